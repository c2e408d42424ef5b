"""Benchmark: modified ASDNSGA-II against pymoo's NSGA-II at a large population.

ZDT1 with 30 variables, population 800 and 80,000 evaluations (the initial population and 99
generations) for both, same machine, same process, each warmed up first (compiled kernels,
imports). Prints the wall time of each (median over ``--repeats`` seeds), their ratio
(ours / pymoo's; the goal is <= 1.0) and the final hypervolume of both (reference point 1.1
per objective), so speed is not bought with quality. Our time includes the run loop's
per-generation history (front, elite). Run from the repository root:
``python -m benchmarks.bench_large_population`` (``--pop-size`` / ``--evaluations`` for a
shorter run).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray

from hapsmodel.solvers.run import run
from hapsmodel.solvers.search import ContinuousProblem

N_VAR = 30


def zdt1(x: NDArray) -> NDArray:
    """ZDT1 objectives of a (P, D) population."""
    g = 1.0 + 9.0 * x[:, 1:].mean(axis=1)
    return np.column_stack([x[:, 0], g * (1.0 - np.sqrt(x[:, 0] / g))])


def hypervolume(F: NDArray) -> float:
    """Hypervolume of a two-objective front with reference point (1.1, 1.1)."""
    from pymoo.indicators.hv import HV

    return float(HV(ref_point=np.array([1.1, 1.1]))(np.asarray(F, float)))


def ours(pop_size: int, evaluations: int, seed: int) -> tuple[float, float, int]:
    """Wall time, final hypervolume and evaluations of one asdnsga2 run."""
    problem = ContinuousProblem(zdt1, np.zeros(N_VAR), np.ones(N_VAR))
    generations = evaluations // pop_size - 1
    start = time.perf_counter()
    result = run(
        problem, ["asdnsga2"], {"seed": seed, "pop_size": pop_size, "generations": generations}
    )["asdnsga2"]
    return time.perf_counter() - start, hypervolume(result.F), result.n_evaluations


def pymoo_nsga2(pop_size: int, evaluations: int, seed: int) -> tuple[float, float, int]:
    """Wall time, final hypervolume and evaluations of one pymoo NSGA-II run."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    problem = get_problem("zdt1", n_var=N_VAR)
    start = time.perf_counter()
    result = minimize(problem, NSGA2(pop_size=pop_size), ("n_evals", evaluations), seed=seed)
    elapsed_s = time.perf_counter() - start
    return elapsed_s, hypervolume(result.F), int(result.algorithm.evaluator.n_eval)


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pop-size", type=int, default=800)
    parser.add_argument("--evaluations", type=int, default=80_000)
    parser.add_argument("--repeats", type=int, default=3, help="seeds (median time)")
    args = parser.parse_args()

    ours(40, 200, 0)  # warm-up: kernels compiled or loaded from the cache
    pymoo_nsga2(40, 200, 0)
    rows = {"asdnsga2": [], "pymoo NSGA-II": []}
    for seed in range(args.repeats):  # interleaved, so both see the same machine load
        rows["asdnsga2"].append(ours(args.pop_size, args.evaluations, seed))
        rows["pymoo NSGA-II"].append(pymoo_nsga2(args.pop_size, args.evaluations, seed))
    print(
        f"ZDT1, {N_VAR} variables, population {args.pop_size}, {args.evaluations} evaluations, "
        f"{args.repeats} seeds (median)"
    )
    medians = {}
    for name, runs in rows.items():
        t_s, hv, n_eval = (float(np.median([r[k] for r in runs])) for k in range(3))
        medians[name] = t_s
        print(f"{name:14s}: {t_s:7.2f} s   hypervolume {hv:.4f}   evaluations {n_eval:.0f}")
    ratio = medians["asdnsga2"] / medians["pymoo NSGA-II"]
    print(f"time ratio asdnsga2 / pymoo NSGA-II: {ratio:.2f}x (goal <= 1.0)")


if __name__ == "__main__":
    main()
