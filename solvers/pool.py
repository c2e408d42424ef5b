"""A mating pool's variation one pair after another: the definition.

:func:`variation_per_pair` applies the operators of :mod:`hapsmodel.solvers.operators` to a
mating pool pair by pair, drawing from the solver's Generator in a fixed order;
:func:`hapsmodel.solvers.variation.variation` gives the same children (and leaves the
generator in the same state) for the whole pool at once, and falls back to this path.
:func:`pool_arrays` coerces and checks the inputs of both.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.operators import (
    Child,
    mutate_count,
    polynomial_mutation,
    variable_blx,
    variable_sbx,
)

__all__ = ["pool_arrays", "variation_per_pair"]


def pool_arrays(
    X: ArrayLike,
    counts: ArrayLike,
    pairs: ArrayLike,
    kinds: ArrayLike,
    cross: ArrayLike,
    mut: ArrayLike,
    n_max: int,
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    """The variation inputs as contiguous arrays of their dtypes, shape-checked.

    ``kinds`` may be one string for every pair. Raises InvalidInputError for wrong shapes or
    an unknown crossover kind.
    """
    X = np.ascontiguousarray(X, dtype=float)
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    pairs = np.ascontiguousarray(np.asarray(pairs, dtype=np.int64).reshape(-1, 2))
    K = len(pairs)
    kinds = np.broadcast_to(np.asarray(kinds, dtype=str), (K,))
    cross = np.asarray(cross, dtype=bool).reshape(-1)
    mut = np.ascontiguousarray(mut, dtype=bool)
    if pairs.shape != (K, 2) or kinds.shape != (K,) or cross.shape != (K,):
        raise InvalidInputError("pairs must be (K, 2) with kinds and cross of shape (K,)")
    if mut.shape != (2 * K, 1 + n_max):
        raise InvalidInputError(f"mut must have shape {(2 * K, 1 + n_max)}, got {mut.shape}")
    bad = sorted(set(kinds.tolist()) - {"sbx", "blx"})
    if bad:
        raise InvalidInputError(f"unknown crossover kind(s) {bad}; use 'sbx' or 'blx'")
    return X, counts, pairs, kinds, cross, mut


def variation_per_pair(
    X: ArrayLike,
    counts: ArrayLike,
    pairs: ArrayLike,
    kinds: ArrayLike,
    cross: ArrayLike,
    mut: ArrayLike,
    eta_c: float,
    eta_m: float,
    problem: Any,
    rng: np.random.Generator,
    alpha: float = 0.5,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Offspring of a mating pool: crossover, mutation and repair, one pair after another.

    The reference definition; :func:`hapsmodel.solvers.variation.variation` gives the same
    children (and leaves the generator in the same state) for the whole pool at once.

    For pair ``k = (i, j)``: when ``cross[k]`` the parents are recombined with ``kinds[k]``
    (``"sbx"``: :func:`variable_sbx` with ``eta_c``; ``"blx"``: :func:`variable_blx` with
    ``alpha``), otherwise children ``2k`` and ``2k + 1`` are copies of parents ``i`` and
    ``j``. Then for child ``c``: when ``mut[c, 0]`` its count is mutated
    (:func:`mutate_count`); afterwards every row ``j < count`` with ``mut[c, 1 + j]`` gets
    :func:`polynomial_mutation`. Finally ``problem.repair`` projects the offspring into the
    feasible region.

    Parameters
    ----------
    X : array_like (P, n_max, d)
    counts : array_like (P,)
    pairs : array_like of int (K, 2)
    kinds : array_like of str (K,)
        ``"sbx"`` or ``"blx"`` (a single string applies to all pairs).
    cross : array_like of bool (K,)
    mut : array_like of bool (2K, 1 + n_max)
        Column 0 triggers count mutation, column ``1 + j`` block ``j``.
    eta_c, eta_m : float
    problem : SearchProblem
    rng : numpy.random.Generator
    alpha : float

    Returns
    -------
    Xc : ndarray (2K, n_max, d)
        NaN-padded, repaired.
    counts_c : ndarray of int64 (2K,)
    """
    n_min, n_max = int(problem.n_min), int(problem.n_max)
    X, counts, pairs, kinds, cross, mut = pool_arrays(X, counts, pairs, kinds, cross, mut, n_max)
    K = len(pairs)
    lower = np.asarray(problem.block_lower, float)
    upper = np.asarray(problem.block_upper, float)
    Xc = np.full((2 * K, n_max, X.shape[2]), np.nan)
    counts_c = np.zeros(2 * K, dtype=np.int64)
    for k, (i, j) in enumerate(pairs):
        children = _cross_pair(X, counts, i, j, kinds[k], cross[k], eta_c, alpha, problem, rng)
        for c, (blocks, n) in zip((2 * k, 2 * k + 1), children, strict=True):
            rows = blocks[:n]
            if mut[c, 0]:
                rows, n = mutate_count(rows, n, eta_m, n_min, n_max, lower, upper, rng)
            rows = polynomial_mutation(rows, mut[c, 1 : 1 + n], eta_m, lower, upper, rng)
            Xc[c, :n] = rows
            counts_c[c] = n
    return problem.repair(Xc, counts_c), counts_c


def _cross_pair(
    X: NDArray,
    counts: NDArray,
    i: int,
    j: int,
    kind: str,
    recombine: bool,
    eta_c: float,
    alpha: float,
    problem: Any,
    rng: np.random.Generator,
) -> tuple[Child, Child]:
    """The two children of parents ``i`` and ``j`` (copies when ``recombine`` is False)."""
    ni, nj = int(counts[i]), int(counts[j])
    if not recombine:
        return (X[i].copy(), ni), (X[j].copy(), nj)
    box = (problem.block_lower, problem.block_upper, int(problem.n_min), int(problem.n_max))
    if kind == "sbx":
        return variable_sbx(X[i], ni, X[j], nj, eta_c, *box, rng)
    return variable_blx(X[i], ni, X[j], nj, alpha, *box, rng)
