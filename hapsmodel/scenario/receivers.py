"""Street receivers: where the GNSS users stand, in the ENU frame of a :class:`City`.

Three ways to place them, all returning ``(N, 3)`` ENU metres with ``z`` = the city's ground
elevation at the point plus the antenna height:

* :func:`grid_receivers` - a regular grid over the city, outside every building;
* :func:`street_receivers` - the vertices of the street centre lines (OSM highway nodes, or the
  crossings of a synthetic grid), optionally densified along each street;
* :func:`points_receivers` - explicit sites given by latitude and longitude, e.g. the surveyed
  sites read by :func:`load_sites_csv`.

:func:`lla_to_enu` and :func:`enu_to_lla` convert between the city frame and geodetic
coordinates (exact, through ECEF).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import shapely.ops
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from hapsmodel.exceptions import DataFileError, GeometryError, InvalidInputError
from hapsmodel.gnss.geodesy import ecef_to_enu, ecef_to_lla, enu_to_ecef, lla_to_ecef
from hapsmodel.scenario.cities import City

__all__ = [
    "Sites",
    "enu_to_lla",
    "grid_receivers",
    "lla_to_enu",
    "load_sites_csv",
    "points_receivers",
    "street_receivers",
]

DEDUP_TOLERANCE_M = 0.1
"""Street receivers closer than this to an earlier one are dropped (metres)."""
MAX_GRID_POINTS = 20_000_000
"""Largest grid :func:`grid_receivers` will build before filtering."""


def _as_float(value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return math.nan
    return number


def _positive(value: Any, name: str, fix: str) -> float:
    number = _as_float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise InvalidInputError(f"{name} must be a finite number > 0, got {value!r}; {fix}")
    return number


def _non_negative(value: Any, name: str) -> float:
    number = _as_float(value)
    if not (math.isfinite(number) and number >= 0.0):
        raise InvalidInputError(f"{name} must be a finite number >= 0 metres, got {value!r}")
    return number


def _with_height(city: City, en_m: NDArray[np.float64], antenna_height_m: float) -> Any:
    """(N, 2) east/north to (N, 3) ENU with z = ground + antenna height."""
    z_m = city.ground_z_m(en_m[:, 0], en_m[:, 1]) + antenna_height_m
    return np.column_stack([en_m, z_m]).astype(np.float64)


def _clear_of_buildings(city: City, en_m: NDArray[np.float64], margin_m: float) -> Any:
    """Boolean mask of the points outside every footprint by at least ``margin_m``."""
    if not city.n_buildings or not len(en_m):
        return np.ones(len(en_m), dtype=bool)
    union = city.union()
    keep = ~shapely.intersects_xy(union, en_m[:, 0], en_m[:, 1])
    if margin_m > 0.0:
        candidates = np.flatnonzero(keep)
        points = shapely.points(en_m[candidates])
        near = shapely.dwithin(union, points, margin_m)
        too_close = shapely.distance(union, points[near]) < margin_m
        keep[candidates[near][too_close]] = False
    return keep


def grid_receivers(
    city: City,
    spacing_m: float = 5.0,
    antenna_height_m: float = 1.5,
    margin_m: float = 1.0,
    bounds: Sequence[float] | None = None,
) -> NDArray[np.float64]:
    """Receivers on a regular grid, keeping the points clear of every building.

    Parameters
    ----------
    city : City
    spacing_m : float
        Grid step along east and north (metres). Points are ``min_east + i * spacing_m``,
        ``min_north + j * spacing_m``.
    antenna_height_m : float
        Height of the antenna above the ground (metres).
    margin_m : float
        Minimum distance from any footprint (metres); points inside footprints always go.
    bounds : (min_east, min_north, max_east, max_north), optional
        Area to cover (ENU metres); default the bounding box of the footprints.

    Returns
    -------
    ndarray (N, 3)
        ENU metres, ordered by north then east.
    """
    spacing_m = _positive(spacing_m, "spacing_m", "give the grid step in metres, e.g. 5.0")
    margin_m = _non_negative(margin_m, "margin_m")
    min_e, min_n, max_e, max_n = _grid_bounds(city, bounds)
    east_m = min_e + spacing_m * np.arange(int(np.floor((max_e - min_e) / spacing_m + 1e-9)) + 1)
    north_m = min_n + spacing_m * np.arange(int(np.floor((max_n - min_n) / spacing_m + 1e-9)) + 1)
    if east_m.size * north_m.size > MAX_GRID_POINTS:
        raise InvalidInputError(
            f"a {spacing_m} m grid over {max_e - min_e:.0f} x {max_n - min_n:.0f} m has "
            f"{east_m.size * north_m.size} points; raise spacing_m or pass smaller bounds"
        )
    grid_e, grid_n = np.meshgrid(east_m, north_m)
    en_m = np.column_stack([grid_e.ravel(), grid_n.ravel()])
    return _with_height(city, en_m[_clear_of_buildings(city, en_m, margin_m)], antenna_height_m)


def _grid_bounds(city: City, bounds: Sequence[float] | None) -> tuple[float, float, float, float]:
    if bounds is None:
        return city.bounds_m
    try:
        min_e, min_n, max_e, max_n = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"bounds must be (min_east, min_north, max_east, max_north) in metres, got {bounds!r}"
        ) from None
    if not (min_e <= max_e and min_n <= max_n and math.isfinite(max_e - min_e + max_n - min_n)):
        raise InvalidInputError(
            f"bounds {bounds!r} are not ordered (min_east, min_north, max_east, max_north); "
            "swap the minima and maxima"
        )
    return min_e, min_n, max_e, max_n


def _densified(line: shapely.LineString, spacing_m: float | None) -> NDArray[np.float64]:
    """The vertices of ``line`` plus, with a spacing, points every ``spacing_m`` along it."""
    vertices = shapely.get_coordinates(line)
    if spacing_m is None or line.length == 0.0:
        return vertices
    distances_m = spacing_m * np.arange(int(line.length // spacing_m) + 1)
    along = shapely.get_coordinates(shapely.line_interpolate_point(line, distances_m))
    return np.concatenate([vertices, along])


def _deduplicated(points_m: NDArray[np.float64], tolerance_m: float) -> NDArray[np.float64]:
    """Drop every point closer than ``tolerance_m`` to an earlier kept point (greedy, in order)."""
    if len(points_m) < 2:
        return points_m
    pairs = cKDTree(points_m).query_pairs(tolerance_m, output_type="ndarray")
    neighbours: dict[int, list[int]] = {}
    for i, j in pairs:
        neighbours.setdefault(int(min(i, j)), []).append(int(max(i, j)))
    dropped = np.zeros(len(points_m), dtype=bool)
    for i in sorted(neighbours):
        if not dropped[i]:
            dropped[neighbours[i]] = True
    return points_m[~dropped]


def street_receivers(
    city: City,
    spacing_m: float | None = None,
    antenna_height_m: float = 1.5,
    margin_m: float = 1.0,
) -> NDArray[np.float64]:
    """Receivers on the street centre lines of the city.

    Takes every street vertex (OSM highway nodes; crossings of a synthetic grid) and, when
    ``spacing_m`` is given, points every ``spacing_m`` along each street from its start.
    Points within 0.1 m of an earlier one are dropped, and so are those inside a building or
    closer than ``margin_m`` to one.

    Returns
    -------
    ndarray (N, 3)
        ENU metres.
    """
    if not city.streets:
        raise InvalidInputError(
            f"the city {city.source!r} has no streets; use grid_receivers (or points_receivers) "
            "instead, or load a source with streets (OSM, synthetic)"
        )
    if spacing_m is not None:
        spacing_m = _positive(spacing_m, "spacing_m", "or pass None for street vertices only")
    margin_m = _non_negative(margin_m, "margin_m")
    en_m = np.concatenate([_densified(line, spacing_m) for line in city.streets])
    en_m = _deduplicated(en_m, DEDUP_TOLERANCE_M)
    return _with_height(city, en_m[_clear_of_buildings(city, en_m, margin_m)], antenna_height_m)


def lla_to_enu(
    city: City, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Geodetic points to (N, 3) ENU metres of the city frame.

    ``alt_m`` defaults to the origin altitude (so z is about 0 near the origin).
    """
    lat_deg = np.atleast_1d(np.asarray(lat_deg, float))
    lon_deg = np.atleast_1d(np.asarray(lon_deg, float))
    if lat_deg.shape != lon_deg.shape or lat_deg.ndim != 1:
        raise InvalidInputError(
            f"lat_deg and lon_deg must be 1-D of one length, got {lat_deg.shape} and "
            f"{lon_deg.shape}"
        )
    alt = np.full(lat_deg.shape, city.origin_lla[2]) if alt_m is None else alt_m
    return ecef_to_enu(lla_to_ecef(lat_deg, lon_deg, alt), city.origin_lla)


def enu_to_lla(city: City, enu_m: ArrayLike) -> NDArray[np.float64]:
    """(N, 3) ENU metres of the city frame to (N, 3) latitude (deg), longitude (deg), height (m)."""
    enu_m = np.asarray(enu_m, float)
    if enu_m.ndim != 2 or enu_m.shape[1] != 3:
        raise InvalidInputError(f"ENU points must have shape (N, 3), got {enu_m.shape}")
    lat_deg, lon_deg, alt_m = ecef_to_lla(enu_to_ecef(enu_m, city.origin_lla))
    return np.column_stack([lat_deg, lon_deg, alt_m])


_INSIDE_MODES = ("snap", "drop", "error")


def _snap_outside(
    city: City, en_m: NDArray[np.float64], margin_m: float, max_move_m: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Move points inside footprints just beyond the nearest footprint edge.

    The step past the edge is ``margin_m``, shrunk (down to 2 cm) where that would land in a
    neighbouring footprint across a narrow alley. Returns the moved points and a mask of
    those that could be placed (moved by at most ``max_move_m``, clear of every footprint).
    """
    boundary = city.union().boundary
    nearest = np.array(
        [
            shapely.get_coordinates(shapely.ops.nearest_points(boundary, p)[0])[0]
            for p in shapely.points(en_m)
        ]
    ).reshape(-1, 2)
    step = nearest - en_m
    length = np.linalg.norm(step, axis=1, keepdims=True)
    outward = np.divide(step, length, out=np.zeros_like(step), where=length > 0)
    moved = nearest.copy()
    placed = np.zeros(len(en_m), dtype=bool)
    for margin in (margin_m, margin_m / 2, margin_m / 5, 0.02):
        trial = nearest + margin * outward
        clear = ~placed & ~city.contains(trial[:, 0], trial[:, 1])
        moved[clear] = trial[clear]
        placed |= clear
    placed &= np.linalg.norm(moved - en_m, axis=1) <= max_move_m
    return moved, placed


def points_receivers(
    city: City,
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    antenna_height_m: float = 1.5,
    inside: str = "snap",
    ids: Sequence[str] | None = None,
    snap_margin_m: float = 0.5,
    max_snap_m: float = 10.0,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Explicit receivers (e.g. surveyed sites) in the city frame.

    Surveyed street sites often fall a few metres inside footprints, whose outlines include
    eaves and arcades; ``inside`` says what to do with them.

    Parameters
    ----------
    city : City
    lat_deg, lon_deg : array_like (N,)
        Geodetic coordinates of the sites, degrees.
    antenna_height_m : float
        Antenna height above the city's ground elevation at each site (metres).
    inside : {"snap", "drop", "error"}
        ``snap``: move such a site to ``snap_margin_m`` outside the nearest footprint edge
        (sites that would move more than ``max_snap_m`` are dropped); ``drop``: drop them;
        ``error``: raise :class:`GeometryError` naming them.
    ids : sequence of str, optional
        Names of the sites, used in the error message (default: their indices).

    Returns
    -------
    enu_m : ndarray (K, 3)
        ENU metres of the kept sites, z = ground + antenna height.
    kept : ndarray (K,) int
        Indices of the kept sites in the input; ``N - K`` were dropped.
    moved_m : ndarray (K,)
        Horizontal distance each kept site was moved (0 for sites already outside).
    """
    if inside not in _INSIDE_MODES:
        raise InvalidInputError(f"inside must be one of {', '.join(_INSIDE_MODES)}, got {inside!r}")
    en_m = lla_to_enu(city, lat_deg, lon_deg)[:, :2]
    names = [str(i) for i in range(len(en_m))] if ids is None else [str(i) for i in ids]
    if len(names) != len(en_m):
        raise InvalidInputError(f"got {len(names)} ids for {len(en_m)} sites; give one id a site")
    is_inside = np.zeros(len(en_m), dtype=bool)
    if city.n_buildings:
        is_inside = city.contains(en_m[:, 0], en_m[:, 1])
    if is_inside.any() and inside == "error":
        shown = ", ".join(names[i] for i in np.flatnonzero(is_inside)[:10])
        raise GeometryError(
            f"{int(is_inside.sum())} of {len(en_m)} sites lie inside building footprints ({shown}"
            f"{', ...' if is_inside.sum() > 10 else ''}); move them to the street or pass "
            "inside='snap' or inside='drop'"
        )
    keep = ~is_inside
    placed_en = en_m.copy()
    if is_inside.any() and inside == "snap":
        moved, placed = _snap_outside(city, en_m[is_inside], snap_margin_m, max_snap_m)
        placed_en[is_inside] = moved
        keep[np.flatnonzero(is_inside)[placed]] = True
    kept = np.flatnonzero(keep)
    moved_m = np.linalg.norm(placed_en[kept] - en_m[kept], axis=1)
    return _with_height(city, placed_en[kept], antenna_height_m), kept.astype(np.int64), moved_m


@dataclass(frozen=True, eq=False)
class Sites:
    """Named sites read from a CSV file.

    Attributes
    ----------
    ids : tuple of str (N,)
        Site names (the id column, or the 0-based row numbers).
    lat_deg, lon_deg : ndarray (N,)
    columns : dict
        Every column of the file, column name -> tuple of the raw strings.
    """

    ids: tuple[str, ...]
    lat_deg: NDArray[np.float64]
    lon_deg: NDArray[np.float64]
    columns: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.ids)


def _read_csv_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    if not path.is_file():
        raise DataFileError(f"sites file {path} does not exist or is not a file; check the path")
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            reader = csv.DictReader(handle)
            rows = list(reader)
            header = list(reader.fieldnames or [])
    except (UnicodeDecodeError, csv.Error) as exc:
        raise DataFileError(f"cannot read {path} as CSV ({exc}); save it as UTF-8 CSV") from None
    if not header or not rows:
        raise DataFileError(f"sites file {path} has no header or no data rows; add both")
    return header, rows


def _numeric_column(rows: list[dict[str, str]], column: str, path: Path) -> NDArray[np.float64]:
    values = np.empty(len(rows))
    for index, row in enumerate(rows):
        text = (row.get(column) or "").strip()
        try:
            values[index] = float(text)
        except ValueError:
            values[index] = math.nan
        if not math.isfinite(values[index]):
            raise DataFileError(
                f"{path}, line {index + 2}: column {column!r} holds {text!r}, not a number; "
                "fix or delete that row"
            )
    return values


def _ids(rows: list[dict[str, str]], column: str, path: Path) -> tuple[str, ...]:
    """The id column, stripped; every id non-empty and unique (they name receivers)."""
    ids = tuple((row.get(column) or "").strip() for row in rows)
    first_line: dict[str, int] = {}
    for index, name in enumerate(ids):
        if not name:
            raise DataFileError(
                f"{path}, line {index + 2}: column {column!r} is empty; give every site an id"
            )
        if name in first_line:
            raise DataFileError(
                f"{path}, line {index + 2}: site id {name!r} is already used on line "
                f"{first_line[name]}; give every site its own id"
            )
        first_line[name] = index + 2
    return ids


def load_sites_csv(
    path: str | Path, lat_column: str, lon_column: str, id_column: str | None = None
) -> Sites:
    """Read sites (latitude/longitude in degrees) from a CSV file with a header row.

    Parameters
    ----------
    path : str or Path
    lat_column, lon_column : str
        Names of the latitude and longitude columns (degrees).
    id_column : str, optional
        Column naming each site; default the 0-based row numbers.

    Returns
    -------
    Sites
    """
    path = Path(path)
    header, rows = _read_csv_rows(path)
    for column in (lat_column, lon_column, id_column):
        if column is not None and column not in header:
            raise InvalidInputError(
                f"column {column!r} is not in {path}; available columns: {', '.join(header)}"
            )
    lat_deg = _numeric_column(rows, lat_column, path)
    lon_deg = _numeric_column(rows, lon_column, path)
    if np.any(np.abs(lat_deg) > 90.0) or np.any(np.abs(lon_deg) > 360.0):
        raise DataFileError(
            f"{path}: {lat_column!r}/{lon_column!r} values are outside [-90, 90]/[-180, 360] "
            "deg; check the columns are not swapped or in projected metres"
        )
    ids = _ids(rows, id_column, path) if id_column else tuple(map(str, range(len(rows))))
    columns = {name: tuple(row.get(name) or "" for row in rows) for name in header}
    return Sites(ids, lat_deg, lon_deg, columns)
