"""Greedy-Add, the method's baseline: add, one step at a time, the grid candidate that lowers
the average PEB most.

Starting from the satellites alone, every step evaluates the exact objective of the problem
- the average PEB over the ROI receivers and worst snapshots - after adding each candidate of
the conical grid of :class:`hapsmodel.grid.CandidateGrid` (by default the method's 0.1 deg
azimuth x 0.1 deg elevation from the mask to 89.9 deg x 1 km altitude steps over the band,
14.4 M candidates), keeps the best (the lowest grid index among equal values) and goes on up
to the problem's largest HAPS count. Candidates are evaluated by rank-one updates of each
receiver-snapshot's inverse FIM (:mod:`hapsmodel.rank_one`), in chunks of the grid. With user
constraints a candidate counts only if the configuration it completes (the HAPS chosen so far
plus it) satisfies every constraint. The nested configurations of counts ``n_min`` .. k are
the solver's Pareto set after step k.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.grid import DEFAULT_CHUNK_SIZE, CandidateGrid, GridChunk
from hapsmodel.problem import PlacementProblem
from hapsmodel.rank_one import CurrentFim, candidate_means
from hapsmodel.solvers.base import Solver, SolverOptions, real_number, whole_number
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import HapsSearchProblem

__all__ = ["Greedy", "GreedyOptions"]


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
    """

    az_step_deg: float = 0.1
    el_step_deg: float = 0.1
    alt_step_m: float = 1000.0
    chunk_size: int = DEFAULT_CHUNK_SIZE

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("az_step_deg", "el_step_deg", "alt_step_m"):
            if not real_number(name, getattr(self, name)) > 0.0:
                raise InvalidInputError(
                    f"{name} must be > 0 (a grid step), got {getattr(self, name)}"
                )
        whole_number("chunk_size", self.chunk_size, 1)


@register
class Greedy(Solver):
    """Greedy-Add over the candidate grid (see the module notes)."""

    name = "greedy"
    Options: ClassVar[type[SolverOptions]] = GreedyOptions
    population_based = False
    accepts_warm_start = False
    handles_user_constraints = True
    STATE = ("chosen", "best_peb_m", "X", "counts", "F", "CV")
    INT_STATE = ("chosen", "counts")

    @property
    def total_steps(self) -> int:
        """One step per HAPS, up to the problem's largest count."""
        return int(self.problem.n_max)

    @cached_property
    def placement(self) -> PlacementProblem:
        """The placement problem behind the search problem."""
        if not isinstance(self.problem, HapsSearchProblem):
            raise InvalidInputError(
                "greedy places HAPS on the candidate grid of a region; give it a "
                f"PlacementProblem, not a {type(self.problem).__name__}"
            )
        return self.problem.problem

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

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Start from the satellites alone (no HAPS chosen)."""
        self.chosen = np.zeros(0, np.int64)
        self.best_peb_m = np.zeros(0)
        self.X = np.zeros((0, self.problem.n_max, self.problem.block_dim))
        self.counts = np.zeros(0, np.int64)
        self.F, self.CV = np.zeros((0, self.problem.n_obj)), np.zeros(0)
        self.timings.setdefault("candidates_s", 0.0)
        _ = self.grid  # options checked against the region before the first step

    def step(self) -> None:
        """Add the best candidate to the HAPS chosen so far."""
        t0 = time.perf_counter()
        chosen_m = self.grid.position(self.chosen).reshape(-1, 3)
        value, index = self._best_candidate(chosen_m)
        self.timings["candidates_s"] += time.perf_counter() - t0
        if index < 0:
            raise InvalidInputError(
                f"no candidate of the grid can be added to the {len(self.chosen)} HAPS chosen "
                "so far without violating a constraint; relax the constraints or refine the "
                "grid (--grid-az-deg, --grid-el-deg, --grid-alt-km)"
            )
        self.chosen = np.append(self.chosen, index)
        self.best_peb_m = np.append(self.best_peb_m, value)
        self._set_front()
        self.generation += 1

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The nested configurations chosen so far (counts n_min .. k)."""
        return self.X.copy(), self.counts.copy(), self.F.copy(), self.CV.copy()

    def _best_candidate(self, chosen_m: NDArray[np.float64]) -> tuple[float, int]:
        """The lowest average PEB over the grid and its flat index (-1 when none is
        allowed); ties go to the lowest index."""
        prob = self.placement
        psi = prob.errors.information_weights()
        weights = (psi.haps_los, psi.haps_nlos, prob.elevation_mask_deg)
        current = CurrentFim.with_haps(prob._sat.terms, prob.receivers, chosen_m, *weights)
        best_value, best_index = np.inf, -1
        opts = self.options
        assert isinstance(opts, GreedyOptions)
        for chunk in self.grid.chunks(opts.chunk_size):
            values = candidate_means(current, prob.receivers, chunk.ecef_m, *weights)
            values[~self._allowed(chunk, chosen_m)] = np.nan
            self.n_evaluations += len(values)
            if np.isnan(values).all():
                continue
            i = int(np.nanargmin(values))
            if values[i] < best_value:
                best_value, best_index = float(values[i]), chunk.start + i
        return best_value, best_index

    def _allowed(self, chunk: GridChunk, chosen_m: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Candidates whose configuration (chosen HAPS plus the candidate) satisfies every
        constraint; all of them when the problem has no user constraints (grid candidates
        lie in the built-in region by construction)."""
        constraints = self.placement.constraints
        if not constraints.user_constraints:
            return np.ones(len(chunk.az_deg), bool)
        k = len(chosen_m)
        configurations = np.empty((len(chunk.az_deg), k + 1, 3))
        configurations[:, :k] = chosen_m
        configurations[:, k] = chunk.ecef_m
        return constraints.is_feasible(configurations, np.full(len(configurations), k + 1))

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
