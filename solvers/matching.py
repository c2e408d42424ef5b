"""Comparing variable-length configurations: ANND matching and decision-space crowding.

Two individuals (a count and that many blocks) are compared with the assignment-based
nearest-neighbour distance (ANND): the blocks of the smaller one are matched greedily, without
reuse, to their nearest blocks of the larger one, and the ANND is the mean distance of the
matched pairs, so it does not depend on the order in which the HAPS are listed. The matching
also pairs blocks for recombination (:mod:`hapsmodel.solvers.operators`) and for the swarm's
attractors (:mod:`hapsmodel.solvers.mopso`); the decision-space crowding of a front is each
member's mean ANND to its nearest neighbours.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError

__all__ = ["annd", "annd_matrix", "as_blocks", "decision_crowding"]


@numba.njit(cache=True)
def greedy_match_kernel(s: NDArray, l: NDArray, m: NDArray) -> float:  # noqa: E741
    """Match rows of ``s`` in order to their nearest unmatched row of ``l``; fill ``m``."""
    used = np.zeros(l.shape[0], dtype=np.bool_)
    total = 0.0
    for i in range(s.shape[0]):
        best = np.inf
        best_j = -1
        for j in range(l.shape[0]):
            if used[j]:
                continue
            dist = 0.0
            for k in range(s.shape[1]):
                diff = s[i, k] - l[j, k]
                dist += diff * diff
            if dist < best:
                best = dist
                best_j = j
        used[best_j] = True
        m[i] = best_j
        total += np.sqrt(best)
    return total


@numba.njit(cache=True)
def annd_matrix_kernel(X: NDArray, counts: NDArray) -> NDArray:
    """Kernel of :func:`annd_matrix` (entry (i, j), i < j, is ``annd(X[i], X[j])``)."""
    P = X.shape[0]
    D = np.zeros((P, P))
    m = np.empty(X.shape[1], dtype=np.int64)
    for i in range(P):
        for j in range(i + 1, P):
            a = X[i, : counts[i]]
            b = X[j, : counts[j]]
            d = (
                greedy_match_kernel(a, b, m)
                if counts[i] <= counts[j]
                else greedy_match_kernel(b, a, m)
            )
            D[i, j] = d
            D[j, i] = d
    return D


def as_blocks(a: ArrayLike) -> NDArray[np.float64]:
    """A (n, d) float block array; NaN rows are refused."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim != 2:
        raise InvalidInputError(f"blocks must be a 2-D (n, d) array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError("blocks must be finite (pass only the active rows)")
    return a


def annd(a: ArrayLike, b: ArrayLike) -> tuple[float, NDArray[np.int64]]:
    """Assignment-based nearest-neighbour distance of two block sets and its matching.

    Let ``s`` be the set with fewer blocks (``a`` on ties) and ``l`` the other. The blocks of
    ``s`` are taken **greedily in index order**: block ``i`` is matched to its nearest
    (Euclidean) block of ``l`` that no earlier block of ``s`` has taken (ties: lowest index),
    so no block of ``l`` is used twice. This is not the optimal assignment.

    Parameters
    ----------
    a : array_like (na, d)
    b : array_like (nb, d)
        Active blocks only (no NaN rows).

    Returns
    -------
    distance : float
        Sum of the matched Euclidean distances.
    m : ndarray of int64 (min(na, nb),)
        ``m[i]`` is the index in ``l`` matched to block ``i`` of ``s``.
    """
    a, b = as_blocks(a), as_blocks(b)
    if a.shape[1] != b.shape[1]:
        raise InvalidInputError(f"block widths differ: {a.shape[1]} vs {b.shape[1]}")
    s, l = (a, b) if len(a) <= len(b) else (b, a)  # noqa: E741
    m = np.empty(len(s), dtype=np.int64)
    return float(greedy_match_kernel(s, l, m)), m


def annd_matrix(X: ArrayLike, counts: ArrayLike) -> NDArray[np.float64]:
    """Pairwise ANND distances of a padded population.

    Entry ``(i, j)`` with ``i < j`` is ``annd(X[i, :counts[i]], X[j, :counts[j]])[0]`` and the
    matrix is mirrored, so it is symmetric with a zero diagonal (the greedy matching itself
    is order-dependent for equal counts; the lower index plays ``a``).

    Parameters
    ----------
    X : array_like (P, n_max, d)
        NaN-padded blocks.
    counts : array_like (P,)

    Returns
    -------
    ndarray (P, P)
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    active = np.arange(X.shape[1])[None, :] < counts[:, None]
    if not np.all(np.isfinite(X[active])):
        raise InvalidInputError("active blocks must be finite")
    return annd_matrix_kernel(X, counts)


def decision_crowding(X: ArrayLike, counts: ArrayLike) -> NDArray[np.float64]:
    """Decision-space crowding of the members of ONE front.

    Each member gets the mean ANND distance to its two nearest other members (to its one
    other member in a two-member front); a single-member front gives ``[1.0]``. The values are
    raw; normalize them with :func:`hapsmodel.solvers.sorting.normalized_crowding`.

    Parameters
    ----------
    X : array_like (k, n_max, d)
    counts : array_like (k,)

    Returns
    -------
    ndarray (k,)
    """
    counts = np.asarray(counts, dtype=np.int64)
    k = len(counts)
    if k <= 1:
        return np.ones(k)
    D = annd_matrix(X, counts)
    np.fill_diagonal(D, np.inf)
    n_near = min(2, k - 1)
    nearest = np.partition(D, n_near - 1, axis=1)[:, :n_near]
    return nearest.mean(axis=1)
