"""Benchmark: the objective with the ROI receivers in shards on Dask, against one call.

Builds the Wall Street scenario (``../shared/data``) and, for a city-scale ROI, repeats its ROI
receivers (their satellite terms, positions and masks) ``--replicate`` times (20: about 19,000
receivers x 10 worst snapshots; the cost per receiver-snapshot is that of real receivers).
One population of 100 random configurations (1 to 8 HAPS) is evaluated:

* in one kernel call in this process, numba with 1 thread (the reference of this run);
* in shards of ``--shard`` receivers on a Dask ``LocalCluster`` of 1 and of 2 single-threaded
  workers, after one warm-up evaluation (scatter and compilation);

and it prints the seconds per evaluation, the speed-up of 2 workers over 1, the overhead of
sharding on one worker against the one-call reference, and whether the 1- and 2-worker
values are bit-identical. ``--replicate 1`` measures Wall Street's own small ROI, where the
per-task round trip of Dask is a large share.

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
from hapsmodel.executor import make_executor
from hapsmodel.gnss.peb import SatelliteFim
from hapsmodel.model.objective.data import ObjectiveData
from hapsmodel.model.objective.kernel import ReceiverSet
from hapsmodel.model.objective.receiver_shards import ReceiverShards
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.spec import load_spec

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml"


def _population(prob: PlacementProblem, size: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [
        prob.haps_at(rng.uniform(0, 360, n), rng.uniform(15, 85, n), rng.uniform(18e3, 22e3, n))
        for n in rng.integers(1, 9, size)
    ]


def _tiled(prob: PlacementProblem, copies: int) -> ObjectiveData:
    """The problem's objective data with its ROI repeated ``copies`` times."""
    data = prob.objective_data
    r = data.receivers
    receivers = ReceiverSet(
        np.tile(r.ecef_m, copies), np.tile(r.enu_rows, copies),
        np.tile(r.sin_skyline, (copies, 1)), np.tile(r.skyline_el_deg, (copies, 1)),
    )  # fmt: skip
    satellites = SatelliteFim(np.tile(data.satellites.terms, (1, 1, copies)))
    return data.with_satellites(satellites, receivers=receivers)


def _seconds(evaluate, repeats: int) -> tuple[float, np.ndarray]:  # type: ignore[no-untyped-def]
    values = evaluate()  # warm-up: compile, scatter
    t0 = time.perf_counter()
    for _ in range(repeats):
        evaluate()
    return (time.perf_counter() - t0) / repeats, values


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicate", type=int, default=20, help="copies of the ROI")
    parser.add_argument("--shard", type=int, default=2400, help="receivers per shard")
    parser.add_argument("--repeats", type=int, default=5, help="evaluations timed")
    args = parser.parse_args()
    shared_data()
    prob = PlacementProblem(build_scenario(load_spec(SPEC)))
    data = _tiled(prob, args.replicate)
    satellites, receivers = data.satellites, data.receivers
    population = prob.as_population(_population(prob, 100))
    pos, counts = population.positions_ecef_m, population.counts
    one_call, _ = _seconds(lambda: data.average_peb(pos, counts), args.repeats)
    seconds, values = {}, {}
    for workers in (1, 2):
        with make_executor(workers=workers) as executor:
            shards = ReceiverShards(data, executor, args.shard)
            seconds[workers], values[workers] = _seconds(
                lambda s=shards: s.avg_peb(pos, counts), args.repeats
            )
    print(
        f"Wall Street ROI x {args.replicate}: {receivers.n} receivers x "
        f"{satellites.n_snapshots} snapshots, 100 configurations, {len(shards.spans)} shards "
        f"of {args.shard}"
    )
    print(f"one call, 1 thread      : {one_call * 1e3:.1f} ms per evaluation")
    print(f"shards, 1 Dask worker   : {seconds[1] * 1e3:.1f} ms "
          f"(overhead {seconds[1] / one_call - 1:+.0%} against one call)")  # fmt: skip
    print(f"shards, 2 Dask workers  : {seconds[2] * 1e3:.1f} ms "
          f"(speed-up {seconds[1] / seconds[2]:.2f}x over 1 worker)")  # fmt: skip
    print(f"1 and 2 workers bit-identical: {np.array_equal(values[1], values[2])}")


if __name__ == "__main__":
    main()
