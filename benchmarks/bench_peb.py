"""Benchmark: the fast batched PEB kernel against the numpy ``np.linalg.inv`` reference.

A Wall-Street-sized case with random but fixed (seeded) geometry: 10 snapshots x 932
receivers x 10 satellites (about 70 % available) x 4 HAPS, population 100. Prints
receiver-snapshot FIMs per second of

* the fast kernel (``hapsmodel.gnss.peb.population_peb``), median over repeats after warm-up;
* the plain reference (``population_reference``: einsum FIMs, condition check, inverse);
* bare ``np.linalg.inv`` of prebuilt 4x4 FIMs (the least a numpy user would do),

and the ratios, all measured in this run. It then times the once-per-problem satellite-term
precompute with three GNSS clocks (GPS + Galileo + BeiDou, 10 satellites each, on the same
snapshots and receivers: ``hapsmodel.scenario.snapshots.reduced_terms``) against the single-clock
``fim_terms`` of the same 30 satellites, and the kernel on the reduced terms (the same kernel:
the clocks are eliminated before it). Run from the repository root:
``python -m benchmarks.bench_peb``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numba
import numpy as np

from hapsmodel.gnss import peb
from hapsmodel.scenario.snapshots import reduced_terms

N_SNAPSHOTS, N_RECEIVERS, N_SATS, N_HAPS, N_POP = 10, 932, 10, 4, 100


def _unit_vectors(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    az = rng.uniform(0.0, 2.0 * np.pi, shape)
    el = np.arcsin(rng.uniform(np.sin(np.radians(10.0)), 1.0, shape))
    return np.stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)], axis=-1)


def make_case(seed: int = 2024) -> dict[str, np.ndarray]:
    """Random but fixed geometry and baseline-like information weights (1/m^2)."""
    rng = np.random.default_rng(seed)
    sat_shape = (N_SNAPSHOTS, N_RECEIVERS, N_SATS)
    haps_shape = (N_POP, N_HAPS, N_RECEIVERS)
    sat_w = rng.choice([0.0, 1 / 100, 1 / 380], size=sat_shape, p=[0.3, 0.3, 0.4])
    haps_w = rng.choice([0.0, 1 / 49, 1 / 190], size=haps_shape, p=[0.1, 0.5, 0.4])
    return {
        "sat_unit": _unit_vectors(rng, sat_shape),
        "sat_weight": sat_w,
        "haps_unit": _unit_vectors(rng, haps_shape),
        "haps_weight": haps_w,
    }


def _median_seconds(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed calls of the fast kernel")
    parser.add_argument(
        "--ref-pop", type=int, default=10, help="individuals timed in the reference"
    )
    args = parser.parse_args()

    case = make_case()
    sat = peb.SatelliteFim.from_geometry(case["sat_unit"], case["sat_weight"])
    hu, hw = case["haps_unit"], case["haps_weight"]
    peb.population_peb(sat, hu, hw)  # compile (or load the cache) before timing
    fast_s = _median_seconds(lambda: peb.population_peb(sat, hu, hw), args.repeats)
    n_fast = N_POP * N_SNAPSHOTS * N_RECEIVERS

    k = args.ref_pop
    n_ref = k * N_SNAPSHOTS * N_RECEIVERS
    ref_s = _median_seconds(
        lambda: peb.population_reference(case["sat_unit"], case["sat_weight"], hu[:k], hw[:k]), 3
    )
    fims = peb.fim_reference(
        np.concatenate(
            [
                np.broadcast_to(case["sat_unit"], (k, *case["sat_unit"].shape)),
                np.swapaxes(hu[:k], 1, 2)[:, None].repeat(N_SNAPSHOTS, 1),
            ],
            axis=-2,
        ),
        np.concatenate(
            [
                np.broadcast_to(case["sat_weight"], (k, *case["sat_weight"].shape)),
                np.swapaxes(hw[:k], 1, 2)[:, None].repeat(N_SNAPSHOTS, 1),
            ],
            axis=-1,
        ),
    ).reshape(-1, 4, 4)
    eig = np.linalg.eigvalsh(fims)
    fims = fims[eig[:, 0] > peb.RCOND * eig[:, -1]]  # np.linalg.inv raises on singular ones
    inv_s = _median_seconds(lambda: np.linalg.inv(fims), 3)

    fast_rate, ref_rate, inv_rate = n_fast / fast_s, n_ref / ref_s, len(fims) / inv_s
    print(
        f"case: {N_SNAPSHOTS} snapshots x {N_RECEIVERS} receivers x {N_SATS} satellites x "
        f"{N_HAPS} HAPS, population {N_POP}; numba threads {numba.get_num_threads()} "
        f"({numba.threading_layer()})"
    )
    print(
        f"fast kernel        : {fast_rate:12.4g} receiver-snapshot FIMs/s "
        f"({fast_s * 1e3:.2f} ms per population)"
    )
    print(
        f"numpy reference    : {ref_rate:12.4g} FIMs/s (H^T W H + eigvalsh check + np.linalg.inv)"
    )
    print(f"bare np.linalg.inv : {inv_rate:12.4g} FIMs/s (inverse of prebuilt FIMs only)")
    print(f"ratio fast / reference          : {fast_rate / ref_rate:8.1f}x")
    print(f"ratio fast / bare np.linalg.inv : {fast_rate / inv_rate:8.1f}x")
    _multi_clock(hu, hw, args.repeats)


def _multi_clock(haps_unit: np.ndarray, haps_weight: np.ndarray, repeats: int) -> None:
    """Satellite terms with k = 3 clocks against k = 1, and the kernel on them."""
    rng = np.random.default_rng(2025)
    shape = (N_SNAPSHOTS, N_RECEIVERS, 3 * N_SATS)
    unit = _unit_vectors(rng, shape)
    weight = rng.choice([0.0, 1 / 100, 1 / 380], size=shape, p=[0.3, 0.3, 0.4])
    system = np.repeat(np.arange(3), N_SATS)
    runs = max(3, repeats // 10)
    one_s = _median_seconds(lambda: peb.fim_terms(unit, weight), runs)
    three_s = _median_seconds(lambda: reduced_terms(unit, weight, system), runs)
    sat = peb.SatelliteFim(reduced_terms(unit, weight, system))
    kernel_s = _median_seconds(lambda: peb.population_peb(sat, haps_unit, haps_weight), repeats)
    print(
        f"satellite terms, {3 * N_SATS} satellites: k = 1 clock {one_s * 1e3:.1f} ms, k = 3 "
        f"clocks (GPS+Galileo+BeiDou) {three_s * 1e3:.1f} ms, once per problem"
    )
    print(f"ratio precompute k = 3 / k = 1  : {three_s / one_s:8.1f}x")
    print(f"fast kernel on k = 3 terms      : {kernel_s * 1e3:8.2f} ms per population")


if __name__ == "__main__":
    main()
