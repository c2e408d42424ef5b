"""The registry of city loaders: which sources a build spec can name, and how each is loaded.

Every loader module registers one :class:`CityLoader` when it is imported, and
:mod:`hapsmodel.cities` imports every loader module, so importing the package fills the
registry. :meth:`hapsmodel.spec.BuildSpec.city_loader` picks the loader whose
:attr:`~CityLoader.spec_field` the spec sets and :mod:`hapsmodel.build` calls its
:attr:`~CityLoader.load`.

Adding a source takes a new module that ends with ``register_city_loader(CityLoader(...))``
and one import of it in ``hapsmodel/cities/__init__.py``. (A source that needs a ``[city]``
key the spec does not have yet also needs that :class:`~hapsmodel.spec.BuildSpec` field and
its command-line option.)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hapsmodel.cities.core import City

__all__ = ["CityLoader", "CityOptions", "city_loaders", "register_city_loader"]

CityOptions = Mapping[str, Any]
"""The ``[city]`` values of a build spec, by :class:`~hapsmodel.spec.BuildSpec` field name."""


@dataclass(frozen=True)
class CityLoader:
    """One source of cities that a build spec can name.

    Attributes
    ----------
    name : str
        Short name of the source, e.g. ``"geojson"``.
    description : str
        One line on what the source reads.
    spec_field : str
        The :class:`~hapsmodel.spec.BuildSpec` field (the ``[city]`` key) whose value selects
        this source: a file path or a preset name. A spec sets exactly one such field.
    option : str
        How the command line names the source, e.g. ``"--buildings FILE.geojson"`` (for
        messages).
    load : callable
        ``load(options) -> City``, ``options`` being the spec's :data:`CityOptions`.
    needs_center : bool
        Whether the source places the city at the spec's ``center`` (which then is required).
    """

    name: str
    description: str
    spec_field: str
    option: str
    load: Callable[[CityOptions], City]
    needs_center: bool = False


_LOADERS: dict[str, CityLoader] = {}


def register_city_loader(loader: CityLoader) -> CityLoader:
    """Add ``loader`` to the registry (after the ones registered before it) and return it.

    Raises
    ------
    ValueError
        If a loader of the same name or for the same spec field is already registered.
    """
    for known in _LOADERS.values():
        if loader.name == known.name or loader.spec_field == known.spec_field:
            raise ValueError(
                f"city loader {loader.name!r} (spec field {loader.spec_field!r}) clashes with "
                f"the registered loader {known.name!r} (spec field {known.spec_field!r})"
            )
    _LOADERS[loader.name] = loader
    return loader


def city_loaders() -> tuple[CityLoader, ...]:
    """Every registered loader, in the order of registration."""
    return tuple(_LOADERS.values())
