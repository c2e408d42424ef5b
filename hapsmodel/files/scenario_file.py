"""The scenario file ``scenario.h5`` (schema version 3): writing and reading.

:func:`write_scenario` stores a scenario atomically
(:func:`~hapsmodel.files.hdf5.atomic_write`) after checking its content with the reader's
rules (:func:`~hapsmodel.files.scenario_schema.check_content`), and
:func:`read_scenario_fields` reads one back after checking every dataset and attribute, so a
damaged, foreign or outdated file fails with one :class:`~hapsmodel.exceptions.DataFileError`
naming the file, the problem and the fix instead of failing later in the solvers. The writer
reports a bad field as :class:`~hapsmodel.exceptions.InvalidInputError`. This module knows the
layout, not the :class:`~hapsmodel.scenario.scenario.Scenario` type, which builds itself from the
fields. The layout is specified in ``docs/file-formats.md``. Files of older schema versions are
still read: version 1 stored no receiver ids (its receivers get generated ids), versions 1 and 2
no structures (their cities have none).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from hapsmodel._version import __version__
from hapsmodel.exceptions import ErrorModelError, InvalidInputError
from hapsmodel.files.hdf5 import (
    FileType,
    FormatError,
    atomic_write,
    attr,
    decoded,
    group,
    open_file,
)
from hapsmodel.files.scenario_schema import (
    DATASETS,
    ERROR_ATTRS,
    KIND_TEXT,
    SYSTEM_PREFIXES,
    Content,
    DatasetSpec,
    check_content,
    coerce,
    metadata_from,
    origin_lla,
    settings_from,
    upgraded,
)
from hapsmodel.gnss.ranging import ErrorPreset, InformationWeights

__all__ = [
    "READABLE_SCENARIO_SCHEMA_VERSIONS",
    "SCENARIO_FILE",
    "SCENARIO_KIND",
    "SCENARIO_SCHEMA_VERSION",
    "read_scenario_fields",
    "write_scenario",
]

SCENARIO_SCHEMA_VERSION = 3
"""Schema version that :func:`write_scenario` writes."""

READABLE_SCENARIO_SCHEMA_VERSIONS: tuple[int, ...] = (1, 2, 3)
"""Schema versions that :func:`read_scenario_fields` reads."""

SCENARIO_KIND = "hapsmodel-scenario"
"""Root ``kind`` attribute of a scenario file."""

SCENARIO_FILE = FileType(
    SCENARIO_KIND,
    "scenario file",
    READABLE_SCENARIO_SCHEMA_VERSIONS,
    "rebuild it with `hapsmodel build`",
)

PSI_RTOL = 1e-6
"""Relative tolerance between stored information weights and those of the stored model."""

_CHUNK_BYTES = 1 << 20
_WIDE_ROW_ITEMS = 64
_GZIP: dict[str, Any] = {
    "compression": "gzip",
    "compression_opts": 4,
    "shuffle": True,
    "fletcher32": True,
}

# --------------------------------------------------------------------------- scenario: write


def write_scenario(scenario: Any, path: str | Path) -> None:
    """Write a :class:`~hapsmodel.scenario.scenario.Scenario` to ``path`` (schema version 3),
    atomically.

    The content is checked first with the reader's rules, so nothing is written (and an
    existing file is kept) when a check fails. Skyline elevations are stored as float32
    (rounding error below 4e-6 deg, a ~1e-5 deg resolution); everything else is stored exactly.

    Raises
    ------
    InvalidInputError
        If a field breaks the schema (shape, dtype, NaN, range, settings, a metadata value
        that is not str/int/float/bool).
    DataFileError
        If the file cannot be written (see :func:`atomic_write`).
    """
    path = Path(path)
    try:
        content = _content_of(scenario)
        check_content(content)
    except FormatError as problem:
        raise InvalidInputError(
            f"cannot write scenario file {path}: {problem}; correct that field of the Scenario "
            "before saving it"
        ) from None
    atomic_write(path, functools.partial(_write_content, content=content))


def _content_of(scenario: Any) -> Content:
    arrays = {
        spec.path: coerce(spec, functools.reduce(getattr, spec.field.split("."), scenario))
        for spec in DATASETS
    }
    if not isinstance(scenario.errors, ErrorPreset):
        raise FormatError(f"errors must be an ErrorPreset, got {type(scenario.errors).__name__}")
    if not isinstance(scenario.city.source, str):
        raise FormatError(f"city.source must be a str, got {scenario.city.source!r}")
    return Content(
        arrays=arrays,
        city_source=scenario.city.source,
        city_origin_lla=origin_lla(scenario.city.origin_lla),
        errors=scenario.errors,
        settings=settings_from(asdict(scenario.settings)),
        metadata=metadata_from(scenario.metadata),
    )


def _write_content(h5: h5py.File, content: Content) -> None:
    h5.attrs["schema_version"] = np.int64(SCENARIO_SCHEMA_VERSION)
    h5.attrs["kind"] = SCENARIO_KIND
    h5.attrs["hapsmodel_version"] = __version__
    for spec in DATASETS:
        _write_dataset(h5, spec, content.arrays[spec.path])
    h5["/city"].attrs["source"] = content.city_source
    h5["/city"].attrs["origin_lla"] = content.city_origin_lla
    _write_attrs(h5.create_group("errors"), _errors_attrs(content.errors))
    _write_attrs(h5.create_group("settings"), dict(content.settings))
    _write_attrs(h5.create_group("metadata", track_order=True), content.metadata)


def _write_dataset(h5: h5py.File, spec: DatasetSpec, array: NDArray[Any]) -> None:
    """Create the dataset ``spec.path`` (and its groups) holding ``array``."""
    options = _compression(array, spec) if spec.compress else {}
    if spec.kind == "str":
        dataset = h5.create_dataset(spec.path, data=_text(spec, array), **options)
    else:
        dataset = h5.create_dataset(spec.path, data=_stored(spec, array), **options)
    if spec.units:
        dataset.attrs["units"] = spec.units


def _text(spec: DatasetSpec, array: NDArray[Any]) -> NDArray[Any]:
    """UTF-8 strings: fixed-length when compressed (HDF5 filters refuse variable length)."""
    if not spec.compress:
        return np.asarray(array, dtype=h5py.string_dtype())
    encoded = [text.encode() for text in array.ravel()]
    fixed = h5py.string_dtype(length=max(map(len, encoded), default=1) or 1)
    return np.asarray(encoded, dtype=fixed).reshape(array.shape)


def _compression(array: NDArray[Any], spec: DatasetSpec) -> dict[str, Any]:
    """gzip options; wide rows (the skyline) are chunked as whole rows of ~1 MiB chunks.

    Narrow arrays keep h5py's chunk guess, which splits columns apart (better for vertices).
    """
    row_items = math.prod(array.shape[1:])
    if array.size == 0 or row_items < _WIDE_ROW_ITEMS:
        return _GZIP | {"chunks": True}
    row_bytes = row_items * np.dtype(spec.stored or array.dtype).itemsize
    rows = min(array.shape[0], max(1, _CHUNK_BYTES // row_bytes))
    return _GZIP | {"chunks": (rows, *array.shape[1:])}


def _stored(spec: DatasetSpec, array: NDArray[Any]) -> NDArray[Any]:
    if spec.stored:
        return array.astype(spec.stored)
    if spec.kind == "int" and spec.compress:
        fits = array.size == 0 or int(array.max()) <= np.iinfo(np.int32).max
        return array.astype(np.int32 if fits else np.int64)
    return array


def _write_attrs(group: h5py.Group, values: Mapping[str, Any]) -> None:
    for key, value in values.items():
        group.attrs[key] = _attr_value(value)


def _attr_value(value: Any) -> Any:
    """Python value -> explicitly typed HDF5 attribute value."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return np.bool_(value)
    if isinstance(value, int | np.integer):
        return np.int64(value)
    if isinstance(value, list | tuple | np.ndarray):
        return np.asarray(value, dtype=np.float64)
    return np.float64(value)


def _errors_attrs(errors: ErrorPreset) -> dict[str, Any]:
    """The /errors attributes: the preset, its four psi, and the psi of every system with its
    own models (``psi_galileo_sat_los_per_m2``, ...; none for a preset without)."""
    return errors.to_dict() | errors.information_weights().to_dict() | _system_psi(errors)


def _system_psi(errors: ErrorPreset) -> dict[str, float]:
    return {
        f"psi_{system}_sat_{kind}_per_m2": psi_per_m2
        for system, pair in errors.system_information_weights().items()
        for kind, psi_per_m2 in zip(("los", "nlos"), pair, strict=True)
    }


# --------------------------------------------------------------------------- scenario: read


def read_scenario_fields(path: str | Path) -> dict[str, Any]:
    """Read and validate a scenario file; the fields of a
    :class:`~hapsmodel.scenario.scenario.Scenario`.

    Returns
    -------
    dict
        The Scenario's fields: read-only float64 arrays (int64 indices, bool ROI),
        ``sat_names`` a tuple of str, ``errors`` rebuilt by :meth:`ErrorPreset.from_dict`,
        ``settings`` a dict of the ``/settings`` attributes, ``metadata`` a dict, and
        ``city`` a dict of the fields of :class:`~hapsmodel.scenario.scenario.CityMeshData`.

    Raises
    ------
    DataFileError
        With one message naming the file, the problem and the fix, if the file is missing,
        not HDF5, truncated, not a scenario, of an unknown schema version, or if a dataset or
        attribute is missing or has a wrong shape, dtype or value (see docs/file-formats.md).
        A schema version 1 file's receivers get
        :func:`~hapsmodel.files.scenario_schema.generated_receiver_ids`.
    """
    path = Path(path)
    with open_file(path, SCENARIO_FILE) as h5:
        content = _read_content(h5)
        check_content(content)
    return _fields_of(content)


def _read_content(h5: h5py.File) -> Content:
    version = int(h5.attrs["schema_version"])  # checked by open_file
    arrays = {spec.path: _read_array(h5, spec) for spec in DATASETS if spec.since <= version}
    for spec in DATASETS:
        if spec.since > version:
            arrays[spec.path] = upgraded(spec, arrays)
    city = group(h5, "/city")
    source = decoded(attr(city, "source"))
    if not isinstance(source, str):
        raise FormatError(f"attribute `source` of /city must be a string, got {source!r}")
    return Content(
        arrays=arrays,
        city_source=source,
        city_origin_lla=origin_lla(attr(city, "origin_lla")),
        errors=_read_errors(group(h5, "/errors")),
        settings=settings_from(group(h5, "/settings").attrs),
        metadata=metadata_from(group(h5, "/metadata").attrs),
    )


def _read_array(h5: h5py.File, spec: DatasetSpec) -> NDArray[Any]:
    dataset = h5.get(spec.path)
    if not isinstance(dataset, h5py.Dataset):
        raise FormatError(f"dataset {spec.path} is missing")
    is_text = h5py.check_string_dtype(dataset.dtype) is not None
    if spec.kind != "str" and is_text:
        raise FormatError(f"dataset {spec.path} holds strings, expected {KIND_TEXT[spec.kind]}")
    if spec.kind != "str":
        return coerce(spec, dataset[()])
    if not is_text:
        raise FormatError(f"dataset {spec.path} has dtype {dataset.dtype}, expected UTF-8 strings")
    try:
        return np.asarray(dataset.asstr()[()], dtype=object)
    except UnicodeDecodeError:
        raise FormatError(f"dataset {spec.path} holds strings that are not valid UTF-8") from None


def _read_errors(group: h5py.Group) -> ErrorPreset:
    names = [*ERROR_ATTRS, *(name for name in group.attrs if name.startswith(SYSTEM_PREFIXES))]
    attrs = {name: decoded(attr(group, name)) for name in names}
    try:
        errors = ErrorPreset.from_dict(attrs)
        stored = InformationWeights.from_dict(attrs).to_dict()
    except ErrorModelError as err:
        raise FormatError(
            f"the attributes of /errors are not a valid error model: {err}"
        ) from None
    stored |= {name: _psi_attr(name, attrs[name]) for name in attrs if name not in stored}
    expected = errors.information_weights().to_dict() | _system_psi(errors)
    for name, psi_per_m2 in expected.items():
        if name not in stored:
            raise FormatError(f"attribute `{name}` of /errors is missing")
        if not math.isclose(stored[name], psi_per_m2, rel_tol=PSI_RTOL):
            raise FormatError(
                f"attribute `{name}` of /errors is {stored[name]:.9g} but the stored error "
                f"model gives {psi_per_m2:.9g}"
            )
    return errors


def _psi_attr(name: str, value: Any) -> Any:
    """A stored system psi as a float (a model parameter is returned unchanged)."""
    if not name.startswith("psi_"):
        return value
    try:
        return float(value)
    except (TypeError, ValueError):
        raise FormatError(f"attribute `{name}` of /errors is {value!r}, not a number") from None


def _fields_of(content: Content) -> dict[str, Any]:
    top: dict[str, Any] = {}
    city: dict[str, Any] = {}
    for spec in DATASETS:
        array = content.arrays[spec.path]
        array.setflags(write=False)
        if spec.field.startswith("city."):
            city[spec.field.removeprefix("city.")] = array
        else:
            top[spec.field] = array
    for name in ("sat_names", "sat_systems", "receiver_ids"):
        top[name] = tuple(str(text) for text in top[name])
    city["structure_names"] = tuple(str(text) for text in city["structure_names"])
    city.update(
        origin_lla=tuple(float(v) for v in content.city_origin_lla),
        source=content.city_source,
    )
    return {
        **top,
        "city": city,
        "errors": content.errors,
        "settings": content.settings,
        "metadata": dict(content.metadata),
    }

