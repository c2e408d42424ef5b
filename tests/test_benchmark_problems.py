"""Our metaheuristics against pymoo on ZDT1-3 and DTLZ2 (2 objectives) at 10,000 evaluations.

Each case runs our solver and its pymoo counterpart (population 100, 99 generations after
the initial 100, pymoo defaults otherwise) over 5 seeds and requires the median hypervolume
(reference point 1.1 per objective) of ours to reach 97 % of pymoo's. To add a solver, list
its name in ``SOLVERS`` with the pymoo algorithm it is compared against in ``BASELINE``.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import pytest

from hapsmodel.solvers.nsga3 import das_dennis
from hapsmodel.solvers.registry import make_options
from hapsmodel.solvers.run import run
from hapsmodel.solvers.search import ContinuousProblem
from hapsmodel.solvers.shared import default_partitions

pytest.importorskip("pymoo")

from pymoo.indicators.hv import HV
from pymoo.problems import get_problem

pytestmark = pytest.mark.slow  # ~4.5 minutes on 2 cores: CI runs it with the slow tests

POP, GENERATIONS, EVALUATIONS = 100, 99, 10_000
SEEDS = range(5)
RATIO = 0.97
PROBLEMS = {
    "zdt1": {},
    "zdt2": {},
    "zdt3": {},
    "dtlz2": {"n_var": 11, "n_obj": 2},
}
SOLVERS = ["asdnsga2", "nsga3"]
BASELINE = {"asdnsga2": "nsga2", "nsga3": "nsga3", "mopso": "nsga2"}
SLOW: set[tuple[str, str]] = set()  # (problem, solver) cases marked slow; the file takes ~30 s

CASES = [
    pytest.param(p, s, marks=[pytest.mark.slow] if (p, s) in SLOW else [], id=f"{p}-{s}")
    for p in PROBLEMS
    for s in SOLVERS
]


def _pymoo_problem(name: str):
    return get_problem(name, **PROBLEMS[name])


def _hypervolume(F: np.ndarray) -> float:
    return float(HV(ref_point=np.full(F.shape[1], 1.1))(F))


def _pymoo_algorithm(name: str) -> Callable[[], object]:
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return lambda: NSGA2(pop_size=POP)
    from pymoo.algorithms.moo.nsga3 import NSGA3

    directions = das_dennis(default_partitions(2, POP), 2)  # the directions ours use
    return lambda: NSGA3(pop_size=POP, ref_dirs=directions)


@cache
def pymoo_median_hv(problem: str, algorithm: str) -> float:
    """Median over the seeds of pymoo's final hypervolume (cached per problem/algorithm)."""
    from pymoo.optimize import minimize

    make = _pymoo_algorithm(algorithm)
    values = [
        _hypervolume(minimize(_pymoo_problem(problem), make(), ("n_evals", EVALUATIONS), seed=s).F)
        for s in SEEDS
    ]
    return float(np.median(values))


def ours_median_hv(problem: str, solver: str) -> float:
    """Median over the seeds of our solver's final hypervolume."""
    p = _pymoo_problem(problem)
    search = ContinuousProblem(
        function=lambda x: p.evaluate(x), lower=p.xl, upper=p.xu, n_obj=p.n_obj
    )
    values = []
    for seed in SEEDS:
        options = make_options(solver, pop_size=POP, generations=GENERATIONS, seed=seed)
        result = run(search, [solver], options)[solver]
        assert result.status == "completed" and result.generation == GENERATIONS
        assert result.n_evaluations == EVALUATIONS
        values.append(_hypervolume(result.F))
    return float(np.median(values))


@pytest.mark.parametrize(("problem", "solver"), CASES)
def test_median_hypervolume_reaches_pymoo(problem: str, solver: str) -> None:
    ours = ours_median_hv(problem, solver)
    theirs = pymoo_median_hv(problem, BASELINE[solver])
    print(f"{problem} {solver}: HV {ours:.4f} vs pymoo {BASELINE[solver]} {theirs:.4f}")
    assert ours >= RATIO * theirs, f"{problem}/{solver}: {ours:.4f} < {RATIO} x {theirs:.4f}"
