"""NSGA-III (Deb & Jain 2014) with the modifications of the HAPS framework.

The reference-point machinery is the original one:

* **Reference directions** are Das-Dennis points on the unit simplex (:func:`das_dennis`):
  every vector of ``M`` multiples of ``1 / p`` summing to one, ``C(p + M - 1, M - 1)`` of
  them for ``p`` partitions.
* **Normalization** (:func:`normalize`) translates the objectives by the ideal point (the
  component-wise minimum of the candidates), finds one extreme point per axis by minimizing
  the achievement scalarizing function with weight 1 on that axis and ``1e-6`` elsewhere,
  and takes the intercepts of the hyperplane through the extreme points. When that
  hyperplane is degenerate (singular system) or an intercept is not positive, the worst
  point (component-wise maximum) of the first front is used as the intercepts instead.
* **Association** (:func:`associate`) attaches every candidate to the reference line with
  the smallest perpendicular distance of its normalized objectives.
* **Niching** (:func:`niching`) fills the last front that fits only partly: the reference
  point with the fewest already-selected members (niche count; random among ties) that
  still has a candidate in the last front gets one more member, the closest candidate when
  its niche count is 0 and a random one otherwise; points without candidates are dropped.

Modifications, shared with the modified ASDNSGA-II (:mod:`hapsmodel.solvers.asdnsga2`):

* Mating uses a binary tournament: lower rank wins, at equal rank the larger normalized
  decision crowding (ANND-based, per front) wins, then a coin flip.
* Heuristic crossover-type assignment: objective crowding is replaced by the perpendicular
  distance ``rho`` of an individual to its nearest reference line (small = well aligned
  with a direction of the simplex). A pair uses SBX only when both its parents are in
  the first front, have ``d_dec > d_dec_th`` and ``rho <= rho_th`` (``crossover_rule=
  "first"``: the first parent alone); else BLX-alpha. The
  threshold adapts each generation (:func:`adaptive_threshold`): sort the *distinct*
  perpendicular distances of the current population ascending and take the
  ``floor(N / 2)``-th one (1-based; the largest one when fewer distinct values exist), so
  about the better-aligned half of the population qualifies whatever the scale of the
  normalized objectives. Distances are computed after normalizing the current population.
* The run's shared crossover/mutation triggers, the repairing variation operators and the
  distinct-first environmental selection (duplicates only fill up) are those of the
  modified ASDNSGA-II.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.base import SolverOptions
from hapsmodel.solvers.crowding import front_measures
from hapsmodel.solvers.genetic import (
    GeneticOptions,
    GeneticSolver,
    SurvivalRule,
    binary_tournament,
    crossover_kinds,
)
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.solvers.shared import default_partitions
from hapsmodel.solvers.sorting import fast_non_dominated_sort

__all__ = [
    "NSGA3",
    "NSGA3Options",
    "adaptive_threshold",
    "associate",
    "das_dennis",
    "niching",
    "normalize",
]

_ASF_EPS = 1e-6  # off-axis weight of the achievement scalarizing function
_TINY = 1e-12  # smallest admissible intercept (after translation by the ideal point)


@dataclass(frozen=True)
class NSGA3Options(GeneticOptions):
    """NSGA-III options: the genetic ones (Table II), crossover assignment, reference points.

    Attributes
    ----------
    d_dec_th : float
        Normalized decision crowding a first-front parent must exceed for SBX.
    n_partitions : int, optional
        Das-Dennis partitions; default ``shared.default_partitions`` of the population size.
    """

    d_dec_th: float = 0.5
    n_partitions: int | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.d_dec_th <= 1.0:
            raise InvalidInputError(f"d_dec_th must lie in [0, 1], got {self.d_dec_th}")
        if self.n_partitions is not None and int(self.n_partitions) < 1:
            raise InvalidInputError(f"n_partitions must be >= 1, got {self.n_partitions}")


# --------------------------------------------------------------------------- reference points


def das_dennis(n_partitions: int, n_obj: int) -> NDArray[np.float64]:
    """Das-Dennis reference directions: all ``(k_1, ..., k_M) / p`` with ``sum k = p``.

    Parameters
    ----------
    n_partitions : int
        ``p >= 1``.
    n_obj : int
        ``M >= 1``.

    Returns
    -------
    ndarray (C(p + M - 1, M - 1), M)
        Rows sum to one; lexicographic order of ``k``.
    """
    p, m = int(n_partitions), int(n_obj)
    if p < 1 or m < 1:
        raise InvalidInputError(f"need n_partitions >= 1 and n_obj >= 1, got {p}, {m}")
    rows: list[list[int]] = []

    def fill(prefix: list[int], left: int) -> None:
        if len(prefix) == m - 1:
            rows.append([*prefix, left])
            return
        for k in range(left + 1):
            fill([*prefix, k], left - k)

    fill([], p)
    return np.array(rows, float) / p


def normalize(F: NDArray, first: NDArray[np.int64]) -> tuple[NDArray, NDArray, NDArray]:
    """Deb & Jain normalization of candidate objectives.

    Parameters
    ----------
    F : ndarray (P, M)
        Objectives of the candidates (the fronts up to the last one considered).
    first : ndarray of int
        Indices of the first front among them (for the fallback intercepts).

    Returns
    -------
    Fn : ndarray (P, M)
        ``(F - ideal) / intercepts``.
    ideal, intercepts : ndarray (M,)
        Intercepts are measured from the ideal point (positive).
    """
    ideal = F.min(axis=0)
    Ft = F - ideal
    M = F.shape[1]
    weights = np.full((M, M), _ASF_EPS)
    np.fill_diagonal(weights, 1.0)
    asf = np.max(Ft[None, :, :] / weights[:, None, :], axis=2)  # (M, P)
    extremes = Ft[np.argmin(asf, axis=1)]
    intercepts = _intercepts(extremes)
    if intercepts is None:
        intercepts = Ft[first].max(axis=0)
    intercepts = np.where(intercepts > _TINY, intercepts, np.maximum(Ft.max(axis=0), _TINY))
    return Ft / intercepts, ideal, intercepts


def _intercepts(extremes: NDArray) -> NDArray | None:
    """Axis intercepts of the hyperplane through the extreme points, None when degenerate."""
    try:
        b = np.linalg.solve(extremes, np.ones(len(extremes)))
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(b)) or np.any(b <= 0.0):
        return None
    a = 1.0 / b
    return a if np.all(np.isfinite(a)) and np.all(a > _TINY) else None


def associate(Fn: NDArray, directions: NDArray) -> tuple[NDArray[np.int64], NDArray]:
    """Nearest reference line and perpendicular distance of each normalized point.

    Returns
    -------
    ref : ndarray of int (P,)
        Index of the closest reference direction (lowest index on ties).
    dist : ndarray (P,)
    """
    U = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    t = Fn @ U.T  # (P, K) scalar projections
    sq = np.sum(Fn**2, axis=1, keepdims=True) - t**2
    D = np.sqrt(np.maximum(sq, 0.0))
    ref = np.argmin(D, axis=1)
    return ref.astype(np.int64), D[np.arange(len(Fn)), ref]


def niching(
    n_select: int,
    niche_count: NDArray,
    ref: NDArray[np.int64],
    dist: NDArray,
    rng: np.random.Generator,
) -> NDArray[np.int64]:
    """Positions (into the last front) of ``n_select`` members chosen by niching.

    Parameters
    ----------
    n_select : int
    niche_count : ndarray of int (K,)
        Members already selected per reference point (from the better fronts).
    ref, dist : ndarray (L,)
        Association and perpendicular distance of the last front's members.
    rng : numpy.random.Generator
        For ties between reference points and for the pick in a non-empty niche.
    """
    count = np.asarray(niche_count, np.int64).copy()
    free = np.ones(len(ref), bool)
    open_refs = np.zeros(len(count), bool)
    open_refs[np.unique(ref)] = True
    chosen: list[int] = []
    while len(chosen) < n_select:
        cand = np.flatnonzero(open_refs)
        least = cand[count[cand] == count[cand].min()]
        j = int(least[rng.integers(len(least))]) if len(least) > 1 else int(least[0])
        members = np.flatnonzero(free & (ref == j))
        if count[j] == 0:
            pick = int(members[np.argmin(dist[members])])
        else:
            pick = int(members[rng.integers(len(members))])
        chosen.append(pick)
        free[pick] = False
        count[j] += 1
        if len(members) == 1:
            open_refs[j] = False
    return np.array(chosen, np.int64)


def adaptive_threshold(dist: NDArray, pop_size: int) -> float:
    """The ``floor(pop_size / 2)``-th smallest distinct perpendicular distance (1-based).

    When fewer distinct values exist the largest one is returned; at least the first
    distinct value is always used.
    """
    values = np.unique(np.asarray(dist, float))
    if values.size == 0:
        return np.inf
    k = min(max(int(pop_size) // 2, 1), values.size)
    return float(values[k - 1])


# --------------------------------------------------------------------------- solver


@register
class NSGA3(GeneticSolver):
    """NSGA-III with tournament mating and heuristic crossover assignment (module docs).

    Attributes
    ----------
    directions : ndarray (K, M)
        Das-Dennis reference directions.
    rank, d_dec, rho : ndarray (N,)
        Front index, normalized decision crowding (per front) and perpendicular distance to
        the nearest reference line, besides the arrays and ``timings`` of
        :class:`~hapsmodel.solvers.genetic.GeneticSolver`.
    """

    name: ClassVar[str] = "nsga3"
    Options: ClassVar[type[SolverOptions]] = NSGA3Options
    STATE: ClassVar[tuple[str, ...]] = ("X", "counts", "F", "CV", "rank", "d_dec", "rho")

    def __init__(self, problem: SearchProblem, options: SolverOptions) -> None:
        super().__init__(problem, options)
        p = self.options.n_partitions
        p = default_partitions(problem.n_obj, self.options.pop_size) if p is None else p
        self.directions = das_dennis(p, problem.n_obj)

    def _update_state(self) -> None:
        """Ranks, per-front decision crowding and reference-line distances."""
        self.rank = fast_non_dominated_sort(self.F, self.CV)
        self.d_dec = front_measures(self.X, self.counts, self.F, self.rank)[0]
        Fn = normalize(self.F, np.flatnonzero(self.rank == 0))[0]
        self.rho = associate(Fn, self.directions)[1]

    def _mating_selection(self) -> NDArray[np.int64]:
        """``N`` parents by binary tournament (rank, then decision crowding)."""
        return binary_tournament(self.rng, self.options.pop_size, self.rank, self.d_dec)

    def _crossover_kinds(self, pairs: NDArray[np.int64]) -> NDArray[np.str_]:
        """SBX for pairs of first-front, decision-sparse, well-aligned parents (both, or the
        first with ``crossover_rule="first"``); BLX otherwise."""
        o = self.options
        aligned = self.rho <= adaptive_threshold(self.rho, len(self.rho))
        return crossover_kinds(pairs, self.rank, self.d_dec, o.d_dec_th, aligned, o.crossover_rule)

    def _survival_rule(self, X: NDArray, counts: NDArray, F: NDArray, CV: NDArray) -> SurvivalRule:
        """Fill by fronts; fill the last front by reference-point niching."""

        def rule(cand: NDArray[np.int64], n: int) -> NDArray[np.int64]:
            if n <= 0:
                return np.zeros(0, np.int64)
            ranks = fast_non_dominated_sort(F[cand], CV[cand])
            order = np.argsort(ranks, kind="stable")
            cut = int(ranks[order[n - 1]])
            if n == len(cand) or ranks[order[n]] > cut:
                return cand[order[:n]]
            pool = np.flatnonzero(ranks <= cut)  # S_t, positions into cand
            Fn = normalize(F[cand[pool]], np.flatnonzero(ranks[pool] == 0))[0]
            ref, dist = associate(Fn, self.directions)
            last = ranks[pool] == cut
            niche = np.bincount(ref[~last], minlength=len(self.directions))
            picks = niching(n - int((~last).sum()), niche, ref[last], dist[last], self.rng)
            return np.concatenate([cand[pool[~last]], cand[pool[last][picks]]])

        return rule
