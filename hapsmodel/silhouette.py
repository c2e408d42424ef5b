"""Exact skyline silhouettes of structures: any triangles, including ones hanging overhead.

The climbing search of :mod:`hapsmodel.visibility` is exact only for ground-standing prisms:
it stops at the first ray that escapes, but a ray can pass *under* a viaduct deck that still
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
:func:`hapsmodel.visibility.skyline_masks`: ``sub_azimuths`` per 1-deg bin, at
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

    Returns
    -------
    ndarray (N, 360 * S)
        Direction ``j`` is azimuth ``(j - (S - 1) / 2) / S`` deg; ``-inf`` where no triangle
        lies in that direction, ``pi / 2`` where one is overhead.
    """
    triangles = np.ascontiguousarray(triangles_enu_m, dtype=np.float64).reshape(-1, 3, 3)
    receivers = np.ascontiguousarray(receivers_enu_m, dtype=np.float64).reshape(-1, 3)
    return _skyline(triangles, receivers, int(sub_azimuths))


@numba.njit(cache=True, parallel=True)
def _skyline(triangles: NDArray, receivers: NDArray, sub: int) -> NDArray:  # pragma: no cover
    n_dir = 360 * sub
    centre = 0.5 * (sub - 1)
    out = np.full((receivers.shape[0], n_dir), -np.inf)
    for i in numba.prange(receivers.shape[0]):
        rel = np.empty((3, 3))
        for t in range(triangles.shape[0]):
            for v in range(3):
                for c in range(3):
                    rel[v, c] = triangles[t, v, c] - receivers[i, c]
            first, last = _direction_span(rel, sub, centre, n_dir)
            for j in range(first, last + 1):
                k = j % n_dir
                az = math.radians((k - centre) / sub)
                el = _triangle_elevation(rel, math.sin(az), math.cos(az))
                if el > out[i, k]:
                    out[i, k] = el
    return out


@numba.njit(cache=True)
def _direction_span(
    rel: NDArray, sub: int, centre: float, n_dir: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Indices (unwrapped, inclusive) of the traced directions the triangle's shadow spans.

    All directions when the receiver lies under (or on an edge of) the projected triangle;
    else the smallest azimuth interval holding the three vertices (less than 180 deg, as the
    projected triangle is convex and misses the receiver), widened by one direction each side.
    """
    inside_pos = True
    inside_neg = True
    for v in range(3):
        w = (v + 1) % 3
        cross = rel[v, 0] * rel[w, 1] - rel[v, 1] * rel[w, 0]
        inside_pos = inside_pos and cross >= 0.0
        inside_neg = inside_neg and cross <= 0.0
    if inside_pos or inside_neg:
        return 0, n_dir - 1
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
    return first, last


@numba.njit(cache=True)
def _triangle_elevation(
    rel: NDArray, sin_az: float, cos_az: float
) -> float:  # pragma: no cover - compiled
    """Highest elevation (rad) of the triangle inside the direction's half-plane (-inf: none).

    ``s`` is the signed distance from the plane of the half-plane, ``t`` the distance along the
    direction; the triangle's points on the plane are its vertices with ``s = 0`` and its edge
    crossings; the piece they bound is clipped to ``t >= 0``.
    """
    s = np.empty(3)
    t = np.empty(3)
    for v in range(3):
        s[v] = rel[v, 0] * cos_az - rel[v, 1] * sin_az
        t[v] = rel[v, 0] * sin_az + rel[v, 1] * cos_az
    pt = np.empty(3)
    pz = np.empty(3)
    n = 0
    for v in range(3):
        if s[v] == 0.0:
            pt[n], pz[n] = t[v], rel[v, 2]
            n += 1
    for v in range(3):
        w = (v + 1) % 3
        if s[v] * s[w] < 0.0:
            f = s[v] / (s[v] - s[w])
            pt[n] = t[v] + f * (t[w] - t[v])
            pz[n] = rel[v, 2] + f * (rel[w, 2] - rel[v, 2])
            n += 1
    best = -np.inf
    for a in range(n):
        if pt[a] >= 0.0:
            best = max(best, math.atan2(pz[a], pt[a]))
        for b in range(a + 1, n):
            if (pt[a] < 0.0) != (pt[b] < 0.0):
                z0 = pz[a] + (0.0 - pt[a]) / (pt[b] - pt[a]) * (pz[b] - pz[a])
                if z0 > 0.0:
                    return _HALF_PI
    return best
