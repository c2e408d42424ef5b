"""Benchmark: the three metaheuristics side by side on Wall Street at the paper's settings.

Builds the Wall Street scenario from ``scenarios/wallstreet.toml`` (real NYC footprints and
TLEs in ``../shared/data``) and runs modified ASDNSGA-II, NSGA-III and MOPSO in fair-comparison
mode (:func:`hapsmodel.solvers.run.run`; population 100, 200 generations, one seed). Prints
the total wall time and, per solver, the mean time of one generation split into

* **evaluation** - measured here, with ``time.perf_counter`` around every
  ``problem.evaluate`` call, by a :class:`TimedSearchProblem` wrapper (and checked against
  the ``evaluation_s`` that :meth:`~hapsmodel.solvers.base.Solver.evaluate` keeps);
* **selection** (non-dominated sorting, crowding/SCD, ANND, niching, archive updates) and
  **variation** (mating, crossover, mutation, repair) - read from the solver's ``timings``,
  a dict of cumulative seconds (``evaluation_s`` kept by the base class, ``selection_s`` and
  ``variation_s`` filled by the solver in :meth:`step`; "n/a" when a solver has no such part);
* **other** - the rest: the run loop's history entry (front, elite, GDOP) and bookkeeping.

Generation 1 is left out of the means: evaluations of the shared first population (every
solver's ``initialize``) happen before it and cannot be told apart from its own. Run from the
repository root: ``python -m benchmarks.bench_solve`` (``--generations``/``--pop-size``/
``--solver`` for a shorter run).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from benchmarks._shared_data import shared_data
from hapsmodel import PlacementProblem
from hapsmodel.results.result import Result
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.spec import load_spec
from hapsmodel.solvers.base import Solver
from hapsmodel.solvers.registry import available_solvers
from hapsmodel.solvers.run import DEFAULT_SOLVERS, run
from hapsmodel.solvers.search import HapsSearchProblem

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml"
_PARTS = ("selection_s", "variation_s")


@dataclass
class TimedSearchProblem(HapsSearchProblem):
    """A HAPS search problem that adds the time of every ``evaluate`` call to ``evaluation_s``."""

    evaluation_s: float = 0.0

    def evaluate(self, X: NDArray, counts: NDArray) -> tuple[NDArray, NDArray]:
        """Evaluate as the parent does, timed."""
        t0 = time.perf_counter()
        out = super().evaluate(X, counts)
        self.evaluation_s += time.perf_counter() - t0
        return out


class _Meter:
    """Per-solver evaluation time (wrapper deltas between ``on_step`` calls) and timings.

    The run loop steps the solvers round-robin and calls ``on_step`` right after each step,
    so the wrapper's time since the previous call is the evaluation time of that step.
    """

    def __init__(self, timed: TimedSearchProblem) -> None:
        self.timed = timed
        self.last_s = 0.0
        self.evaluation_s: dict[str, float] = {}
        self.after_first: dict[str, dict[str, float]] = {}
        self.solvers: dict[str, Solver] = {}

    def __call__(self, solver: Solver, entry: dict[str, Any]) -> None:
        delta = self.timed.evaluation_s - self.last_s
        self.last_s = self.timed.evaluation_s
        name = solver.name
        self.solvers[name] = solver
        if entry["generation"] == 1:  # carries the initialization: the means start after it
            self.evaluation_s[name] = 0.0
            self.after_first[name] = dict(solver.timings)
        else:
            self.evaluation_s[name] += delta


def _row(name: str, result: Result, meter: _Meter) -> str:
    runtime_s = [e["runtime_s"] for e in result.history]
    steps = len(runtime_s) - 1
    if steps < 1:
        return f"{name:<10} (needs >= 2 generations)"
    total_ms = 1e3 * (runtime_s[-1] - runtime_s[0]) / steps
    eval_ms = 1e3 * meter.evaluation_s[name] / steps
    timings = meter.solvers[name].timings
    first = meter.after_first[name]
    parts = [
        1e3 * (timings[k] - first.get(k, 0.0)) / steps if k in timings else None for k in _PARTS
    ]
    known = eval_ms + sum(p for p in parts if p is not None)
    cells = [f"{total_ms:9.2f}", f"{eval_ms:11.2f}"]
    cells += ["{:>10}".format("n/a") if p is None else f"{p:10.2f}" for p in parts]
    cells.append(f"{total_ms - known:8.2f}")
    own = sum(p for p in parts if p is not None)
    cells.append(f"{own / eval_ms:12.2f}" if eval_ms > 0 else "{:>12}".format("n/a"))
    return f"{name:<10}" + " ".join(cells) + f"   {result.n_evaluations:>7} evaluations"


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=200)
    parser.add_argument("--pop-size", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--solver", action="append", help="solver (repeat; default the three)")
    args = parser.parse_args()
    names = args.solver or list(DEFAULT_SOLVERS)
    installed = {info.name for info in available_solvers()}
    missing = [name for name in names if name not in installed]
    if missing:
        sys.exit(f"skipped: solver(s) {', '.join(missing)} are not available yet")

    shared_data()
    t0 = time.perf_counter()
    scn = build_scenario(load_spec(SPEC))
    build_s = time.perf_counter() - t0
    prob = PlacementProblem(scn)
    timed = TimedSearchProblem(prob)
    meter = _Meter(timed)
    options = {"generations": args.generations, "pop_size": args.pop_size, "seed": args.seed}
    t0 = time.perf_counter()
    results = run(timed, names, options, on_step=meter)
    total_s = time.perf_counter() - t0

    n_rx = int(scn.roi.sum())
    print(
        f"Wall Street: {n_rx} ROI receivers x {prob.snapshot_indices.size} snapshots x "
        f"{len(scn.sat_names)} satellites; {len(names)} solvers x population {args.pop_size} x "
        f"{args.generations} generations, seed {args.seed}; numba threads "
        f"{numba.get_num_threads()}"
    )
    print(f"scenario build: {build_s:.1f} s (not counted)")
    evaluations = sum(r.n_evaluations for r in results.values())
    print(
        f"total wall time: {total_s:.2f} s for {evaluations} evaluations "
        f"({evaluations / total_s:.0f} per second overall; evaluate itself "
        f"{timed.evaluation_s:.2f} s)"
    )
    print(
        "goals: whole run <= 5 s on 2 cores at the defaults; selection + variation below "
        "evaluation ((sel+var)/ev < 1) for every solver"
    )
    print(f"per generation, mean of generations 2..{args.generations} (ms):")
    print(
        f"{'solver':<10}{'total':>9} {'evaluation':>11} {'selection':>10} {'variation':>10} "
        f"{'other':>8} {'(sel+var)/ev':>12}"
    )
    for name in names:
        print(_row(name, results[name], meter))
    for name in names:
        r = results[name]
        elite = (
            "none"
            if r.elite is None
            else (
                f"{r.elite.count} HAPS, {r.elite.objective_m:.3f} m"
                + ("" if r.elite.meets_threshold else " (flagged: above tau)")
                + ("" if r.elite.feasible else " (infeasible)")
            )
        )
        print(f"{name:<10} Pareto set {r.counts.size:>3}, elite {elite}, status {r.status}")
    assert all(np.isfinite(r.F[:, 0]).any() for r in results.values())
    # every evaluation goes through Solver.evaluate, whose clock wraps the wrapper's
    solver_eval_s = sum(s.timings["evaluation_s"] for s in meter.solvers.values())
    print(f"evaluation by the solvers' own clocks: {solver_eval_s:.2f} s")
    assert solver_eval_s >= timed.evaluation_s * (1 - 1e-9), (solver_eval_s, timed.evaluation_s)


if __name__ == "__main__":
    main()
