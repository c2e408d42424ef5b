"""Objectives beyond the method's: HPEB/VPEB, epoch percentiles, N-1 outages, drift."""

from __future__ import annotations

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.gnss.peb import fim_reference
from hapsmodel.model.objective.epoch_values import snapshot_means
from hapsmodel.scenario.sources import source_geometry


@pytest.fixture(scope="module")
def problem(demo: hm.Scenario) -> hm.PlacementProblem:
    return hm.PlacementProblem(demo)


@pytest.fixture(scope="module")
def configs(problem: hm.PlacementProblem) -> list[np.ndarray]:
    return [
        problem.haps_at([0, 120, 240], [50, 50, 50], [20e3] * 3),
        problem.haps_at([30, 200], [70, 40], [19e3, 21e3]),
        problem.haps_at([90], [60], [20e3]),
    ]


def _weights(geometry, psi) -> np.ndarray:
    return np.where(geometry.available, np.where(geometry.los, psi[0], psi[1]), 0.0)


def _reference_bounds(problem: hm.PlacementProblem, config: np.ndarray) -> np.ndarray:
    """(3, T, R) 3D, horizontal and vertical bounds by np.linalg.inv of every full FIM,
    rotated to each receiver's east/north/up frame."""
    scn, psi = problem.scenario, problem.errors.information_weights()
    rx, sky = scn.receivers_ecef_m[scn.roi], scn.skyline_el_deg[scn.roi]
    lat, lon, _ = geodesy.ecef_to_lla(rx)
    rotation = geodesy.enu_rotation(lat, lon)
    haps = source_geometry(rx, sky, config, -90.0)
    out = np.empty((3, problem.snapshot_indices.size, len(rx)))
    for t, epoch in enumerate(problem.snapshot_indices):
        sat = source_geometry(rx, sky, scn.sat_ecef_m[epoch], problem.elevation_mask_deg)
        unit = np.concatenate([sat.unit, haps.unit], axis=1)
        weights = np.concatenate(
            [
                _weights(sat, (psi.sat_los, psi.sat_nlos)),
                _weights(haps, (psi.haps_los, psi.haps_nlos)),
            ],
            axis=1,
        )
        position = np.linalg.inv(fim_reference(unit, weights))[:, :3, :3]
        local = rotation @ position @ np.transpose(rotation, (0, 2, 1))
        diag = np.diagonal(local, axis1=1, axis2=2)
        out[:, t] = np.sqrt([diag.sum(1), diag[:, 0] + diag[:, 1], diag[:, 2]])
    return out


def test_snapshot_means_match_the_full_inverse_in_the_local_frame(problem, configs) -> None:
    pop = problem.as_population(configs[:2])
    psi = problem.errors.information_weights()
    for c, config in enumerate(configs[:2]):
        expected = _reference_bounds(problem, config).mean(axis=2)  # (3, T)
        for m, metric in enumerate(("3d", "horizontal", "vertical")):
            got = snapshot_means(
                problem.objective_data.satellites, problem.receivers, pop.positions_ecef_m,
                pop.counts, psi.haps_los, psi.haps_nlos, problem.haps_mask_deg, metric,
            )[c]  # fmt: skip
            np.testing.assert_allclose(got, expected[m], rtol=1e-9)
    horizontal = expected[1]
    assert np.all(horizontal < expected[0]) and np.all(expected[2] < expected[0])


def test_the_3d_mean_is_the_methods_average_peb(problem, configs) -> None:
    spec = hm.ObjectiveSpec(metric="3d", epochs="mean")
    assert spec.is_method
    values = problem.value_of(hm.ObjectiveSpec(metric="3d", outage="none"), configs)
    np.testing.assert_allclose(values, problem.avg_peb(configs), rtol=1e-12)


def test_a_percentile_over_epochs_is_numpys(demo, configs) -> None:
    spec = hm.ObjectiveSpec(epochs="p95")
    prob = hm.PlacementProblem(demo, snapshots="all", objective=spec)
    per_snapshot = _reference_bounds(prob, configs[0])[0].mean(axis=1)
    assert per_snapshot.size == demo.epochs_unix_s.size
    np.testing.assert_allclose(
        prob.objective_value(configs[:1]), np.percentile(per_snapshot, 95), rtol=1e-9
    )
    assert prob.evaluate(configs[:1]).objective_m[0] == prob.objective_value(configs[:1])[0]


def test_n_minus_1_equals_removing_each_haps_by_hand(demo, problem, configs) -> None:
    worst = hm.PlacementProblem(demo, objective=hm.ObjectiveSpec(outage="n-1-worst"))
    mean = hm.PlacementProblem(demo, objective=hm.ObjectiveSpec(outage="n-1-mean"))
    for config in configs:
        by_hand = problem.avg_peb([np.delete(config, h, axis=0) for h in range(len(config))])
        np.testing.assert_allclose(worst.objective_value([config]), by_hand.max(), rtol=1e-12)
        np.testing.assert_allclose(mean.objective_value([config]), by_hand.mean(), rtol=1e-12)
        report = problem.outage_peb(config)
        assert report["worst"] == pytest.approx(by_hand.max(), rel=1e-12)
    # one HAPS removed from one leaves the satellites alone
    alone = problem.avg_peb([np.zeros((0, 3))])[0]
    assert worst.objective_value([configs[2]])[0] == pytest.approx(alone, rel=1e-12)


def _common_drift_mc(problem, config, radius_m, vertical_m, n, seed) -> tuple[float, float]:
    """Monte Carlo of the common-displacement drift: mean and its standard error."""
    rng = np.random.default_rng(seed)
    r = radius_m * np.sqrt(rng.random(n))
    a = 2 * np.pi * rng.random(n)
    h = vertical_m * (2 * rng.random(n) - 1)
    offsets = np.stack([r * np.sin(a), r * np.cos(a), h], -1)
    lat, lon, _ = geodesy.ecef_to_lla(config)
    rotation = geodesy.enu_rotation(lat, lon)  # (H, 3, 3) rows east, north, up
    moved = [config + np.einsum("hji,j->hi", rotation, d) for d in offsets]
    values = problem.avg_peb(moved)
    return float(values.mean()), float(values.std(ddof=1) / np.sqrt(n))


def test_drift_quadrature_converges_to_monte_carlo(demo, problem, configs) -> None:
    config = configs[1]
    mc_mean, mc_se = _common_drift_mc(problem, config, 3000.0, 1000.0, 4000, seed=1)
    estimates = []
    for radial, angles, levels in ((1, 3, 1), (2, 6, 2), (3, 10, 3), (4, 16, 4)):
        drift = hm.Drift(3000.0, 1000.0, radial=radial, angles=angles, levels=levels)
        prob = hm.PlacementProblem(demo, objective=hm.ObjectiveSpec(drift=drift))
        estimates.append(float(prob.objective_value([config])[0]))
    steps = np.abs(np.diff(estimates))
    assert steps[-1] < steps[0]  # the rule converges
    assert abs(estimates[-1] - mc_mean) < 3 * mc_se + 1e-3
    worst = hm.PlacementProblem(
        demo, objective=hm.ObjectiveSpec(drift=hm.Drift(3000.0, 1000.0, statistic="worst"))
    )
    assert worst.objective_value([config])[0] >= estimates[1]


def test_zero_drift_is_no_drift_and_samples_are_seeded(demo, problem, configs) -> None:
    still = hm.PlacementProblem(demo, objective=hm.ObjectiveSpec(drift=hm.Drift(0.0, 0.0)))
    np.testing.assert_allclose(still.objective_value(configs), problem.avg_peb(configs), rtol=1e-12)
    sampled = hm.ObjectiveSpec(drift=hm.Drift(2000.0, 500.0, rule="samples", samples=32, seed=4))
    a = hm.PlacementProblem(demo, objective=sampled).objective_value(configs)
    b = hm.PlacementProblem(demo, objective=sampled).objective_value(configs)
    np.testing.assert_array_equal(a, b)
    assert hm.ObjectiveSpec.from_dict(sampled.to_dict()) == sampled


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: hm.ObjectiveSpec(metric="2d"), "objective metric"),
        (lambda: hm.ObjectiveSpec(epochs="p101"), "'mean' or 'pNN'"),
        (lambda: hm.ObjectiveSpec(epochs="median"), "'mean' or 'pNN'"),
        (lambda: hm.ObjectiveSpec(outage="n-2"), "objective outage"),
        (lambda: hm.Drift(-5.0), "radius_m must be >= 0"),
        (lambda: hm.Drift(100.0, statistic="best"), "drift statistic"),
        (lambda: hm.Drift(100.0, radial=0), "drift radial"),
    ],
)
def test_bad_objective_values_are_refused(make, message) -> None:
    with pytest.raises(InvalidInputError, match=message):
        make()


def test_an_outage_objective_plans_two_haps_or_more_by_default(demo) -> None:
    outage = hm.ObjectiveSpec(outage="n-1-mean")
    assert hm.PlacementProblem(demo, objective=outage).count_bounds == (2, 8)
    assert hm.PlacementProblem(demo, n_min=1, n_max=3, objective=outage).count_bounds == (1, 3)
    assert hm.PlacementProblem(
        demo, objective=hm.ObjectiveSpec(metric="vertical")
    ).count_bounds == (1, 8)
