"""Small problems and helpers shared by the solver tests."""

from __future__ import annotations

import numpy as np

from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.registry import solver_info
from hapsmodel.solvers.search import ContinuousProblem, SearchProblem


def zdt1(x: np.ndarray) -> np.ndarray:
    """ZDT1 objectives of a (P, D) population."""
    g = 1.0 + 9.0 * x[:, 1:].mean(axis=1)
    return np.column_stack([x[:, 0], g * (1.0 - np.sqrt(x[:, 0] / g))])


def small_zdt1() -> ContinuousProblem:
    """A 5-variable ZDT1 as a one-block search problem."""
    return ContinuousProblem(function=zdt1, lower=np.zeros(5), upper=np.ones(5))


def start(problem: SearchProblem, options: SolverOptions, name: str) -> Solver:
    """Solver ``name`` set up on the shared first population of ``options.seed``, as the run
    loop sets up a population-based solver."""
    solver = solver_info(name).cls(problem, options)
    X, counts = initial_population(problem, options.pop_size, options.seed)
    solver.initialize(X, counts)
    return solver
