"""The convex SDP relaxation as a solver: relaxed A-optimal designs rounded to configurations.

For every count N of the problem (one step each, smallest first) the relaxation of
:mod:`hapsmodel.model.relaxation` is solved on a coarse conical grid (by default 15 deg azimuth x
10 deg elevation x 4 km altitude: 384 candidates on the default band) with the ROI reduced to
``receivers`` skyline-clustered representatives and at most ``snapshots`` snapshots. Its
weights are rounded to N grid positions:

* the N largest weights (lowest grid index among equal ones);
* ``draws`` randomized roundings: N distinct candidates drawn with probabilities
  proportional to the weights (the solver's seeded generator);
* of those the feasible configuration (every user constraint) with the lowest true average
  PEB - the problem's objective on the whole ROI and its snapshots - is polished by 1-swap
  local search: each HAPS in turn is replaced by the best of the ``polish_pool`` highest-weight
  candidates not in the configuration when that lowers the true average PEB and stays
  feasible, for at most ``polish_passes`` passes.

Grid candidates that break a per-HAPS user constraint are dropped before the relaxation.
The step's history entry records the relaxed optimum (``relaxed_mean_sq_peb_m2``), the
reduced objective at the rounded configuration (``rounded_mean_sq_peb_m2``) and the conic
solve's seconds; the Pareto set holds the rounded configurations with their true average
PEB. The configurations are the warm start the metaheuristics take (``warm_start=`` of
:func:`hapsmodel.solvers.run.run`, ``hapsmodel solve --warm-start sdp``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.grid import CandidateGrid
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.model.relaxation import (
    CONIC_SOLVERS,
    DesignData,
    RelaxedDesign,
    mean_squared_peb,
    representatives,
)
from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import placement_of
from hapsmodel.solvers.shared import allowed
from hapsmodel.validation import one_of, real_number, whole_number

__all__ = ["Sdp", "SdpOptions"]


@dataclass(frozen=True)
class SdpOptions(SolverOptions):
    """Options of the SDP relaxation (see the module notes).

    Attributes
    ----------
    coarse_az_step_deg, coarse_el_step_deg, coarse_alt_step_m : float
        The candidate grid's steps (named apart from greedy's grid options, which a run
        passes to every solver that takes them).
    receivers : int
        Representative receivers (skyline-mask clusters).
    snapshots : int
        Snapshots kept, at most.
    draws : int
        Randomized roundings per count.
    polish_pool, polish_passes : int
        Candidates tried per HAPS in the 1-swap polish, and passes over the HAPS.
    ridge_fraction : float
        The ridge added to every FIM, as a fraction of the mean satellite FIM trace.
    conic_solver : str
        ``"CLARABEL"`` (default) or ``"SCS"``.
    """

    coarse_az_step_deg: float = 15.0
    coarse_el_step_deg: float = 10.0
    coarse_alt_step_m: float = 4000.0
    receivers: int = 40
    snapshots: int = 10
    draws: int = 64
    polish_pool: int = 24
    polish_passes: int = 3
    ridge_fraction: float = 1e-9
    conic_solver: str = "CLARABEL"

    def __post_init__(self) -> None:
        super().__post_init__()
        steps = ("coarse_az_step_deg", "coarse_el_step_deg", "coarse_alt_step_m")
        for name in (*steps, "ridge_fraction"):
            if not real_number(name, getattr(self, name)) > 0.0:
                raise InvalidInputError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("receivers", "snapshots", "polish_pool"):
            whole_number(name, getattr(self, name), 1)
        for name in ("draws", "polish_passes"):
            whole_number(name, getattr(self, name), 0)
        one_of("conic_solver", self.conic_solver, CONIC_SOLVERS)


@register
class Sdp(Solver):
    """The SDP relaxation with rounding and polish (see the module notes)."""

    name = "sdp"
    Options: ClassVar[type[SolverOptions]] = SdpOptions
    population_based = False
    accepts_warm_start = False
    handles_user_constraints = True
    requires = ("cvxpy", "clarabel")
    extra = "sdp"
    STATE = ("chosen", "relaxed", "X", "counts", "F", "CV")
    INT_STATE = ("chosen", "counts")

    @property
    def total_steps(self) -> int:
        """One step per count n_min .. n_max."""
        return int(self.problem.n_max - self.problem.n_min + 1)

    @cached_property
    def placement(self) -> PlacementProblem:
        """The placement problem behind the search problem."""
        return placement_of(self.problem, self.name)

    @cached_property
    def candidates_m(self) -> NDArray[np.float64]:
        """ECEF positions (C, 3) of the grid points every per-HAPS user constraint allows."""
        opts = self._opts
        grid = CandidateGrid.for_region(
            self.placement.region,
            az_step_deg=opts.coarse_az_step_deg,
            el_step_deg=opts.coarse_el_step_deg,
            alt_step_m=opts.coarse_alt_step_m,
        )
        positions = grid.position(np.arange(len(grid)))
        keep = allowed(self.placement.constraints, positions, np.empty((0, 3)), ("haps",))
        if keep.sum() < self.problem.n_max:
            raise InvalidInputError(
                f"{int(keep.sum())} of the {len(grid)} grid candidates satisfy the per-HAPS "
                f"constraints, fewer than the {self.problem.n_max} HAPS to place; relax them "
                "or refine the grid (coarse_az_step_deg, coarse_el_step_deg, coarse_alt_step_m)"
            )
        return positions[keep]

    @cached_property
    def design(self) -> tuple[DesignData, RelaxedDesign]:
        """The reduced design and its compiled program."""
        objective, opts = self.placement.objective_data, self._opts
        receivers = objective.receivers
        picks, sizes = representatives(receivers.sin_skyline, opts.receivers, opts.seed)
        n_t = objective.satellites.n_snapshots
        rows = np.unique(np.linspace(0, n_t - 1, min(opts.snapshots, n_t)).round().astype(int))
        terms = objective.satellites.terms[:, rows][:, :, picks]
        data = DesignData.build(
            terms, receivers.subset(picks), sizes, self.candidates_m, objective.haps_weights,
            opts.ridge_fraction,
        )  # fmt: skip
        return data, RelaxedDesign(data, opts.conic_solver)

    @property
    def _opts(self) -> SdpOptions:
        assert isinstance(self.options, SdpOptions)
        return self.options

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Nothing chosen yet; the grid is checked now (before any step)."""
        self.chosen = np.zeros((0, self.problem.n_max), np.int64)
        self.relaxed = np.zeros((0, 3))
        self.X = np.zeros((0, self.problem.n_max, self.problem.block_dim))
        self.counts = np.zeros(0, np.int64)
        self.F, self.CV = np.zeros((0, self.problem.n_obj)), np.zeros(0)
        _ = self.candidates_m

    def step(self) -> None:
        """Solve the relaxation for the next count, round it and polish it."""
        data, program = self.design
        n = self.problem.n_min + self.generation
        w, relaxed, seconds = program.solve(n)
        chosen = self._round(w, n)
        rounded = np.zeros(data.n_candidates)
        rounded[chosen] = 1.0
        self.relaxed = np.vstack(
            [self.relaxed, [relaxed, mean_squared_peb(data, rounded), seconds]]
        )
        row = np.full(self.problem.n_max, -1, np.int64)
        row[:n] = chosen
        self.chosen = np.vstack([self.chosen, row])
        self._set_front()
        self.generation += 1

    def step_notes(self) -> dict[str, Any]:
        """The last count's relaxed optimum, the reduced objective at its rounding and the
        conic solve's seconds."""
        relaxed, rounded, seconds = self.relaxed[-1]
        return {
            "relaxed_mean_sq_peb_m2": float(relaxed),
            "rounded_mean_sq_peb_m2": float(rounded),
            "sdp_solve_s": float(seconds),
        }

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The rounded configuration of every count solved so far."""
        return self.X.copy(), self.counts.copy(), self.F.copy(), self.CV.copy()

    def _round(self, w: NDArray[np.float64], n: int) -> NDArray[np.int64]:
        """Candidate indices of the best feasible rounding of ``w`` to ``n``, polished."""
        top = np.argsort(-w, kind="stable")
        options = [np.sort(top[:n])]
        p = np.clip(w, 0.0, None) + 1e-12
        for _ in range(self._opts.draws):
            options.append(np.sort(self.rng.choice(len(w), n, replace=False, p=p / p.sum())))
        values = self._values(options)
        best = options[int(np.argmin(values))]
        if not np.isfinite(values.min()):
            raise InvalidInputError(
                f"no rounding of the relaxation to {n} HAPS satisfies the constraints; relax "
                "them or refine the grid"
            )
        return self._polish(best, float(values.min()), top[: self._opts.polish_pool])

    def _polish(self, chosen: NDArray[np.int64], value: float, pool: NDArray) -> NDArray:
        """1-swap local search with the true objective (see the module notes)."""
        for _ in range(self._opts.polish_passes):
            improved = False
            for slot in range(len(chosen)):
                others = [c for c in pool if c not in chosen]
                trials = [np.sort(np.append(np.delete(chosen, slot), c)) for c in others]
                if not trials:
                    continue
                values = self._values(trials)
                i = int(np.argmin(values))
                if values[i] < value:
                    chosen, value, improved = trials[i], float(values[i]), True
            if not improved:
                break
        return chosen

    def _values(self, options: list[NDArray[np.int64]]) -> NDArray[np.float64]:
        """True average PEB of each candidate-index configuration; inf where infeasible."""
        configurations = [self.candidates_m[c] for c in options]
        evaluation = self.placement.evaluate(configurations)
        self.n_evaluations += len(configurations)
        return np.where(evaluation.feasible, evaluation.objective_m, np.inf)

    def _set_front(self) -> None:
        counts = (self.chosen >= 0).sum(axis=1)
        configurations = [
            self.candidates_m[row[:k]] for row, k in zip(self.chosen, counts, strict=True)
        ]
        self.X, self.counts = self.problem.encode(configurations)
        self.F, self.CV = self.evaluate(self.X, self.counts)
