"""The scenario file's schema: its datasets, and the checks both the reader and the writer run.

Every dataset is described by a :class:`DatasetSpec`; :class:`Content` is everything a
scenario file holds, normalised. :func:`check_content` applies the rules of
``docs/file-formats.md`` (shapes that agree, finite values, ranges, index bounds, settings,
metadata types) and raises :class:`~hapsmodel.files.hdf5.FormatError` naming the first
broken one, so hapsmodel never writes a file it would refuse to read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.files.hdf5 import FormatError, decoded
from hapsmodel.gnss.ranging import ErrorPreset
from hapsmodel.gnss.systems import SYSTEMS

__all__ = [
    "DATASETS",
    "ERROR_ATTRS",
    "KIND_TEXT",
    "SETTINGS_ATTRIBUTES",
    "SYSTEM_PREFIXES",
    "Content",
    "DatasetSpec",
    "check_content",
    "check_settings",
    "coerce",
    "generated_receiver_ids",
    "metadata_from",
    "origin_lla",
    "settings_from",
    "upgraded",
]

SKYLINE_BINS = 360
_INT64 = np.iinfo(np.int64)

ERROR_ATTRS = (
    "name",
    "sat_los_mean_m",
    "sat_los_std_m",
    "haps_los_mean_m",
    "haps_los_std_m",
    "sat_nlos_means_m",
    "sat_nlos_stds_m",
    "sat_nlos_weights",
    "haps_nlos_means_m",
    "haps_nlos_stds_m",
    "haps_nlos_weights",
    "psi_sat_los_per_m2",
    "psi_sat_nlos_per_m2",
    "psi_haps_los_per_m2",
    "psi_haps_nlos_per_m2",
)
"""Attributes of ``/errors`` (ErrorPreset.to_dict() and InformationWeights.to_dict() keys)."""

SYSTEM_PREFIXES = tuple(
    prefix for system in SYSTEMS for prefix in (f"{system}_sat_", f"psi_{system}_sat_")
)
"""Prefixes of the optional /errors attributes of a system with its own satellite models."""


@dataclass(frozen=True)
class DatasetSpec:
    """One dataset of the scenario file.

    ``kind`` is the value type ("float", "int", "bool" or "str"); ``shape`` holds fixed sizes
    and dimension letters that must agree between datasets (the first dataset using a letter
    sets it); ``stored`` is the on-disk dtype when it differs from the in-memory one; ``since``
    is the first schema version holding the dataset (older files get it from
    :func:`upgraded`).
    """

    path: str
    field: str
    kind: str
    shape: tuple[int | str, ...]
    units: str = ""
    compress: bool = False
    stored: str = ""
    allow_inf: bool = False
    since: int = 1


DATASETS = (
    DatasetSpec("/receivers/lla", "receivers_lla", "float", ("N", 3), "deg, deg, m"),
    DatasetSpec("/receivers/id", "receiver_ids", "str", ("N",), compress=True, since=2),
    DatasetSpec("/receivers/ecef_m", "receivers_ecef_m", "float", ("N", 3), "m"),
    DatasetSpec(
        "/receivers/skyline_el_deg",
        "skyline_el_deg",
        "float",
        ("N", SKYLINE_BINS),
        "deg",
        compress=True,
        stored="float32",
    ),
    DatasetSpec("/receivers/roi", "roi", "bool", ("N",)),
    DatasetSpec("/roi/center_lla", "center_lla", "float", (3,), "deg, deg, m"),
    DatasetSpec("/epochs/unix_s", "epochs_unix_s", "float", ("E",), "s"),
    DatasetSpec("/epochs/worst", "worst_epochs", "int", ("K",)),
    DatasetSpec("/epochs/sat_only_peb_m", "sat_only_peb_m", "float", ("E",), "m", allow_inf=True),
    DatasetSpec("/satellites/names", "sat_names", "str", ("S",)),
    DatasetSpec("/satellites/ecef_m", "sat_ecef_m", "float", ("E", "S", 3), "m", compress=True),
    DatasetSpec("/satellites/system", "sat_systems", "str", ("S",), since=3),
    DatasetSpec(
        "/city/vertices_enu_m", "city.vertices_enu_m", "float", ("V", 3), "m", compress=True
    ),
    DatasetSpec("/city/faces", "city.faces", "int", ("F", 3), compress=True),
    DatasetSpec("/city/face_building", "city.face_building", "int", ("F",), compress=True),
    DatasetSpec("/city/building_top_m", "city.building_top_m", "float", ("B",), "m"),
    DatasetSpec(
        "/city/structure_triangles_enu_m",
        "city.structure_triangles_enu_m",
        "float",
        ("T", 3, 3),
        "m",
        compress=True,
        since=3,
    ),
    DatasetSpec(
        "/city/triangle_structure", "city.triangle_structure", "int", ("T",), compress=True, since=3
    ),
    DatasetSpec("/city/structure_names", "city.structure_names", "str", ("C",), since=3),
)


def generated_receiver_ids(n_receivers: int) -> tuple[str, ...]:
    """Ids of receivers that have no name of their own: ``rx`` and the 0-based row, 6 digits.

    Grid and street receivers get these at build time, and so do the receivers of a schema
    version 1 file (which stored no ids) when it is read.
    """
    return tuple(f"rx{index:06d}" for index in range(n_receivers))


def upgraded(spec: DatasetSpec, arrays: Mapping[str, NDArray[Any]]) -> NDArray[Any]:
    """The value of a dataset that a file of an older schema version lacks."""
    if spec.path == "/receivers/id":
        n_receivers = arrays["/receivers/lla"].shape[0]
        return np.asarray(generated_receiver_ids(n_receivers), dtype=object)
    if spec.path == "/satellites/system":  # GPS alone before version 3
        return np.asarray(["gps"] * arrays["/satellites/names"].shape[0], dtype=object)
    if spec.since == 3 and spec.path.startswith("/city/"):  # no structures before version 3
        empty = {"float": np.zeros((0, 3, 3)), "int": np.zeros(0, np.int64)}
        return empty.get(spec.kind, np.zeros(0, dtype=object))
    raise FormatError(f"dataset {spec.path} is missing")  # pragma: no cover - a schema bug


@dataclass(frozen=True)
class Content:
    """Everything a scenario file holds, normalised (arrays keyed by dataset path)."""

    arrays: dict[str, NDArray[Any]]
    city_source: str
    city_origin_lla: NDArray[np.float64]
    errors: ErrorPreset
    settings: dict[str, float | int]
    metadata: dict[str, Any]


# --------------------------------------------------------------------------- shared checks

KIND_TEXT = {
    "float": "real numbers",
    "int": "integers",
    "bool": "booleans (or 0/1)",
    "str": "strings",
}


def coerce(spec: DatasetSpec, value: Any) -> NDArray[Any]:
    """``value`` as an array of the spec's in-memory dtype, or a FormatError naming the dtype."""
    if spec.kind == "str":
        return _names(spec, value)
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        raise FormatError(
            f"{spec.path} is not a rectangular array of {KIND_TEXT[spec.kind]}"
        ) from None
    kind = array.dtype.kind
    if spec.kind == "float" and kind in "fiu":
        return array.astype(np.float64)
    if spec.kind == "int" and kind in "iu":
        return array.astype(np.int64)
    if spec.kind == "bool" and kind == "b":
        return array
    if spec.kind == "bool" and kind in "iu":
        _check_interval(spec.path, array, 0, 1)
        return array.astype(np.bool_)
    raise FormatError(f"{spec.path} has dtype {array.dtype}, expected {KIND_TEXT[spec.kind]}")


def _names(spec: DatasetSpec, value: Any) -> NDArray[Any]:
    if isinstance(value, str):
        raise FormatError(f"{spec.path} must be a sequence of strings, got the string {value!r}")
    names = value if isinstance(value, np.ndarray) else np.asarray(list(value), dtype=object)
    bad = [name for name in names.ravel() if not isinstance(name, str)]
    if bad:
        raise FormatError(f"{spec.path} must hold strings, got {bad[0]!r}")
    return names.astype(object)


def origin_lla(value: Any) -> NDArray[np.float64]:
    try:
        origin = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FormatError(f"/city origin_lla must be 3 numbers, got {value!r}") from None
    if origin.shape != (3,):
        raise FormatError(f"/city origin_lla must be 3 numbers (lat, lon, h), got {value!r}")
    return origin


def check_content(content: Content) -> None:
    dims = _check_shapes(content.arrays)
    for spec in DATASETS:
        if spec.kind == "float":
            _check_finite(spec.path, content.arrays[spec.path], spec.allow_inf)
    _check_values(content.arrays, dims)
    _check_finite("/city origin_lla", content.city_origin_lla, allow_inf=False)
    _check_lla("/city origin_lla", content.city_origin_lla[None, :])
    check_settings(content.settings)
    _check_roi(content)


def _check_roi(content: Content) -> None:
    """The ROI must hold a receiver: the objective averages over it."""
    if not content.arrays["/receivers/roi"].any():
        threshold = content.settings["skyline_threshold_deg"]
        raise FormatError(
            "/receivers/roi selects no receiver: none has a mean skyline elevation above "
            f"skyline_threshold_deg = {threshold:g} deg (the ROI rule), so there is no PEB to "
            "optimize; lower skyline_threshold_deg or place the receivers in a denser part of "
            "the city"
        )


def _check_shapes(arrays: Mapping[str, NDArray[Any]]) -> dict[str, tuple[int, str]]:
    """Check every shape; returns the dimension letters as (size, defining dataset)."""
    dims: dict[str, tuple[int, str]] = {}
    for spec in DATASETS:
        shape = arrays[spec.path].shape
        expected = "(" + ", ".join(str(d) for d in spec.shape) + ")"
        if len(shape) != len(spec.shape):
            raise FormatError(f"{spec.path} has shape {shape}, expected {expected}")
        for want, got in zip(spec.shape, shape, strict=True):
            if isinstance(want, str) and want not in dims:
                dims[want] = (got, spec.path)
            elif isinstance(want, str) and dims[want][0] != got:
                size, source = dims[want]
                raise FormatError(
                    f"{spec.path} has shape {shape}, expected {expected} with {want} = {size} "
                    f"as in {source}"
                )
            elif isinstance(want, int) and want != got:
                raise FormatError(f"{spec.path} has shape {shape}, expected {expected}")
    return dims


def _first(mask: NDArray[np.bool_]) -> int | tuple[int, ...]:
    index = tuple(int(i) for i in np.argwhere(mask)[0])
    return index[0] if len(index) == 1 else index


def _check_finite(label: str, values: NDArray[np.float64], allow_inf: bool) -> None:
    bad = np.isnan(values) if allow_inf else ~np.isfinite(values)
    if bad.any():
        index = _first(bad)
        allowed = "NaN is not allowed (+inf is)" if allow_inf else "values must be finite"
        raise FormatError(f"{label} holds {values[index]} at index {index}; {allowed}")


def _check_interval(label: str, values: NDArray[Any], lo: float, hi: float) -> None:
    bad = (values < lo) | (values > hi)
    if bad.any():
        index = _first(bad)
        raise FormatError(
            f"{label} is {values[index]:g} at index {index}, outside [{lo:g}, {hi:g}]"
        )


def _check_lla(label: str, lla: NDArray[np.float64]) -> None:
    _check_interval(f"{label} latitude (column 0)", lla[:, 0], -90.0, 90.0)
    _check_interval(f"{label} longitude (column 1)", lla[:, 1], -180.0, 180.0)


def _check_ids(label: str, ids: NDArray[Any], owner: str = "receiver") -> None:
    """Ids must be non-empty, without surrounding spaces, and unique."""
    for index, name in enumerate(ids):
        if not name or name != name.strip():
            raise FormatError(
                f"{label} holds {name!r} at index {index}; ids must be non-empty, without "
                "leading or trailing spaces"
            )
    names, counts = np.unique(ids.astype(str), return_counts=True)
    if (counts > 1).any():
        repeated = names[counts > 1]
        raise FormatError(
            f"{label} repeats the id {str(repeated[0])!r} ({int(counts.max())} times; "
            f"{repeated.size} ids repeated); every {owner} needs its own id"
        )


def _check_indices(label: str, indices: NDArray[np.int64], dim: tuple[int, str]) -> None:
    size, source = dim
    bad = (indices < 0) | (indices >= size)
    if bad.any():
        index = _first(bad)
        raise FormatError(
            f"{label} holds index {indices[index]} at position {index}, but {source} has "
            f"{size} rows (valid indices 0 to {size - 1})"
        )


def _check_values(arrays: Mapping[str, NDArray[Any]], dims: dict[str, tuple[int, str]]) -> None:
    _check_lla("/receivers/lla", arrays["/receivers/lla"])
    _check_ids("/receivers/id", arrays["/receivers/id"])
    _check_lla("/roi/center_lla", arrays["/roi/center_lla"][None, :])
    _check_interval("/receivers/skyline_el_deg", arrays["/receivers/skyline_el_deg"], 0.0, 90.0)
    _check_interval("/epochs/sat_only_peb_m", arrays["/epochs/sat_only_peb_m"], 0.0, math.inf)
    _check_indices("/epochs/worst", arrays["/epochs/worst"], dims["E"])
    _check_indices("/city/faces", arrays["/city/faces"], dims["V"])
    _check_indices("/city/face_building", arrays["/city/face_building"], dims["B"])
    _check_indices("/city/triangle_structure", arrays["/city/triangle_structure"], dims["C"])
    _check_ids("/city/structure_names", arrays["/city/structure_names"], "structure")
    _check_systems(arrays["/satellites/system"])


def _check_systems(systems: NDArray[Any]) -> None:
    for index, name in enumerate(systems):
        if name not in SYSTEMS:
            raise FormatError(
                f"/satellites/system holds {name!r} at index {index}; every satellite's system "
                f"must be one of {', '.join(SYSTEMS)}"
            )


SETTINGS_ATTRIBUTES: dict[str, type] = {
    "elevation_mask_deg": float,
    "skyline_threshold_deg": float,
    "alt_min_m": float,
    "alt_max_m": float,
    "n_min": int,
    "n_max": int,
    "peb_threshold_m": float,
    "n_worst": int,
}
"""The attributes of ``/settings`` and their kinds (the fields of
:class:`hapsmodel.scenario.settings.Settings`, which a test keeps equal)."""


def settings_from(values: Mapping[str, Any]) -> dict[str, float | int]:
    """The ``/settings`` values of a mapping (HDF5 attributes or ``asdict`` of the scenario's
    settings), every attribute present and typed."""
    typed: dict[str, Any] = {}
    for name, kind in SETTINGS_ATTRIBUTES.items():
        if name not in values:
            raise FormatError(f"attribute `{name}` of /settings is missing")
        typed[name] = _setting_value(name, values[name], kind)
    return typed


def _setting_value(name: str, value: Any, kind: type) -> Any:
    is_bool = isinstance(value, bool | np.bool_)
    if kind is int and isinstance(value, int | np.integer) and not is_bool:
        return int(value)
    if kind is float and isinstance(value, int | float | np.integer | np.floating) and not is_bool:
        return float(value)
    plain = value.item() if isinstance(value, np.generic) else value
    expected = "an integer" if kind is int else "a real number"
    raise FormatError(f"/settings `{name}` is {plain!r}, expected {expected}")


def check_settings(values: Mapping[str, float | int]) -> None:
    """Every setting finite and within the rules of docs/file-formats.md, else a FormatError."""
    s = SimpleNamespace(**values)
    for name, value in values.items():
        if not math.isfinite(value):
            raise FormatError(f"/settings `{name}` is {value}, expected a finite number")
    rules = (
        (s.alt_min_m < s.alt_max_m, f"alt_min_m ({s.alt_min_m}) < alt_max_m ({s.alt_max_m})"),
        (0 <= s.n_min <= s.n_max, f"0 <= n_min ({s.n_min}) <= n_max ({s.n_max})"),
        (
            0.0 <= s.elevation_mask_deg < 90.0,
            f"elevation_mask_deg ({s.elevation_mask_deg}) in [0, 90)",
        ),
        (
            0.0 <= s.skyline_threshold_deg <= 90.0,
            f"skyline_threshold_deg ({s.skyline_threshold_deg}) in [0, 90]",
        ),
        (s.peb_threshold_m > 0.0, f"peb_threshold_m ({s.peb_threshold_m}) > 0"),
        (s.n_worst >= 1, f"n_worst ({s.n_worst}) >= 1"),
    )
    for ok, rule in rules:
        if not ok:
            raise FormatError(f"/settings must satisfy {rule}")


def metadata_from(values: Any) -> dict[str, Any]:
    """Metadata (a dict or the attributes of /metadata) with plain Python values, in order."""
    if not isinstance(values, Mapping):
        raise FormatError(f"metadata must be a dict, got {type(values).__name__}")
    return {key: _metadata_value(key, value) for key, value in values.items()}


def _metadata_value(key: Any, value: Any) -> str | bool | int | float:
    """A metadata value as a plain Python str/bool/int/float, or a FormatError."""
    if not isinstance(key, str) or not key:
        raise FormatError(f"metadata keys must be non-empty strings, got {key!r}")
    value = decoded(value)
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        if not _INT64.min <= int(value) <= _INT64.max:
            raise FormatError(f"/metadata `{key}` = {value} does not fit a 64-bit integer")
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value)
    raise FormatError(
        f"/metadata `{key}` holds a {type(value).__name__} ({value!r:.60}); metadata values must "
        "be str, int, float or bool (e.g. store a dict as json.dumps(...))"
    )
