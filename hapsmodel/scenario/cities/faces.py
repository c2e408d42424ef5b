"""Planar faces (an outer ring with optional holes, in 3D) cut into triangles.

Used by the structure loaders (:mod:`hapsmodel.scenario.cities.structure_geojson`): a face's plane
is found by Newell's method (the least-squares plane through its points when the ring's vector
area vanishes, as for a symmetric bow tie), the rings are projected onto the plane's 2D basis,
repaired with ``shapely.make_valid`` if they are not a valid polygon there, and cut by earcut.
The triangles are lifted back onto the rings' own 3D vertices, so no input vertex moves; only
the crossing points a repair adds are placed on the plane. Every triangle is wound so that its
normal agrees with the face's (the outer ring's orientation).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import mapbox_earcut
import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

__all__ = [
    "MIN_FACE_AREA_M2",
    "MIN_TRIANGLE_AREA_M2",
    "NON_PLANAR_TOLERANCE_M",
    "cross",
    "newell_normal",
    "triangulate_face",
]

MIN_FACE_AREA_M2 = 1e-6
"""Faces (and repaired face parts) smaller than this, in square metres, are degenerate."""

NON_PLANAR_TOLERANCE_M = 0.05
"""A face with a vertex farther than this from its plane is counted as non-planar."""

NOTE_NON_PLANAR = f"non-planar face (> {NON_PLANAR_TOLERANCE_M:g} m off its plane), triangulated"
NOTE_REPAIRED = "self-intersecting face repaired (shapely make_valid)"
NOTE_HOLE = "degenerate hole dropped"

MIN_TRIANGLE_AREA_M2 = 1e-12
"""Triangles smaller than this (square metres) have no area: earcut slivers, zero-area faces."""


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross product over the last axis (cheaper than np.cross for small arrays)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def newell_normal(ring_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Newell's vector area of an open ring (N, 3): normal times twice the enclosed area."""
    shifted = ring_m - ring_m.mean(axis=0)
    return cross(shifted, np.roll(shifted, -1, axis=0)).sum(axis=0)


def _plane_normal(points_m: NDArray[np.float64], outer_m: NDArray[np.float64]) -> Any:
    """Unit normal of the face, or None when its points span no plane."""
    normal = newell_normal(outer_m)
    length = float(np.linalg.norm(normal))
    if 0.5 * length >= MIN_FACE_AREA_M2:
        return normal / length
    # vector area ~0: collinear points, or a ring whose loops cancel (a bow tie)
    _, singular, vt = np.linalg.svd(points_m - points_m.mean(axis=0))
    if singular[0] * singular[1] < 2.0 * MIN_FACE_AREA_M2:
        return None
    return vt[2]


def _basis(normal: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors u, v with u x v = normal."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = cross(helper, normal)
    u /= np.linalg.norm(u)
    return u, cross(normal, u)


def _polygon_parts(geometry: Any) -> list[Polygon]:
    if isinstance(geometry, Polygon):
        return [geometry]
    return [part for sub in getattr(geometry, "geoms", ()) for part in _polygon_parts(sub)]


def triangulate_face(
    rings_m: list[NDArray[np.float64]], notes: Counter[str]
) -> NDArray[np.float64] | None:
    """The triangles of one planar face, or None if the face is degenerate.

    Parameters
    ----------
    rings_m : list of ndarray (N, 3)
        The outer ring and then the holes, each open (first vertex not repeated) and without
        repeated consecutive vertices, in metres.
    notes : Counter
        Counts the non-planar faces, the repaired ones and the degenerate holes dropped.

    Returns
    -------
    ndarray (T, 3, 3) or None
        None when the outer ring has fewer than 3 distinct vertices or (after repair) less
        than :data:`MIN_FACE_AREA_M2` of area.
    """
    outer = rings_m[0]
    if len(np.unique(outer, axis=0)) < 3:
        return None
    holes = [hole for hole in rings_m[1:] if len(np.unique(hole, axis=0)) >= 3]
    notes[NOTE_HOLE] += len(rings_m) - 1 - len(holes)
    points = np.concatenate([outer, *holes])
    normal = _plane_normal(points, outer)
    if normal is None:
        return None
    centre = points.mean(axis=0)
    if np.max(np.abs((points - centre) @ normal)) > NON_PLANAR_TOLERANCE_M:
        notes[NOTE_NON_PLANAR] += 1
    u, v = _basis(normal)
    rings = [outer, *holes]
    flat = [(ring - centre) @ np.stack([u, v], axis=1) for ring in rings]
    lifted = {
        (float(x), float(y)): point
        for ring_2d, ring in zip(flat, rings, strict=True)
        for (x, y), point in zip(ring_2d, ring, strict=True)
    }
    polygon = Polygon(flat[0], flat[1:])
    if not polygon.is_valid:
        polygon = shapely.make_valid(polygon)
        notes[NOTE_REPAIRED] += 1
    parts = [part for part in _polygon_parts(polygon) if part.area >= MIN_FACE_AREA_M2]
    if not parts:
        return None
    triangles = np.concatenate([_earcut(part, lifted, centre, u, v) for part in parts])
    return _wound_along(triangles, normal)


def _earcut(
    part: Polygon,
    lifted: dict[tuple[float, float], NDArray[np.float64]],
    centre: NDArray[np.float64],
    u: NDArray[np.float64],
    v: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Earcut one valid 2D polygon and lift its vertices back to 3D."""
    rings = [np.asarray(ring.coords)[:-1] for ring in (part.exterior, *part.interiors)]
    flat = np.concatenate(rings)
    ends = np.cumsum([len(ring) for ring in rings]).astype(np.uint32)
    index = mapbox_earcut.triangulate_float64(flat, ends).astype(np.int64)
    vertices = np.array(
        [
            lifted.get((float(x), float(y)), centre + x * u + y * v)  # a repair's new vertex
            for x, y in flat
        ]
    )
    return vertices[index].reshape(-1, 3, 3)


def _wound_along(triangles: NDArray[np.float64], normal: NDArray[np.float64]) -> Any:
    """The non-sliver triangles, each wound so that its normal points along ``normal``."""
    normals = cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    keep = 0.5 * np.linalg.norm(normals, axis=1) >= MIN_TRIANGLE_AREA_M2
    triangles, normals = triangles[keep], normals[keep]
    flip = normals @ normal < 0.0
    triangles[flip] = triangles[flip][:, ::-1]
    return triangles if len(triangles) else None
