"""Benchmark: the objective with the ROI receivers in shards on Dask, against one call.

Builds the Wall Street scenario (``../shared/data``) and evaluates one population of 100
random configurations (1 to 8 HAPS) of its 935 ROI receivers x 10 worst snapshots:

* in one kernel call in this process, numba with 1 thread (the reference of this run);
* in shards of ``--shard`` receivers on a Dask ``LocalCluster`` of 1 and of 2 single-threaded
  workers, after one warm-up evaluation (scatter and compilation);

and prints the seconds per evaluation, the speed-up of 2 workers over 1, the overhead of
sharding on one worker against the one-call reference, and whether the 1- and 2-worker
values are bit-identical. Wall Street's ROI is small for sharding: the per-call round trip is
a larger share than it would be for a city-scale ROI (docs/scaling.md).

Run from the repository root: ``python -m benchmarks.bench_shards``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

os.environ["NUMBA_NUM_THREADS"] = "1"  # this process and the workers it starts, before numba

from benchmarks._shared_data import shared_data
from hapsmodel import PlacementProblem
from hapsmodel.build import build_scenario
from hapsmodel.executor import make_executor
from hapsmodel.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml"


def _population(prob: PlacementProblem, size: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [
        prob.haps_at(rng.uniform(0, 360, n), rng.uniform(15, 85, n), rng.uniform(18e3, 22e3, n))
        for n in rng.integers(1, 9, size)
    ]


def _seconds(prob: PlacementProblem, population: list[np.ndarray], repeats: int) -> float:
    prob.avg_peb(population)  # warm-up: compile, scatter
    t0 = time.perf_counter()
    for _ in range(repeats):
        prob.avg_peb(population)
    return (time.perf_counter() - t0) / repeats


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shard", type=int, default=240, help="receivers per shard")
    parser.add_argument("--repeats", type=int, default=10, help="evaluations timed")
    args = parser.parse_args()
    shared_data()
    prob = PlacementProblem(build_scenario(load_spec(SPEC)))
    population = _population(prob, 100)
    one_call = _seconds(prob, population, args.repeats)
    seconds, values = {}, {}
    for workers in (1, 2):
        with make_executor(workers=workers) as executor:
            prob.distribute(executor, args.shard)
            seconds[workers] = _seconds(prob, population, args.repeats)
            values[workers] = prob.avg_peb(population)
        prob.distribute(None)
    shards = len(range(0, prob.receivers.n, args.shard))
    print(
        f"Wall Street: {prob.receivers.n} ROI receivers x {prob.snapshot_indices.size} "
        f"snapshots, 100 configurations, {shards} shards of {args.shard}"
    )
    print(f"one call, 1 thread      : {one_call * 1e3:.1f} ms per evaluation")
    print(f"shards, 1 Dask worker   : {seconds[1] * 1e3:.1f} ms "
          f"(overhead {seconds[1] / one_call - 1:+.0%} against one call)")  # fmt: skip
    print(f"shards, 2 Dask workers  : {seconds[2] * 1e3:.1f} ms "
          f"(speed-up {seconds[1] / seconds[2]:.2f}x over 1 worker)")  # fmt: skip
    print(f"1 and 2 workers bit-identical: {np.array_equal(values[1], values[2])}")


if __name__ == "__main__":
    main()
