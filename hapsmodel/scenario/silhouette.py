"""Exact skyline silhouettes of structures: any triangles, including ones hanging overhead.

The climbing search of :mod:`hapsmodel.scenario.visibility` is exact only for ground-standing
prisms: it stops at the first ray that escapes, but a ray can pass *under* a viaduct deck that still
blocks the sky higher up. Structures are therefore handled analytically.

Seen from a receiver, the sky in azimuth direction ``az`` is the vertical half-plane through
the receiver that contains that direction. A triangle meets the plane of that half-plane in a
segment (or a point, or, for a triangle lying in the plane, the triangle itself); clipped to the
half-plane's side ``t >= 0`` (``t`` the horizontal distance along the direction), the highest
elevation angle ``atan2(z, t)`` it reaches lies at an end of the clipped piece, because the
elevation angle is monotonic along any straight segment that misses the receiver. Where the
piece crosses the receiver's vertical line (``t = 0``) above the receiver, the structure is
overhead and the elevation is 90 deg. The mask value of a direction is the highest elevation of
any triangle in it: the sky is clear above it, and gaps under a deck count as blocked (a mask
holds one elevation per direction).

Every triangle is visited once per receiver; its horizontal projection spans an azimuth interval
as seen from the receiver (all azimuths when the receiver lies under it), and only the traced
directions inside that interval are evaluated. Directions are the same as those of
:func:`hapsmodel.scenario.visibility.skyline_masks`: ``sub_azimuths`` per 1-deg bin, at
``k + (m - (S - 1) / 2) / S`` deg.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["structure_skyline_rad"]

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi


def structure_skyline_rad(
    triangles_enu_m: NDArray[np.float64],
    receivers_enu_m: NDArray[np.float64],
    sub_azimuths: int,
    floor_rad: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Highest elevation (rad) of any structure triangle in every traced direction.

    Parameters
    ----------
    triangles_enu_m : ndarray (T, 3, 3)
        Triangle vertices in the receivers' ENU frame, metres.
    receivers_enu_m : ndarray (N, 3)
        Receiver positions, metres.
    sub_azimuths : int
        Directions per 1-degree bin (S).
    floor_rad : ndarray (N, 360), optional
        A known lower bound of each bin's mask (e.g. the buildings' skyline): a triangle that
        cannot rise above it in any bin its shadow spans is skipped, as is a direction whose
        bin floor the triangle cannot exceed. Default 0 (the horizon).

    Returns
    -------
    ndarray (N, 360 * S)
        Direction ``j`` is azimuth ``(j - (S - 1) / 2) / S`` deg; the highest elevation of the
        structures there where it exceeds ``floor_rad``, ``pi / 2`` where one is overhead, and
        otherwise ``-inf`` or some value not above the floor.
    """
    triangles = np.ascontiguousarray(triangles_enu_m, dtype=np.float64).reshape(-1, 3, 3)
    receivers = np.ascontiguousarray(receivers_enu_m, dtype=np.float64).reshape(-1, 3)
    if floor_rad is None:
        floor_rad = np.zeros((len(receivers), 360))
    floor = np.ascontiguousarray(floor_rad, dtype=np.float64)
    return _skyline(triangles, receivers, int(sub_azimuths), floor)


@numba.njit(cache=True, parallel=True)
def _skyline(
    triangles: NDArray, receivers: NDArray, sub: int, floor: NDArray
) -> NDArray:  # pragma: no cover - compiled
    n_dir = 360 * sub
    centre = 0.5 * (sub - 1)
    out = np.full((receivers.shape[0], n_dir), -np.inf)
    for i in numba.prange(receivers.shape[0]):
        rel = np.empty((3, 3))
        for t in range(triangles.shape[0]):
            for v in range(3):
                for c in range(3):
                    rel[v, c] = triangles[t, v, c] - receivers[i, c]
            top = max(rel[0, 2], rel[1, 2], rel[2, 2])
            if top <= 0.0:
                continue  # wholly below the receiver's horizon
            first, last, near_m = _shadow(rel, sub, centre, n_dir)
            bound = math.atan2(top, near_m)
            if not _rises_above(floor[i], bound, first, last, sub):
                continue
            for j in range(first, last + 1):
                k = j % n_dir
                if bound <= floor[i, k // sub] or bound <= out[i, k]:
                    continue
                az = math.radians((k - centre) / sub)
                el = _triangle_elevation(rel, math.sin(az), math.cos(az))
                if el > out[i, k]:
                    out[i, k] = el
    return out


@numba.njit(cache=True)
def _rises_above(
    floor: NDArray, bound: float, first: int, last: int, sub: int
) -> bool:  # pragma: no cover - compiled
    """Whether ``bound`` exceeds the floor of some bin between directions first..last."""
    n_dir = 360 * sub
    for j in range(first, last + 1, sub):
        if bound > floor[(j % n_dir) // sub]:
            return True
    return bound > floor[(last % n_dir) // sub]


@numba.njit(cache=True)
def _shadow(
    rel: NDArray, sub: int, centre: float, n_dir: int
) -> tuple[int, int, float]:  # pragma: no cover - compiled
    """The traced directions (unwrapped, inclusive) the triangle's horizontal projection spans,
    and the horizontal distance from the receiver to that projection (metres).

    All directions and distance 0 when the receiver lies under (or on an edge of) the
    projection; else the smallest azimuth interval holding the three vertices (less than 180
    deg, as the projection is convex and misses the receiver), widened by one direction each
    side.
    """
    inside_pos = True
    inside_neg = True
    near2 = np.inf
    for v in range(3):
        w = (v + 1) % 3
        ax, ay = rel[v, 0], rel[v, 1]
        ex, ey = rel[w, 0] - ax, rel[w, 1] - ay
        cross = ax * rel[w, 1] - ay * rel[w, 0]
        inside_pos = inside_pos and cross >= 0.0
        inside_neg = inside_neg and cross <= 0.0
        length2 = ex * ex + ey * ey
        f = 0.0 if length2 == 0.0 else min(1.0, max(0.0, -(ax * ex + ay * ey) / length2))
        px, py = ax + f * ex, ay + f * ey
        near2 = min(near2, px * px + py * py)
    if inside_pos or inside_neg:
        return 0, n_dir - 1, 0.0
    a0 = math.atan2(rel[0, 0], rel[0, 1])
    lo = 0.0
    hi = 0.0
    for v in range(1, 3):
        d = math.atan2(rel[v, 0], rel[v, 1]) - a0
        d -= _TWO_PI * math.floor((d + math.pi) / _TWO_PI)
        lo = min(lo, d)
        hi = max(hi, d)
    first = math.ceil(math.degrees(a0 + lo) * sub + centre) - 1
    last = math.floor(math.degrees(a0 + hi) * sub + centre) + 1
    return first, last, math.sqrt(near2)


@numba.njit(cache=True)
def _triangle_elevation(
    rel: NDArray, sin_az: float, cos_az: float
) -> float:  # pragma: no cover - compiled
    """Highest elevation (rad) of the triangle inside the direction's half-plane (-inf: none).

    ``s`` is the signed distance from the plane of the half-plane, ``t`` the distance along the
    direction; the triangle's points on the plane are its vertices with ``s = 0`` and its edge
    crossings (at most three points, kept as scalars); the piece they bound is clipped to
    ``t >= 0``.
    """
    s0 = rel[0, 0] * cos_az - rel[0, 1] * sin_az
    s1 = rel[1, 0] * cos_az - rel[1, 1] * sin_az
    s2 = rel[2, 0] * cos_az - rel[2, 1] * sin_az
    if (s0 > 0.0 and s1 > 0.0 and s2 > 0.0) or (s0 < 0.0 and s1 < 0.0 and s2 < 0.0):
        return -np.inf
    t0 = rel[0, 0] * sin_az + rel[0, 1] * cos_az
    t1 = rel[1, 0] * sin_az + rel[1, 1] * cos_az
    t2 = rel[2, 0] * sin_az + rel[2, 1] * cos_az
    n = 0
    pt_a = pz_a = pt_b = pz_b = pt_c = pz_c = 0.0
    for v in range(6):  # vertices on the plane (v < 3), then edge crossings (v >= 3)
        if v < 3:
            sv = s0 if v == 0 else (s1 if v == 1 else s2)
            if sv != 0.0:
                continue
            tv = t0 if v == 0 else (t1 if v == 1 else t2)
            zv = rel[v, 2]
        else:
            a, b = v - 3, (v - 2) % 3
            sa = s0 if a == 0 else (s1 if a == 1 else s2)
            sb = s0 if b == 0 else (s1 if b == 1 else s2)
            if not sa * sb < 0.0:
                continue
            ta = t0 if a == 0 else (t1 if a == 1 else t2)
            tb = t0 if b == 0 else (t1 if b == 1 else t2)
            f = sa / (sa - sb)
            tv = ta + f * (tb - ta)
            zv = rel[a, 2] + f * (rel[b, 2] - rel[a, 2])
        if n == 0:
            pt_a, pz_a = tv, zv
        elif n == 1:
            pt_b, pz_b = tv, zv
        else:
            pt_c, pz_c = tv, zv
        n += 1
    best = -np.inf
    if n >= 1 and pt_a >= 0.0:
        best = max(best, math.atan2(pz_a, pt_a))
    if n >= 2:
        if pt_b >= 0.0:
            best = max(best, math.atan2(pz_b, pt_b))
        if _overhead(pt_a, pz_a, pt_b, pz_b):
            return _HALF_PI
    if n >= 3:
        if pt_c >= 0.0:
            best = max(best, math.atan2(pz_c, pt_c))
        if _overhead(pt_a, pz_a, pt_c, pz_c) or _overhead(pt_b, pz_b, pt_c, pz_c):
            return _HALF_PI
    return best


@numba.njit(cache=True, inline="always")
def _overhead(ta: float, za: float, tb: float, zb: float) -> bool:  # pragma: no cover
    """Whether the segment crosses the receiver's vertical line (t = 0) above the receiver."""
    if (ta < 0.0) == (tb < 0.0):
        return False
    return za + (0.0 - ta) / (tb - ta) * (zb - za) > 0.0
