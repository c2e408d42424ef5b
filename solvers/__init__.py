"""Solver backends for hapsmodel placement problems (imported as ``hapsmodel.solvers``).

The metaheuristics (modified ASDNSGA-II, NSGA-III, MOPSO) live here one module each, behind
a registry by name (:mod:`hapsmodel.solvers.registry`); :func:`solve` and :func:`run` run
them (:mod:`hapsmodel.solvers.run`). The layers, bottom up: search problems
(:mod:`~hapsmodel.solvers.search`), the solver contract (:mod:`~hapsmodel.solvers.base`),
the shared first population (:mod:`~hapsmodel.solvers.first_population`), sorting and operators,
the genetic template (:mod:`~hapsmodel.solvers.genetic`), the solvers, and the run loop.
"""

from hapsmodel.results.result import Checkpoint
from hapsmodel.solvers import (  # noqa: F401 - registers solvers
    asdnsga2,
    baselines_platypus,
    baselines_pymoo,
    greedy,
    mopso,
    nsga3,
    sdp,
)
from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.registry import SolverInfo, available_solvers, register, solver_info
from hapsmodel.solvers.run import DEFAULT_SOLVERS, run, solve
from hapsmodel.solvers.search import ContinuousProblem, HapsSearchProblem, SearchProblem

__all__ = [
    "DEFAULT_SOLVERS",
    "Checkpoint",
    "ContinuousProblem",
    "HapsSearchProblem",
    "SearchProblem",
    "Solver",
    "SolverInfo",
    "SolverOptions",
    "available_solvers",
    "register",
    "run",
    "solve",
    "solver_info",
]
