"""The genetic template shared by the modified ASDNSGA-II and NSGA-III.

:class:`GeneticSolver` runs one generation per step: mating selection, crossover-type
assignment, variation with the run's shared triggers and repair, evaluation, and
environmental selection of ``pop_size`` survivors out of parents and children, distinct
individuals first (:func:`select_unique_first`). Subclasses supply the per-individual
selection measures, the mating selection, the crossover-type rule and the survival rule of
the last front. :class:`GeneticOptions` are the method's Table II values.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.base import Solver, SolverOptions, real_number
from hapsmodel.solvers.crowding import front_measures
from hapsmodel.solvers.first_population import (
    TriggeredOptions,
    crossover_triggers,
    initial_population,
    mutation_triggers,
    pairwise_memory_bytes,
)
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.solvers.sorting import unique_mask
from hapsmodel.solvers.variation import variation

__all__ = [
    "GeneticOptions",
    "GeneticSolver",
    "SurvivalRule",
    "binary_tournament",
    "crossover_kinds",
    "front_crowding",
    "select_unique_first",
]

CROSSOVER_RULES = ("both", "first")

SurvivalRule = Callable[[NDArray[np.int64], int], NDArray[np.int64]]
"""``rule(candidates, n) -> chosen``: ``n`` survivors out of the candidate indices."""


@dataclass(frozen=True)
class GeneticOptions(TriggeredOptions):
    """Options of the genetic solvers: the population ones (Table II), BLX-alpha and the
    crossover-type rule.

    Attributes
    ----------
    blx_alpha : float
        Extension factor of BLX-alpha.
    crossover_rule : str
        Which parents decide SBX: ``"both"`` (the method's: both parents of the pair in the
        first front and well spread) or ``"first"`` (the first parent alone, our earlier
        reading). With ``"both"`` the order of the parents in a pair does not matter.
    """

    blx_alpha: float = 0.5
    crossover_rule: str = "both"

    def __post_init__(self) -> None:
        super().__post_init__()
        if real_number("blx_alpha", self.blx_alpha) < 0.0:
            raise InvalidInputError(f"blx_alpha must be >= 0, got {self.blx_alpha}")
        if self.crossover_rule not in CROSSOVER_RULES:
            raise InvalidInputError(
                f"crossover_rule must be one of {', '.join(CROSSOVER_RULES)}, got "
                f"{self.crossover_rule!r}"
            )


def front_crowding(
    X: NDArray, counts: NDArray, F: NDArray, members: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Normalized decision crowding, normalized objective crowding and SCD of one front.

    Parameters
    ----------
    X, counts, F : ndarray
        The population.
    members : ndarray of int
        Indices of the front's members.

    Returns
    -------
    d_dec, d_obj, scd : ndarray (len(members),)
    """
    measures = front_measures(X, counts, F, np.zeros(0), members=members)
    return tuple(m[members] for m in measures)  # type: ignore[return-value]


def binary_tournament(
    rng: np.random.Generator, n: int, rank: NDArray, crowding: NDArray
) -> NDArray[np.int64]:
    """``n`` winners of binary tournaments between two distinct random individuals.

    The lower rank wins; at equal rank the larger crowding value wins; a fair coin decides
    what is still tied.
    """
    P = len(rank)
    a = rng.integers(0, P, n)
    b = (a + rng.integers(1, P, n)) % P
    coin = rng.random(n) < 0.5
    a_wins = (rank[a] < rank[b]) | (
        (rank[a] == rank[b]) & ((crowding[a] > crowding[b]) | ((crowding[a] == crowding[b]) & coin))
    )
    return np.where(a_wins, a, b).astype(np.int64)


def crossover_kinds(
    pairs: NDArray[np.int64],
    rank: NDArray,
    d_dec: NDArray,
    d_dec_th: float,
    spread_ok: NDArray[np.bool_],
    rule: str = "both",
) -> NDArray[np.str_]:
    """Crossover type per pair: ``"sbx"`` when the deciding parents are well spread in the
    first front (both with ``rule="both"``, the first with ``"first"``), else ``"blx"``.

    Parameters
    ----------
    pairs : ndarray of int (K, 2)
        The parents of each pair.
    rank, d_dec : ndarray (P,)
        Front index and normalized decision crowding of the population.
    d_dec_th : float
    spread_ok : ndarray of bool (P,)
        The solver's objective-space condition (ASDNSGA-II: ``d_obj > d_obj_th``).
    rule : str
        ``"both"`` or ``"first"`` (see :class:`GeneticOptions`).
    """
    qualifies = (rank == 0) & (d_dec > d_dec_th) & spread_ok
    sbx = qualifies[pairs[:, 0]]
    if rule == "both":
        sbx = sbx & qualifies[pairs[:, 1]]
    return np.where(sbx, "sbx", "blx")


def select_unique_first(
    F: NDArray, X: NDArray, counts: NDArray, n: int, rule: SurvivalRule
) -> NDArray[np.int64]:
    """``n`` survivors, distinct individuals first (duplicates only to fill up), sorted."""
    uniq = unique_mask(F, X, counts)
    pool = np.flatnonzero(uniq)
    if len(pool) >= n:
        return np.sort(rule(pool, n))
    rest = rule(np.flatnonzero(~uniq), n - len(pool))
    return np.sort(np.concatenate([pool, rest]))


class GeneticSolver(Solver):
    """Generation loop shared by the modified ASDNSGA-II and NSGA-III.

    Subclasses provide the per-individual state (:meth:`_update_state`), the mating
    selection, the crossover-type rule and the survival rule of the last front.

    Attributes
    ----------
    X, counts, F, CV : ndarray
        Current population, objectives and violations.
    timings : dict of str -> float
        Cumulative ``evaluation_s``, ``selection_s`` (sorting, crowding, tournament, niching)
        and ``variation_s`` (seconds).
    """

    Options: ClassVar[type[SolverOptions]] = GeneticOptions
    population_based: ClassVar[bool] = True
    accepts_warm_start: ClassVar[bool] = True
    STATE: ClassVar[tuple[str, ...]] = ("X", "counts", "F", "CV", "rank")
    INT_STATE: ClassVar[tuple[str, ...]] = ("counts", "rank")

    def __init__(self, problem: SearchProblem, options: SolverOptions) -> None:
        super().__init__(problem, options)
        self.timings.update(selection_s=0.0, variation_s=0.0)

    @property
    def total_steps(self) -> int:
        """The planned generations."""
        return int(self.options.generations)

    @classmethod
    def memory_estimate_bytes(cls, options: SolverOptions, problem: SearchProblem) -> int:
        """Pairwise work on parents and children together (2 ``pop_size``)."""
        return pairwise_memory_bytes(2 * options.pop_size, problem.n_obj)

    # ------------------------------------------------------------------ generation

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Evaluate the first population (the shared one of the seed when none is given)."""
        if X is None or counts is None:
            X, counts = initial_population(self.problem, self.options.pop_size, self.options.seed)
        self.X = np.array(X, float)
        self.counts = np.asarray(counts, np.int64).copy()
        self.F, self.CV = self.evaluate(self.X, self.counts)
        t0 = time.perf_counter()
        self._update_state()
        self.timings["selection_s"] += time.perf_counter() - t0

    def step(self) -> None:
        """One generation: mating, variation, evaluation, environmental selection."""
        t0 = time.perf_counter()
        parents = self._mating_selection()
        pairs = parents.reshape(-1, 2)
        kinds = self._crossover_kinds(pairs)
        t1 = time.perf_counter()
        Xc, cc = self._vary(pairs, kinds)
        t2 = time.perf_counter()
        Fc, CVc = self.evaluate(Xc, cc)
        t3 = time.perf_counter()
        self._survive(
            np.concatenate([self.X, Xc]),
            np.concatenate([self.counts, cc]),
            np.concatenate([self.F, Fc]),
            np.concatenate([self.CV, CVc]),
        )
        t4 = time.perf_counter()
        self.timings["selection_s"] += (t1 - t0) + (t4 - t3)
        self.timings["variation_s"] += t2 - t1
        self.generation += 1

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The current unique first front (X, counts, F, CV), copies."""
        idx = np.flatnonzero(self.rank == 0)
        idx = idx[unique_mask(self.F[idx], self.X[idx], self.counts[idx])]
        return self.X[idx].copy(), self.counts[idx].copy(), self.F[idx].copy(), self.CV[idx].copy()

    def population(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The current population (X, counts, F, CV), copies."""
        return self.X.copy(), self.counts.copy(), self.F.copy(), self.CV.copy()

    # ------------------------------------------------------------------ pieces

    def _update_state(self) -> None:
        """Ranks and per-individual selection measures of the current population."""
        raise NotImplementedError

    def _mating_selection(self) -> NDArray[np.int64]:
        """``N`` parent indices."""
        raise NotImplementedError

    def _crossover_kinds(self, pairs: NDArray[np.int64]) -> NDArray[np.str_]:
        """``"sbx"`` or ``"blx"`` per pair (K, 2) of parent indices."""
        raise NotImplementedError

    def _survival_rule(self, X: NDArray, counts: NDArray, F: NDArray, CV: NDArray) -> SurvivalRule:
        """How ``n`` survivors are chosen among candidate indices of the merged population."""
        raise NotImplementedError

    def _vary(self, pairs: NDArray[np.int64], kinds: NDArray) -> tuple[NDArray, NDArray]:
        """Children of the pairs with the run's shared crossover and mutation triggers."""
        o = self.options
        gen = self.generation + 1
        cross = crossover_triggers(o.seed, gen, len(pairs), o.p_c)
        p = self.problem
        fixed = p.n_min == p.n_max
        mut = mutation_triggers(o.seed, gen, 2 * len(pairs), p.n_max + 1, o.p_m, o.mutation_rule,
                                fixed_count=fixed)  # fmt: skip
        Xc, cc = variation(
            self.X,
            self.counts,
            pairs,
            kinds,
            cross,
            mut,
            o.eta_c,
            o.eta_m,
            self.problem,
            self.rng,
            alpha=o.blx_alpha,
        )
        return np.asarray(Xc, float), np.asarray(cc, np.int64)

    def _survive(self, X: NDArray, counts: NDArray, F: NDArray, CV: NDArray) -> None:
        """Environmental selection of ``N`` out of parents and children."""
        keep = select_unique_first(
            F, X, counts, self.options.pop_size, self._survival_rule(X, counts, F, CV)
        )
        self.X, self.counts, self.F, self.CV = X[keep], counts[keep], F[keep], CV[keep]
        self._update_state()
