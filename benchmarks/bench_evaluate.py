"""Benchmark: the objective path on the Wall Street scenario, population 100.

Builds the Wall Street scenario from the real NYC footprints and TLEs (``../shared/data``),
draws a fixed random population of 100 configurations with 1..8 HAPS in the search chart,
and times what a solver calls per generation, ``HapsSearchProblem.evaluate`` (chart decoding,
population checks, constraint amounts, HAPS geometry, availability, LOS, FIM and PEB over the
10 worst snapshots of every ROI receiver), and its parts. Prints, all measured in this run:

* evaluations per second of the whole path, and the split: decoding, constraints, kernel
  (``PlacementProblem.avg_peb``) and the rest;
* the FIM limit of this machine: the FIM/PEB kernel alone on precomputed HAPS geometry
  (``peb.population_peb``, as ``bench_peb``) for the same receivers, snapshots and
  population (its unit vectors and weights padded to 8 HAPS), and the whole path's rate as
  a fraction of it - what the path could reach if geometry, constraints and decoding were
  free;
* the slow per-receiver reference (``np.linalg.inv`` per receiver and snapshot) and the
  largest relative difference from it.

The target is 30,000 evaluations per second for the whole path. Run from the repository
root: ``python -m benchmarks.bench_evaluate``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

from benchmarks._shared_data import shared_data
from hapsmodel import PlacementProblem
from hapsmodel.gnss import peb
from hapsmodel.model.problem import Population
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.sources import source_geometry
from hapsmodel.scenario.spec import load_spec
from hapsmodel.solvers.search import HapsSearchProblem

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml"
POPULATION, TARGET_PER_S = 100, 30_000


def _chart_population(prob: PlacementProblem, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Chart blocks (P, n_max, 3), NaN-padded, and counts of a random population."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(prob.count_bounds[0], prob.count_bounds[1] + 1, POPULATION)
    X = np.full((POPULATION, prob.count_bounds[1], 3), np.nan)
    for i, c in enumerate(counts):
        X[i, :c] = np.column_stack([rng.uniform(-1, 1, (c, 2)), rng.uniform(0, 1, c)])
    return X, counts


def _haps_geometry(prob: PlacementProblem, pop: Population) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (P, H, R, 3) and weights (P, H, R) of the population's HAPS, 0-padded."""
    rx = prob.receivers
    psi = prob.errors.information_weights()
    unit = np.zeros((len(pop), pop.positions_ecef_m.shape[1], rx.n, 3))
    weight = np.zeros(unit.shape[:-1])
    for i in range(len(pop)):
        config = pop.configuration(i)
        geo = source_geometry(rx.ecef_m.T, rx.skyline_el_deg, config, prob.haps_mask_deg)
        unit[i, : len(config)] = np.swapaxes(geo.unit, 0, 1)
        w = np.where(geo.los, psi.haps_los, psi.haps_nlos) * geo.available
        weight[i, : len(config)] = w.T
    return unit, weight


def _median_s(parts: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median seconds of each part, the parts timed in turn within every repeat so that a
    busy machine slows them alike."""
    times: dict[str, list[float]] = {name: [] for name in parts}
    for _ in range(repeats):
        for name, fn in parts.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: float(np.median(t)) for name, t in times.items()}


def _rate(seconds: float) -> str:
    return f"{POPULATION / seconds:8.0f} evaluations/s ({seconds * 1e3:6.2f} ms per population)"


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed calls of each part")
    parser.add_argument("--reference", type=int, default=2, help="individuals in the reference")
    args = parser.parse_args()

    shared_data()
    scn = build_scenario(load_spec(SPEC))
    prob = PlacementProblem(scn)
    search = HapsSearchProblem(prob)
    X, counts = _chart_population(prob, seed=7)
    pop = Population(search.positions(X, counts), counts.astype(np.int64))
    unit, weight = _haps_geometry(prob, pop)
    sat = prob.satellite_terms(prob.snapshot_indices)
    search.evaluate(X, counts)  # caches and compiled kernels warm
    peb.population_peb(sat, unit, weight)

    parts = {
        "whole path": lambda: search.evaluate(X, counts),
        "decoding": lambda: search.positions(X, counts),
        "constraints": lambda: prob.constraints.violations(pop.positions_ecef_m, pop.counts),
        "kernel": lambda: prob.avg_peb(pop),
        "FIM limit": lambda: peb.population_peb(sat, unit, weight),
    }
    seconds = _median_s(parts, args.repeats)
    rest_s = seconds["whole path"] - sum(seconds[k] for k in ("decoding", "constraints", "kernel"))

    configs = [pop.configuration(i) for i in range(args.reference)]
    start = time.perf_counter()
    ref = prob.avg_peb_reference(configs)
    ref_s = time.perf_counter() - start
    agree = np.max(np.abs(ref / prob.avg_peb(configs) - 1.0))

    print(
        f"Wall Street: {prob.receivers.n} ROI receivers x {prob.snapshot_indices.size} "
        f"snapshots x {len(scn.sat_names)} satellites; population {POPULATION}, mean "
        f"{counts.mean():.2f} HAPS; numba threads {numba.get_num_threads()}"
    )
    print(f"whole path (search.evaluate) : {_rate(seconds['whole path'])}")
    for name in ("decoding", "constraints", "kernel"):
        share = seconds[name] / seconds["whole path"]
        print(f"  {name:27s}: {seconds[name] * 1e3:6.2f} ms ({share:4.0%})")
    print(f"  {'rest (checks, assembly)':27s}: {rest_s * 1e3:6.2f} ms")
    print(f"kernel only (avg_peb)        : {_rate(seconds['kernel'])}")
    print(f"FIM limit (peb kernel alone) : {_rate(seconds['FIM limit'])}")
    print(
        f"whole path / FIM limit       : {seconds['FIM limit'] / seconds['whole path']:8.2f} "
        f"(target {TARGET_PER_S} evaluations/s: "
        f"{POPULATION / seconds['whole path'] / TARGET_PER_S:.2f} of it)"
    )
    print(
        f"per-receiver reference       : {len(configs) / ref_s:8.3f} evaluations/s "
        f"(relative difference {agree:.1e}; whole path "
        f"{(POPULATION / seconds['whole path']) / (len(configs) / ref_s):.0f}x faster)"
    )


if __name__ == "__main__":
    main()
