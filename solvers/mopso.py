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
   (:func:`~hapsmodel.solvers.population.mutation_triggers` for generation ``g + 1`` after ``g``
   completed ones, ``n_max + 1`` columns: column 0 the count, column ``1 + j`` block ``j``;
   the same call as the genetic solvers make), in the order of
   :func:`~hapsmodel.solvers.operators.variation`: a triggered count is mutated by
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
6. **Stratified archive update** (:func:`update_archive`). Archive and swarm are merged,
   duplicates removed (:func:`~hapsmodel.solvers.sorting.unique_mask`, the archive copy
   kept), and the first front under constrained domination kept (only feasible members when
   any exist). Inside each count stratum, members whose other objectives coincide keep only
   the one with the smallest first objective (the first one on ties). For the
   two-objective HAPS problem (PEB, count) the second objective *is* the count, so this
   leaves at most one member per count: the one with the smallest PEB (the first front
   already drops a count whose best PEB is not better than that of a smaller count). For
   fixed-length benchmarks (a single count) it leaves the non-dominated set (with identical
   objective vectors merged). When more than ``archive_size`` members remain, the most
   crowded member (smallest crowding distance, first on ties) is removed and crowding is
   recomputed, repeatedly, until ``archive_size`` remain.

:meth:`MOPSO.front` returns the archive, which is a unique first front by construction.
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
from hapsmodel.solvers.genetic import GeneticOptions
from hapsmodel.solvers.operators import annd, mutate_count, polynomial_mutation
from hapsmodel.solvers.population import initial_population, mutation_triggers
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.solvers.sorting import (
    crowding_distance,
    dominates_matrix,
    fast_non_dominated_sort,
    unique_mask,
)

__all__ = [
    "MOPSO",
    "MOPSOOptions",
    "carry_velocity",
    "matched_targets",
    "select_leaders",
    "update_archive",
    "update_personal_best",
]


@dataclass(frozen=True)
class MOPSOOptions(GeneticOptions):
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


# --------------------------------------------------------------------------- archive


def _stratify(counts: NDArray, F: NDArray, members: NDArray[np.int64]) -> NDArray[np.int64]:
    """Members that have the smallest first objective among those sharing count and F[:, 1:]."""
    key = np.column_stack([counts[members], F[members, 1:]])
    # sort by the key, then by the first objective, then by position (stable: first on ties)
    order = np.lexsort((np.arange(len(members)), F[members, 0], *key.T[::-1]))
    k = key[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(k[1:] != k[:-1], axis=1)
    return np.sort(members[order[first]])


def _truncate(F: NDArray, members: NDArray[np.int64], size: int) -> NDArray[np.int64]:
    """Drop the most crowded member (recomputing crowding) until ``size`` remain."""
    members = members.copy()
    while len(members) > size:
        d = crowding_distance(F[members])
        members = np.delete(members, int(np.argmin(d)))
    return members


def update_archive(
    X: NDArray, counts: NDArray, F: NDArray, CV: NDArray, size: int
) -> NDArray[np.int64]:
    """The stratified archive update (module notes, step 6) of a merged candidate set.

    Parameters
    ----------
    X : ndarray (K, n_max, d)
        NaN-padded blocks of the candidates (old archive first, then the swarm).
    counts : ndarray (K,)
    F : ndarray (K, n_obj)
    CV : ndarray (K,)
    size : int
        Archive capacity.

    Returns
    -------
    ndarray of int64
        Sorted indices of the candidates that form the new archive.
    """
    counts = np.asarray(counts, np.int64)
    F = np.asarray(F, float)
    CV = np.asarray(CV, float)
    uniq = np.flatnonzero(unique_mask(F, X, counts))
    first = uniq[fast_non_dominated_sort(F[uniq], CV[uniq]) == 0]
    return _truncate(F, _stratify(counts, F, first), int(size))


def select_leaders(
    counts: NDArray,
    archive_counts: NDArray,
    crowding: NDArray,
    rng: np.random.Generator,
    current: NDArray | None = None,
) -> NDArray[np.int64]:
    """One archive leader per particle, of the particle's count (``-1`` when there is none).

    A particle whose ``current`` leader is an archive member of its count keeps it. For the
    others, counts are handled in increasing order; for the particles of one count, two
    distinct random candidates of that count meet, the larger crowding wins, a coin decides
    ties. A single candidate is chosen without drawing.

    Parameters
    ----------
    counts : ndarray (P,)
        The particles' counts.
    archive_counts, crowding : ndarray (A,)
        Counts and crowding distances of the archive members.
    rng : numpy.random.Generator
    current : ndarray of int64 (P,), optional
        The particles' leaders so far (archive indices, ``-1`` for none); None: all draw.

    Returns
    -------
    ndarray of int64 (P,)
        Archive index of each particle's leader, ``-1`` without a same-count member.
    """
    counts = np.asarray(counts, np.int64)
    archive_counts = np.asarray(archive_counts, np.int64)
    leaders = np.full(len(counts), -1, dtype=np.int64)
    if current is not None:
        current = np.asarray(current, np.int64)
        valid = (current >= 0) & (current < len(archive_counts))
        safe = np.where(valid, current, 0)
        if len(archive_counts):
            valid &= archive_counts[safe] == counts
        else:
            valid[:] = False
        leaders[valid] = current[valid]
    draw = leaders < 0
    for n in np.unique(counts[draw]):
        who = np.flatnonzero(draw & (counts == n))
        cand = np.flatnonzero(archive_counts == n)
        if len(cand) == 1:
            leaders[who] = cand[0]
        elif len(cand) > 1:
            a = rng.integers(0, len(cand), len(who))
            b = (a + rng.integers(1, len(cand), len(who))) % len(cand)
            coin = rng.random(len(who)) < 0.5
            ca, cb = crowding[cand[a]], crowding[cand[b]]
            a_wins = (ca > cb) | ((ca == cb) & coin)
            leaders[who] = cand[np.where(a_wins, a, b)]
    return leaders


def matched_targets(
    X: NDArray, counts: NDArray, T: NDArray, t_counts: NDArray, use: NDArray
) -> NDArray[np.float64]:
    """Attractor blocks aligned with each particle's blocks by the ANND matching.

    Parameters
    ----------
    X : ndarray (P, n_max, d)
        Particle positions.
    counts : ndarray (P,)
    T : ndarray (P, n_max, d)
        One attractor (personal best or leader) per particle.
    t_counts : ndarray (P,)
    use : ndarray of bool (P,)
        Particles to align; each must have ``t_counts == counts``.

    Returns
    -------
    ndarray (P, n_max, d)
        Row ``j`` of particle ``i`` is ``T[i, m[j]]`` with ``m`` the
        :func:`~hapsmodel.solvers.operators.annd` matching of ``X[i]`` (as ``a``) into
        ``T[i]``; NaN for particles not used and padding rows.
    """
    out = np.full(X.shape, np.nan)
    for i in np.flatnonzero(use):
        n = int(counts[i])
        if int(t_counts[i]) != n:
            raise InvalidInputError("matched_targets needs equal counts for the used particles")
        if n == 1:
            out[i, 0] = T[i, 0]
            continue
        _, m = annd(X[i, :n], T[i, :n])
        out[i, :n] = T[i, m]
    return out


def update_personal_best(
    F: NDArray, CV: NDArray, pbest_F: NDArray, pbest_CV: NDArray, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Which particles' new positions replace their personal bests.

    A new position replaces the personal best when it dominates it (constrained domination),
    never when the personal best dominates it, and on a fair coin otherwise. One coin per
    particle is drawn every call.

    Returns
    -------
    ndarray of bool (P,)
    """
    P = len(F)
    D = dominates_matrix(np.vstack([F, pbest_F]), np.concatenate([CV, pbest_CV]))
    idx = np.arange(P)
    new_wins, old_wins = D[idx, P + idx], D[P + idx, idx]
    coin = rng.random(P) < 0.5
    return new_wins | (~old_wins & coin)


# --------------------------------------------------------------------------- solver


def carry_velocity(
    old: NDArray, old_v: NDArray, new: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Velocity rows of ``new`` blocks: those of identical surviving ``old`` rows, else zero.

    :func:`~hapsmodel.solvers.operators.mutate_count` keeps the surviving blocks unchanged and
    in order and appends new ones, so the survivors are found as an ordered subsequence.

    Parameters
    ----------
    old, old_v : ndarray (n, d)
        Blocks and velocities before the count mutation.
    new : ndarray (n', d)
        Blocks after it.

    Returns
    -------
    v : ndarray (n', d)
    survived : ndarray of bool (n',)
        True for rows found among the old blocks (False: new block, zero velocity).
    """
    v = np.zeros(new.shape)
    survived = np.zeros(len(new), dtype=bool)
    i = 0
    for j in range(len(new)):
        while i < len(old) and not np.array_equal(old[i], new[j]):
            i += 1
        if i == len(old):
            break
        v[j], survived[j] = old_v[i], True
        i += 1
    return v, survived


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
        self._v_max = options.v_max_fraction * (upper - lower)

    @property
    def total_steps(self) -> int:
        """The planned generations."""
        return int(self.options.generations)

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
        """The archive (a unique first front): X, counts, F, CV, copies."""
        return (
            self.archive_X.copy(),
            self.archive_counts.copy(),
            self.archive_F.copy(),
            self.archive_CV.copy(),
        )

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
        """Shared-trigger count and block mutation (module step 3).

        Returns the (P, n_max) mask of the rows that did not come straight from the flight
        (mutated or new blocks).
        """
        o, p = self.options, self.problem
        lower, upper = self._bounds
        mut = mutation_triggers(o.seed, self.generation + 1, len(self.counts), p.n_max + 1, o.p_m)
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
