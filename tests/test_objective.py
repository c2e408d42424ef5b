"""The fused population objective against the slow per-receiver reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hapsmodel.gnss import geodesy
from hapsmodel.model.objective.kernel import (
    ReceiverSet,
    population_objective,
    population_objective_reference,
)
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.snapshots import satellite_fim

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"


def _random_population(scn: Scenario, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    counts = np.resize(np.arange(1, 9), n)
    az, el = rng.uniform(0, 360, (n, 8)), rng.uniform(5, 90, (n, 8))  # some below the mask
    pos = geodesy.point_at_azimuth_elevation(
        tuple(scn.center_lla), az, el, rng.uniform(18e3, 22e3, (n, 8))
    )
    return pos, counts


def _check(scn: Scenario, roi_subset: slice, n_pop: int, seed: int) -> None:
    rx = scn.receivers_ecef_m[scn.roi][roi_subset]
    sky = scn.skyline_el_deg[scn.roi][roi_subset]
    psi = scn.errors.information_weights()
    sats = scn.sat_ecef_m[scn.worst_epochs[:3]]
    sat = satellite_fim(rx, sky, sats, psi)
    pos, counts = _random_population(scn, n_pop, seed)
    fast = population_objective(
        sat, ReceiverSet.from_arrays(rx, sky), pos, counts, psi.haps_los, psi.haps_nlos
    )
    ref = population_objective_reference(
        rx,
        sky,
        sats,
        (psi.sat_los, psi.sat_nlos),
        (psi.haps_los, psi.haps_nlos),
        [pos[i, :c] for i, c in enumerate(counts)],
    )
    np.testing.assert_allclose(fast, ref, rtol=1e-9)
    assert np.all(np.isfinite(ref))


def test_objective_equals_reference_on_the_demo() -> None:
    _check(Scenario.load(DEMO_H5), slice(0, 60), 16, seed=1)


def test_objective_equals_reference_on_wall_street(shared_data: Path, tmp_path: Path) -> None:
    from hapsmodel.scenario.build import build_scenario
    from hapsmodel.scenario.spec import load_spec

    scn = build_scenario(
        load_spec(Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml")
    )
    _check(scn, slice(0, None, 25), 16, seed=2)


def test_azimuth_bin_edges_are_decided_exactly() -> None:
    """HAPS whose azimuth from the receiver sits within 1e-7 deg of a bin edge, where the mask
    jumps from 0 to 89 deg: the LOS decision (hence the PEB) must match the reference."""
    ref_lla = (40.7, -74.0, 1.5)
    rx = geodesy.lla_to_ecef(*ref_lla)[None]
    sky = np.zeros((1, 360))
    sky[0, 1::2] = 89.0  # odd bins blocked, even bins open
    sats = geodesy.point_at_azimuth_elevation(ref_lla, np.arange(0, 360, 45.0), 60.0, 2e7)[None]
    psi_sat, psi_haps = (1e-2, 2e-3), (1 / 49, 1 / 300)
    configs = []
    for edge in (0.5, 1.5, 100.5, 359.5):
        for offset in (-1e-7, 1e-7, -3e-5, 3e-5):
            configs.append(
                geodesy.point_at_azimuth_elevation(ref_lla, edge + offset, 30.0, 20e3)[None]
            )
    counts = np.ones(len(configs), np.int64)
    sat = satellite_fim(
        rx, sky, sats, type("Psi", (), {"sat_los": psi_sat[0], "sat_nlos": psi_sat[1]})()
    )
    fast = population_objective(
        sat, ReceiverSet.from_arrays(rx, sky), np.stack(configs), counts, *psi_haps
    )
    ref = population_objective_reference(rx, sky, sats, psi_sat, psi_haps, configs)
    np.testing.assert_allclose(fast, ref, rtol=1e-12)
    # the two sides of each edge really differ (so the test can fail)
    assert len(np.unique(np.round(ref, 9))) == 2


def test_gdop_mode_equals_the_gdop_reference() -> None:
    from hapsmodel.gnss.peb import gdop_reference
    from hapsmodel.scenario.sources import source_geometry

    scn = Scenario.load(DEMO_H5)
    rx = scn.receivers_ecef_m[scn.roi][:15]
    sky = scn.skyline_el_deg[scn.roi][:15]
    sats = scn.sat_ecef_m[scn.worst_epochs[:2]]
    sat1 = satellite_fim(rx, sky, sats, scn.errors.information_weights(), unit_weights=True)
    pos, counts = _random_population(scn, 5, seed=3)
    fast = population_objective(
        sat1, ReceiverSet.from_arrays(rx, sky), pos, counts, 1.0, 1.0, gdop=True
    )
    for i, c in enumerate(counts):
        values = []
        for t in range(len(sats)):
            geo = source_geometry(rx, sky, np.concatenate([sats[t], pos[i, :c]]))
            values.append(gdop_reference(geo.unit, geo.available))
        assert fast[i] == pytest.approx(np.mean(values), rel=1e-9)


def test_table_azimuth_bins_equal_atan2_bins() -> None:
    import numba

    from hapsmodel.model.objective.kernel import _BIN_BASE, _BIN_EDGE, azimuth_bin_of

    @numba.njit
    def bins(east: np.ndarray, north: np.ndarray) -> np.ndarray:
        out = np.empty(east.size, np.int64)
        for i in range(east.size):
            out[i] = azimuth_bin_of(east[i], north[i], _BIN_BASE, _BIN_EDGE)
        return out

    rng = np.random.default_rng(11)
    edges = np.radians(np.arange(-180, 181) + 0.5)
    ang = np.concatenate(
        [
            rng.uniform(-np.pi, np.pi, 500_000),
            edges + 1e-9,
            edges - 1e-9,
            np.radians(np.arange(-180, 181.0)),
        ]
    )
    scale = rng.uniform(0.01, 100.0, ang.size)
    east, north = np.sin(ang) * scale, np.cos(ang) * scale
    expected = np.floor(np.degrees(np.arctan2(east, north)) + 0.5).astype(int) % 360
    np.testing.assert_array_equal(bins(east, north), expected)
    np.testing.assert_array_equal(
        bins(np.array([0.0, 1, 0, -1, 0]), np.array([1.0, 0, -1, 0, 0])), [0, 90, 180, 270, 0]
    )
