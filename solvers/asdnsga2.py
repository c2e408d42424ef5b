"""Modified ASDNSGA-II: NSGA-II with special crowding and heuristic crossover-type assignment.

The solver evolves a population of ``N`` variable-length individuals (a HAPS count and that
many chart blocks; see :mod:`hapsmodel.solvers.search`). One generation (:meth:`ASDNSGA2.step`)
does the following.

1. **Ranking and crowding.** The population is sorted into fronts by constrained
   non-dominated sorting (feasible before infeasible, smaller violation first). Inside each
   front two crowding measures are computed and normalized to ``[0, 1]``: the decision-space
   crowding ``d_dec`` (average nearest-neighbour distance between configurations, which is
   insensitive to the order of the HAPS) and the usual objective-space crowding distance
   ``d_obj``. They are merged into the special crowding distance (SCD): a member that is
   sparser than its front's average in either space gets the larger of the two values,
   every other member the smaller one.
2. **Mating selection.** ``N`` parents are drawn by an improved binary tournament: two
   distinct random individuals meet, the lower rank wins, at equal rank the larger SCD wins,
   and a coin flip settles what is still tied.
3. **Variation.** Consecutive parents form ``N / 2`` pairs. A pair is recombined with SBX
   only when its first parent lies in the first front *and* is well spread in both spaces
   (``d_dec > d_dec_th`` and ``d_obj > d_obj_th``): exploitation around good, isolated
   points. Every other pair uses BLX-alpha, which explores the box spanned by the parents.
   Whether a pair recombines at all, and which counts and blocks of the children mutate,
   come from the run's shared trigger sequences (:func:`~hapsmodel.solvers.first_population.
   crossover_triggers`, :func:`~hapsmodel.solvers.first_population.mutation_triggers`, both for
   generation ``g + 1`` when producing it from generation ``g``; mutation column 0 is the
   count, column ``1 + j`` block ``j``) so that every solver of a fair comparison sees the
   same ones. Children are repaired into the feasible
   region by :func:`~hapsmodel.solvers.operators.variation`.
4. **Environmental selection.** Parents and children (``2N``) are merged. Distinct
   individuals are preferred: duplicates (same count, objectives and blocks) are considered
   only when fewer than ``N`` distinct ones exist. Survivors are taken front by front; the
   front that does not fit is cut by SCD recomputed on that front alone, largest first, ties
   resolved by the lower index so that the cut is deterministic.

The generation loop is the genetic template of :mod:`hapsmodel.solvers.genetic`; the elite
(fewest HAPS meeting the PEB threshold) is chosen by the run loop from :meth:`ASDNSGA2.front`
after every generation.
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
    front_crowding,
)
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.sorting import fast_non_dominated_sort, fronts

__all__ = ["ASDNSGA2", "ASDNSGA2Options"]


@dataclass(frozen=True)
class ASDNSGA2Options(GeneticOptions):
    """ASDNSGA-II options: the genetic ones (Table II) plus the crossover-assignment thresholds.

    Attributes
    ----------
    d_dec_th, d_obj_th : float
        Normalized decision / objective crowding a first-front parent must exceed for SBX.
    """

    d_dec_th: float = 0.5
    d_obj_th: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("d_dec_th", "d_obj_th"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InvalidInputError(f"{name} must lie in [0, 1], got {getattr(self, name)}")


@register
class ASDNSGA2(GeneticSolver):
    """Modified ASDNSGA-II (see the module docs for one generation).

    Attributes
    ----------
    rank, d_dec, d_obj, scd : ndarray (N,)
        Front index, normalized decision and objective crowding and SCD (per front), besides
        the population arrays and ``timings`` of :class:`GeneticSolver`.
    """

    name: ClassVar[str] = "asdnsga2"
    Options: ClassVar[type[SolverOptions]] = ASDNSGA2Options
    STATE: ClassVar[tuple[str, ...]] = ("X", "counts", "F", "CV", "rank", "d_dec", "d_obj", "scd")

    def _update_state(self) -> None:
        """Ranks and per-front crowding of the current population."""
        self.rank = fast_non_dominated_sort(self.F, self.CV)
        self.d_dec, self.d_obj, self.scd = front_measures(self.X, self.counts, self.F, self.rank)

    def _mating_selection(self) -> NDArray[np.int64]:
        """``N`` parents by the improved binary tournament (rank, then SCD)."""
        return binary_tournament(self.rng, self.options.pop_size, self.rank, self.scd)

    def _crossover_kinds(self, pairs: NDArray[np.int64]) -> NDArray[np.str_]:
        """SBX for pairs of first-front parents sparse in both spaces (both parents, or the
        first with ``crossover_rule="first"``), BLX otherwise."""
        o = self.options
        spread = self.d_obj > o.d_obj_th
        return crossover_kinds(pairs, self.rank, self.d_dec, o.d_dec_th, spread, o.crossover_rule)

    def _survival_rule(self, X: NDArray, counts: NDArray, F: NDArray, CV: NDArray) -> SurvivalRule:
        """Fill by fronts, cut the last front by SCD (descending, ties by index)."""

        def rule(cand: NDArray[np.int64], n: int) -> NDArray[np.int64]:
            chosen: list[NDArray[np.int64]] = []
            left = n
            for members in fronts(fast_non_dominated_sort(F[cand], CV[cand])):
                members = cand[members]
                if len(members) > left:
                    scd = front_crowding(X, counts, F, members)[2]
                    members = members[np.lexsort((members, -scd))[:left]]
                chosen.append(members)
                left -= len(members)
                if left == 0:
                    break
            return np.concatenate(chosen) if chosen else np.zeros(0, np.int64)

        return rule
