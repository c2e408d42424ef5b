"""Greedy-Add, the method's baseline: add, one step at a time, the grid candidate that lowers
the average PEB most.

Starting from the satellites alone, every step evaluates the exact objective of the problem
- the average PEB over the ROI receivers and worst snapshots - after adding each candidate of
the conical grid of :class:`hapsmodel.model.grid.CandidateGrid` (by default the method's 0.1 deg
azimuth x 0.1 deg elevation from the mask to 89.9 deg x 1 km altitude steps over the band,
14.4 M candidates), keeps the best (the lowest grid index among equal values) and goes on up
to the problem's largest HAPS count. Candidates are evaluated by rank-one updates of each
receiver-snapshot's inverse FIM (:mod:`hapsmodel.model.objective.rank_one`), in chunks of the grid.

Precision (``precision="mixed"``, the default): each chunk is screened with float32 updates
(relative error of a mean about 1e-7), then every allowed candidate whose screened value is
within :data:`SCREEN_MARGIN` (relative) of the chunk's best screened value is evaluated again in
float64, and the step keeps the best float64 value. The exact float64 argmin is among them as
long as screening errors stay below half the margin; the chunk checks this on every candidate
it re-evaluates and, where one error exceeds :data:`SCREEN_CHECK`, evaluates the whole chunk in
float64 instead. ``precision="float64"`` evaluates every candidate in float64. With user
constraints a candidate counts only if the configuration it completes (the HAPS chosen so far
plus it) satisfies every constraint. The nested configurations of counts ``n_min`` .. k are
the solver's Pareto set after step k.
"""

from __future__ import annotations

import time
from contextlib import closing
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.grid import DEFAULT_CHUNK_SIZE, CandidateGrid
from hapsmodel.model.objective.kernel import ReceiverSet
from hapsmodel.model.objective.rank_one import CurrentFim, candidate_means
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import placement_of
from hapsmodel.solvers.shared import allowed
from hapsmodel.validation import one_of, real_number, whole_number

__all__ = ["SCREEN_CHECK", "SCREEN_MARGIN", "Greedy", "GreedyOptions", "allowed"]

SCREEN_MARGIN = 2e-5
"""Relative margin above a chunk's best screened value within which candidates are evaluated
again in float64 (about 140x the largest screening error measured on Wall Street, 1.4e-7)."""
SCREEN_CHECK = SCREEN_MARGIN / 8
"""A re-evaluated candidate whose screening error exceeds this sends its chunk to float64."""
PRECISIONS = ("mixed", "float64")


@dataclass(frozen=True)
class GreedyOptions(SolverOptions):
    """Options of Greedy-Add: the candidate grid's steps and the chunk size.

    Attributes
    ----------
    az_step_deg, el_step_deg : float
        Azimuth and elevation steps of the grid (elevations from the region's mask to 89.9
        deg).
    alt_step_m : float
        Altitude step over the region's band.
    chunk_size : int
        Candidates evaluated together (memory: about 30 bytes per candidate).
    refine : int
        1 (the default, the method's): every step evaluates the whole grid. ``f > 1``:
        coarse-to-fine - every step evaluates the grid points ``f`` times coarser in azimuth
        and elevation (every altitude), then, at full resolution, the neighbourhoods (``f``
        fine steps either way in azimuth and elevation) of the ``refine_top`` best of them,
        and adds the best fine candidate found. About ``f^2`` times fewer evaluations; it
        may miss the exhaustive choice (see docs/solvers.md for the measured agreement).
    refine_top : int
        Coarse candidates whose neighbourhoods are refined.
    precision : str
        ``"mixed"`` (float32 screening, float64 near the best; see the module notes) or
        ``"float64"`` (every candidate in float64, about 1.5x slower). The exhaustive scan's;
        coarse-to-fine evaluates in float64.
    """

    az_step_deg: float = 0.1
    el_step_deg: float = 0.1
    alt_step_m: float = 1000.0
    chunk_size: int = DEFAULT_CHUNK_SIZE
    refine: int = 1
    refine_top: int = 16
    precision: str = "mixed"

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("az_step_deg", "el_step_deg", "alt_step_m"):
            if not real_number(name, getattr(self, name)) > 0.0:
                raise InvalidInputError(
                    f"{name} must be > 0 (a grid step), got {getattr(self, name)}"
                )
        whole_number("chunk_size", self.chunk_size, 1)
        whole_number("refine", self.refine, 1)
        whole_number("refine_top", self.refine_top, 1)
        one_of("precision", self.precision, PRECISIONS)


@register
class Greedy(Solver):
    """Greedy-Add over the candidate grid (see the module notes)."""

    name = "greedy"
    Options: ClassVar[type[SolverOptions]] = GreedyOptions
    population_based = False
    accepts_warm_start = False
    handles_user_constraints = True
    seed_matters = False
    STATE = ("chosen", "best_peb_m", "X", "counts", "F", "CV", "partial", "screening")
    INT_STATE = ("chosen", "counts")

    @property
    def total_steps(self) -> int:
        """One step per HAPS, up to the problem's largest count."""
        return int(self.problem.n_max)

    @cached_property
    def placement(self) -> PlacementProblem:
        """The placement problem behind the search problem."""
        return placement_of(self.problem, self.name)

    @cached_property
    def grid(self) -> CandidateGrid:
        """The candidate grid of the problem's region."""
        opts = self.options
        assert isinstance(opts, GreedyOptions)
        return CandidateGrid.for_region(
            self.placement.region,
            az_step_deg=opts.az_step_deg,
            el_step_deg=opts.el_step_deg,
            alt_step_m=opts.alt_step_m,
        )

    @cached_property
    def haps_allowed(self) -> NDArray[np.bool_] | None:
        """Which grid points satisfy every per-HAPS user constraint (evaluated once, in
        chunks); None when there is none."""
        cs = self.placement.constraints
        if not any(c.kind == "haps" for c in cs.user_constraints):
            return None
        opts = self.options
        assert isinstance(opts, GreedyOptions)
        mask = np.empty(len(self.grid), bool)
        for chunk in self.grid.chunks(opts.chunk_size):
            stop = chunk.start + len(chunk.az_deg)
            mask[chunk.start : stop] = allowed(cs, chunk.ecef_m, np.empty((0, 3)), ("haps",))
        return mask

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Start from the satellites alone (no HAPS chosen)."""
        self.chosen = np.zeros(0, np.int64)
        self.best_peb_m = np.zeros(0)
        self.X = np.zeros((0, self.problem.n_max, self.problem.block_dim))
        self.counts = np.zeros(0, np.int64)
        self.F, self.CV = np.zeros((0, self.problem.n_obj)), np.zeros(0)
        self.partial = _fresh_step()
        self.screening = np.zeros((0, 3))
        self.timings.setdefault("candidates_s", 0.0)
        if self.haps_allowed is not None and not self.haps_allowed.any():
            raise InvalidInputError(
                f"no point of the {len(self.grid):,}-candidate grid satisfies the per-HAPS "
                "constraints; relax them or change the grid (--grid-az-deg, --grid-el-deg, "
                "--grid-alt-km)"
            )

    def step(self) -> None:
        """Add the best candidate to the HAPS chosen so far; a step asked to stop between
        chunks returns early with its progress in ``partial`` (next flat index, best value,
        best index, then the screening figures of :meth:`step_notes` so far) and continues
        from there."""
        t0 = time.perf_counter()
        finished = self._scan()
        self.timings["candidates_s"] += time.perf_counter() - t0
        if not finished:
            return
        value, index = self.partial[1], self.partial[2]
        if index < 0:
            raise InvalidInputError(
                f"no candidate of the grid can be added to the {len(self.chosen)} HAPS chosen "
                "so far without violating a constraint; relax the constraints or refine the "
                "grid (--grid-az-deg, --grid-el-deg, --grid-alt-km)"
            )
        self.chosen = np.append(self.chosen, int(index))
        self.best_peb_m = np.append(self.best_peb_m, value)
        self.screening = np.vstack([self.screening, self.partial[3:]])
        self.partial = _fresh_step()
        self._set_front()
        self.generation += 1

    def _scan(self) -> bool:
        """Evaluate the grid from ``partial``'s next index on, chunk by chunk, keeping the
        best; False when stopped before the end."""
        opts = self.options
        assert isinstance(opts, GreedyOptions)
        chosen_m = self.grid.position(self.chosen).reshape(-1, 3)
        evaluate = _CandidateValues(self.placement, chosen_m, self.haps_allowed)
        if opts.refine > 1:
            self._coarse_to_fine(evaluate, opts)
            return True
        executor, screen = self.hooks.executor, opts.precision == "mixed"
        starts = range(int(self.partial[0]), len(self.grid), opts.chunk_size)
        inputs = (self.grid, opts.chunk_size, evaluate.kernel_inputs(), screen)
        with closing(executor.map(_chunk_means, starts, executor.scatter(inputs))) as chunks:
            for start, means in zip(starts, chunks, strict=True):
                values = evaluate.restricted(self.grid, start, means)
                self.n_evaluations += len(values)
                if screen:
                    values, notes = evaluate.refined(self.grid, start, values)
                    self.n_evaluations += int(notes[0])
                    self.partial[3:] = _add_notes(self.partial[3:], notes)
                self.partial = _better(self.partial, values, start)
                self.hooks.progress(self.generation + self.partial[0] / len(self.grid))
                if self.partial[0] < len(self.grid):
                    if self.hooks.should_stop():
                        return False
                    self.hooks.save()
        return True

    def step_notes(self) -> dict[str, float | int]:
        """The last step's screening: candidates evaluated again in float64, the largest
        relative screening error among them, and chunks evaluated wholly in float64 (none
        when nothing is screened: ``precision="float64"`` or coarse-to-fine)."""
        opts = self.options
        assert isinstance(opts, GreedyOptions)
        if not len(self.screening) or opts.precision != "mixed" or opts.refine > 1:
            return {}
        again, error, chunks = self.screening[-1]
        return {"float64_reevaluated": int(again), "screen_error_max": float(error),
                "float64_chunks": int(chunks)}  # fmt: skip

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The nested configurations chosen so far (counts n_min .. k)."""
        return self.X.copy(), self.counts.copy(), self.F.copy(), self.CV.copy()

    def _coarse_to_fine(self, evaluate: _CandidateValues, opts: GreedyOptions) -> None:
        """One coarse-to-fine step (see ``GreedyOptions.refine``) into ``partial``."""
        f, (n_az, n_el, _) = opts.refine, self.grid.shape
        coarse = _flat(self.grid.shape, np.arange(0, n_az, f), np.arange(0, n_el, f))
        values = self._values(evaluate, coarse, opts.chunk_size)
        order = np.argsort(np.where(np.isnan(values), np.inf, values), kind="stable")
        top = coarse[order[: opts.refine_top]][np.isfinite(values[order[: opts.refine_top]])]
        i_az, i_el, _ = np.unravel_index(top, self.grid.shape)
        offsets = np.arange(-f, f + 1)
        fine = np.unique(
            np.concatenate(
                [
                    _flat(self.grid.shape, (a + offsets) % n_az, np.clip(e + offsets, 0, n_el - 1))
                    for a, e in zip(i_az, i_el, strict=True)
                ]
                or [coarse[:0]]
            )
        )
        best = _better(_fresh_step(), self._values(evaluate, fine, opts.chunk_size), 0)
        best[0], best[2] = len(self.grid), fine[int(best[2])] if best[2] >= 0 else -1
        self.partial = best

    def _values(self, evaluate: _CandidateValues, indices: NDArray, chunk_size: int) -> NDArray:
        """Values of the candidates at flat ``indices``, in chunks."""
        out = np.empty(len(indices))
        for start in range(0, len(indices), chunk_size):
            part = indices[start : start + chunk_size]
            out[start : start + len(part)] = evaluate(part, self.grid.position(part))
        self.n_evaluations += len(indices)
        return out

    def _set_front(self) -> None:
        """Encode and evaluate the nested configurations of counts n_min .. k."""
        p = self.problem
        positions = self.grid.position(self.chosen).reshape(-1, 3)
        sizes = range(max(p.n_min, 1), len(self.chosen) + 1)
        if not sizes:
            return
        X, counts = p.encode([positions[:n] for n in sizes])
        self.X, self.counts = X, counts
        self.F, self.CV = self.evaluate(X, counts)


def _fresh_step() -> NDArray[np.float64]:
    """``partial`` at the start of a step: next flat index 0, no best yet, no screening
    figures yet."""
    return np.array([0.0, np.inf, -1.0, 0.0, 0.0, 0.0])


def _add_notes(notes: NDArray, more: NDArray) -> NDArray[np.float64]:
    """Screening figures (re-evaluated, largest error, float64 chunks) of two runs of chunks."""
    return np.array([notes[0] + more[0], max(notes[1], more[1]), notes[2] + more[2]])


def _better(partial: NDArray, values: NDArray, start: int) -> NDArray[np.float64]:
    """``partial`` after the chunk of ``values`` starting at flat index ``start``: the lower
    value wins, the earlier index among equal ones (NaN: not allowed)."""
    out = partial.copy()
    out[0] = start + len(values)
    if len(values) and not np.isnan(values).all():
        i = int(np.nanargmin(values))
        if values[i] < partial[1]:
            out[1], out[2] = values[i], start + i
    return out


class _CandidateValues:
    """Average PEB after adding each candidate to the chosen HAPS; NaN for the candidates a
    user constraint forbids (``haps_allowed``: the per-HAPS verdict of every grid point)."""

    def __init__(
        self,
        problem: PlacementProblem,
        chosen_m: NDArray[np.float64],
        haps_allowed: NDArray[np.bool_] | None,
    ) -> None:
        data = problem.objective_data
        self.problem, self.chosen_m, self.haps_allowed = problem, chosen_m, haps_allowed
        self.receivers, self.weights = data.receivers, data.haps_weights
        self.current = CurrentFim.with_haps(
            data.satellites.terms, data.receivers, chosen_m, *self.weights
        )

    def kernel_inputs(self) -> tuple[CurrentFim, ReceiverSet, tuple[float, float, float]]:
        """What :func:`candidate_means` needs besides the candidates (sent to workers)."""
        return self.current, self.receivers, self.weights

    def __call__(self, indices: NDArray[np.int64], candidates_m: NDArray) -> NDArray[np.float64]:
        values = candidate_means(self.current, self.receivers, candidates_m, *self.weights)
        return self._masked(indices, candidates_m, values)

    def restricted(
        self, grid: CandidateGrid, start: int, means: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The means of the grid run from flat index ``start`` with the forbidden ones NaN
        (their positions recomputed here only when a pair or configuration constraint needs
        them)."""
        indices = start + np.arange(len(means))
        kinds = {c.kind for c in self.problem.constraints.user_constraints}
        positions = grid.position(indices) if kinds - {"haps"} else None
        return self._masked(indices, positions, means)

    def refined(
        self, grid: CandidateGrid, start: int, screened: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Float64 values of the chunk's candidates within :data:`SCREEN_MARGIN` of its best
        screened (allowed) value, NaN elsewhere - or of every allowed candidate when a
        screening error exceeds :data:`SCREEN_CHECK` - and the screening figures
        (re-evaluated, largest relative error, 1 if the whole chunk went to float64)."""
        finite = np.isfinite(screened)
        if not finite.any():
            return screened, np.zeros(3)
        near = np.flatnonzero(finite & (screened <= screened[finite].min() * (1 + SCREEN_MARGIN)))
        exact = self._float64(grid, start + near)
        error = float(np.max(np.abs(screened[near] / exact - 1.0)))
        if error > SCREEN_CHECK:
            values = self._float64(grid, start + np.arange(len(screened)))
            values[np.isnan(screened)] = np.nan
            return values, np.array([len(screened), error, 1.0])
        values = np.full(len(screened), np.nan)
        values[near] = exact
        return values, np.array([len(near), error, 0.0])

    def _float64(self, grid: CandidateGrid, indices: NDArray[np.int64]) -> NDArray[np.float64]:
        positions = grid.position(indices)
        return candidate_means(self.current, self.receivers, positions, *self.weights)

    def _masked(
        self, indices: NDArray[np.int64], candidates_m: NDArray | None, values: NDArray
    ) -> NDArray[np.float64]:
        mask = self.haps_allowed
        ok = np.ones(len(values), bool) if mask is None else mask[indices]
        if candidates_m is not None:
            cs = self.problem.constraints
            ok &= allowed(cs, candidates_m, self.chosen_m, ("pair", "configuration"))
        values[~ok] = np.nan
        return values


def _flat(shape: tuple[int, int, int], i_az: NDArray, i_el: NDArray) -> NDArray[np.int64]:
    """Flat indices of every (azimuth, elevation) pair of the given axis indices and every
    altitude, sorted."""
    grid = np.ravel_multi_index(
        np.meshgrid(np.unique(i_az), np.unique(i_el), np.arange(shape[2]), indexing="ij"), shape
    )
    return np.sort(grid.ravel()).astype(np.int64)


def _chunk_means(
    start: int, shared: tuple[CandidateGrid, int, tuple[CurrentFim, ReceiverSet, tuple], bool]
) -> NDArray[np.float64]:
    """The average PEB of every candidate of the grid chunk starting at flat index ``start``,
    screened or float64 (a task of the executor: the grid, chunk size, kernel inputs and
    precision are scattered once)."""
    grid, chunk_size, (current, receivers, weights), screen = shared
    chunk = next(grid.chunks(chunk_size, workers=1, start=start))
    return candidate_means(current, receivers, chunk.ecef_m, *weights, screen=screen)
