"""Benchmark: Greedy-Add's candidate evaluation on Wall Street, and the projected full run.

Builds the Wall Street scenario (``../shared/data``), places two HAPS (a step in the middle
of a greedy run), and times, on slices of the method's full grid (0.1 deg x 0.1 deg x 1 km,
14.4 M candidates), all measured in this run:

* the rank-one kernel (:func:`hapsmodel.model.objective.rank_one.candidate_means`): candidate x
  receiver x snapshot updates per second, in float64 and screened (float32 updates, what the default
  ``precision="mixed"`` scans the grid with), and the screening's largest relative error;
* the straightforward reference: every candidate's configuration through
  ``PlacementProblem.avg_peb`` (the FIM rebuilt from every source, closed-form PEB), and the
  ratio of the two rates;
* the projected wall time of the exhaustive run, 14.4 M candidates x 8 steps, from the
  screened and the float64 kernels' measured rates (goal <= 20 minutes on 2 cores);
* with ``--dask``: one greedy step on Wall Street (a 1 x 0.5 deg x 1 km grid, 8 chunks) on a
  Dask LocalCluster of 1 worker and of 2 workers, one thread each (numba too), and the
  speed-up (goal >= 1.7x on 2 cores);
* with ``--agreement DEG``: exhaustive greedy on a DEG x DEG x 1 km grid against the
  coarse-to-fine mode (``refine`` 3, 5 and 10): evaluations, wall time, the chosen average PEB
  per count and how many steps chose the exhaustive candidate.

Run from the repository root: ``python -m benchmarks.bench_greedy`` (``--slice`` and
``--reference`` set the slice sizes).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numba
import numpy as np

from benchmarks._shared_data import shared_data
from hapsmodel import PlacementProblem, Result, solve
from hapsmodel.executor import make_executor
from hapsmodel.model.grid import CandidateGrid
from hapsmodel.model.objective.rank_one import CurrentFim, candidate_means
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.spec import load_spec
from hapsmodel.solvers.run import run

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml"
STEPS, GOAL_MIN = 8, 20.0


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slice", type=int, default=200_000, help="candidates for the kernel")
    parser.add_argument("--reference", type=int, default=2_000, help="candidates, reference")
    parser.add_argument("--agreement", type=float, default=0.0, help="grid step (deg) to compare")
    parser.add_argument("--dask", action="store_true", help="time a step on 1 and 2 workers")
    args = parser.parse_args()
    shared_data()
    prob = PlacementProblem(build_scenario(load_spec(SPEC)))
    grid = CandidateGrid.for_region(prob.region)
    psi = prob.errors.information_weights()
    weights = (psi.haps_los, psi.haps_nlos, prob.haps_mask_deg)
    chosen = prob.haps_at(np.array([0.0, 180.0]), np.array([60.0, 45.0]), np.array([20e3, 20e3]))
    current = CurrentFim.with_haps(
        prob.objective_data.satellites.terms, prob.receivers, chosen, *weights
    )
    rng = np.random.default_rng(0)
    picks = np.sort(rng.choice(len(grid), args.slice, replace=False))
    candidates = grid.position(picks)
    cells = prob.receivers.n * prob.snapshot_indices.size
    rates, runs = {}, {}
    for screen in (False, True):
        candidate_means(current, prob.receivers, candidates[:10], *weights, screen=screen)
        t0 = time.perf_counter()
        runs[screen] = candidate_means(current, prob.receivers, candidates, *weights, screen=screen)
        rates[screen] = args.slice * cells / (time.perf_counter() - t0)
    values, screen_error = runs[False], np.max(np.abs(runs[True] / runs[False] - 1.0))

    subset = candidates[: args.reference]
    configurations = [np.vstack([chosen, p[None]]) for p in subset]
    prob.avg_peb(configurations[:2])
    t0 = time.perf_counter()
    reference = prob.avg_peb(configurations)
    reference_s = time.perf_counter() - t0
    reference_rate = args.reference * cells / reference_s
    agree = np.max(np.abs(values[: args.reference] / reference - 1.0))

    print(
        f"Wall Street: {prob.receivers.n} ROI receivers x {prob.snapshot_indices.size} "
        f"snapshots; grid {len(grid):,} candidates; numba threads {numba.get_num_threads()}"
    )
    print(f"rank-one kernel, float64  : {rates[False]:.3g} updates/s ({args.slice:,} candidates)")
    print(f"rank-one kernel, screened : {rates[True]:.3g} updates/s (largest relative error "
          f"{screen_error:.1e})")  # fmt: skip
    print(f"reference                 : {reference_rate:.3g} updates/s ({args.reference:,} "
          "candidates)")  # fmt: skip
    for screen, label in ((False, "float64 "), (True, "screened")):
        print(f"ratio {label}            : {rates[screen] / reference_rate:.1f}x")
    print(f"float64 vs reference: largest relative difference {agree:.1e}")
    for screen, label in ((True, "mixed precision (default)"), (False, "float64")):
        minutes = len(grid) * STEPS * cells / rates[screen] / 60.0
        print(
            f"projected exhaustive run, {label} ({len(grid):,} x {STEPS} steps): "
            f"{minutes:.1f} min (goal <= {GOAL_MIN:.0f} min)"
        )
    if args.agreement > 0:
        _agreement(prob, args.agreement)
    if args.dask:
        _dask_speedup(prob)


def _dask_speedup(prob: PlacementProblem) -> None:
    """One greedy step on Dask LocalClusters of 1 and 2 single-threaded workers."""
    os.environ["NUMBA_NUM_THREADS"] = "1"  # inherited by the worker processes
    one_step = PlacementProblem(prob.scenario, n_min=1, n_max=1)
    options = {"az_step_deg": 1.0, "el_step_deg": 0.5, "alt_step_m": 1000.0, "chunk_size": 36_000}
    seconds, results = {}, {}
    for workers in (1, 2):
        with make_executor(workers=workers) as executor:
            warm = {**options, "az_step_deg": 90.0, "chunk_size": 50}  # every worker compiles
            run(one_step, ["greedy"], warm, executor=executor)
            t0 = time.perf_counter()
            results[workers] = run(one_step, ["greedy"], options, executor=executor)["greedy"]
            seconds[workers] = time.perf_counter() - t0
    same = np.array_equal(results[1].X, results[2].X) and np.array_equal(results[1].F, results[2].F)
    print(
        f"greedy step on Dask (288,000 candidates in 8 chunks, 1 thread per worker): 1 worker "
        f"{seconds[1]:.1f} s, 2 workers {seconds[2]:.1f} s, speed-up "
        f"{seconds[1] / seconds[2]:.2f}x (goal >= 1.7x); same result: {'yes' if same else 'NO'}"
    )


def _agreement(prob: PlacementProblem, step_deg: float) -> None:
    """Exhaustive greedy vs coarse-to-fine on one grid: PEB per count and matching choices."""
    grid = {"az_step_deg": step_deg, "el_step_deg": step_deg, "alt_step_m": 1000.0}
    runs = {}
    for refine in (1, 3, 5, 10):
        t0 = time.perf_counter()
        runs[refine] = (solve(prob, "greedy", refine=refine, **grid), time.perf_counter() - t0)
    exhaustive = runs[1][0]
    print(f"agreement on a {step_deg} x {step_deg} deg x 1 km grid (refine 1 = exhaustive):")
    header = f"{'refine':>6} {'evaluations':>12} {'wall s':>8} {'same choices':>13}"
    print(header + "  PEB per count (m)")
    for refine, (result, wall_s) in runs.items():
        same = _same_prefix(result, exhaustive)
        pebs = " ".join(f"{v:.3f}" for v in result.F[:, 0])
        counts = f"{refine:>6} {result.n_evaluations:>12,} {wall_s:>8.1f}"
        print(f"{counts} {same:>9}/{len(result.F)}    {pebs}")


def _same_prefix(result: Result, exhaustive: Result) -> int:
    """Steps (from the first) whose chosen HAPS equal the exhaustive run's."""
    a = max(result.pareto, key=lambda c: len(c.ecef_m)).ecef_m
    b = max(exhaustive.pareto, key=lambda c: len(c.ecef_m)).ecef_m
    same = np.all(np.isclose(a, b, rtol=0.0, atol=1e-3), axis=1)
    return int(np.argmin(same)) if not same.all() else len(same)


if __name__ == "__main__":
    main()
