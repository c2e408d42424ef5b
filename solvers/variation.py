"""Variation of a whole mating pool at once, bit-identical to the per-pair operators.

:func:`hapsmodel.solvers.pool.variation_per_pair` applies crossover, mutation and repair
one pair after another in Python; its random numbers come from the solver's Generator in a
fixed order. :func:`variation` produces the same children, bit for bit, in three stages:

1. **Plan** (one compiled kernel, :func:`_plan_kernel`). It walks the pairs in the same order,
   drawing the same random numbers from the Generator's raw words
   (:mod:`hapsmodel.solvers.rngstream`), and decides everything that steers the draws: the
   children's counts (count recombination and count mutation), the ANND matching, which blocks
   each child keeps and which new ones it gets. It records where every row of every child
   comes from (a parent row, an offspring row of a matched pair, a new uniform row) and the
   uniforms each arithmetic step will use.
2. **Arithmetic** in numpy, vectorized over the whole pool: SBX / BLX-alpha of all matched
   rows, the new rows, and polynomial mutation of all triggered rows, with the very functions
   the per-pair operators use (:func:`~hapsmodel.solvers.operators.sbx_values`,
   :func:`~hapsmodel.solvers.operators.blx_values`,
   :func:`~hapsmodel.solvers.operators.pm_values`), so every value is computed by the same
   numpy expressions.
3. **Check**. The plan rounds counts computed with the C library's ``pow``, numpy's own
   vectorized ``power`` may differ in the last bit; the counts whose real value lies within
   1e-9 of a rounding edge are recomputed with numpy and, in the (practically impossible)
   case that a rounded count differs, the generator is left untouched and the per-pair path
   runs instead. Otherwise the generator is advanced exactly
   as the per-pair draws would have left it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.solvers.matching import greedy_match_kernel
from hapsmodel.solvers.operators import (
    blx_values,
    pm_values,
    sbx_values,
    uniform_rows,
)
from hapsmodel.solvers.pool import pool_arrays, variation_per_pair
from hapsmodel.solvers.rngstream import (
    RawWords,
    choice_without_replacement,
    next_double,
)

__all__ = ["VariationPlan", "plan_variation", "variation"]

_EPS = 1e-14  # as operators._EPS
_PARENT, _OFFSPRING, _NEW = 0, 1, 2  # where a child's row comes from
_MAX_POPULATION_CHOICE = 10000  # numpy's small-population branch of choice(replace=False)
_COUNT_MARGIN = 1e-9  # a real count this close to a half-integer is rechecked with numpy


# --------------------------------------------------------------------------- scalar counts


@numba.njit(cache=True)
def _spread(beta: float, u: float, eta: float) -> float:
    expo = 1.0 / (eta + 1.0)
    alpha = 2.0 - beta ** (-(eta + 1.0))
    if u <= 1.0 / alpha:
        return (u * alpha) ** expo
    return (1.0 / (2.0 - u * alpha)) ** expo


@numba.njit(cache=True)
def _sbx_count(x1, x2, eta, lo, hi, r_do, u, r_swap):  # type: ignore[no-untyped-def]
    """Scalar SBX of two counts (probability 1 per variable), C ``pow``."""
    if not (r_do <= 1.0 and abs(x1 - x2) > _EPS):
        return x1, x2
    y1, y2 = min(x1, x2), max(x1, x2)
    diff = y2 - y1
    c1 = 0.5 * ((y1 + y2) - _spread(1.0 + 2.0 * max(y1 - lo, 0.0) / diff, u, eta) * diff)
    c2 = 0.5 * ((y1 + y2) + _spread(1.0 + 2.0 * max(hi - y2, 0.0) / diff, u, eta) * diff)
    c1, c2 = min(max(c1, lo), hi), min(max(c2, lo), hi)
    return (c2, c1) if r_swap <= 0.5 else (c1, c2)


@numba.njit(cache=True)
def _blx_count(x1, x2, alpha, lo, hi, r1, r2):  # type: ignore[no-untyped-def]
    y1, y2 = min(x1, x2), max(x1, x2)
    span = y2 - y1
    y1, y2 = y1 - alpha * span, y2 + alpha * span
    return min(max(y1 + (y2 - y1) * r1, lo), hi), min(max(y1 + (y2 - y1) * r2, lo), hi)


@numba.njit(cache=True)
def _pm_count(y, eta, lo, hi, u):  # type: ignore[no-untyped-def]
    span = hi - lo
    d1 = min(max((y - lo) / span, 0.0), 1.0)
    d2 = min(max((hi - y) / span, 0.0), 1.0)
    expo = 1.0 / (eta + 1.0)
    if u <= 0.5:
        delta = (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1) ** (eta + 1.0)) ** expo - 1.0
    else:
        up_u = max(u - 0.5, 0.0)
        delta = 1.0 - (2.0 * (1.0 - u) + 2.0 * up_u * (1.0 - d2) ** (eta + 1.0)) ** expo
    return min(max(y + delta * span, lo), hi)


@numba.njit(cache=True)
def _round_count(x: float, n_min: int, n_max: int) -> int:
    return int(min(max(np.floor(x + 0.5), n_min), n_max))


@numba.njit(cache=True)
def _margin(x: float) -> float:
    """How far ``x`` is from a rounding edge (a half-integer)."""
    return abs(x + 0.5 - np.floor(x + 1.0))


# --------------------------------------------------------------------------- plan kernel


@numba.njit(cache=True)
def _resize(rows, have, n, d, words, state, new_u, n_new, scratch):  # type: ignore[no-untyped-def]
    """Drop random rows (the others keep their order) or append new uniform rows."""
    if have > n:
        choice_without_replacement(words, state, have, n, scratch)
        keep = np.sort(scratch[:n])
        kept = rows[keep].copy()
        rows[:n] = kept
    else:
        for q in range(have, n):
            for v in range(d):
                new_u[n_new, v] = next_double(words, state)
            rows[q, 0], rows[q, 1], rows[q, 2] = _NEW, n_new, 0
            n_new += 1
    return n_new


@numba.njit(cache=True)
def _put(row, a, b, c, d, e, f):  # type: ignore[no-untyped-def]
    row[0], row[1], row[2], row[3], row[4], row[5] = a, b, c, d, e, f


@numba.njit(cache=True)
def _draw(words, state, out, first, count, d, layer):  # type: ignore[no-untyped-def]
    """``count`` rows of ``d`` uniforms into ``out[first:first + count, layer]``."""
    for q in range(count):
        for v in range(d):
            out[first + q, layer, v] = next_double(words, state)


@numba.njit(cache=True)
def _plan_kernel(X, counts, pairs, sbx, cross, mut, params, words, state, out):  # type: ignore[no-untyped-def]
    """Walk the pairs as the per-pair path does; fill the plan arrays ``out`` (see
    :class:`VariationPlan`) and return the number of used entries of each."""
    eta_c, eta_m, alpha = params[0], params[1], params[2]
    n_min, n_max = int(params[3]), int(params[4])
    lo, hi = float(n_min), float(n_max)
    rows_out, counts_out, ops, op_u, count_ops, count_u, new_u, pm_rows, pm_u = out
    d = X.shape[2]
    n_ops = n_counts = n_new = n_pm = 0
    match = np.empty(X.shape[1], np.int64)
    scratch = np.empty(X.shape[1], np.int64)
    child = np.zeros((2, 2 * X.shape[1], 3), np.int64)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        ni, nj = counts[i], counts[j]
        n = np.array([ni, nj])
        if cross[k]:
            if n_min != n_max:
                r0, r1 = next_double(words, state), next_double(words, state)
                r2 = next_double(words, state) if sbx[k] else 0.0
                if sbx[k]:
                    c0, c1 = _sbx_count(float(ni), float(nj), eta_c, lo, hi, r0, r1, r2)
                else:
                    c0, c1 = _blx_count(float(ni), float(nj), alpha, lo, hi, r0, r1)
                n[0], n[1] = _round_count(c0, n_min, n_max), _round_count(c1, n_min, n_max)
                _put(count_ops[n_counts], 0 if sbx[k] else 1, k, ni, nj, n[0], n[1])
                count_u[n_counts, 0], count_u[n_counts, 1], count_u[n_counts, 2] = r0, r1, r2
                count_u[n_counts, 3] = min(_margin(c0), _margin(c1))
                n_counts += 1
            else:
                n[0] = n[1] = n_min
            s, l = (i, j) if ni <= nj else (j, i)  # noqa: E741
            ns, nl = min(ni, nj), max(ni, nj)
            greedy_match_kernel(X[s, :ns], X[l, :nl], match)
            for layer in range(3 if sbx[k] else 2):
                _draw(words, state, op_u, n_ops, ns, d, layer)
            for c in range(2):
                for r in range(nl):
                    child[c, r, 0], child[c, r, 1], child[c, r, 2] = _PARENT, l, r
                for q in range(ns):
                    child[c, match[q], 0], child[c, match[q], 1] = _OFFSPRING, n_ops + q
                    child[c, match[q], 2] = c
            for q in range(ns):
                _put(ops[n_ops + q], k, 0 if sbx[k] else 1, s, q, l, match[q])
            n_ops += ns
            for c in range(2):
                n_new = _resize(child[c], nl, n[c], d, words, state, new_u, n_new, scratch)
        else:
            for c, p in ((0, i), (1, j)):
                for r in range(counts[p]):
                    child[c, r, 0], child[c, r, 1], child[c, r, 2] = _PARENT, p, r
        for c in range(2):
            ci = 2 * k + c
            have = n[c]
            if mut[ci, 0]:
                if n_min != n_max:
                    u = next_double(words, state)
                    real = _pm_count(float(have), eta_m, lo, hi, u)
                    n[c] = _round_count(real, n_min, n_max)
                    count_u[n_counts, 3] = _margin(real)
                    _put(count_ops[n_counts], 2, ci, have, 0, n[c], 0)
                    count_u[n_counts, 0] = u
                    n_counts += 1
                else:
                    n[c] = n_min
                n_new = _resize(child[c], have, n[c], d, words, state, new_u, n_new, scratch)
            for r in range(n[c]):
                if mut[ci, 1 + r]:
                    pm_rows[n_pm, 0], pm_rows[n_pm, 1] = ci, r
                    for v in range(d):
                        pm_u[n_pm, v] = next_double(words, state)
                    n_pm += 1
            rows_out[ci, : n[c]] = child[c, : n[c]]
            counts_out[ci] = n[c]
    return n_ops, n_counts, n_new, n_pm


# --------------------------------------------------------------------------- the plan


@dataclass
class VariationPlan:
    """Where every child row comes from, and the uniforms of each arithmetic step.

    Attributes
    ----------
    counts : ndarray of int64 (C,)
        The children's counts.
    rows : ndarray of int64 (C, n_max, 3)
        Per child row: (source kind, a, b) - a parent row ``X[a, b]``, offspring ``b`` (0 or
        1) of matched row ``a``, or new row ``a``.
    ops : ndarray of int64 (T, 6)
        Matched rows: pair, kind (0 SBX, 1 BLX), parent and row of ``s``, parent and row of
        ``l``; ``op_u[t]`` (3, d) their uniforms.
    count_ops : ndarray of int64 (Q, 6)
        Count steps: kind (0 SBX, 1 BLX, 2 mutation), pair or child, the count(s) in and out;
        ``count_u[q, :3]`` their uniforms, ``count_u[q, 3]`` how far their real values are
        from a rounding edge.
    new_u : ndarray (N, d)
        Uniforms of the new rows.
    pm_rows, pm_u : ndarray
        Mutated rows (child, row) and their uniforms.
    """

    counts: NDArray[np.int64]
    rows: NDArray[np.int64]
    ops: NDArray[np.int64]
    op_u: NDArray[np.float64]
    count_ops: NDArray[np.int64]
    count_u: NDArray[np.float64]
    new_u: NDArray[np.float64]
    pm_rows: NDArray[np.int64]
    pm_u: NDArray[np.float64]
    words: RawWords

    def counts_agree(
        self, eta_c: float, eta_m: float, alpha: float, n_min: int, n_max: int
    ) -> bool:
        """Whether numpy's arithmetic gives the rounded counts the plan used.

        The plan's real counts differ from numpy's by a few ulps at most (``pow`` in the last
        bit, propagated through a handful of operations on numbers below ``n_max``), so only
        the ones within ``_COUNT_MARGIN`` of a rounding edge are recomputed with numpy.
        """
        close = self.count_u[:, 3] < _COUNT_MARGIN
        q, u = self.count_ops[close], self.count_u[close]
        kind = q[:, 0]
        got = np.empty((len(q), 2), np.int64)
        for code, pick in ((0, kind == 0), (1, kind == 1)):
            if pick.any():
                x1, x2 = q[pick, 2].astype(float), q[pick, 3].astype(float)
                if code == 0:
                    c = sbx_values(x1, x2, eta_c, n_min, n_max, u[pick, 0], u[pick, 1],
                                   u[pick, 2], 1.0)  # fmt: skip
                else:
                    c = blx_values(x1, x2, alpha, n_min, n_max, u[pick, 0], u[pick, 1])
                got[pick] = np.column_stack([_rounded(v, n_min, n_max) for v in c])
        pick = kind == 2
        if pick.any():
            y = q[pick, 2].astype(float)
            real = pm_values(y, eta_m, np.full(y.shape, float(n_min)),
                             np.full(y.shape, float(n_max)), u[pick, 0])  # fmt: skip
            got[pick, 0], got[pick, 1] = _rounded(real, n_min, n_max), 0
        return bool(np.array_equal(got, q[:, 4:6]))

    def children(
        self, X: NDArray, eta_c: float, alpha: float, lower: NDArray, upper: NDArray
    ) -> NDArray[np.float64]:
        """The children's blocks before mutation (NaN-padded)."""
        t = self.ops
        o1 = np.empty((len(t), X.shape[2]))
        o2 = np.empty_like(o1)
        for code in (0, 1):
            pick = t[:, 1] == code
            if not pick.any():
                continue
            x1, x2, u = X[t[pick, 2], t[pick, 3]], X[t[pick, 4], t[pick, 5]], self.op_u[pick]
            if code == 0:
                c = sbx_values(x1, x2, eta_c, lower, upper, u[:, 0], u[:, 1], u[:, 2], 0.5)
            else:
                c = blx_values(x1, x2, alpha, lower, upper, u[:, 0], u[:, 1])
            o1[pick], o2[pick] = c
        Xc = np.full((len(self.counts), X.shape[1], X.shape[2]), np.nan)
        kind, a, b = self.rows[..., 0], self.rows[..., 1], self.rows[..., 2]
        active = np.arange(X.shape[1])[None, :] < self.counts[:, None]
        where = active & (kind == _PARENT)
        Xc[where] = X[a[where], b[where]]
        where = active & (kind == _OFFSPRING)
        Xc[where] = np.where((b[where] == 0)[:, None], o1[a[where]], o2[a[where]])
        where = active & (kind == _NEW)
        Xc[where] = uniform_rows(lower, upper, self.new_u)[a[where]]
        return Xc

    def mutated(self, Xc: NDArray, eta_m: float, lower: NDArray, upper: NDArray) -> NDArray:
        """``Xc`` with polynomial mutation applied to the triggered rows (a copy)."""
        out = Xc.copy()
        c, r = self.pm_rows[:, 0], self.pm_rows[:, 1]
        if len(c):
            out[c, r] = pm_values(out[c, r], eta_m, lower, upper, self.pm_u)
        return out


def _rounded(x: NDArray, n_min: int, n_max: int) -> NDArray[np.int64]:
    return np.clip(np.floor(x + 0.5), n_min, n_max).astype(np.int64)


def _word_budget(K: int, n_max: int, d: int) -> int:
    """Words one pass usually needs: per pair the count and block draws, two resizes and
    two mutations (rejection sampling can need more; the caller then retries)."""
    per_pair = 8 + 5 * n_max * d + 2 * (2 * n_max * d + 3 * n_max)
    return 64 + K * per_pair


def plan_variation(
    X: NDArray,
    counts: NDArray,
    pairs: NDArray,
    sbx: NDArray,
    cross: NDArray,
    mut: NDArray,
    params: tuple[float, float, float, int, int],
    rng: np.random.Generator,
) -> VariationPlan | None:
    """The plan of one variation (module notes); None when the generator cannot be emulated.

    ``params`` is ``(eta_c, eta_m, alpha, n_min, n_max)``. The generator is not moved; call
    ``plan.words.commit()`` once the plan is used.
    """
    K, n_max, d = len(pairs), X.shape[1], X.shape[2]
    if not RawWords.supports(rng) or n_max > _MAX_POPULATION_CHOICE:
        return None
    budget = _word_budget(K, n_max, d)
    while True:
        words = RawWords.take(rng, budget)
        out = (
            np.zeros((2 * K, n_max, 3), np.int64),
            np.zeros(2 * K, np.int64),
            np.zeros((K * n_max, 6), np.int64),
            np.zeros((K * n_max, 3, d)),
            np.zeros((3 * K, 6), np.int64),
            np.zeros((3 * K, 4)),
            np.zeros((4 * K * n_max, d)),
            np.zeros((2 * K * n_max, 2), np.int64),
            np.zeros((2 * K * n_max, d)),
        )
        used = _plan_kernel(
            X, counts, pairs, sbx, cross, mut, np.array(params, float), words.words,
            words.state, out,
        )  # fmt: skip
        if not words.overflowed:
            break
        budget *= 4
    n_ops, n_counts, n_new, n_pm = used
    rows, child_counts, ops, op_u, count_ops, count_u, new_u, pm_rows, pm_u = out
    return VariationPlan(
        child_counts, rows, ops[:n_ops], op_u[:n_ops], count_ops[:n_counts], count_u[:n_counts],
        new_u[:n_new], pm_rows[:n_pm], pm_u[:n_pm], words,
    )  # fmt: skip


def variation(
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
    """Offspring of a mating pool: crossover, mutation and repair, for the whole pool at once.

    Same arguments and results (bit for bit, generator state included) as
    :func:`hapsmodel.solvers.pool.variation_per_pair`, which documents the operators.
    """
    n_min, n_max = int(problem.n_min), int(problem.n_max)
    X, counts, pairs, kinds, cross, mut = pool_arrays(X, counts, pairs, kinds, cross, mut, n_max)
    lower = np.asarray(problem.block_lower, float)
    upper = np.asarray(problem.block_upper, float)
    params = (float(eta_c), float(eta_m), float(alpha), n_min, n_max)
    plan = plan_variation(X, counts, pairs, kinds == "sbx", cross, mut, params, rng)
    if plan is None or not plan.counts_agree(eta_c, eta_m, alpha, n_min, n_max):
        return variation_per_pair(
            X, counts, pairs, kinds, cross, mut, eta_c, eta_m, problem, rng, alpha=alpha
        )
    Xc = plan.mutated(plan.children(X, eta_c, alpha, lower, upper), eta_m, lower, upper)
    plan.words.commit()
    return problem.repair(Xc, plan.counts), plan.counts.copy()
