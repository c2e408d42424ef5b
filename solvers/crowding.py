"""Crowding measures of every front of a population in one compiled pass.

:func:`front_measures` gives, for each member of each front, the three measures the genetic
solvers select with: the normalized decision-space crowding ``d_dec`` (mean ANND to the two
nearest other members, :func:`hapsmodel.solvers.matching.decision_crowding`), the normalized
objective-space crowding distance ``d_obj`` (:func:`hapsmodel.solvers.sorting.crowding_distance`)
and the special crowding distance ``scd``
(:func:`hapsmodel.solvers.sorting.special_crowding_distance`), each normalized per front
(:func:`hapsmodel.solvers.sorting.normalized_crowding`). The values are bit-identical to those
functions applied front by front: the same compiled ANND and crowding kernels, and means by
numpy's own pairwise summation (:func:`pairwise_sum`).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.solvers.matching import annd_matrix_kernel
from hapsmodel.solvers.sorting import crowding_kernel

__all__ = ["front_measures", "pairwise_sum"]

_BLOCK = 128  # numpy's PW_BLOCKSIZE


@numba.njit(cache=True)
def _block_sum(a: NDArray, first: int, n: int) -> float:
    """numpy's sum of at most 128 values: a plain loop below 8, else 8 partial sums."""
    if n < 8:
        total = 0.0
        for i in range(n):
            total += a[first + i]
        return total
    r = a[first : first + 8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[first + i + j]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += a[first + i]
        i += 1
    return total


@numba.njit(cache=True)
def pairwise_sum(a: NDArray, first: int, n: int) -> float:
    """``a[first:first + n].sum()`` exactly as numpy adds a contiguous float64 array: its
    pairwise summation (:func:`_block_sum` up to 128 values; above, the sum of the two halves,
    the first a multiple of 8 long), walked with an explicit stack (numba caches no
    recursion)."""
    frames = np.empty((64, 3), np.int64)  # first, n, children done
    values = np.empty(64)
    depth, n_values = 0, 0
    frames[0, 0], frames[0, 1], frames[0, 2] = first, n, 0
    while depth >= 0:
        f, m, done = frames[depth, 0], frames[depth, 1], frames[depth, 2]
        if m <= _BLOCK or done == 2:
            if m <= _BLOCK:
                values[n_values] = _block_sum(a, f, m)
            else:
                n_values -= 1
                values[n_values - 1] = values[n_values - 1] + values[n_values]
                n_values -= 1
            n_values += 1
            depth -= 1
            continue
        half = m // 2
        half -= half % 8
        frames[depth, 2] = done + 1
        depth += 1
        if done == 0:
            frames[depth, 0], frames[depth, 1] = f, half
        else:
            frames[depth, 0], frames[depth, 1] = f + half, m - half
        frames[depth, 2] = 0
    return values[0]


@numba.njit(cache=True)
def _normalized(d: NDArray) -> NDArray:
    """Infinite/NaN values to 1, finite ones divided by the largest finite one (0 if it is 0)."""
    out = np.ones(d.size)
    top, seen = 0.0, False
    for v in d:
        if np.isfinite(v) and (not seen or v > top):
            top, seen = v, True
    for i in range(d.size):
        if np.isfinite(d[i]):
            out[i] = d[i] / top if top > 0.0 else 0.0
    return out


@numba.njit(cache=True)
def _decision_raw(X: NDArray, counts: NDArray) -> NDArray:
    """Raw decision crowding of one front's members (mean ANND to the nearest two)."""
    k = X.shape[0]
    if k <= 1:
        return np.ones(k)
    D = annd_matrix_kernel(X, counts)
    out = np.empty(k)
    for i in range(k):
        first = second = np.inf
        for j in range(k):
            if j != i:
                v = D[i, j]
                if v < first:
                    first, second = v, first
                elif v < second:
                    second = v
        out[i] = first if k == 2 else (0.0 + first + second) / 2.0
    return out


@numba.njit(cache=True)
def _front(X, counts, F, members, d_dec, d_obj, scd):  # type: ignore[no-untyped-def]
    k = members.size
    dec = _normalized(_decision_raw(X[members], counts[members]))
    obj = _normalized(np.full(k, np.inf) if k <= 2 else crowding_kernel(F[members]))
    mean_dec, mean_obj = pairwise_sum(dec, 0, k) / k, pairwise_sum(obj, 0, k) / k
    for t in range(k):
        i = members[t]
        d_dec[i], d_obj[i] = dec[t], obj[t]
        sparse = dec[t] > mean_dec or obj[t] > mean_obj
        scd[i] = max(dec[t], obj[t]) if sparse else min(dec[t], obj[t])


@numba.njit(cache=True)
def _all_fronts(X, counts, F, order, bounds, d_dec, d_obj, scd):  # type: ignore[no-untyped-def]
    for f in range(bounds.size - 1):
        if bounds[f + 1] > bounds[f]:
            _front(X, counts, F, order[bounds[f] : bounds[f + 1]], d_dec, d_obj, scd)


def front_measures(
    X: NDArray, counts: NDArray, F: NDArray, rank: NDArray, members: NDArray | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Normalized decision crowding, objective crowding and SCD of every member, per front.

    Parameters
    ----------
    X, counts, F : ndarray
        The population (P, n_max, d), (P,), (P, M); active blocks finite.
    rank : ndarray of int (P,)
        Front of every member (:func:`~hapsmodel.solvers.sorting.fast_non_dominated_sort`).
    members : ndarray of int, optional
        Only these members, in this order, taken as ONE front (``rank`` is then ignored).

    Returns
    -------
    d_dec, d_obj, scd : ndarray (P,)
        Zero for members left out.
    """
    X = np.ascontiguousarray(X, dtype=float)
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    F = np.ascontiguousarray(np.asarray(F, float).reshape(len(counts), -1))
    if members is None:
        rank = np.asarray(rank, np.int64)
        order = np.argsort(rank, kind="stable")
        bounds = np.searchsorted(rank[order], np.arange(int(rank.max(initial=-1)) + 2))
    else:
        order = np.ascontiguousarray(members, dtype=np.int64)  # order kept: ANND ties use it
        bounds = np.array([0, order.size])
    out = tuple(np.zeros(len(counts)) for _ in range(3))
    _all_fronts(X, counts, F, order, bounds, *out)
    return out
