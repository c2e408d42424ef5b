"""Load a city from a GeoJSON FeatureCollection of footprints with a height property.

Registered as the ``geojson`` city source: the ``buildings`` key of a spec's ``[city]``
section (``--buildings FILE.geojson``), read with its ``height_field``, ``height_unit``,
``base_field`` and ``base_unit``.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from shapely.geometry import shape

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.scenario.cities.core import IDW_NEIGHBOURS, City, idw
from hapsmodel.scenario.cities.features import parse_number, sorted_counts
from hapsmodel.scenario.cities.frame import (
    check_lonlat_bounds,
    check_origin,
    default_origin,
    enu_polygons,
)
from hapsmodel.scenario.cities.registry import CityLoader, CityOptions, register_city_loader

__all__ = ["load_geojson", "read_features"]

_UNIT_TO_M = {"m": 1.0, "ft": 0.3048}
_SENTINEL = -9999.0  # the "unknown height" value of NYC and PLATEAU exports


@dataclass
class _Feature:
    """One accepted GeoJSON feature before conversion to ENU."""

    geometry: Any
    height_m: float
    base_m: float  # NaN when unknown


def _unit_scale(unit: str, what: str) -> float:
    if unit not in _UNIT_TO_M:
        raise InvalidInputError(
            f"unknown {what} {unit!r}; use one of {sorted(_UNIT_TO_M)} (metres or feet)"
        )
    return _UNIT_TO_M[unit]


def read_features(path: Path, layer: str, kinds: str) -> list[Any]:
    """The features of the GeoJSON FeatureCollection in ``path``.

    Parameters
    ----------
    path : Path
    layer : str
        What the file holds (``"buildings"``, ``"structures"``), for the messages.
    kinds : str
        The geometry types the reader accepts (``"Polygon/MultiPolygon"``), for the messages.

    Raises
    ------
    DataFileError
        If the file is missing, not UTF-8, empty, not JSON, not a FeatureCollection, or has no
        features.
    """
    return _feature_list(_read_json(path, layer), path, layer, kinds)


def _read_json(path: Path, layer: str) -> Any:
    if not path.exists():
        raise DataFileError(f"GeoJSON file {path} does not exist; check the path")
    if not path.is_file():
        raise DataFileError(f"{path} is not a file; pass the path of a .geojson file")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{path} is not UTF-8 text ({exc}); save it as UTF-8") from None
    if not text.strip():
        raise DataFileError(f"GeoJSON file {path} is empty; re-export the {layer} layer")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFileError(
            f"{path} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); "
            "re-export it as GeoJSON"
        ) from None


def _feature_list(data: Any, path: Path, layer: str, kinds: str) -> list[Any]:
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        found = data.get("type") if isinstance(data, dict) else type(data).__name__
        raise DataFileError(
            f"{path} is not a GeoJSON FeatureCollection (top-level type {found!r}); export "
            f"the {layer} as a FeatureCollection of {kinds} features"
        )
    features = data.get("features")
    if not isinstance(features, list) or not features:
        raise DataFileError(
            f"{path} is a FeatureCollection with no features; export a layer that contains {layer}"
        )
    return features


def _properties(feature: Any) -> dict[str, Any]:
    props = feature.get("properties") if isinstance(feature, dict) else None
    return props if isinstance(props, dict) else {}


def _check_field_present(features: list[Any], name: str, what: str, path: Path) -> None:
    if any(name in _properties(f) for f in features):
        return
    available = sorted({key for f in features[:200] for key in _properties(f)})
    shown = ", ".join(available[:12]) + (", ..." if len(available) > 12 else "")
    raise InvalidInputError(
        f"{what} {name!r} is not a property of any feature in {path}; pick one of the "
        f"available properties: {shown or '(none)'}"
    )


def _height_or_reason(props: dict[str, Any], name: str, scale: float, min_m: float) -> Any:
    """The height in metres, or the reason (str) why the feature is skipped."""
    if props.get(name) is None:
        return "missing height"
    raw = parse_number(props[name])
    if raw is None:
        return "non-numeric height"
    if raw == _SENTINEL:
        return "unknown height (-9999)"
    if raw <= 0.0:
        return "non-positive height"
    if raw * scale < min_m:
        return f"height below {min_m:g} m"
    return raw * scale


def _geometry_or_reason(feature: Any) -> Any:
    """A 2D shapely (Multi)Polygon in lon/lat, or the reason (str) why it is skipped."""
    geometry = feature.get("geometry") if isinstance(feature, dict) else None
    if not isinstance(geometry, dict):
        return "missing geometry"
    kind = geometry.get("type")
    if kind not in ("Polygon", "MultiPolygon"):
        return f"not a polygon ({kind})"
    try:
        polygon = shapely.force_2d(shape(geometry))
    except (ValueError, TypeError, AttributeError, IndexError, shapely.errors.GEOSException):
        return "malformed geometry"
    return polygon if not polygon.is_empty else "empty geometry"


def _parse_features(
    features: list[Any],
    height_field: str,
    height_scale: float,
    base_field: str | None,
    base_scale: float,
    min_height_m: float,
    skipped: Counter[str],
) -> list[_Feature]:
    kept = []
    for feature in features:
        props = _properties(feature)
        height = _height_or_reason(props, height_field, height_scale, min_height_m)
        geometry = _geometry_or_reason(feature) if not isinstance(height, str) else height
        if isinstance(geometry, str):
            skipped[geometry] += 1
            continue
        base = parse_number(props.get(base_field)) if base_field else 0.0
        base_m = base * base_scale if base is not None else math.nan
        kept.append(_Feature(geometry, height, base_m))
    return kept


def _fill_missing_bases(
    centroids_m: NDArray[np.float64], base_m: NDArray[np.float64], notes: Counter[str]
) -> NDArray[np.float64]:
    """Interpolate unknown (NaN) bases from the known ones (inverse distance, 8 nearest)."""
    unknown = np.isnan(base_m)
    if not unknown.any():
        return base_m
    if unknown.all():
        notes["base unknown (set to 0)"] += int(unknown.sum())
        return np.zeros_like(base_m)
    tree = cKDTree(centroids_m[~unknown])
    k = min(IDW_NEIGHBOURS, int((~unknown).sum()))
    dist_m, index = tree.query(centroids_m[unknown], k=k)
    dist_m, index = dist_m.reshape(-1, k), index.reshape(-1, k)
    filled = base_m.copy()
    filled[unknown] = idw(dist_m, base_m[~unknown][index])
    notes["base interpolated (missing or non-numeric)"] += int(unknown.sum())
    return filled


def _no_buildings_error(path: Path, n_features: int, skipped: Counter[str]) -> DataFileError:
    reasons = ", ".join(f"{n} {why}" for why, n in sorted_counts(skipped).items())
    return DataFileError(
        f"no buildings left in {path}: all {n_features} features were skipped ({reasons}); "
        "check the height property and its unit (height_field and height_unit in [city], "
        "--height-field and --height-unit)"
    )


def load_geojson(
    path: str | Path,
    height_field: str,
    height_unit: str = "m",
    base_field: str | None = None,
    base_unit: str | None = None,
    origin_lla: Sequence[float] | None = None,
    min_height_m: float = 0.5,
) -> City:
    """Read building footprints with heights from a GeoJSON FeatureCollection.

    Every Polygon feature, and every polygon part of a MultiPolygon feature, becomes a building
    (the parts share the feature's height). 3D coordinates are accepted and their z ignored.
    Features without a usable height (missing, non-numeric, the -9999 sentinel, <= 0 or below
    ``min_height_m``) or without a polygonal geometry are skipped and counted in
    :attr:`City.skipped`; invalid polygons are repaired with ``shapely.make_valid``.

    Parameters
    ----------
    path : str or Path
        The GeoJSON file (lon/lat WGS-84 degrees). It is only read, never modified.
    height_field : str
        Property holding the building height above ground (numbers or numeric strings).
    height_unit : {"m", "ft"}
        Unit of ``height_field``.
    base_field : str, optional
        Property holding the ground elevation of each building. Bases are made relative to
        the lowest one, which becomes the origin altitude (unless ``origin_lla`` is given).
        Missing values are interpolated from the neighbouring buildings.
    base_unit : {"m", "ft"}, optional
        Unit of ``base_field``; defaults to ``height_unit``.
    origin_lla : (lat_deg, lon_deg, alt_m), optional
        ENU origin. Default: the centre of the footprints' lon/lat bounding box, at the lowest
        base (or 0 m without ``base_field``).
    min_height_m : float
        Buildings lower than this (metres) are skipped.

    Returns
    -------
    City

    Raises
    ------
    DataFileError
        The file is missing, empty, not JSON, not a FeatureCollection, has no features, or
        no building survives the checks.
    InvalidInputError
        An unknown unit, or a height/base property that no feature has.
    """
    path = Path(path)
    height_scale = _unit_scale(height_unit, "height_unit")
    base_scale = _unit_scale(base_unit or height_unit, "base_unit")
    features = read_features(path, "buildings", "Polygon/MultiPolygon")
    _check_field_present(features, height_field, "height_field", path)
    if base_field is not None:
        _check_field_present(features, base_field, "base_field", path)
    skipped: Counter[str] = Counter()
    kept = _parse_features(
        features, height_field, height_scale, base_field, base_scale, min_height_m, skipped
    )
    if not kept:
        raise _no_buildings_error(path, len(features), skipped)
    return _city_from_features(kept, path, origin_lla, base_field is not None, skipped)


def _city_from_features(
    kept: list[_Feature],
    path: Path,
    origin_lla: Sequence[float] | None,
    has_base: bool,
    skipped: Counter[str],
) -> City:
    notes: Counter[str] = Counter()
    lonlat_bounds = shapely.total_bounds(np.asarray([f.geometry for f in kept], dtype=object))
    check_lonlat_bounds(lonlat_bounds, path)
    base_abs_m = np.array([f.base_m for f in kept])
    if origin_lla is None:
        known = base_abs_m[~np.isnan(base_abs_m)]
        alt_m = float(known.min()) if has_base and known.size else 0.0
        origin_lla = default_origin(lonlat_bounds, alt_m)
    origin = check_origin(origin_lla)
    parts = enu_polygons([f.geometry for f in kept], origin, notes)
    centroids_m = np.array(
        [p[0].centroid.coords[0] if p else (0.0, 0.0) for p in parts], dtype=float
    )
    base_abs_m = _fill_missing_bases(centroids_m, base_abs_m, notes)
    footprints, base_m, height_m = [], [], []
    for feature, polygons, base in zip(kept, parts, base_abs_m, strict=True):
        if not polygons:
            skipped["invalid or degenerate geometry"] += 1
        footprints.extend(polygons)
        base_m.extend([base - origin[2]] * len(polygons))
        height_m.extend([feature.height_m] * len(polygons))
    if not footprints:
        raise _no_buildings_error(path, len(kept) + sum(skipped.values()), skipped)
    return City(
        origin,
        tuple(footprints),
        np.array(base_m),
        np.array(height_m),
        (),
        path.name,
        sorted_counts(skipped),
        sorted_counts(notes),
    )


def _load_spec_options(path: str, options: CityOptions) -> City:
    """:func:`load_geojson` of the spec's ``buildings`` file with its height and base keys."""
    return load_geojson(
        path,
        options["height_field"],
        height_unit=options["height_unit"],
        base_field=options["base_field"],
        base_unit=options["base_unit"],
    )


def _check_spec_options(_path: str, options: CityOptions) -> None:
    """Refuse an unknown height or base unit before the file is read."""
    _unit_scale(options["height_unit"], "height_unit")
    _unit_scale(options["base_unit"] or options["height_unit"], "base_unit")


register_city_loader(
    CityLoader(
        name="geojson",
        description="GeoJSON footprints with a height property",
        spec_field="buildings",
        option="--buildings FILE.geojson",
        load=_load_spec_options,
        suffixes=(".geojson", ".json"),
        check=_check_spec_options,
    )
)
