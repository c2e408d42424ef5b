"""The registry of city loaders: which sources a build spec can name, and how each is loaded.

Every loader module registers one :class:`CityLoader` when it is imported, and
:mod:`hapsmodel.scenario.cities` imports every loader module, so importing the package fills the
registry. :meth:`hapsmodel.scenario.spec.BuildSpec.city_loader` picks the loader of the one city key
the spec sets and :mod:`hapsmodel.scenario.build` calls its :attr:`~CityLoader.load`:

* a ``buildings`` file (:data:`CITY_FILE_FIELD`) goes to the loader that claims its suffix
  (:func:`loader_for_file`: the longest matching :attr:`~CityLoader.suffixes`, ignoring case),
  so ``buildings = "city.geojson"`` is read by the GeoJSON loader and
  ``buildings = "city.osm.pbf"`` by the OSM one;
* any other city key (``osm``, ``synthetic``) selects the one loader whose
  :attr:`~CityLoader.spec_field` it is.

Adding a file format takes a new module that ends with
``register_city_loader(CityLoader(..., spec_field="buildings", suffixes=(".gpkg",)))`` and
one import of it in ``hapsmodel/scenario/cities/__init__.py``; ``buildings = "city.gpkg"`` in a spec
file and ``hapsmodel build --buildings city.gpkg`` then use it, with no change to the build
spec or the command line. The loader reads the ``[city]`` options it needs (``height_field``,
``height_unit``, ``base_field``, ``base_unit``, ...) from its :data:`CityOptions`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.scenario.cities.core import City

__all__ = [
    "CITY_FILE_FIELD",
    "CityLoader",
    "CityOptions",
    "city_loaders",
    "loader_for_file",
    "register_city_loader",
]

CityOptions = Mapping[str, Any]
"""The ``[city]`` values of a build spec, by :class:`~hapsmodel.scenario.spec.BuildSpec` field
name."""

CITY_FILE_FIELD = "buildings"
"""The city key whose file is read by the loader that claims the file's suffix."""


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
        The :class:`~hapsmodel.scenario.spec.BuildSpec` field (the ``[city]`` key) that selects this
        source. File formats share :data:`CITY_FILE_FIELD` (``"buildings"``) and are told apart
        by their :attr:`suffixes`; any other field (``"osm"``, ``"synthetic"``) belongs to this
        loader alone and selects it whatever its value (a file path or a preset name).
    option : str
        How the command line names the source, e.g. ``"--buildings FILE.geojson"`` (for
        messages).
    load : callable
        ``load(source, options) -> City``: ``source`` is the value of the city key that selected
        the loader (the file path, or the preset name) and ``options`` the spec's
        :data:`CityOptions`, from which the loader reads the ones it needs.
    needs_center : bool
        Whether the source places the city at the spec's ``center`` (which then is required).
    suffixes : tuple of str
        Lower-case file suffixes (``".geojson"``, ``".osm.pbf"``) of the ``buildings`` files this
        loader reads; empty for a source that reads no file of that key (``synthetic``).
    check : callable, optional
        ``check(source, options)``: raise :class:`~hapsmodel.exceptions.InvalidInputError` for
        a source or option value that :attr:`load` would refuse, without reading any file. The
        build spec calls it when it is validated, so a bad value fails before any work.
    """

    name: str
    description: str
    spec_field: str
    option: str
    load: Callable[[str, CityOptions], City]
    needs_center: bool = False
    suffixes: tuple[str, ...] = ()
    check: Callable[[str, CityOptions], None] | None = None


_LOADERS: dict[str, CityLoader] = {}


def _check_suffixes(loader: CityLoader) -> None:
    """Refuse a file loader without suffixes and suffixes that are not lower-case ``.ext``."""
    if loader.spec_field == CITY_FILE_FIELD and not loader.suffixes:
        raise ValueError(
            f"city loader {loader.name!r} reads {CITY_FILE_FIELD!r} files but claims no "
            "suffixes; give the suffixes of its files, e.g. suffixes=('.gpkg',)"
        )
    for suffix in loader.suffixes:
        if len(suffix) < 2 or not suffix.startswith(".") or suffix != suffix.lower():
            raise ValueError(
                f"city loader {loader.name!r}: suffix {suffix!r} must be a lower-case "
                "'.ext', e.g. '.gpkg' or '.osm.pbf'"
            )


def _clash(loader: CityLoader, known: CityLoader) -> str | None:
    """What ``loader`` and the registered ``known`` both claim, or None."""
    if loader.name == known.name:
        return f"the name {loader.name!r}"
    if loader.spec_field == known.spec_field != CITY_FILE_FIELD:
        return f"the spec field {loader.spec_field!r}"
    shared = [suffix for suffix in loader.suffixes if suffix in known.suffixes]
    if shared:
        return f"the suffix(es) {', '.join(shared)}"
    return None


def register_city_loader(loader: CityLoader) -> CityLoader:
    """Add ``loader`` to the registry (after the ones registered before it) and return it.

    Raises
    ------
    ValueError
        If a registered loader has the same name, the same spec field (other than
        :data:`CITY_FILE_FIELD`, which file formats share) or one of the same suffixes; or if
        a :data:`CITY_FILE_FIELD` loader claims no suffix, or a suffix is not a lower-case
        ``.ext``.
    """
    _check_suffixes(loader)
    for known in _LOADERS.values():
        clash = _clash(loader, known)
        if clash is not None:
            raise ValueError(
                f"city loader {loader.name!r} clashes with the registered loader "
                f"{known.name!r}: both claim {clash}"
            )
    _LOADERS[loader.name] = loader
    return loader


def city_loaders() -> tuple[CityLoader, ...]:
    """Every registered loader, in the order of registration."""
    return tuple(_LOADERS.values())


def loader_for_file(path: str | Path) -> CityLoader:
    """The loader that reads a ``buildings`` file: the longest suffix of its name that one claims.

    Suffixes are compared ignoring case (``CITY.GeoJSON`` is a ``.geojson`` file).

    Raises
    ------
    InvalidInputError
        If no registered loader claims a suffix of the file's name.
    """
    name = Path(path).name.lower()
    claims = [
        (len(suffix), loader)
        for loader in _LOADERS.values()
        for suffix in loader.suffixes
        if name.endswith(suffix)
    ]
    if not claims:
        understood = "; ".join(
            f"{', '.join(loader.suffixes)} ({loader.name})"
            for loader in _LOADERS.values()
            if loader.suffixes
        )
        raise InvalidInputError(
            f"no city loader reads {CITY_FILE_FIELD} file {path}: its name ends in none of the "
            f"understood suffixes {understood}; convert it to one of these formats (or rename "
            "it if it already is one), or add a loader for its format to hapsmodel/scenario/cities/"
        )
    return max(claims, key=lambda claim: claim[0])[1]
