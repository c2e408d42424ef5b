"""Non-dominated sorting, crowding and de-duplication shared by the metaheuristics.

All objectives are minimized. Constrained domination follows Deb (2000): a feasible
individual (total violation ``CV <= 0``) dominates every infeasible one, an infeasible one
with a smaller violation dominates one with a larger violation, and among feasible
individuals the usual Pareto dominance applies (no objective worse, at least one better).
:func:`dominates_matrix` spells this out by brute force (the reference of the tests and of
small pairwise checks); :func:`fast_non_dominated_sort` gives the same fronts without it, in
O(P log P) for two objectives and O(P) memory for any number.

Crowding comes in two flavours: the NSGA-II objective-space :func:`crowding_distance` of one
front and, for the decision space, :func:`hapsmodel.solvers.operators.decision_crowding`.
:func:`normalized_crowding` maps either to ``[0, 1]`` and :func:`special_crowding_distance`
combines the two normalized values with the special-crowding-distance (SCD) rule.
"""

from __future__ import annotations

import itertools

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "crowding_distance",
    "dominates",
    "dominates_matrix",
    "fast_non_dominated_sort",
    "fronts",
    "normalized_crowding",
    "peeled_ranks",
    "special_crowding_distance",
    "unique_mask",
]


def _objectives(F: ArrayLike) -> NDArray[np.float64]:
    """Objectives as a float (P, M) array (a 1-D input is one objective)."""
    F = np.asarray(F, float)
    return F[:, None] if F.ndim == 1 else F


def dominates(
    Fa: ArrayLike, CVa: ArrayLike | None, Fb: ArrayLike, CVb: ArrayLike | None
) -> NDArray[np.bool_]:
    """Whether ``a`` dominates ``b`` under constrained domination, elementwise.

    The definition itself (module notes): objectives ``(..., M)`` and violations ``(...)``
    broadcast against each other over the leading axes; ``None`` violations mean feasible.
    """
    Fa, Fb = np.asarray(Fa, float), np.asarray(Fb, float)
    pareto = np.all(Fa <= Fb, axis=-1) & np.any(Fa < Fb, axis=-1)
    if CVa is None or CVb is None:
        return pareto
    cva, cvb = np.asarray(CVa, float), np.asarray(CVb, float)
    feas_a, feas_b = cva <= 0.0, cvb <= 0.0
    less_violation = ~feas_a & ~feas_b & (cva < cvb)
    return (feas_a & feas_b & pareto) | (feas_a & ~feas_b) | less_violation


def dominates_matrix(F: ArrayLike, CV: ArrayLike | None = None) -> NDArray[np.bool_]:
    """Constrained-domination relation of a population, by brute force.

    :func:`dominates` over a dense (P, P, M) comparison: O(P^2 M) time and memory. It is the
    reference :func:`fast_non_dominated_sort` is tested against; do not use it to rank a
    large population.

    Parameters
    ----------
    F : array_like (P, M)
        Objectives (minimized).
    CV : array_like (P,), optional
        Total constraint violations; ``None`` means all feasible.

    Returns
    -------
    ndarray of bool (P, P)
        ``D[i, j]`` is True when individual ``i`` dominates individual ``j``.
    """
    F = _objectives(F)
    if CV is None:
        return dominates(F[:, None, :], None, F[None, :, :], None)
    cv = np.broadcast_to(np.asarray(CV, float).reshape(-1), (len(F),))
    return dominates(F[:, None, :], cv[:, None], F[None, :, :], cv[None, :])


def peeled_ranks(F: ArrayLike, CV: ArrayLike | None = None) -> NDArray[np.int64]:
    """Front index of every individual by peeling the fronts of :func:`dominates_matrix`.

    The definition of :func:`fast_non_dominated_sort`'s ranks, in O(P^2 M) time and memory:
    its tested reference, not for ranking a large population.
    """
    D = dominates_matrix(F, CV)
    n_dominators = D.sum(axis=0).astype(np.int64)
    ranks = np.full(len(D), -1, dtype=np.int64)
    remaining = np.ones(len(D), dtype=bool)
    rank = 0
    while remaining.any():
        current = remaining & (n_dominators == 0)
        ranks[current] = rank
        remaining &= ~current
        n_dominators -= D[current].sum(axis=0)
        rank += 1
    return ranks


@numba.njit(cache=True)
def _ranks_2d(F: NDArray, order: NDArray) -> NDArray:
    """Pareto ranks of two objectives; ``order`` sorts the rows lexicographically.

    In that order every dominator of a point comes before it. Along a front the second
    objective does not increase, so the last member added to a front has its smallest ``f2``
    and the front dominates the next point exactly when that member does: it has a smaller
    ``f2``, or the same ``f2`` and a smaller ``f1`` (the same point does not dominate). The
    fronts dominating a point are the first few, so the point's front is found by bisection.
    """
    n = order.shape[0]
    ranks = np.empty(n, np.int64)
    last_f1 = np.empty(n)
    last_f2 = np.empty(n)
    n_fronts = 0
    for t in range(n):
        i = order[t]
        a = F[i, 0]
        b = F[i, 1]
        lo, hi = 0, n_fronts
        while lo < hi:
            mid = (lo + hi) // 2
            if last_f2[mid] < b or (last_f2[mid] == b and last_f1[mid] < a):
                lo = mid + 1
            else:
                hi = mid
        ranks[i] = lo
        last_f1[lo] = a
        last_f2[lo] = b
        n_fronts = max(n_fronts, lo + 1)
    return ranks


@numba.njit(cache=True)
def _front_dominates(F: NDArray, j: int, before: NDArray, i: int) -> bool:
    """Whether a member of the front whose last member is ``j`` Pareto-dominates row ``i``.

    The members are visited from the last one added back through ``before``.
    """
    m = F.shape[1]
    while j >= 0:
        k = 0
        strict = False
        while k < m and F[j, k] <= F[i, k]:
            strict = strict or F[j, k] < F[i, k]
            k += 1
        if k == m and strict:
            return True
        j = before[j]
    return False


@numba.njit(cache=True)
def _ranks_nd(F: NDArray, order: NDArray) -> NDArray:
    """Pareto ranks of any number of objectives (efficient non-dominated sort, ENS-SS).

    ``order`` sorts the rows lexicographically, so every dominator of a point comes before
    it; the point joins the first front none of whose members dominates it, the fronts being
    tried in turn and their members from the last one added. Memory is O(P).
    """
    n = order.shape[0]
    ranks = np.empty(n, np.int64)
    last = np.empty(n, np.int64)  # last member added to each front
    before = np.empty(n, np.int64)  # the member added to the same front before it, or -1
    n_fronts = 0
    for t in range(n):
        i = order[t]
        k = 0
        while k < n_fronts and _front_dominates(F, last[k], before, i):
            k += 1
        ranks[i] = k
        before[i] = last[k] if k < n_fronts else -1
        last[k] = i
        n_fronts = max(n_fronts, k + 1)
    return ranks


def _pareto_ranks(F: NDArray[np.float64]) -> NDArray[np.int64]:
    """Pareto ranks of rows free of NaN (``+-inf`` compare as numbers)."""
    M = F.shape[1]
    if M == 0 or len(F) == 0:
        return np.zeros(len(F), np.int64)
    if M == 1:
        F = np.column_stack([F, F])
    order = np.lexsort(F.T[::-1])
    return _ranks_2d(F, order) if F.shape[1] == 2 else _ranks_nd(F, order)


def fast_non_dominated_sort(F: ArrayLike, CV: ArrayLike | None = None) -> NDArray[np.int64]:
    """Front index of every individual under constrained domination.

    The ranks are those of peeling the fronts of :func:`dominates_matrix`, computed without
    it. The feasible individuals are ranked by Pareto dominance (sort-based in O(P log P) for
    one or two objectives, an efficient non-dominated sort in O(P) memory for more); an
    individual with a NaN objective takes part in no dominance and is in the first front.
    The infeasible individuals follow, one front per distinct violation in increasing order;
    one with a NaN violation is dominated by the feasible ones only and joins the first
    infeasible front.

    Parameters
    ----------
    F : array_like (P, M)
    CV : array_like (P,), optional

    Returns
    -------
    ndarray of int64 (P,)
        0 for the first (non-dominated) front, 1 for the next, ...
    """
    F = _objectives(F)
    cv = np.zeros(len(F)) if CV is None else np.asarray(CV, float).reshape(-1)
    cv = np.broadcast_to(cv, len(F))
    feas = cv <= 0.0
    ranks = np.zeros(len(F), np.int64)
    ranked = np.flatnonzero(feas & ~np.isnan(F).any(axis=1))
    ranks[ranked] = _pareto_ranks(F[ranked])
    n_feasible_fronts = ranks[feas].max() + 1 if feas.any() else 0
    infeas = np.flatnonzero(~feas)
    violation = cv[infeas]
    levels = np.unique(violation[~np.isnan(violation)])
    below = np.where(np.isnan(violation), 0, np.searchsorted(levels, violation))
    ranks[infeas] = n_feasible_fronts + below
    return ranks


def fronts(ranks: ArrayLike) -> list[NDArray[np.int64]]:
    """Indices of each front, best first, from :func:`fast_non_dominated_sort` ranks.

    Front ``r`` lists the indices of rank ``r`` in increasing order, for every ``r`` from 0
    to the largest rank (a rank nobody has gives an empty front).
    """
    ranks = np.asarray(ranks, dtype=np.int64).reshape(-1)
    if ranks.size == 0 or ranks.max() < 0:
        return []
    order = np.argsort(ranks, kind="stable")
    bounds = np.searchsorted(ranks[order], np.arange(ranks.max() + 2))
    return [order[a:b] for a, b in itertools.pairwise(bounds)]


@numba.njit(cache=True)
def crowding_kernel(F: NDArray) -> NDArray:
    """Kernel of :func:`crowding_distance` for three or more members."""
    k, m = F.shape
    d = np.zeros(k)
    for j in range(m):
        f = F[:, j].copy()
        if np.isnan(f).any():
            continue  # the range is NaN: no contribution, as a zero range
        span = f.max() - f.min()
        if not span > 0.0:
            continue
        order = np.argsort(f, kind="mergesort")  # stable
        for t in range(1, k - 1):
            d[order[t]] += (f[order[t + 1]] - f[order[t - 1]]) / span
        d[order[0]] = np.inf
        d[order[k - 1]] = np.inf
    return d


def crowding_distance(F: ArrayLike) -> NDArray[np.float64]:
    """NSGA-II crowding distance of the members of ONE front.

    For every objective the members are sorted (stably); the two extremes get ``+inf`` and an
    interior member adds ``(f_next - f_prev) / (f_max - f_min)``. An objective with zero
    (or NaN) range over the front contributes nothing (and gives no ``inf``). Fronts of one
    or two members are all ``+inf``.

    Parameters
    ----------
    F : array_like (k, M)

    Returns
    -------
    ndarray (k,)
    """
    F = _objectives(F)
    if len(F) <= 2:
        return np.full(len(F), np.inf)
    return crowding_kernel(np.ascontiguousarray(F))


def normalized_crowding(d: ArrayLike) -> NDArray[np.float64]:
    """Crowding values mapped to ``[0, 1]``.

    Infinite values become 1; finite values are divided by the largest finite value. When the
    largest finite value is 0 the finite values stay 0 (no division), so an all-``inf`` front
    gives ones and an all-zero front zeros, never NaN.
    """
    d = np.asarray(d, float).reshape(-1)
    out = np.ones_like(d)
    finite = np.isfinite(d)
    if finite.any():
        top = d[finite].max()
        out[finite] = d[finite] / top if top > 0.0 else 0.0
    return out


def special_crowding_distance(d_dec: ArrayLike, d_obj: ArrayLike) -> NDArray[np.float64]:
    """Special crowding distance (SCD) from normalized decision and objective crowding.

    Member ``i`` gets ``max(d_dec[i], d_obj[i])`` when it is less crowded than average in
    either space (``d_dec[i] > mean(d_dec)`` or ``d_obj[i] > mean(d_obj)``) and
    ``min(d_dec[i], d_obj[i])`` otherwise.
    """
    d_dec = np.asarray(d_dec, float).reshape(-1)
    d_obj = np.asarray(d_obj, float).reshape(-1)
    if d_dec.shape != d_obj.shape:
        raise ValueError(f"crowding shapes differ: {d_dec.shape} vs {d_obj.shape}")
    if d_dec.size == 0:
        return np.zeros(0)
    sparse = (d_dec > d_dec.mean()) | (d_obj > d_obj.mean())
    return np.where(sparse, np.maximum(d_dec, d_obj), np.minimum(d_dec, d_obj))


@numba.njit(cache=True)
def _row_less(rows: NDArray, i: int, r: int, q: int) -> bool:
    """Whether row ``r`` of individual ``i`` sorts before row ``q`` in ``np.lexsort`` order
    (lexicographic; NaN after every number, NaNs equal)."""
    for k in range(rows.shape[2]):
        a = rows[i, r, k]
        b = rows[i, q, k]
        if a < b or (b != b and a == a):
            return True
        if b < a or (a != a and b == b):
            return False
    return False


@numba.njit(cache=True)
def _sorted_blocks(rows: NDArray, live: NDArray) -> NDArray:
    """The first ``live[i]`` rows of every ``rows[i]`` sorted stably (as ``np.lexsort``), then
    zeros, flattened to one key row per individual."""
    P, n_max, d = rows.shape
    out = np.zeros((P, n_max * d))
    perm = np.empty(n_max, np.int64)
    for i in range(P):
        for r in range(live[i]):  # insertion sort of the row indices: stable
            s = r
            while s > 0 and _row_less(rows, i, r, perm[s - 1]):
                perm[s] = perm[s - 1]
                s -= 1
            perm[s] = r
        for r in range(live[i]):
            for k in range(d):
                out[i, r * d + k] = rows[i, perm[r], k]
    return out


@numba.njit(cache=True)
def _first_occurrences(keys: NDArray) -> NDArray:
    """True for the first of every set of equal rows of ``keys`` (uint64), by hashing."""
    P, K = keys.shape
    size = 1
    while size < 2 * P:
        size *= 2
    table = np.full(size, -1, np.int64)
    mask = np.zeros(P, np.bool_)
    for i in range(P):
        h = np.uint64(1469598103934665603)
        for k in range(K):
            h = (h ^ keys[i, k]) * np.uint64(1099511628211)
            h ^= h >> np.uint64(29)
        slot = np.int64(h & np.uint64(size - 1))
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                mask[i] = True
                break
            k = 0
            while k < K and keys[i, k] == keys[j, k]:
                k += 1
            if k == K:
                break
            slot = (slot + 1) & (size - 1)
    return mask


def unique_mask(
    F: ArrayLike, X: ArrayLike, counts: ArrayLike, decimals: int = 9
) -> NDArray[np.bool_]:
    """True for the first occurrence of each distinct individual.

    Two individuals are duplicates when their counts are equal, their objectives rounded to
    ``decimals`` are equal and their active blocks, rounded and sorted lexicographically by
    row (so the order of the HAPS does not matter), are equal. Values are compared by their
    bits after rounding (``-0.0`` is folded into ``0.0``; NaNs of one bit pattern are equal).

    Parameters
    ----------
    F : array_like (P, M)
    X : array_like (P, n_max, d)
        NaN-padded blocks.
    counts : array_like (P,)
    decimals : int

    Returns
    -------
    ndarray of bool (P,)
    """
    F = _objectives(F)
    X = np.asarray(X, float)
    counts = np.asarray(counts, dtype=np.int64).reshape(-1)
    n_max = X.shape[1]
    live = np.clip(np.where(counts < 0, counts + n_max, counts), 0, n_max)  # len(X[i][:n])
    obj = np.round(F, decimals) + 0.0  # + 0.0 folds -0.0 into 0.0
    blocks = _sorted_blocks(np.round(X, decimals) + 0.0, live)
    parts = [counts[:, None], obj, blocks]
    keys = np.hstack([np.ascontiguousarray(a).view(np.uint64) for a in parts])
    return _first_occurrences(keys)
