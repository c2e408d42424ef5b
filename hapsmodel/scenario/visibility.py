"""Skyline masks by ray tracing (Intel Embree through embreex) and the LOS test.

A receiver's *skyline mask* holds, for each of 360 azimuth bins, the lowest elevation above
which the sky is unobstructed. Bin k is centred on azimuth k deg (clockwise from north) and
spans [k - 0.5, k + 0.5); its value is the maximum of the skyline over ``sub_azimuths``
equally spaced directions inside the bin (10 by default: k - 0.45, ..., k + 0.45 deg).

Fast method (:func:`skyline_masks`). The city is made of vertical prisms that all reach down
below street level, so a ray leaving a street receiver upwards can only enter a building
through a vertical wall. A ray cast at elevation e that first hits building b at horizontal
distance d therefore tells exactly how high b rises in that direction:
``atan((top_b - z_rx) / d)``. The search jumps straight to that elevation (plus 1e-5 rad) and
casts again, until a ray escapes; each cast climbs over one more building, so a direction
costs one ray plus one per building that raises its skyline, and the result is exact (to
1e-5 rad, i.e. 0.0006 deg) instead of a bisection's step. Within a bin, the centre direction
is traced first and the other directions start just above its skyline, since only a higher
skyline can raise the bin maximum.

Structures (viaducts, decks, any mesh: :attr:`CityMeshData.structure_triangles_enu_m`) are not
ground-standing prisms, so a ray can pass under one that blocks the sky higher up and the climb
would miss it; their skyline in every traced direction is found exactly by
:func:`hapsmodel.scenario.silhouette.structure_skyline_rad`, and a direction's value is the higher
of the two. A city without structures gets the climb's masks alone, bit for bit.

Reference (:func:`skyline_masks_raster`): a full raster of occlusion rays at every
0.1 deg x 0.1 deg cell of the upper hemisphere (buildings and structures); used by tests and
the benchmark.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from itertools import pairwise

import numpy as np
from embreex import mesh_construction, rtcore_scene
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.scenario.scenario import CityMeshData
from hapsmodel.scenario.silhouette import structure_skyline_rad

__all__ = [
    "DEFAULT_SUB_AZIMUTHS",
    "N_AZIMUTH_BINS",
    "RayTracer",
    "azimuth_bin",
    "line_of_sight",
    "skyline_masks",
    "skyline_masks_raster",
    "structure_masks",
]

N_AZIMUTH_BINS = 360
_STEP_RAD = 1e-5  # clearance above a building top before the next cast
_MAX_CASTS = 2000
_PARALLEL_MIN_RAYS = 20_000
_HALF_PI = 0.5 * np.pi


def azimuth_bin(az_deg: ArrayLike) -> NDArray[np.int64]:
    """Index of the azimuth bin holding ``az_deg`` (bin k spans [k - 0.5, k + 0.5) deg)."""
    return (np.floor(np.asarray(az_deg, float) + 0.5).astype(np.int64)) % N_AZIMUTH_BINS


def line_of_sight(
    skyline_el_deg: ArrayLike, az_deg: ArrayLike, el_deg: ArrayLike
) -> NDArray[np.bool_]:
    """LOS test: the source's elevation exceeds the mask at its azimuth bin.

    Parameters
    ----------
    skyline_el_deg : array_like, shape (..., 360)
        Skyline masks, broadcastable against ``az_deg``/``el_deg`` on the leading axes.
    az_deg, el_deg : array_like, shape (...)
        Source directions seen from each receiver.
    """
    mask = np.asarray(skyline_el_deg, float)
    az = np.asarray(az_deg, float)
    el = np.asarray(el_deg, float)
    shape = np.broadcast_shapes(mask.shape[:-1], az.shape, el.shape)
    mask = np.broadcast_to(mask, (*shape, N_AZIMUTH_BINS))
    bins = np.broadcast_to(azimuth_bin(az), shape)
    skyline = np.take_along_axis(mask, bins[..., None], axis=-1)[..., 0]
    return np.broadcast_to(el, shape) > skyline


class RayTracer:
    """First-hit and occlusion queries against a city mesh (Embree, two threads).

    Coordinates are shifted to the mesh's bounding-box centre before going to Embree's
    single-precision arithmetic, which keeps hit positions accurate to ~0.1 mm.

    Parameters
    ----------
    mesh : CityMeshData
    threads : int
        Threads that cast large batches of rays.
    structures : bool
        Also trace the mesh's structure triangles (after the building faces, so a face index
        below ``len(mesh.faces)`` is a building's). The climbing search needs building faces
        only; the raster reference traces both.
    """

    def __init__(self, mesh: CityMeshData, threads: int = 2, structures: bool = False) -> None:
        vertices = np.asarray(mesh.vertices_enu_m, float)
        triangles = vertices[np.asarray(mesh.faces, np.int64)].reshape(-1, 3, 3)
        if structures:
            triangles = np.concatenate([triangles, mesh.structure_triangles_enu_m])
        if len(triangles) == 0:
            raise InvalidInputError("the city mesh has no triangles: there is nothing to trace")
        corners = triangles.reshape(-1, 3)
        self.shift_m = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
        self._scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(self._scene, (triangles - self.shift_m).astype(np.float32))
        self.face_top_m = np.asarray(mesh.building_top_m, float)[np.asarray(mesh.face_building)]
        self._threads = max(1, int(threads))
        self._pool = ThreadPoolExecutor(self._threads) if self._threads > 1 else None
        self.rays_cast = 0

    def _run(self, origins: NDArray, directions: NDArray, query: str) -> tuple:
        o = np.ascontiguousarray(origins - self.shift_m, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        self.rays_cast += len(o)
        if query == "OCCLUDED":
            return (self._scene.run(o, d, query="OCCLUDED"),)
        out = self._scene.run(o, d, output=1)
        return out["primID"], out["tfar"]

    def _query(self, origins: NDArray, directions: NDArray, query: str) -> tuple:
        n = len(origins)
        if self._pool is None or n < _PARALLEL_MIN_RAYS:
            return self._run(origins, directions, query)
        cuts = np.linspace(0, n, self._threads + 1).astype(int)
        parts = list(
            self._pool.map(
                lambda ab: self._run(origins[ab[0] : ab[1]], directions[ab[0] : ab[1]], query),
                pairwise(cuts),
            )
        )
        return tuple(np.concatenate(items) for items in zip(*parts, strict=True))

    def first_hit(
        self, origins: NDArray[np.float64], directions: NDArray[np.float64]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Index of the first face hit (-1 for none) and the distance along the unit ray."""
        prim, tfar = self._query(origins, directions, "INTERSECT")
        return np.asarray(prim, np.int64), np.asarray(tfar, float)

    def occluded(self, origins: NDArray[np.float64], directions: NDArray[np.float64]) -> NDArray:
        """True where the ray hits any face."""
        (hit,) = self._query(origins, directions, "OCCLUDED")
        return np.asarray(hit) != -1

    def climb(
        self,
        origins: NDArray[np.float64],
        az_rad: NDArray[np.float64],
        start_el_rad: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Skyline elevation (rad) per ray direction, searched upwards from ``start_el_rad``.

        Returns ``-inf`` where the ray at the start elevation already escapes (the skyline is
        below the start), else the elevation of the highest building top met on the way up.
        """
        skyline = np.full(len(origins), -np.inf)
        el = np.array(start_el_rad, float)
        active = np.arange(len(origins))
        for _ in range(_MAX_CASTS):
            if active.size == 0:
                break
            prim, dist = self.first_hit(
                origins[active], geodesy.enu_unit_vector(az_rad[active], el[active])
            )
            hit = prim >= 0
            idx = active[hit]
            horizontal_m = dist[hit] * np.cos(el[idx])
            top_el = np.arctan2(self.face_top_m[prim[hit]] - origins[idx, 2], horizontal_m)
            skyline[idx] = np.maximum(skyline[idx], top_el)
            el[idx] = np.maximum(top_el, el[idx]) + _STEP_RAD
            active = idx[el[idx] < _HALF_PI]
        skyline[active] = el[active]  # only reached by pathological meshes: stay conservative
        return np.minimum(skyline, _HALF_PI)


def _check_receivers(receivers_enu_m: ArrayLike) -> NDArray[np.float64]:
    rx = np.asarray(receivers_enu_m, float)
    if rx.ndim != 2 or rx.shape[1] != 3 or not np.all(np.isfinite(rx)):
        raise InvalidInputError(
            f"receivers must be a finite (N, 3) array of ENU metres, got shape {rx.shape}"
        )
    return rx


DEFAULT_SUB_AZIMUTHS = 10
"""Directions traced per bin by default: conservative at building corners, where a single
direction per degree can miss a corner that rises inside the bin."""


def _sub_azimuths_deg(sub_azimuths: int) -> NDArray[np.float64]:
    if sub_azimuths < 1:
        raise InvalidInputError(f"sub_azimuths must be >= 1, got {sub_azimuths}")
    return (np.arange(sub_azimuths) - 0.5 * (sub_azimuths - 1)) / sub_azimuths


def _chunk_masks(
    tracer: RayTracer | None, rx: NDArray, offsets_deg: NDArray, structures: NDArray
) -> NDArray[np.float64]:
    """Bin masks (n, 360) in radians for one chunk of receivers.

    ``tracer`` traces the buildings (None for a city without any); ``structures`` holds the
    structure triangles (T, 3, 3), possibly none. Structures are searched above the
    buildings' masks, which they can only raise.
    """
    zeros = np.zeros((len(rx), N_AZIMUTH_BINS))
    best = _building_masks(tracer, rx, offsets_deg) if tracer is not None else zeros
    if len(structures):
        return np.maximum(best, _structure_bins(structures, rx, len(offsets_deg), best))
    return best


def _structure_bins(
    structures: NDArray, rx: NDArray, sub_azimuths: int, floor_rad: NDArray
) -> NDArray[np.float64]:
    """Per bin, the structures' highest elevation (rad) where it exceeds ``floor_rad``."""
    per_direction = structure_skyline_rad(structures, rx, sub_azimuths, floor_rad)
    return per_direction.reshape(len(rx), N_AZIMUTH_BINS, sub_azimuths).max(axis=2)


def _building_masks(tracer: RayTracer, rx: NDArray, offsets_deg: NDArray) -> NDArray[np.float64]:
    """Bin masks (n, 360) in radians of the buildings alone (the climbing search)."""
    n = len(rx)
    bins_deg = np.arange(N_AZIMUTH_BINS, dtype=float)
    centre = len(offsets_deg) // 2
    origins = np.repeat(rx, N_AZIMUTH_BINS, axis=0)
    az_centre = np.radians(np.tile(bins_deg + offsets_deg[centre], n))
    best = np.maximum(tracer.climb(origins, az_centre, np.zeros(len(origins))), 0.0)
    others = np.delete(offsets_deg, centre)
    if others.size:
        m = len(others)
        az = np.radians((np.tile(bins_deg, n)[:, None] + others[None, :]).ravel())
        start = np.repeat(best + _STEP_RAD, m)
        climbed = tracer.climb(np.repeat(origins, m, axis=0), az, start)
        best = np.maximum(best, climbed.reshape(-1, m).max(axis=1))
    return best.reshape(n, N_AZIMUTH_BINS)


def skyline_masks(
    mesh: CityMeshData,
    receivers_enu_m: ArrayLike,
    sub_azimuths: int = DEFAULT_SUB_AZIMUTHS,
    chunk_receivers: int = 200,
    progress: Callable[[int], None] | None = None,
    tracer: RayTracer | None = None,
) -> NDArray[np.float64]:
    """Skyline masks of street receivers, degrees, shape (N, 360).

    Parameters
    ----------
    mesh : CityMeshData
        City of vertical prisms reaching below street level (as built by
        ``hapsmodel.scenario.cities``), and any structures.
    receivers_enu_m : array_like, shape (N, 3)
        Receiver antenna positions in the mesh's ENU frame, outside every building and solid.
    sub_azimuths : int
        Directions traced per 1-degree bin (the bin value is their maximum); 1 traces the
        bin's centre only, one direction per degree as the method does.
    chunk_receivers : int
        Receivers traced per batch (memory use grows with it).
    progress : callable, optional
        Called with the number of receivers finished after every batch.
    tracer : RayTracer, optional
        Reuse an existing tracer of the same mesh's buildings.
    """
    rx = _check_receivers(receivers_enu_m)
    offsets_deg = _sub_azimuths_deg(sub_azimuths)
    if tracer is None and len(mesh.faces):
        tracer = RayTracer(mesh)
    structures = np.asarray(mesh.structure_triangles_enu_m, float)
    masks = np.empty((len(rx), N_AZIMUTH_BINS))
    for start in range(0, len(rx), chunk_receivers):
        stop = min(start + chunk_receivers, len(rx))
        masks[start:stop] = _chunk_masks(tracer, rx[start:stop], offsets_deg, structures)
        if progress is not None:
            progress(stop - start)
    return np.degrees(masks)


def structure_masks(
    mesh: CityMeshData,
    receivers_enu_m: ArrayLike,
    skyline_el_deg: ArrayLike,
    sub_azimuths: int = DEFAULT_SUB_AZIMUTHS,
) -> NDArray[np.bool_]:
    """Which bins of the receivers' masks the structures set, shape (N, 360).

    Parameters
    ----------
    mesh : CityMeshData
    receivers_enu_m : array_like (N, 3)
    skyline_el_deg : array_like (N, 360)
        The masks :func:`skyline_masks` traced for these receivers and ``sub_azimuths``.
    sub_azimuths : int

    Returns
    -------
    ndarray (N, 360) bool
        True where a structure rises to the bin's mask (above the horizon): the bin would be
        lower without the structures, or equal where a building rises exactly as high.
    """
    rx = _check_receivers(receivers_enu_m)
    structures = np.asarray(mesh.structure_triangles_enu_m, float)
    if not len(structures):
        return np.zeros((len(rx), N_AZIMUTH_BINS), dtype=bool)
    mask_rad = np.radians(np.asarray(skyline_el_deg, float))
    # searched just below the masks, so only the triangles that reach them are evaluated
    floor_rad = np.maximum(mask_rad - 1e-9, 0.0)
    bins = _structure_bins(structures, rx, len(_sub_azimuths_deg(sub_azimuths)), floor_rad)
    return (bins > 0.0) & (bins >= mask_rad - 1e-9)


def skyline_masks_raster(
    mesh: CityMeshData,
    receivers_enu_m: ArrayLike,
    step_deg: float = 0.1,
    tracer: RayTracer | None = None,
) -> NDArray[np.float64]:
    """Brute-force reference masks: occlusion rays on a full ``step_deg`` az x el raster.

    Columns sit at the same sub-azimuths as :func:`skyline_masks` (``1 / step_deg`` per bin);
    rows at elevations ``(j + 0.5) step_deg``. The sky of a column opens between the centre of
    its highest blocked cell and the next cell's centre; the estimate is their midpoint (0 when
    no cell is blocked), within ``step_deg / 2`` of the truth. The bin value is the maximum
    over its columns. Buildings and structures are traced alike (a ``tracer`` passed in must
    have been built with ``structures=True`` for a city with structures).
    """
    rx = _check_receivers(receivers_enu_m)
    per_bin = round(1.0 / step_deg)
    az = np.radians((np.arange(N_AZIMUTH_BINS)[:, None] + _sub_azimuths_deg(per_bin)).ravel())
    n_el = round(90.0 / step_deg)
    el = np.radians((np.arange(n_el) + 0.5) * step_deg)
    directions = geodesy.enu_unit_vector(np.repeat(az, n_el), np.tile(el, az.size))
    tracer = tracer or RayTracer(mesh, structures=True)
    masks = np.empty((len(rx), N_AZIMUTH_BINS))
    for i, origin in enumerate(rx):
        blocked = tracer.occluded(np.broadcast_to(origin, directions.shape), directions)
        blocked = blocked.reshape(az.size, n_el)
        # cells up to and including the highest blocked one (0 when the column is clear)
        n_up = np.where(blocked.any(axis=1), n_el - np.argmax(blocked[:, ::-1], axis=1), 0)
        masks[i] = (n_up * step_deg).reshape(N_AZIMUTH_BINS, per_bin).max(axis=1)
    return masks
