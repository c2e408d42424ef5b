"""The three-pass objective kernel gives the bits of the fused per-receiver loop it replaced.

The reference below is that loop, kept verbatim (receivers outside, HAPS inside, the 10 terms
summed in registers, the skyline read as (R, 360)), compiled with the same flags, inside the
same parallel population kernel. Besides the PEB itself, two probes reach values the PEB
hides: the sine of each elevation, recovered bit for bit by bisection on a constant skyline
(a last-bit difference there would flip a LOS decision only on rare inputs), and the azimuth
bin of HAPS placed within a few ulps of a bin edge.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from hapsmodel.gnss import geodesy
from hapsmodel.gnss.peb import SatelliteFim, snapshot_mean
from hapsmodel.model.objective.kernel import (
    _BIN_BASE,
    _BIN_EDGE,
    _TABLE_CELLS,
    ReceiverSet,
    population_objective,
    population_objective_reference,
)
from hapsmodel.model.problem import PlacementProblem, Population
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.snapshots import satellite_fim

_FASTMATH = {"nsz", "arcp", "contract"}  # the objective kernel's flags (no reassoc)


@numba.njit(inline="always", fastmath=_FASTMATH)
def _azimuth_bin(east, north, base, edge):  # type: ignore[no-untyped-def]
    ax, ay = abs(north), abs(east)
    big, small = max(ax, ay), min(ax, ay)
    a = small / big if big > 0.0 else 0.0
    cell = min(int(a * _TABLE_CELLS), _TABLE_CELLS - 1)
    j = base[cell] + (1 if a >= edge[cell] else 0)
    phi = j if ax >= ay else 90 - j
    if north >= 0.0:
        k = phi if east >= 0.0 else 360 - phi
    else:
        k = 180 - phi if east >= 0.0 else 180 + phi
    return k % 360


@numba.njit(fastmath=_FASTMATH, cache=True)
def _fused_terms(pos, count, rx, enu, sin_sky, sin_mask, psi_los, psi_nlos, out):  # type: ignore[no-untyped-def]
    bin_base, bin_edge = _BIN_BASE, _BIN_EDGE
    for r in range(rx.shape[1]):
        rx0, rx1, rx2 = rx[0, r], rx[1, r], rx[2, r]
        e0, e1, e2 = enu[0, r], enu[1, r], enu[2, r]
        n0, n1, n2 = enu[3, r], enu[4, r], enu[5, r]
        u0, u1, u2 = enu[6, r], enu[7, r], enu[8, r]
        a00 = a01 = a02 = a11 = a12 = a22 = b0 = b1 = b2 = c = 0.0
        for h in range(count):
            dx, dy, dz = pos[h, 0] - rx0, pos[h, 1] - rx1, pos[h, 2] - rx2
            inv = 1.0 / np.sqrt(dx * dx + dy * dy + dz * dz)
            ux, uy, uz = dx * inv, dy * inv, dz * inv
            sin_el = u0 * ux + u1 * uy + u2 * uz
            if sin_el < sin_mask:
                continue
            east = e0 * ux + e1 * uy + e2 * uz
            north = n0 * ux + n1 * uy + n2 * uz
            k = _azimuth_bin(east, north, bin_base, bin_edge)
            w = psi_los if sin_el > sin_sky[r, k] else psi_nlos
            wx, wy, wz = w * ux, w * uy, w * uz
            a00 += wx * ux
            a01 += wx * uy
            a02 += wx * uz
            a11 += wy * uy
            a12 += wy * uz
            a22 += wz * uz
            b0 += wx
            b1 += wy
            b2 += wz
            c += w
        out[0, r], out[1, r], out[2, r], out[3, r], out[4, r] = a00, a01, a02, a11, a12
        out[5, r], out[6, r], out[7, r], out[8, r], out[9, r] = a22, b0, b1, b2, c


@numba.njit(parallel=True, fastmath=_FASTMATH, cache=True)
def _fused_kernel(  # type: ignore[no-untyped-def]
    sat, pos, counts, rx, enu, sin_sky, sin_mask, psi_los, psi_nlos, gdop, per_receiver, mean, each
):
    for p in numba.prange(pos.shape[0]):
        hc = np.empty((10, rx.shape[1]))
        _fused_terms(pos[p], counts[p], rx, enu, sin_sky, sin_mask, psi_los, psi_nlos, hc)
        out_each = each[p] if per_receiver else each[0]
        mean[p] = snapshot_mean(sat, hc, gdop, per_receiver, out_each)


def _fused(
    sat: SatelliteFim,
    rx: ReceiverSet,
    pop: Population,
    psi: tuple[float, float],
    mask_deg: float = 10.0,
    gdop: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and per-receiver values of the reference kernel."""
    n = len(pop)
    mean, each = np.empty(n), np.empty((n, sat.n_snapshots, sat.n_receivers))
    sin_mask = float(np.sin(np.radians(mask_deg)))
    args = (rx.ecef_m, rx.enu_rows, rx.sin_skyline, sin_mask, float(psi[0]), float(psi[1]))
    _fused_kernel(sat.terms, pop.positions_ecef_m, pop.counts, *args, gdop, True, mean, each)
    return mean, each


def _new(
    sat: SatelliteFim,
    rx: ReceiverSet,
    pop: Population,
    psi: tuple[float, float],
    mask_deg: float = 10.0,
    gdop: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    return population_objective(
        sat, rx, pop.positions_ecef_m, pop.counts, *psi, mask_deg, gdop=gdop, per_receiver=True
    )


@pytest.fixture(scope="module")
def demo_problem(demo: Scenario) -> PlacementProblem:
    return PlacementProblem(demo, haps_availability="receiver")  # exercises the HAPS mask


def _population(prob: PlacementProblem, n: int, seed: int) -> Population:
    """0..8 HAPS in the chart and beyond it: low elevations (masked for some receivers) and
    altitudes outside the band."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 9, n)
    configs = []
    for c in counts:
        az, el = rng.uniform(0, 360, c), rng.uniform(0.0, 90.0, c) ** rng.uniform(0.4, 1.0)
        configs.append(prob.haps_at(az, el, rng.uniform(5e3, 30e3, c)))
    return Population.from_configurations(configs, width=8)


def test_objective_is_bit_identical_to_the_fused_loop(demo_problem: PlacementProblem) -> None:
    prob = demo_problem
    psi = prob.errors.information_weights()
    rx, haps_psi = prob.receivers, (psi.haps_los, psi.haps_nlos)
    for seed in range(2):
        pop = _population(prob, 40, seed)
        for sat, weights, gdop in (
            (prob.objective_data.satellites, haps_psi, False),
            (prob.gdop_data.satellites, (1, 1), True),
        ):
            new_mean, new_each = _new(sat, rx, pop, weights, gdop=gdop)
            ref_mean, ref_each = _fused(sat, rx, pop, weights, gdop=gdop)
            np.testing.assert_array_equal(new_mean, ref_mean)
            np.testing.assert_array_equal(new_each, ref_each)
        np.testing.assert_array_equal(prob.evaluate(pop).objective_m, ref_mean_peb(prob, pop))
        center = PlacementProblem(prob.scenario)  # the method's rule: every HAPS available
        expected, _ = _fused(prob.objective_data.satellites, rx, pop, haps_psi, mask_deg=-90.0)
        np.testing.assert_array_equal(center.evaluate(pop).objective_m, expected)
    # the populations exercise the mask, both LOS outcomes and empty configurations
    sin_el, los = _numpy_geometry(prob, _population(prob, 40, 0))
    assert np.any(sin_el < np.sin(np.radians(10.0))) and 0.05 < los.mean() < 0.95


def ref_mean_peb(prob: PlacementProblem, pop: Population) -> np.ndarray:
    psi = prob.errors.information_weights()
    return _fused(
        prob.objective_data.satellites, prob.receivers, pop, (psi.haps_los, psi.haps_nlos)
    )[0]


def _numpy_geometry(prob: PlacementProblem, pop: Population) -> tuple[np.ndarray, np.ndarray]:
    """Sine of the elevation and LOS flag of every active (HAPS, receiver) pair."""
    rx = prob.receivers
    pos = pop.positions_ecef_m[np.arange(8)[None] < pop.counts[:, None]]
    los_vec = pos[:, :, None] - rx.ecef_m[None]
    unit = los_vec / np.linalg.norm(los_vec, axis=1, keepdims=True)
    sin_el = np.einsum("kr,hkr->hr", rx.enu_rows[6:9], unit)
    east = np.einsum("kr,hkr->hr", rx.enu_rows[0:3], unit)
    north = np.einsum("kr,hkr->hr", rx.enu_rows[3:6], unit)
    az_bin = np.floor(np.degrees(np.arctan2(east, north)) + 0.5).astype(int) % 360
    los = sin_el > rx.sin_skyline[np.arange(rx.n)[None], az_bin]
    return sin_el, los


def _constant_skyline(rx: ReceiverSet, sin_threshold: np.ndarray) -> ReceiverSet:
    sky = np.repeat(sin_threshold[:, None], 360, axis=1)
    return ReceiverSet(rx.ecef_m, rx.enu_rows, sky, np.degrees(np.arcsin(sky)))


def _sine_probe(kernel, sat: SatelliteFim, rx: ReceiverSet, pos: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The exact sine of the elevation of one HAPS the kernel compares with each receiver's
    skyline: the smallest constant skyline that makes the receiver NLOS, by bisection on the
    ordered bit patterns of the doubles in [0, 1]."""
    pop, psi = Population(pos[None, None], np.array([1])), (1 / 49, 1 / 300)
    all_los = kernel(sat, _constant_skyline(rx, np.full(rx.n, -1.0)), pop, psi, -90.0)[1][0, 0]
    lo = np.full(rx.n, np.float64(0.0).view(np.int64))
    hi = np.full(rx.n, np.float64(1.0).view(np.int64))
    while np.any(hi - lo > 1):
        mid = lo + (hi - lo) // 2
        each = kernel(sat, _constant_skyline(rx, mid.view(np.float64)), pop, psi, -90.0)
        is_los = each[1][0, 0] == all_los
        lo, hi = np.where(is_los, mid, lo), np.where(is_los, hi, mid)
    return hi.view(np.float64)


def test_elevation_sines_are_bit_identical(demo: Scenario) -> None:
    roi = np.flatnonzero(demo.roi)[::10]
    rx = ReceiverSet.from_arrays(demo.receivers_ecef_m[roi], demo.skyline_el_deg[roi])
    sat = satellite_fim(rx.ecef_m.T, rx.skyline_el_deg, demo.sat_ecef_m[demo.worst_epochs[:1]],
                        demo.errors.information_weights())  # fmt: skip
    rng = np.random.default_rng(5)
    positions = geodesy.point_at_azimuth_elevation(
        demo.center_lla, rng.uniform(0, 360, 3), rng.uniform(15, 90, 3), rng.uniform(18e3, 22e3, 3)
    )
    for pos in positions:
        new, ref = _sine_probe(_new, sat, rx, pos), _sine_probe(_fused, sat, rx, pos)
        np.testing.assert_array_equal(new, ref)
        los_vec = pos - rx.ecef_m.T
        sin_el = np.einsum("kr,rk->r", rx.enu_rows[6:9], los_vec) / np.linalg.norm(los_vec, axis=1)
        np.testing.assert_allclose(new, sin_el, rtol=0, atol=1e-15)  # the probe finds the sine


def test_azimuth_bins_at_bin_edges_are_identical(demo: Scenario) -> None:
    """HAPS within 1e-12..1e-9 deg of a bin edge as seen from one receiver each, skylines that
    block odd bins only: the bin decides LOS, and the last bits of east and north decide the
    bin."""
    roi = np.flatnonzero(demo.roi)[:24]
    sky = np.zeros((roi.size, 360))
    sky[:, 1::2] = 89.0
    rx = ReceiverSet.from_arrays(demo.receivers_ecef_m[roi], sky)
    lla = np.column_stack(geodesy.ecef_to_lla(rx.ecef_m.T))
    rng = np.random.default_rng(8)
    offsets = (-1e-9, -1e-11, -1e-12, 0.0, 1e-12, 1e-11, 1e-9)
    configs, owners = [], []
    for r in range(roi.size):
        edge = rng.integers(0, 360) + 0.5
        for offset in offsets:
            configs.append(geodesy.point_at_azimuth_elevation(lla[r], edge + offset, 40.0, 20e3))
            owners.append(r)
    pop = Population.from_configurations([c[None] for c in configs])
    sat = satellite_fim(rx.ecef_m.T, sky, demo.sat_ecef_m[demo.worst_epochs[:1]],
                        demo.errors.information_weights())  # fmt: skip
    new, ref = _new(sat, rx, pop, (1 / 49, 1 / 300)), _fused(sat, rx, pop, (1 / 49, 1 / 300))
    np.testing.assert_array_equal(new[1], ref[1])
    own = new[1][np.arange(len(owners)), 0, owners].reshape(roi.size, len(offsets))
    assert np.all(own[:, 0] != own[:, -1])  # the two sides of each edge differ


def test_objective_equals_the_per_receiver_reference(demo: Scenario) -> None:
    roi = np.flatnonzero(demo.roi)[::40]
    rx, sky = demo.receivers_ecef_m[roi], demo.skyline_el_deg[roi]
    psi = demo.errors.information_weights()
    sats = demo.sat_ecef_m[demo.worst_epochs[:2]]
    prob = PlacementProblem(demo)
    pop = _population(prob, 6, seed=4)
    pop = Population.from_configurations([pop.configuration(i) for i in range(6)] + [[]])
    fast = population_objective(
        satellite_fim(rx, sky, sats, psi), ReceiverSet.from_arrays(rx, sky),
        pop.positions_ecef_m, pop.counts, psi.haps_los, psi.haps_nlos,
    )  # fmt: skip
    ref = population_objective_reference(
        rx, sky, sats, (psi.sat_los, psi.sat_nlos), (psi.haps_los, psi.haps_nlos),
        [pop.configuration(i) for i in range(len(pop))],
    )  # fmt: skip
    np.testing.assert_allclose(fast, ref, rtol=1e-9)
