"""Variation operators for variable-length block individuals (see :mod:`hapsmodel.solvers.search`).

An individual is a count ``n`` and ``n`` blocks (rows) of ``d`` reals inside the box
``[lower, upper]``; the ANND matching (:func:`hapsmodel.solvers.matching.annd`) pairs the
blocks of two individuals for recombination.

Crossover (:func:`variable_sbx`, :func:`variable_blx`) works in four steps:

1. The two counts are recombined as reals in ``[n_min, n_max]`` by the same operator (SBX or
   BLX-alpha, always applied to the count) and rounded half-up, then clipped, giving the
   children's counts ``n1`` and ``n2``.
2. The blocks of the smaller parent ``s`` are matched to blocks of the larger parent ``l`` by
   the ANND matching; each matched pair ``(s[i], l[m[i]])`` is recombined per variable.
3. Both children start as a copy of ``l``'s blocks in ``l``'s order, with row ``m[i]``
   replaced by the first (child 1) or second (child 2) offspring of pair ``i``; the unmatched
   blocks of ``l`` are thus copied to both children.
4. A child with more blocks than its count drops randomly chosen blocks (uniform, without
   replacement, the others keep their order); a child with fewer appends new blocks drawn
   uniformly in the box.

With ``n_min = n_max = 1`` this is plain SBX / BLX-alpha on one real vector. Mutation is
Deb's bounded polynomial mutation of whole blocks (:func:`polynomial_mutation`) and of the
count (:func:`mutate_count`). :mod:`hapsmodel.solvers.pool` applies them to a mating pool
pair by pair (the definition), :mod:`hapsmodel.solvers.variation` to all pairs at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.matching import annd, as_blocks

__all__ = [
    "blx_values",
    "mutate_count",
    "pm_values",
    "polynomial_mutation",
    "sbx_values",
    "uniform_rows",
    "variable_blx",
    "variable_sbx",
]

_EPS = 1e-14  # parents closer than this in a variable are copied by SBX (Deb's EPS)
_SBX_VARIABLE_PROB = 0.5  # per-variable probability that a matched variable is recombined

Child = tuple[NDArray[np.float64], int]


# --------------------------------------------------------------------------- recombination


def _round_count(x: float, n_min: int, n_max: int) -> int:
    """A real count rounded half-up and clipped to ``[n_min, n_max]``."""
    return int(np.clip(np.floor(x + 0.5), n_min, n_max))


def _sbx(
    x1: NDArray,
    x2: NDArray,
    eta: float,
    lower: ArrayLike,
    upper: ArrayLike,
    rng: np.random.Generator,
    prob_var: float,
) -> tuple[NDArray, NDArray]:
    """Bounded SBX of two equal-shape arrays, drawing its uniforms (see :func:`sbx_values`)."""
    shape = np.shape(x1)
    r_do, u, r_swap = rng.random(shape), rng.random(shape), rng.random(shape)
    return sbx_values(x1, x2, eta, lower, upper, r_do, u, r_swap, prob_var)


def sbx_values(
    x1: ArrayLike,
    x2: ArrayLike,
    eta: float,
    lower: ArrayLike,
    upper: ArrayLike,
    r_do: NDArray,
    u: NDArray,
    r_swap: NDArray,
    prob_var: float,
) -> tuple[NDArray, NDArray]:
    """Bounded SBX (Deb & Agrawal; Deb's NSGA-II code) of two equal-shape real arrays.

    Each variable is recombined when its uniform ``r_do <= prob_var`` (and only when the
    parents differ by more than ``_EPS``), else copied; ``u`` sets the spread and the two
    offspring values of a recombined variable are swapped when ``r_swap <= 0.5``. Results are
    clipped to the bounds. Elementwise, so a whole population's pairs can be stacked.
    """
    x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
    lower = np.broadcast_to(np.asarray(lower, float), x1.shape)
    upper = np.broadcast_to(np.asarray(upper, float), x1.shape)
    do = (r_do <= prob_var) & (np.abs(x1 - x2) > _EPS)
    swap = r_swap <= 0.5
    y1, y2 = np.minimum(x1, x2), np.maximum(x1, x2)
    diff = np.where(do, y2 - y1, 1.0)
    expo = 1.0 / (eta + 1.0)

    def spread(beta: NDArray) -> NDArray:
        alpha = 2.0 - beta ** (-(eta + 1.0))
        low = (u * alpha) ** expo
        high = (1.0 / (2.0 - u * alpha)) ** expo
        return np.where(u <= 1.0 / alpha, low, high)

    beta1 = 1.0 + 2.0 * np.maximum(y1 - lower, 0.0) / diff
    beta2 = 1.0 + 2.0 * np.maximum(upper - y2, 0.0) / diff
    c1 = np.clip(0.5 * ((y1 + y2) - spread(beta1) * diff), lower, upper)
    c2 = np.clip(0.5 * ((y1 + y2) + spread(beta2) * diff), lower, upper)
    c1, c2 = np.where(swap, c2, c1), np.where(swap, c1, c2)
    return np.where(do, c1, x1), np.where(do, c2, x2)


def _blx(
    x1: NDArray,
    x2: NDArray,
    alpha: float,
    lower: ArrayLike,
    upper: ArrayLike,
    rng: np.random.Generator,
) -> tuple[NDArray, NDArray]:
    """BLX-alpha of two equal-shape arrays, drawing its uniforms (see :func:`blx_values`)."""
    shape = np.shape(x1)
    r1 = rng.random(shape)
    return blx_values(x1, x2, alpha, lower, upper, r1, rng.random(shape))


def blx_values(
    x1: ArrayLike,
    x2: ArrayLike,
    alpha: float,
    lower: ArrayLike,
    upper: ArrayLike,
    r1: NDArray,
    r2: NDArray,
) -> tuple[NDArray, NDArray]:
    """BLX-alpha: the uniforms ``r1``, ``r2`` placed in ``[min - alpha I, max + alpha I]``,
    clipped. Elementwise."""
    x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
    lo, hi = np.minimum(x1, x2), np.maximum(x1, x2)
    span = hi - lo
    lo, hi = lo - alpha * span, hi + alpha * span
    c1 = lo + (hi - lo) * r1
    c2 = lo + (hi - lo) * r2
    return np.clip(c1, lower, upper), np.clip(c2, lower, upper)


def uniform_rows(lower: NDArray, upper: NDArray, r: NDArray) -> NDArray:
    """New blocks from uniforms ``r (k, d)``: ``lower + (upper - lower) r``."""
    return lower + (upper - lower) * r


def _resize(
    blocks: NDArray, n: int, lower: NDArray, upper: NDArray, rng: np.random.Generator
) -> NDArray:
    """Drop random blocks (others keep their order) or append uniform ones to get ``n`` rows."""
    have = len(blocks)
    if have > n:
        keep = np.sort(rng.choice(have, size=n, replace=False))
        return blocks[keep]
    if have < n:
        new = uniform_rows(lower, upper, rng.random((n - have, len(lower))))
        return np.vstack([blocks, new])
    return blocks


def _padded(blocks: NDArray, n_max: int) -> NDArray:
    """Rows padded with NaN to ``(n_max, d)``."""
    out = np.full((n_max, blocks.shape[1]), np.nan)
    out[: len(blocks)] = blocks
    return out


def _recombine(
    a: ArrayLike,
    na: int,
    b: ArrayLike,
    nb: int,
    pair_op: Any,
    lower: ArrayLike,
    upper: ArrayLike,
    n_min: int,
    n_max: int,
    rng: np.random.Generator,
) -> tuple[Child, Child]:
    """The common crossover scheme (module notes); ``pair_op(x1, x2, lo, hi, prob_var)``."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    a = as_blocks(np.asarray(a, float)[: int(na)])
    b = as_blocks(np.asarray(b, float)[: int(nb)])
    if n_min == n_max:
        n1 = n2 = int(n_min)
    else:
        r1, r2 = pair_op(np.array([float(na)]), np.array([float(nb)]), n_min, n_max, 1.0)
        n1, n2 = _round_count(r1[0], n_min, n_max), _round_count(r2[0], n_min, n_max)
    _, m = annd(a, b)
    s, l = (a, b) if len(a) <= len(b) else (b, a)  # noqa: E741
    o1, o2 = pair_op(s, l[m], lower, upper, _SBX_VARIABLE_PROB)
    c1, c2 = l.copy(), l.copy()
    c1[m], c2[m] = o1, o2
    c1 = _resize(c1, n1, lower, upper, rng)
    c2 = _resize(c2, n2, lower, upper, rng)
    return (_padded(c1, n_max), n1), (_padded(c2, n_max), n2)


def variable_sbx(
    a: ArrayLike,
    na: int,
    b: ArrayLike,
    nb: int,
    eta_c: float,
    lower: ArrayLike,
    upper: ArrayLike,
    n_min: int,
    n_max: int,
    rng: np.random.Generator,
) -> tuple[Child, Child]:
    """Variable-length simulated binary crossover.

    Counts: bounded SBX on ``(na, nb)`` in ``[n_min, n_max]`` (always applied), rounded
    half-up. Blocks: matched pairs get Deb & Agrawal's bounded SBX with distribution index
    ``eta_c``; each variable is recombined with probability 0.5 (else copied) and its two
    offspring values are swapped with probability 0.5. See the module notes for the
    matching, copying and trimming/extension.

    Parameters
    ----------
    a, b : array_like (>= na, d), (>= nb, d)
        Parents' blocks (padded rows beyond the counts are ignored).
    na, nb : int
    eta_c : float
    lower, upper : array_like (d,)
    n_min, n_max : int
    rng : numpy.random.Generator

    Returns
    -------
    (c1, n1), (c2, n2)
        Children as ``(n_max, d)`` NaN-padded arrays and their counts.
    """

    def op(x1: NDArray, x2: NDArray, lo: Any, hi: Any, prob_var: float) -> Any:
        return _sbx(x1, x2, eta_c, lo, hi, rng, prob_var)

    return _recombine(a, na, b, nb, op, lower, upper, n_min, n_max, rng)


def variable_blx(
    a: ArrayLike,
    na: int,
    b: ArrayLike,
    nb: int,
    alpha: float = 0.5,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    n_min: int = 1,
    n_max: int = 1,
    rng: np.random.Generator | None = None,
) -> tuple[Child, Child]:
    """Variable-length BLX-alpha crossover.

    Counts and every variable of matched block pairs are drawn uniformly in ``[min - alpha I,
    max + alpha I]`` (``I = |x1 - x2|``) and clipped to the bounds; counts are then rounded
    half-up. Same scheme as :func:`variable_sbx` otherwise (module notes).

    Parameters
    ----------
    a, b : array_like (>= na, d), (>= nb, d)
    na, nb : int
    alpha : float
    lower, upper : array_like (d,)
        Required.
    n_min, n_max : int
    rng : numpy.random.Generator
        Required.

    Returns
    -------
    (c1, n1), (c2, n2)
        Children as ``(n_max, d)`` NaN-padded arrays and their counts.
    """
    if lower is None or upper is None or rng is None:
        raise InvalidInputError("variable_blx needs lower, upper and rng")

    def op(x1: NDArray, x2: NDArray, lo: Any, hi: Any, prob_var: float) -> Any:
        return _blx(x1, x2, alpha, lo, hi, rng)

    return _recombine(a, na, b, nb, op, lower, upper, n_min, n_max, rng)


# --------------------------------------------------------------------------- mutation


def _pm(
    y: NDArray, eta: float, lower: NDArray, upper: NDArray, rng: np.random.Generator
) -> NDArray:
    """Polynomial mutation of every entry of ``y``, drawing its uniforms (:func:`pm_values`)."""
    return pm_values(y, eta, lower, upper, rng.random(y.shape))


def pm_values(y: NDArray, eta: float, lower: NDArray, upper: NDArray, u: NDArray) -> NDArray:
    """Deb's bounded polynomial mutation of every entry of ``y`` with uniforms ``u`` (bounds
    broadcast). Elementwise."""
    span = upper - lower
    d1 = np.clip((y - lower) / span, 0.0, 1.0)
    d2 = np.clip((upper - y) / span, 0.0, 1.0)
    expo = 1.0 / (eta + 1.0)
    low = (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1) ** (eta + 1.0)) ** expo - 1.0
    up_u = np.maximum(u - 0.5, 0.0)
    high = 1.0 - (2.0 * (1.0 - u) + 2.0 * up_u * (1.0 - d2) ** (eta + 1.0)) ** expo
    delta = np.where(u <= 0.5, low, high)
    return np.clip(y + delta * span, lower, upper)


def polynomial_mutation(
    blocks: ArrayLike,
    mutate_rows: ArrayLike,
    eta_m: float,
    lower: ArrayLike,
    upper: ArrayLike,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """Bounded polynomial mutation (Deb) of every variable of the triggered rows.

    Parameters
    ----------
    blocks : array_like (n, d)
    mutate_rows : array_like of bool (n,)
    eta_m : float
    lower, upper : array_like (d,)
    rng : numpy.random.Generator

    Returns
    -------
    ndarray (n, d)
        A copy; untriggered rows are unchanged, mutated values stay in the bounds.
    """
    out = np.array(blocks, dtype=float)
    rows = np.asarray(mutate_rows, dtype=bool)
    if rows.any():
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        out[rows] = _pm(out[rows], eta_m, lower, upper, rng)
    return out


def mutate_count(
    blocks: ArrayLike,
    n: int,
    eta_m: float,
    n_min: int,
    n_max: int,
    lower: ArrayLike,
    upper: ArrayLike,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], int]:
    """Polynomial mutation of the count, then resizing of the blocks to match.

    The count is mutated as a real in ``[n_min, n_max]`` and rounded half-up; blocks are then
    dropped at random (the rest keep their order) or new ones drawn uniformly in the box are
    appended.

    Parameters
    ----------
    blocks : array_like (>= n, d)
        Only the first ``n`` rows are used.
    n : int
    eta_m : float
    n_min, n_max : int
    lower, upper : array_like (d,)
    rng : numpy.random.Generator

    Returns
    -------
    new_blocks : ndarray (new_n, d)
    new_n : int
    """
    rows = np.array(blocks, dtype=float)[: int(n)]
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if n_min == n_max:
        return _resize(rows, int(n_min), lower, upper, rng), int(n_min)
    real = _pm(np.array([float(n)]), eta_m, np.array([float(n_min)]), np.array([float(n_max)]), rng)
    new_n = _round_count(real[0], n_min, n_max)
    return _resize(rows, new_n, lower, upper, rng), new_n
