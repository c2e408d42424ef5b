"""Load structures (viaducts, bridges, decks) from a GeoJSON FeatureCollection of 3D surfaces.

The ``structures`` key of a spec's ``[city]`` section (``--structures FILE.geojson``). Every
feature is one structure: its geometry is a ``Polygon``, a ``MultiPolygon``, or one of the
non-standard ``PolyhedralSurface`` / ``TIN`` types some exporters write (laid out like a
MultiPolygon), each polygon one planar face with optional holes, in lon/lat degrees with z in
metres in the buildings' vertical datum. A vertex goes to the city's ENU frame as the buildings
do (:func:`~hapsmodel.scenario.cities.frame.lonlat_to_en` at the origin's altitude for east/north,
``z - alt`` for up), and every face is triangulated on its plane
(:func:`~hapsmodel.scenario.cities.faces.triangulate_face`).

What is dropped or repaired is counted in :attr:`Structures.skipped
<hapsmodel.scenario.cities.structures.Structures.skipped>` and :attr:`~Structures.notes`: features
that repeat an earlier feature's geometry exactly, features without z, faces with non-finite
coordinates, degenerate faces and holes, unclosed rings, repeated vertices, non-planar and
self-intersecting faces.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import DataFileError
from hapsmodel.scenario.cities.faces import triangulate_face
from hapsmodel.scenario.cities.features import sorted_counts
from hapsmodel.scenario.cities.frame import check_lonlat_bounds, check_origin, lonlat_to_en
from hapsmodel.scenario.cities.geojson import read_features
from hapsmodel.scenario.cities.structures import Structures

__all__ = ["SURFACE_TYPES", "load_structure_geojson"]

SURFACE_TYPES = ("Polygon", "MultiPolygon", "PolyhedralSurface", "TIN")
"""The geometry types read as surfaces (the last two laid out like a MultiPolygon)."""

SKIP_DEGENERATE = "degenerate face (< 3 distinct vertices or zero area)"
SKIP_NON_FINITE = "face with non-finite coordinates"
SKIP_2D = "feature without z (2D coordinates)"
SKIP_NO_FACE = "feature with no usable face"
NOTE_DUPLICATE = "duplicate feature removed (same geometry as an earlier one)"
NOTE_UNCLOSED = "unclosed ring closed"
NOTE_REPEATED = "repeated vertex removed"
NOTE_RENAMED = "duplicate id renamed (#k appended)"

_Face = list[NDArray[np.float64]]  # outer ring then holes, (N, 3) lon/lat/z each


def _surface_or_reason(feature: Any) -> list[_Face] | str:
    """The feature's faces as raw lon/lat/z rings, or the reason (str) why it is skipped."""
    geometry = feature.get("geometry") if isinstance(feature, dict) else None
    if not isinstance(geometry, dict):
        return "missing geometry"
    kind = geometry.get("type")
    if kind not in SURFACE_TYPES:
        return f"not a surface ({kind})"
    coordinates = geometry.get("coordinates")
    polygons = [coordinates] if kind == "Polygon" else coordinates
    try:
        faces = [[_ring(ring) for ring in polygon] for polygon in polygons]
    except (TypeError, ValueError):
        return "malformed geometry"
    faces = [face for face in faces if face]
    if not faces:
        return "empty geometry"
    if any(ring.shape[1] < 3 for face in faces for ring in face):
        return SKIP_2D
    return faces


def _ring(positions: Any) -> NDArray[np.float64]:
    """One ring's positions as an (N, 3) float array (an M value beyond z is ignored)."""
    if not isinstance(positions, list) or not positions:
        raise ValueError("a ring is a non-empty list of positions")
    if any(not isinstance(p, list) or len(p) < 2 for p in positions):
        raise ValueError("a position is a list of at least two numbers")
    width = min(len(p) for p in positions)
    if any(isinstance(x, bool) for p in positions for x in p):
        raise ValueError("booleans are not coordinates")
    return np.array([p[: min(width, 3)] for p in positions], dtype=np.float64)


def _geometry_key(faces: list[_Face]) -> bytes:
    """Bytes that are equal exactly when two features' rings are."""
    parts = [np.array([len(faces)], np.int64).tobytes()]
    for face in faces:
        parts.append(np.array([len(ring) for ring in face], np.int64).tobytes())
        parts.extend(ring.tobytes() for ring in face)
    return b"".join(parts)


def _name(feature: dict[str, Any], path: Path, number: int) -> str:
    """The ``id`` property, else the feature's ``id``, else ``FILE#number``."""
    props = feature.get("properties")
    for value in ((props or {}).get("id") if isinstance(props, dict) else None, feature.get("id")):
        if value is not None and str(value).strip():
            return str(value)
    return f"{path.name}#{number}"


def _clean_ring(ring: NDArray[np.float64], notes: Counter[str]) -> NDArray[np.float64]:
    """The ring open (its closing vertex dropped), closed if it was not, without repeats."""
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    else:
        notes[NOTE_UNCLOSED] += 1
    repeated = np.all(ring == np.roll(ring, 1, axis=0), axis=1)
    repeated[0] = repeated[0] and not repeated.all()  # keep one vertex of A A A
    notes[NOTE_REPEATED] += int(repeated.sum())
    return ring[~repeated]


def _to_enu(
    rings: list[NDArray[np.float64]], origin: tuple[float, float, float]
) -> list[NDArray[np.float64]]:
    """Lon/lat/z rings to ENU metres (converted together: one call for a whole feature)."""
    stacked = np.concatenate(rings)
    enu = np.column_stack([lonlat_to_en(stacked[:, :2], origin), stacked[:, 2] - origin[2]])
    return np.split(enu, np.cumsum([len(ring) for ring in rings])[:-1])


def _triangles(
    faces: list[_Face],
    origin: tuple[float, float, float],
    skipped: Counter[str],
    notes: Counter[str],
) -> list[NDArray[np.float64]]:
    """The triangles of one feature's faces (dropping and counting the unusable faces)."""
    finite = [face for face in faces if all(np.isfinite(ring).all() for ring in face)]
    skipped[SKIP_NON_FINITE] += len(faces) - len(finite)
    if not finite:
        return []
    cleaned = [[_clean_ring(ring, notes) for ring in face] for face in finite]
    enu = iter(_to_enu([ring for face in cleaned for ring in face], origin))
    triangles = []
    for face in cleaned:
        face_triangles = triangulate_face([next(enu) for _ in face], notes)
        if face_triangles is None:
            skipped[SKIP_DEGENERATE] += 1
        else:
            triangles.append(face_triangles)
    return triangles


def _unique_features(
    features: list[Any], path: Path, skipped: Counter[str], notes: Counter[str]
) -> list[tuple[str, list[_Face]]]:
    """(name, faces) of every feature with a surface, exact repeats of an earlier one dropped."""
    kept: list[tuple[str, list[_Face]]] = []
    seen: set[bytes] = set()
    names: set[str] = set()
    for number, feature in enumerate(features, start=1):
        faces = _surface_or_reason(feature)
        if isinstance(faces, str):
            skipped[faces] += 1
            continue
        key = _geometry_key(faces)
        if key in seen:
            notes[NOTE_DUPLICATE] += 1
            continue
        seen.add(key)
        name = _name(feature, path, number)
        if name in names:
            name = f"{name}#{number}"
            notes[NOTE_RENAMED] += 1
        names.add(name)
        kept.append((name, faces))
    return kept


def _lonlat_bounds(kept: list[tuple[str, list[_Face]]]) -> tuple[float, ...] | None:
    """(min_lon, min_lat, max_lon, max_lat) of the finite vertices (None when there are none)."""
    lonlat = np.concatenate([ring[:, :2] for _, faces in kept for face in faces for ring in face])
    lonlat = lonlat[np.isfinite(lonlat).all(axis=1)]
    if not len(lonlat):
        return None
    (min_lon, min_lat), (max_lon, max_lat) = lonlat.min(axis=0), lonlat.max(axis=0)
    return float(min_lon), float(min_lat), float(max_lon), float(max_lat)


def _no_structures_error(path: Path, n_features: int, skipped: Counter[str]) -> DataFileError:
    reasons = ", ".join(f"{n} {why}" for why, n in sorted_counts(skipped).items())
    return DataFileError(
        f"no usable structure in {path}: none of its {n_features} features has a usable face "
        f"({reasons or 'nothing skipped'}); export the structures as 3D Polygon, MultiPolygon, "
        "PolyhedralSurface or TIN features with (lon, lat, z) coordinates"
    )


def load_structure_geojson(path: str | Path, origin_lla: Sequence[float]) -> Structures:
    """Read 3D structure surfaces from a GeoJSON FeatureCollection into the city's ENU frame.

    Parameters
    ----------
    path : str or Path
        The GeoJSON file: lon/lat degrees (WGS-84 or JGD2011) and z in metres, in the same
        vertical datum as the city's buildings. It is only read, never modified.
    origin_lla : (lat_deg, lon_deg, alt_m)
        The city's ENU origin (:attr:`City.origin_lla
        <hapsmodel.scenario.cities.core.City.origin_lla>`).

    Returns
    -------
    Structures
        One structure per kept feature, named by its ``id`` property, else the feature's
        ``id``, else ``FILE#k`` (k the feature's 1-based place in the file); an id already
        taken by a structure of different geometry gets ``#k`` appended.

    Raises
    ------
    DataFileError
        The file is missing, empty, not JSON, not a FeatureCollection, has no features, its
        coordinates are not degrees, or no face survives the checks.
    """
    path = Path(path)
    origin = check_origin(origin_lla)
    features = read_features(path, "structures", "/".join(SURFACE_TYPES))
    skipped: Counter[str] = Counter()
    notes: Counter[str] = Counter()
    kept = _unique_features(features, path, skipped, notes)
    bounds = _lonlat_bounds(kept) if kept else None
    if bounds is not None:
        check_lonlat_bounds(bounds, path)
    triangles, owner, names = [], [], []
    for name, faces in kept:
        feature_triangles = _triangles(faces, origin, skipped, notes)
        if not feature_triangles:
            skipped[SKIP_NO_FACE] += 1
            continue
        stacked = np.concatenate(feature_triangles)
        triangles.append(stacked)
        owner.append(np.full(len(stacked), len(names), np.int64))
        names.append(name)
    if not names:
        raise _no_structures_error(path, len(features), skipped)
    return Structures(
        np.concatenate(triangles),
        np.concatenate(owner),
        tuple(names),
        (path.name,),
        sorted_counts(+skipped),
        sorted_counts(+notes),
    )
