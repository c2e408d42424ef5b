"""A test-only solver: random search around the population that keeps its best individuals.

It exists so the result files, the CLI, checkpoints and resume can be tested without the real
metaheuristics. It draws from ``self.rng`` every generation (so a resume that lost the
generator state would diverge), uses the shared mutation trigger sequence, and checkpoints
through the base class (``STATE``).

:class:`ToyScan` is the other shape of solver the contract allows: not population-based and
not generational. Each step evaluates one deterministic batch of configurations (a spiral of
HAPS positions in the chart, one more HAPS per step) and keeps the best per count; it has
options of its own and no ``pop_size`` or ``generations``.

:func:`install` registers them as ``TOY_NAME``, ``TOY_WIDE_NAME`` and ``TOY_SCAN_NAME``; the
test subprocesses do that through a ``sitecustomize`` module (see ``tests/test_solve_cli.py``).
Nothing else in the package is touched to add them.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers import registry
from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.first_population import (
    PopulationOptions,
    initial_population,
    mutation_triggers,
)
from hapsmodel.solvers.registry import register

__all__ = [
    "TOY_NAME",
    "TOY_SCAN_NAME",
    "TOY_WIDE_NAME",
    "ToyRandomSearch",
    "ToyScan",
    "ToyWideSearch",
    "install",
    "registered",
    "subprocess_env",
]

TOY_NAME = "toy-random"
TOY_WIDE_NAME = "toy-wide"
TOY_SCAN_NAME = "toy-scan"


def _ranks(F: NDArray, CV: NDArray) -> NDArray[np.int64]:
    """Non-dominated rank (0 = first front) under constrained domination."""
    n = len(F)
    feasible = CV <= 0
    dominated_by = np.zeros((n, n), bool)  # [i, j]: j dominates i
    for i in range(n):
        for j in range(n):
            if feasible[j] and not feasible[i]:
                dominated_by[i, j] = True
            elif not feasible[j] and not feasible[i]:
                dominated_by[i, j] = CV[j] < CV[i]
            elif feasible[j] and feasible[i]:
                dominated_by[i, j] = bool(np.all(F[j] <= F[i]) and np.any(F[j] < F[i]))
    ranks = np.full(n, -1, np.int64)
    remaining = np.ones(n, bool)
    rank = 0
    while remaining.any():
        front = remaining & ~(dominated_by & remaining[None, :]).any(axis=1)
        ranks[front] = rank
        remaining &= ~front
        rank += 1
    return ranks


class ToyRandomSearch(Solver):
    """Perturb random parents, change counts at random, keep the best ``pop_size``."""

    name = TOY_NAME
    Options: ClassVar[type[SolverOptions]] = PopulationOptions
    population_based = True
    accepts_warm_start = True
    STATE = ("X", "counts", "F", "CV")
    INT_STATE = ("counts",)
    step_size: float = 0.2

    @property
    def total_steps(self) -> int:
        """The planned generations."""
        return int(self.options.generations)

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Evaluate the given (shared) population, or draw one."""
        if X is None or counts is None:
            X, counts = initial_population(self.problem, self.options.pop_size, self.options.seed)
        self.X, self.counts = np.array(X, float), np.array(counts, np.int64)
        self.initial = (self.X.copy(), self.counts.copy())
        self.F, self.CV = self.evaluate(self.X, self.counts)

    def step(self) -> None:
        """One generation."""
        p, rng, size = self.problem, self.rng, self.options.pop_size
        parents = rng.integers(0, len(self.counts), size)
        counts = np.clip(self.counts[parents] + rng.integers(-1, 2, size), p.n_min, p.n_max)
        lo, hi = p.block_lower, p.block_upper
        fresh = lo + (hi - lo) * rng.random((size, p.n_max, p.block_dim))
        X = np.where(np.isnan(self.X[parents]), fresh, self.X[parents])
        move = mutation_triggers(
            self.options.seed, self.generation + 1, size, p.n_max, self.options.p_m, "variable"
        )
        X[move] += self.step_size * rng.standard_normal((int(move.sum()), p.block_dim))
        X[np.arange(p.n_max)[None, :] >= counts[:, None]] = np.nan
        X = p.repair(X, counts)
        F, CV = self.evaluate(X, counts)
        allX = np.concatenate([self.X, X])
        allc = np.concatenate([self.counts, counts])
        allF, allCV = np.concatenate([self.F, F]), np.concatenate([self.CV, CV])
        keep = np.lexsort((allF[:, 0], _ranks(allF, allCV)))[:size]
        self.X, self.counts, self.F, self.CV = allX[keep], allc[keep], allF[keep], allCV[keep]
        self.generation += 1

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The unique first front of the population."""
        first = np.flatnonzero(_ranks(self.F, self.CV) == 0)
        _, unique = np.unique(self.F[first], axis=0, return_index=True)
        sel = first[np.sort(unique)]
        return self.X[sel], self.counts[sel], self.F[sel], self.CV[sel]


class ToyWideSearch(ToyRandomSearch):
    """The same search with larger steps (a second solver for side-by-side runs)."""

    name = TOY_WIDE_NAME
    step_size = 0.6


@dataclass(frozen=True)
class ToyScanOptions(SolverOptions):
    """Options of :class:`ToyScan`: the points per step."""

    points_per_step: int = 24

    def __post_init__(self) -> None:
        super().__post_init__()
        if int(self.points_per_step) < 1:
            raise InvalidInputError(f"points_per_step must be >= 1, got {self.points_per_step}")


class ToyScan(Solver):
    """Step ``k`` (1-based) evaluates ``points_per_step`` configurations of ``n_min + k - 1``
    HAPS spread on a spiral of the chart, keeping the best (feasible first) per count."""

    name = TOY_SCAN_NAME
    Options: ClassVar[type[SolverOptions]] = ToyScanOptions
    STATE = ("X", "counts", "F", "CV")
    INT_STATE = ("counts",)

    @property
    def total_steps(self) -> int:
        """One step per HAPS count."""
        return self.problem.n_max - self.problem.n_min + 1

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Start with an empty set of bests."""
        p = self.problem
        self.X = np.zeros((0, p.n_max, p.block_dim))
        self.counts = np.zeros(0, np.int64)
        self.F = np.zeros((0, p.n_obj))
        self.CV = np.zeros(0)

    def step(self) -> None:
        """Evaluate the next count's spiral and keep its best configuration."""
        p, k = self.problem, int(self.options.points_per_step)
        n = p.n_min + self.generation
        t = (np.arange(k)[:, None] * n + np.arange(n)[None, :]) * 2.399963  # golden angle
        radius = np.sqrt((np.arange(k * n).reshape(k, n) + 0.5) / (k * n))
        X = np.full((k, p.n_max, p.block_dim), np.nan)
        X[:, :n] = np.stack([radius * np.sin(t), radius * np.cos(t), 0.5 + 0 * t], axis=-1)
        counts = np.full(k, n, np.int64)
        X = p.repair(X, counts)
        F, CV = self.evaluate(X, counts)
        best = int(np.lexsort((F[:, 0], CV))[0])
        self.X = np.concatenate([self.X, X[best : best + 1]])
        self.counts = np.concatenate([self.counts, counts[best : best + 1]])
        self.F = np.concatenate([self.F, F[best : best + 1]])
        self.CV = np.concatenate([self.CV, CV[best : best + 1]])
        self.generation += 1

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The non-dominated bests so far."""
        keep = np.flatnonzero(_ranks(self.F, self.CV) == 0)
        return self.X[keep], self.counts[keep], self.F[keep], self.CV[keep]


SITECUSTOMIZE = f"""
import os, sys, time
sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
import _toy_solver
_toy_solver.install()
_delay_s = float(os.environ.get("HAPSMODEL_TEST_EVAL_SLEEP_S") or 0)
_block_after = int(os.environ.get("HAPSMODEL_TEST_BLOCK_AFTER_EVALS") or 0)
if _delay_s or _block_after:
    from hapsmodel.solvers.search import HapsSearchProblem
    _evaluate = HapsSearchProblem.evaluate
    _calls = [0]
    def _slow_evaluate(self, X, counts):
        _calls[0] += 1
        if _block_after and _calls[0] > _block_after:
            time.sleep(3600)  # the run is held here until the test kills it
        time.sleep(_delay_s)
        return _evaluate(self, X, counts)
    HapsSearchProblem.evaluate = _slow_evaluate
"""


def subprocess_env(tmp_path: Path, delay_s: float, block_after: int = 0) -> dict[str, str]:
    """Environment for a ``python -m hapsmodel`` subprocess that has the toy solvers (through
    a ``sitecustomize`` module in ``tmp_path/site``), sleeps ``delay_s`` in every evaluation,
    and - with ``block_after`` - holds its evaluation number ``block_after + 1`` until killed."""
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["HAPSMODEL_TEST_EVAL_SLEEP_S"] = str(delay_s)
    env["HAPSMODEL_TEST_BLOCK_AFTER_EVALS"] = str(block_after)
    return env


def install() -> None:
    """Register the toy solvers for good (in test subprocesses)."""
    register(ToyRandomSearch)
    register(ToyWideSearch)
    register(ToyScan)


@contextmanager
def registered() -> Iterator[None]:
    """The toy solvers registered inside the block only (the registry is restored after)."""
    saved = dict(registry._REGISTRY)
    install()
    try:
        yield
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved)
