"""MOPSO: multi-objective particle swarm optimization over variable-length block individuals.

The swarm is the population: every particle has a position (a count ``n`` and ``n`` blocks,
NaN-padded as in :mod:`hapsmodel.solvers.search`), a velocity of the same shape (one row per
active block, NaN padding, zero at the start) and a personal best (blocks, count, objectives,
violation). An external archive holds the best configurations found so far and supplies the
leaders. One generation (:meth:`MOPSO.step`) does the following.

1. **Leaders.** Every particle has a leader among the archive members holding the *same*
   count. A particle keeps its leader from one generation to the next as long as that
   member is still in the archive and still has the particle's count (the archive update
   re-indexes the kept leaders; a count mutation or the member's removal releases it).
   A particle without a valid leader draws one: a binary tournament between two distinct
   random same-count candidates (the solver's RNG), the larger crowding distance (computed
   once over the whole archive) winning and a coin settling ties; a single candidate is the
   leader outright. When the archive has no member with the particle's count the particle
   has no leader and its social term is skipped (simpler and more faithful to the per-count
   strata than borrowing a leader of another count, whose blocks could not all be paired).
   Keeping the leader gives each particle a steady social attractor: re-drawing it every
   generation made the attractor jump along the front, and with the Table II coefficients
   (``w = 0.5``, ``c1 + c2 = 3.5``, near the edge of the second-order stability region of
   PSO, ``c1 + c2 < 24 (1 - w^2) / (7 - 5 w) = 4``) that kept interior distance variables
   oscillating around their optimum (two-objective DTLZ2 reached 0.93 of NSGA-II's
   hypervolume with per-generation draws, 0.99 with kept leaders). For the two-objective
   HAPS problem every count has at most one archive member, so the rule changes nothing
   there but when the draw happens.
2. **Flight.** Blocks are paired by the ANND matching
   (:func:`~hapsmodel.solvers.operators.annd`, the particle playing ``a``): block ``j`` of
   the particle is pulled toward its counterpart ``m[j]`` in the personal best and,
   independently, toward its counterpart in the leader, so each HAPS follows "its" HAPS
   whatever order the blocks are listed in. Per variable, with ``r1, r2 ~ U(0, 1)``::

       v <- w v + c1 r1 (pbest[m1[j]] - x[j]) + c2 r2 (leader[m2[j]] - x[j])

   The cognitive term is used only when the personal best holds the particle's count (it
   can differ after a count mutation; the personal best is then kept but does not attract)
   and the social term only when the particle has a leader. Each velocity component is
   clamped to ``v_max_fraction`` times the box width of its variable, then ``x <- x + v``.
3. **Mutation.** The run's shared triggers
   (:func:`~hapsmodel.solvers.first_population.mutation_triggers` for generation ``g + 1``
   after ``g`` completed ones, ``n_max + 1`` columns: column 0 the count, column ``1 + j``
   block ``j``; as the genetic solvers, but one trigger per particle instead of per pair), in
   the order of :func:`~hapsmodel.solvers.operators.variation`: a triggered count is mutated by
   :func:`~hapsmodel.solvers.operators.mutate_count` (dropped blocks take their velocity rows
   with them, the surviving blocks keep theirs, appended blocks start at rest), then every
   triggered block ``j < n`` gets bounded polynomial mutation. Mutation moves positions, not
   velocities.
4. **Repair and bounds.** ``problem.repair`` projects the swarm back into the feasible region
   (box clip for plain problems; chart clip, and IPOPT projection with user geometric
   constraints, for HAPS). For the blocks that came straight from the flight (neither
   mutated nor new) the repair's correction ``x_repaired - x`` is added to the velocity, so
   the velocity is the step the block actually made, ``v = x_new - x_old``: a block that
   flew into a wall keeps only the part of its step the wall allowed. Mutated and new blocks
   keep the velocity they have (their moves are not flights). Zeroing or reversing the
   clipped components instead was measured worse on ZDT1-3 (reversal much worse).
5. **Evaluation and bests.** The swarm is evaluated. A new position replaces the personal best
   when it dominates it (constrained domination of :mod:`hapsmodel.solvers.sorting`), is
   discarded when the personal best dominates it, and otherwise replaces it on a fair coin.
6. **Stratified archive update** (:func:`~hapsmodel.solvers.swarm.update_archive`), as the
   method publishes it. Archive and swarm are merged, duplicates removed
   (:func:`~hapsmodel.solvers.sorting.unique_mask`, the archive copy kept), and the merged set
   is sorted into fronts under constrained domination. For every count present, the members of
   that count in the *first front that has any* are kept - so a count whose best member is
   dominated (by a smaller count with a lower PEB, or only infeasible) keeps its leader.
   Inside each count stratum, members whose other objectives coincide keep only the one with
   the smallest first objective (the first one on ties). For the two-objective HAPS problem
   (PEB, count) the second objective *is* the count, so this leaves exactly one member per
   count present: the one with the smallest PEB (among the feasible ones when any exist). For
   fixed-length benchmarks (a single count) it leaves the first front (identical objective
   vectors merged). When more than ``archive_size`` members remain, the most crowded member
   (smallest crowding distance, first on ties) is removed and crowding is recomputed,
   repeatedly, until ``archive_size`` remain.

:meth:`MOPSO.front` returns the archive's first front (its non-dominated members, feasible
ones first): the archive itself may hold dominated members, one per count, as leaders.
Timings of the three phases accumulate in ``MOPSO.timings`` (``evaluation_s``,
``selection_s``: leaders, personal bests and archive, ``variation_s``: flight, mutation and
repair). :meth:`~hapsmodel.solvers.base.Solver.get_state` holds every array of
``MOPSO.STATE``, the RNG state, the counters and timings, so a resumed run continues
bit-identically.

Performance. With 100 particles and 10,000 evaluations the median hypervolume (reference
point (1.1, 1.1), 5 seeds) relative to pymoo's NSGA-II is 1.03 on ZDT1, 1.09 on ZDT2,
1.02 on ZDT3 and 0.99 on two-objective DTLZ2 (``tests/test_mopso.py`` requires 0.97).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.first_population import (
    TriggeredOptions,
    initial_population,
    mutation_triggers,
    pairwise_memory_bytes,
)
from hapsmodel.solvers.operators import mutate_count, polynomial_mutation
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.solvers.sorting import crowding_distance, fast_non_dominated_sort
from hapsmodel.solvers.swarm import (
    carry_velocity,
    matched_targets,
    select_leaders,
    update_archive,
    update_personal_best,
)
from hapsmodel.solvers.variation import plan_variation

__all__ = ["MOPSO", "MOPSOOptions"]


@dataclass(frozen=True)
class MOPSOOptions(TriggeredOptions):
    """MOPSO options: the population ones (Table II) plus the swarm coefficients.

    Attributes
    ----------
    w : float
        Inertia weight.
    c1, c2 : float
        Cognitive (personal best) and social (leader) acceleration coefficients.
    archive_size : int or None
        Capacity of the external archive (default ``pop_size``).
    v_max_fraction : float
        Velocity clamp per variable, as a fraction of the variable's box width.
    """

    w: float = 0.5
    c1: float = 1.5
    c2: float = 2.0
    archive_size: int | None = None
    v_max_fraction: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("w", "c1", "c2"):
            if not getattr(self, name) >= 0.0:
                raise InvalidInputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.v_max_fraction > 0.0:
            raise InvalidInputError(f"v_max_fraction must be > 0, got {self.v_max_fraction}")
        if self.archive_size is not None and int(self.archive_size) < 1:
            raise InvalidInputError(
                f"archive_size must be >= 1 (or None for pop_size), got {self.archive_size}"
            )

    @property
    def capacity(self) -> int:
        """The archive capacity (``archive_size`` or ``pop_size``)."""
        return int(self.pop_size if self.archive_size is None else self.archive_size)


@register
class MOPSO(Solver):
    """Multi-objective particle swarm with a stratified archive (see the module notes).

    Attributes
    ----------
    X, counts, V : ndarray
        Positions (P, n_max, d), counts (P,) and velocities (P, n_max, d) of the particles.
    F, CV : ndarray
        Objectives and violations of the current positions.
    pbest_X, pbest_counts, pbest_F, pbest_CV : ndarray
        Personal bests.
    archive_X, archive_counts, archive_F, archive_CV, archive_crowding : ndarray
        The external archive and its crowding distances.
    leaders : ndarray of int64
        Each particle's leader (archive index, ``-1`` for none), kept across generations.
    timings : dict of str -> float
        Cumulative ``evaluation_s``, ``selection_s`` and ``variation_s`` (seconds).
    """

    name: ClassVar[str] = "mopso"
    Options: ClassVar[type[SolverOptions]] = MOPSOOptions
    population_based: ClassVar[bool] = True
    accepts_warm_start: ClassVar[bool] = True
    STATE: ClassVar[tuple[str, ...]] = (
        "X",
        "counts",
        "V",
        "F",
        "CV",
        "pbest_X",
        "pbest_counts",
        "pbest_F",
        "pbest_CV",
        "archive_X",
        "archive_counts",
        "archive_F",
        "archive_CV",
        "archive_crowding",
        "leaders",
    )
    INT_STATE: ClassVar[tuple[str, ...]] = ("counts", "pbest_counts", "archive_counts", "leaders")

    def __init__(self, problem: SearchProblem, options: SolverOptions) -> None:
        super().__init__(problem, options)
        self.timings.update(selection_s=0.0, variation_s=0.0)
        lower = np.asarray(problem.block_lower, float)
        upper = np.asarray(problem.block_upper, float)
        self._bounds = (lower, upper)
        self._v_max = self.options.v_max_fraction * (upper - lower)

    @property
    def total_steps(self) -> int:
        """The planned generations."""
        return int(self.options.generations)

    @classmethod
    def memory_estimate_bytes(cls, options: SolverOptions, problem: SearchProblem) -> int:
        """Pairwise work on the archive and the swarm together."""
        n = options.pop_size + options.capacity  # type: ignore[attr-defined]
        return pairwise_memory_bytes(n, problem.n_obj)

    # ------------------------------------------------------------------ generation

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Evaluate the first swarm (the shared one of the seed when none is given)."""
        if X is None or counts is None:
            X, counts = initial_population(self.problem, self.options.pop_size, self.options.seed)
        self.X = np.array(X, float)
        self.counts = np.asarray(counts, np.int64).copy()
        self.V = np.where(self._active(self.counts)[..., None], 0.0, np.nan)
        self.F, self.CV = self.evaluate(self.X, self.counts)
        self.pbest_X, self.pbest_counts = self.X.copy(), self.counts.copy()
        self.pbest_F, self.pbest_CV = self.F.copy(), self.CV.copy()
        empty = np.zeros(0)
        self.archive_X = np.zeros((0, *self.X.shape[1:]))
        self.archive_counts = np.zeros(0, np.int64)
        self.archive_F = np.zeros((0, self.F.shape[1]))
        self.archive_CV = empty
        self.leaders = np.full(len(self.counts), -1, dtype=np.int64)
        t0 = time.perf_counter()
        self._update_archive()
        self.timings["selection_s"] += time.perf_counter() - t0

    def step(self) -> None:
        """One generation: leaders, flight, mutation, repair, evaluation, bests, archive."""
        t0 = time.perf_counter()
        self.leaders = select_leaders(
            self.counts, self.archive_counts, self.archive_crowding, self.rng, self.leaders
        )
        t1 = time.perf_counter()
        self._fly(self.leaders)
        self._repair(self._mutate())
        t2 = time.perf_counter()
        self.F, self.CV = self.evaluate(self.X, self.counts)
        t3 = time.perf_counter()
        self._update_personal_bests()
        self._update_archive()
        t4 = time.perf_counter()
        self.timings["selection_s"] += (t1 - t0) + (t4 - t3)
        self.timings["variation_s"] += t2 - t1
        self.generation += 1

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The archive's first front (constrained domination): X, counts, F, CV, copies."""
        first = fast_non_dominated_sort(self.archive_F, self.archive_CV) == 0
        return (
            self.archive_X[first].copy(),
            self.archive_counts[first].copy(),
            self.archive_F[first].copy(),
            self.archive_CV[first].copy(),
        )

    def population(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The swarm's current positions (X, counts, F, CV), copies."""
        return self.X.copy(), self.counts.copy(), self.F.copy(), self.CV.copy()

    # ------------------------------------------------------------------ pieces

    def _active(self, counts: NDArray) -> NDArray[np.bool_]:
        """Active-block mask (P, n_max)."""
        return np.arange(self.problem.n_max)[None, :] < counts[:, None]

    def _fly(self, leaders: NDArray[np.int64]) -> None:
        """Velocity update with ANND-matched attractors, clamp and move (module step 2)."""
        o = self.options
        use_pb = self.pbest_counts == self.counts
        use_ld = leaders >= 0
        safe = np.where(use_ld, leaders, 0)
        ld_X = self.archive_X[safe] if len(self.archive_X) else np.full(self.X.shape, np.nan)
        ld_counts = np.where(use_ld, self.archive_counts[safe], -1)
        pb = matched_targets(self.X, self.counts, self.pbest_X, self.pbest_counts, use_pb)
        ld = matched_targets(self.X, self.counts, ld_X, ld_counts, use_ld)
        r1 = self.rng.random(self.X.shape)
        r2 = self.rng.random(self.X.shape)
        cognitive = np.where(use_pb[:, None, None], o.c1 * r1 * (pb - self.X), 0.0)
        social = np.where(use_ld[:, None, None], o.c2 * r2 * (ld - self.X), 0.0)
        V = np.clip(o.w * self.V + cognitive + social, -self._v_max, self._v_max)
        self.V = np.where(self._active(self.counts)[..., None], V, np.nan)
        self.X = self.X + self.V

    def _mutate(self) -> NDArray[np.bool_]:
        """Shared-trigger count and block mutation (module step 3), the whole swarm at once
        (:func:`~hapsmodel.solvers.variation.plan_variation` with no crossover; one particle
        after another when the plan cannot be used, with the same result).

        Returns the (P, n_max) mask of the rows that did not come straight from the flight
        (mutated or new blocks).
        """
        o, p = self.options, self.problem
        lower, upper = self._bounds
        gen, fixed = self.generation + 1, p.n_min == p.n_max
        mut = mutation_triggers(o.seed, gen, len(self.counts), p.n_max + 1, o.p_m,
                                o.mutation_rule, group=1, fixed_count=fixed)  # fmt: skip
        K = len(self.counts) // 2
        none = np.zeros(K, dtype=bool)
        params = (o.eta_c, o.eta_m, 0.0, p.n_min, p.n_max)
        pairs = np.arange(2 * K).reshape(K, 2)
        plan = plan_variation(self.X, self.counts, pairs, none, none, mut, params, self.rng)
        if plan is None or not plan.counts_agree(o.eta_c, o.eta_m, 0.0, p.n_min, p.n_max):
            return self._mutate_each(mut)
        resized = plan.children(self.X, o.eta_c, 0.0, lower, upper)
        plan.words.commit()
        survived = np.ones(mut[:, 1:].shape, dtype=bool)
        V = self.V.copy()
        for i in np.flatnonzero(mut[:, 0]):
            n_old, n_new = int(self.counts[i]), int(plan.counts[i])
            v, survived[i, :n_new] = carry_velocity(
                self.X[i, :n_old], self.V[i, :n_old], resized[i, :n_new]
            )
            V[i], V[i, :n_new] = np.nan, v
        self.X = plan.mutated(resized, o.eta_m, lower, upper)
        self.V, self.counts = V, plan.counts.copy()
        return (mut[:, 1:] | ~survived) & self._active(self.counts)

    def _mutate_each(self, mut: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """:meth:`_mutate` one particle after another (the reference the plan reproduces)."""
        o, p = self.options, self.problem
        lower, upper = self._bounds
        touched = np.zeros(mut[:, 1:].shape, dtype=bool)
        for i in np.flatnonzero(mut.any(axis=1)):
            n = int(self.counts[i])
            rows, v = self.X[i, :n].copy(), self.V[i, :n].copy()
            survived = np.ones(n, dtype=bool)
            if mut[i, 0]:
                new_rows, n = mutate_count(
                    rows, n, o.eta_m, p.n_min, p.n_max, lower, upper, self.rng
                )
                v, survived = carry_velocity(rows, v, new_rows)
                rows = new_rows
            hit = mut[i, 1 : 1 + n]
            rows = polynomial_mutation(rows, hit, o.eta_m, lower, upper, self.rng)
            self.X[i], self.V[i] = np.nan, np.nan
            self.X[i, :n], self.V[i, :n] = rows, v
            self.counts[i] = n
            touched[i, :n] = hit | ~survived
        return touched

    def _repair(self, touched: NDArray[np.bool_]) -> None:
        """Project into the feasible region; flown rows add the repair's correction to v."""
        repaired = np.asarray(self.problem.repair(self.X, self.counts), float)
        active = self._active(self.counts)[..., None]
        flown = active & ~touched[..., None]
        self.V = np.where(flown, self.V + (repaired - self.X), self.V)
        self.V = np.where(active, self.V, np.nan)
        self.X = np.where(active, repaired, np.nan)

    def _update_personal_bests(self) -> None:
        """Dominance-based personal-best replacement (module step 5)."""
        take = update_personal_best(self.F, self.CV, self.pbest_F, self.pbest_CV, self.rng)
        self.pbest_X[take] = self.X[take]
        self.pbest_counts[take] = self.counts[take]
        self.pbest_F[take] = self.F[take]
        self.pbest_CV[take] = self.CV[take]

    def _update_archive(self) -> None:
        """Stratified archive update from the archive and the swarm (module step 6).

        The leaders are re-indexed into the new archive (``-1`` for those it dropped).
        """
        X = np.concatenate([self.archive_X, self.X])
        counts = np.concatenate([self.archive_counts, self.counts])
        F = np.concatenate([self.archive_F, self.F])
        CV = np.concatenate([self.archive_CV, self.CV])
        keep = update_archive(X, counts, F, CV, self.options.capacity)
        new_index = np.full(len(F), -1, dtype=np.int64)
        new_index[keep] = np.arange(len(keep))
        held = self.leaders >= 0  # indices into the old archive, the first rows of the merge
        self.leaders = np.where(held, new_index[np.where(held, self.leaders, 0)], -1)
        self.archive_X, self.archive_counts = X[keep], counts[keep]
        self.archive_F, self.archive_CV = F[keep], CV[keep]
        self.archive_crowding = crowding_distance(self.archive_F)
