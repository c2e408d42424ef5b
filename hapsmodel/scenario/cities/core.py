"""The 3D city: building footprints and heights, turned into one triangle mesh in a local ENU frame.

A :class:`City` holds footprints (shapely polygons in east/north metres of a local ENU frame),
the ground elevation and height of every building, and optionally the street centre lines.
The loaders that make one are registered in :mod:`hapsmodel.scenario.cities` (see
:mod:`hapsmodel.scenario.cities.registry`); this module knows none of them.

:meth:`City.mesh` extrudes every footprint into a prism. All prisms go down to one common floor
``min(base_m) - 1 m`` so that, on sloping ground, no building floats above a street receiver: a
ray leaving a receiver at street level can then only enter a building through a vertical wall,
which the skyline algorithm relies on.

Heights and ground elevations
-----------------------------
``base_m`` is the ground elevation of each building relative to the origin's altitude and
``height_m`` its height above that ground. The loaders take the origin altitude from the data's
own vertical datum (e.g. NAVD88 in New York, T.P. in Tokyo); the few tens of metres between such
orthometric heights and WGS-84 ellipsoidal heights do not change a skyline, which depends only on
differences of heights within the city.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import shapely
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from shapely.geometry import LineString, Polygon

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.scenario.cities.frame import check_origin
from hapsmodel.scenario.cities.structures import Structures
from hapsmodel.scenario.scenario import CityMeshData

__all__ = ["FLOOR_DEPTH_M", "IDW_NEIGHBOURS", "City", "idw"]

FLOOR_DEPTH_M = 1.0
"""How far below the lowest building base the common floor of all prisms lies (metres)."""

IDW_NEIGHBOURS = 8
"""How many nearest known bases an inverse-distance interpolation of the ground uses."""


@dataclass(frozen=True, eq=False)
class City:
    """Building footprints with heights (and street centre lines) in a local ENU frame.

    Attributes
    ----------
    origin_lla : tuple (lat_deg, lon_deg, alt_m)
        Origin of the ENU frame; ``alt_m`` is the reference ground elevation (metres).
    footprints : tuple of shapely.Polygon (B,)
        Footprints in ENU metres (x east, y north).
    base_m : ndarray (B,)
        Ground elevation of each building relative to the origin altitude, metres (0 = unknown).
    height_m : ndarray (B,)
        Height of each building above its base, metres (> 0).
    streets : tuple of shapely.LineString
        Street centre lines in ENU metres (may be empty).
    source : str
        Where the city came from (file name, or ``synthetic:PRESET``).
    skipped : dict
        Reason -> number of input features that were skipped.
    notes : dict
        How values were obtained or repaired (rule -> count), e.g. which OSM tag gave the height.
    structures : Structures
        Occluders that are not ground-standing prisms (viaducts, decks, meshes); none by
        default.
    """

    origin_lla: tuple[float, float, float]
    footprints: tuple[Polygon, ...]
    base_m: NDArray[np.float64]
    height_m: NDArray[np.float64]
    streets: tuple[LineString, ...] = ()
    source: str = "unknown"
    skipped: dict[str, int] = field(default_factory=dict)
    notes: dict[str, int] = field(default_factory=dict)
    structures: Structures = field(default_factory=Structures.empty)

    def __post_init__(self) -> None:
        origin = check_origin(self.origin_lla)
        base_m = _readonly(self.base_m)
        height_m = _readonly(self.height_m)
        n_buildings = len(self.footprints)
        if base_m.shape != (n_buildings,) or height_m.shape != (n_buildings,):
            raise InvalidInputError(
                f"a city with {n_buildings} footprints needs base_m and height_m of shape "
                f"({n_buildings},), got {base_m.shape} and {height_m.shape}"
            )
        if not np.all(np.isfinite(height_m) & (height_m > 0.0)):
            raise InvalidInputError(
                "building heights must be finite and > 0 m; drop the buildings without a "
                "known height before building the City"
            )
        if not np.all(np.isfinite(base_m)):
            raise InvalidInputError(
                "building bases must be finite; use 0 m where the ground elevation is unknown"
            )
        if not all(isinstance(p, Polygon) and not p.is_empty for p in self.footprints):
            raise InvalidInputError(
                "every footprint must be a non-empty shapely Polygon; split MultiPolygons "
                "into one building per part"
            )
        object.__setattr__(self, "origin_lla", origin)
        object.__setattr__(self, "base_m", base_m)
        object.__setattr__(self, "height_m", height_m)
        object.__setattr__(self, "footprints", tuple(self.footprints))
        object.__setattr__(self, "streets", tuple(self.streets))

    @property
    def n_buildings(self) -> int:
        """Number of buildings B."""
        return len(self.footprints)

    @property
    def top_m(self) -> NDArray[np.float64]:
        """Roof elevation of each building (ENU up, metres): ``base_m + height_m``."""
        return self.base_m + self.height_m

    @property
    def floor_m(self) -> float:
        """The common floor of all prisms: ``min(base_m) - 1 m`` (0 - 1 m for an empty city)."""
        lowest_m = float(self.base_m.min()) if self.n_buildings else 0.0
        return lowest_m - FLOOR_DEPTH_M

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """(min_east, min_north, max_east, max_north) of the footprints, metres."""
        if not self.n_buildings:
            raise InvalidInputError("the city has no buildings, so it has no bounds")
        return tuple(float(v) for v in shapely.total_bounds(np.asarray(self.footprints)))

    def mesh(self) -> CityMeshData:
        """Extrude every footprint into a prism from the common floor up to its roof.

        Returns
        -------
        CityMeshData
            Vertices (float64 ENU metres), triangles, the building index of every face and
            every building's roof elevation; and the triangles of the structures.
        """
        floor_m = self.floor_m
        vertices, faces, owners = [], [], []
        n_vertices = 0
        for index, (polygon, top_m) in enumerate(zip(self.footprints, self.top_m, strict=True)):
            prism = _prism(polygon, floor_m, float(top_m))
            vertices.append(prism.vertices)
            faces.append(prism.faces + n_vertices)
            owners.append(np.full(len(prism.faces), index, dtype=np.int64))
            n_vertices += len(prism.vertices)
        if not vertices:
            vertices, faces, owners = [np.zeros((0, 3))], [np.zeros((0, 3), int)], [np.zeros(0)]
        return CityMeshData(
            vertices_enu_m=np.concatenate(vertices).astype(np.float64),
            faces=np.concatenate(faces).astype(np.int64),
            face_building=np.concatenate(owners).astype(np.int64),
            building_top_m=self.top_m.astype(np.float64),
            origin_lla=self.origin_lla,
            source=self.source,
            structure_triangles_enu_m=np.array(self.structures.triangles_enu_m),
            triangle_structure=np.array(self.structures.owner),
            structure_names=self.structures.names,
        )

    def ground_z_m(self, east_m: ArrayLike, north_m: ArrayLike) -> NDArray[np.float64]:
        """Ground elevation (ENU z, metres) at arbitrary points.

        Inverse-distance weighting (power 2) of the bases of the nearest (up to 8) buildings,
        by the distance to their footprint centroids; 0 everywhere when every base is 0.

        Parameters
        ----------
        east_m, north_m : array_like
            Broadcastable ENU coordinates, metres.

        Returns
        -------
        ndarray
            Ground elevation with the broadcast shape of the inputs.
        """
        east_m, north_m = np.broadcast_arrays(np.asarray(east_m, float), np.asarray(north_m, float))
        if not np.any(self.base_m):
            return np.zeros(east_m.shape)
        points = np.stack([east_m.ravel(), north_m.ravel()], axis=-1)
        k = min(IDW_NEIGHBOURS, self.n_buildings)
        dist_m, index = self._centroid_tree.query(points, k=k)
        dist_m, index = dist_m.reshape(len(points), k), index.reshape(len(points), k)
        return idw(dist_m, self.base_m[index]).reshape(east_m.shape)

    def union(self) -> Any:
        """The union of all footprints (a shapely geometry, cached and prepared)."""
        return self._union

    def contains(self, east_m: ArrayLike, north_m: ArrayLike) -> NDArray[np.bool_]:
        """Whether each point lies in (or on the boundary of) some footprint (vectorized)."""
        east_m, north_m = np.broadcast_arrays(np.asarray(east_m, float), np.asarray(north_m, float))
        return shapely.intersects_xy(self._union, east_m, north_m)

    def report(self) -> str:
        """One line: where the city came from, buildings kept, features skipped by reason."""
        skipped = sum(self.skipped.values())
        line = f"{self.source}: {self.n_buildings} buildings kept, {skipped} features skipped"
        if skipped:
            line += " (" + ", ".join(f"{n} {why}" for why, n in self.skipped.items()) + ")"
        line += f", {len(self.streets)} streets"
        if self.notes:
            line += "; " + ", ".join(f"{why}: {n}" for why, n in self.notes.items())
        if self.structures.n_structures:
            line += "; " + self.structures.report()
        return line

    @cached_property
    def _union(self) -> Any:
        union = shapely.union_all(np.asarray(self.footprints, dtype=object))
        shapely.prepare(union)
        return union

    @cached_property
    def _centroid_tree(self) -> cKDTree:
        centroids = shapely.get_coordinates(shapely.centroid(np.asarray(self.footprints)))
        return cKDTree(centroids)


def idw(dist_m: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse-distance (power 2) weighting along axis 1; a zero distance takes that value.

    Parameters
    ----------
    dist_m : ndarray (N, k)
        Distances from each of N points to its k nearest known points, ascending, metres.
    values : ndarray (N, k)
        The known values at those k points.

    Returns
    -------
    ndarray (N,)
        The interpolated value at each point.
    """
    weight = 1.0 / np.maximum(dist_m, 1e-12) ** 2
    result = np.sum(weight * values, axis=1) / np.sum(weight, axis=1)
    exact = dist_m[:, 0] < 1e-9
    result[exact] = values[exact, 0]
    return result


def _prism(polygon: Polygon, floor_m: float, top_m: float) -> trimesh.Trimesh:
    """A watertight prism over ``polygon`` from ``floor_m`` up to ``top_m`` (earcut)."""
    prism = trimesh.creation.extrude_polygon(polygon, top_m - floor_m, engine="earcut")
    prism.apply_translation([0.0, 0.0, floor_m])
    return prism


def _readonly(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array
