"""Benchmark: the toll of user constraints on a seeded ``asdnsga2`` run on the demo scenario.

Runs ``asdnsga2`` on ``scenarios/demo.h5`` (shipped with the repository) with the same seed
and budget (population 60 x 60 generations by default) on three problems, in one process:

* **unconstrained** - the built-in cone and altitude band only (the reference);
* **pair** - plus ``ca.norm_2(p - q) >= 30e3``: every two HAPS at least 30 km apart;
* **pair + per-HAPS** - plus a keep-out cylinder around Newark airport (EWR): no HAPS within
  15 km of the airport horizontally (measured in the airport's local horizontal plane, at
  any altitude). EWR lies 14 km west of the demo centre, so the cylinder covers part of the
  zenith area the solvers like and binds on many children.

Each problem is warmed up with a short run first (numba kernels, the satellite terms, the
CasADi row functions and IPOPT solvers of every HAPS count), then the runs are repeated
(``--repeats``, interleaved) and the median wall time of each is printed with the ratio
constrained / unconstrained (target <= 3) and how many children the repair sent down each
path (none needed, closed form = the chart clip, first order, IPOPT, unrepaired) during the
timed runs. Every final Pareto member of every constrained run is checked with numpy
(pair distances, horizontal distance to EWR) and by the constraint set, and the repeats of
each problem must be bit-identical; the script exits non-zero if either fails. Run from
the repository root: ``python -m benchmarks.bench_constraints`` (``--generations``,
``--pop-size``, ``--repeats`` for a shorter run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

import hapsmodel as hm
from hapsmodel.gnss import geodesy
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL
from hapsmodel.model.repair.projection import REPAIR_PATHS, repair_tally

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
SEPARATION_M = 30e3
EWR_LLA = (40.6895, -74.1745, 0.0)  # Newark Liberty International Airport
KEEP_OUT_M = 15e3
_EWR_ECEF = geodesy.lla_to_ecef(*EWR_LLA)
_EWR_HORIZONTAL = geodesy.enu_rotation(EWR_LLA[0], EWR_LLA[1])[:2]  # east, north rows


def _separation(p: ca.SX, q: ca.SX) -> ca.SX:
    return ca.norm_2(p - q) >= SEPARATION_M


def _keep_out(p: ca.SX) -> ca.SX:
    return ca.norm_2(ca.DM(_EWR_HORIZONTAL) @ (p - ca.DM(_EWR_ECEF))) >= KEEP_OUT_M


def _problems(scenario: hm.Scenario) -> dict[str, hm.PlacementProblem]:
    plain = hm.PlacementProblem(scenario)
    pair = hm.PlacementProblem(scenario)
    pair.subject_to_pairs(_separation, name="separation")
    both = hm.PlacementProblem(scenario)
    both.subject_to_pairs(_separation, name="separation")
    both.subject_to(_keep_out, name="keep_out_ewr")
    return {"unconstrained": plain, "pair": pair, "pair + per-HAPS": both}


def _numpy_feasible(configuration: np.ndarray, keep_out: bool) -> bool:
    """The user constraints checked independently of CasADi, within the tolerance."""
    gaps_m = np.linalg.norm(configuration[:, None] - configuration[None], axis=-1)
    pairs_ok = np.all(gaps_m[np.triu_indices(len(configuration), 1)] >= SEPARATION_M - 1e-4)
    horizontal_m = np.linalg.norm((configuration - _EWR_ECEF) @ _EWR_HORIZONTAL.T, axis=-1)
    return bool(pairs_ok and (not keep_out or np.all(horizontal_m >= KEEP_OUT_M - 1e-4)))


def _all_feasible(problem: hm.PlacementProblem, result: hm.Result, keep_out: bool) -> bool:
    members = [c.ecef_m for c in result.pareto]
    by_set = all(problem.is_feasible(c) for c in members)
    return by_set and all(_numpy_feasible(c, keep_out) for c in members)


def _same(a: hm.Result, b: hm.Result) -> bool:
    keys = ("X", "counts", "F", "CV")
    return all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in keys)


def main() -> int:
    """Run the benchmark, print its figures; 1 when a final member is infeasible or the
    repeats differ."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--pop-size", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    options = {"seed": args.seed, "pop_size": args.pop_size, "generations": args.generations}

    problems = _problems(hm.Scenario.load(DEMO))
    for problem in problems.values():  # warm-up: kernels, caches, row functions, solvers
        hm.solve(problem, "asdnsga2", seed=args.seed + 1, pop_size=40, generations=4)
    times_s: dict[str, list[float]] = {name: [] for name in problems}
    paths = {name: dict.fromkeys(REPAIR_PATHS, 0) for name in problems}
    results: dict[str, hm.Result] = {}
    identical = True
    for _ in range(args.repeats):
        for name, problem in problems.items():
            before = dict(repair_tally(problem.constraints))
            t0 = time.perf_counter()
            result = hm.solve(problem, "asdnsga2", **options)
            times_s[name].append(time.perf_counter() - t0)
            identical &= name not in results or _same(results[name], result)
            results[name] = result
            after = repair_tally(problem.constraints)
            for path in REPAIR_PATHS:
                paths[name][path] += after[path] - before[path]

    print(
        f"demo scenario, asdnsga2, population {args.pop_size} x {args.generations} "
        f"generations, seed {args.seed}; median of {args.repeats} interleaved runs "
        f"(feasibility tolerance {FEASIBILITY_TOL:g})"
    )
    reference_s = statistics.median(times_s["unconstrained"])
    header = f"{'problem':<17}{'wall s':>8}{'ratio':>8}  " + " ".join(
        f"{p:>11}" for p in REPAIR_PATHS
    )
    print(header + "   final members feasible")
    failed = False
    for name, problem in problems.items():
        median_s = statistics.median(times_s[name])
        counts = " ".join(f"{paths[name][p] // args.repeats:>11}" for p in REPAIR_PATHS)
        if name == "unconstrained":
            feasible = "n/a (no user constraints)"
        else:
            ok = _all_feasible(problem, results[name], keep_out="per-HAPS" in name)
            failed |= not ok
            feasible = f"{'yes' if ok else 'NO'} ({len(results[name].pareto)} members)"
        print(f"{name:<17}{median_s:>8.2f}{median_s / reference_s:>7.2f}x  {counts}   {feasible}")
    print("repair paths: children per run; closed form = feasible once clipped into the chart")
    print(f"repeated runs bit-identical: {'yes' if identical else 'NO'}")
    failed |= not identical
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
