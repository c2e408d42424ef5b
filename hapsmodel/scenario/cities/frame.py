"""The local ENU frame of a city: its origin, and lon/lat footprints brought into it.

Shared by the loaders that read geographic data (:mod:`hapsmodel.scenario.cities.geojson`,
:mod:`hapsmodel.scenario.cities.osm`) and by :class:`~hapsmodel.scenario.cities.core.City`, which
checks its origin with :func:`check_origin`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.gnss.geodesy import ecef_to_enu, lla_to_ecef

__all__ = [
    "check_lonlat_bounds",
    "check_origin",
    "default_origin",
    "enu_polygons",
    "lonlat_to_en",
]

_MIN_AREA_M2 = 0.01  # polygons smaller than this (m^2, in ENU) are dropped as degenerate


def check_origin(origin_lla: Any) -> tuple[float, float, float]:
    """``origin_lla`` as three floats (lat_deg, lon_deg, alt_m), checked for range.

    Raises
    ------
    InvalidInputError
        If it is not three numbers, or latitude/longitude are out of range (e.g. swapped).
    """
    try:
        lat_deg, lon_deg, alt_m = (float(v) for v in origin_lla)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"origin_lla must be three numbers (lat_deg, lon_deg, alt_m), got {origin_lla!r}"
        ) from None
    if not (abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0 and math.isfinite(alt_m)):
        raise InvalidInputError(
            f"origin_lla {origin_lla!r} is out of range; give latitude in [-90, 90] first, "
            "then longitude in [-180, 180] (degrees), then altitude in metres"
        )
    return lat_deg, lon_deg, alt_m


def default_origin(lonlat_bounds: Sequence[float], alt_m: float) -> tuple[float, float, float]:
    """The centre of a (min_lon, min_lat, max_lon, max_lat) box, at altitude ``alt_m``."""
    min_lon, min_lat, max_lon, max_lat = lonlat_bounds
    return 0.5 * (min_lat + max_lat), 0.5 * (min_lon + max_lon), float(alt_m)


def check_lonlat_bounds(bounds: Sequence[float], path: Path) -> None:
    """Raise if the (min_lon, min_lat, max_lon, max_lat) of ``path`` are not WGS-84 degrees.

    Raises
    ------
    DataFileError
        If the box leaves [-180, 180] x [-90, 90] (a projected file, or swapped axes).
    """
    min_lon, min_lat, max_lon, max_lat = bounds
    if not (-180.0 <= min_lon <= max_lon <= 180.0 and -90.0 <= min_lat <= max_lat <= 90.0):
        raise DataFileError(
            f"{path}: coordinates span lon {min_lon:.6g}..{max_lon:.6g}, lat {min_lat:.6g}.."
            f"{max_lat:.6g}, which are not WGS-84 degrees; reproject the file to EPSG:4326 "
            "(lon/lat) first"
        )


def lonlat_to_en(
    lonlat_deg: NDArray[np.float64], origin_lla: tuple[float, float, float]
) -> NDArray[np.float64]:
    """(N, 2) lon/lat degrees to (N, 2) east/north metres, exact via ECEF at the origin alt."""
    if not len(lonlat_deg):
        return np.zeros((0, 2))
    alt_m = np.full(len(lonlat_deg), origin_lla[2])
    ecef_m = lla_to_ecef(lonlat_deg[:, 1], lonlat_deg[:, 0], alt_m)
    return ecef_to_enu(ecef_m, origin_lla)[:, :2]


def enu_polygons(
    geometries: Sequence[Any], origin_lla: tuple[float, float, float], notes: Counter[str]
) -> list[list[Polygon]]:
    """Lon/lat geometries to lists of valid ENU polygons (repairing invalid ones).

    Parameters
    ----------
    geometries : sequence of shapely geometries
        Footprints in lon/lat degrees.
    origin_lla : (lat_deg, lon_deg, alt_m)
        The ENU origin.
    notes : Counter
        Counts ``"repaired invalid geometry"`` for every geometry made valid.

    Returns
    -------
    list of list of Polygon
        Per input geometry, its polygon parts in ENU metres of at least 0.01 m^2 (possibly
        none).
    """
    enu = shapely.transform(
        np.asarray(geometries, dtype=object), lambda c: lonlat_to_en(c, origin_lla)
    )
    result = []
    for geometry in enu:
        if not geometry.is_valid:
            geometry = shapely.make_valid(geometry)
            notes["repaired invalid geometry"] += 1
        result.append([p for p in _polygon_parts(geometry) if p.area >= _MIN_AREA_M2])
    return result


def _polygon_parts(geometry: Any) -> list[Polygon]:
    """The polygons of a (possibly collection) geometry, dropping lines and points."""
    if isinstance(geometry, Polygon):
        return [geometry] if not geometry.is_empty else []
    return [part for sub in getattr(geometry, "geoms", ()) for part in _polygon_parts(sub)]
