"""HAPS availability referenced to the region centre (the method's rule) against the
per-receiver elevation mask, and first populations uniform over the feasible cone."""

from __future__ import annotations

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.search import HapsSearchProblem


def _boundary_haps(prob: hm.PlacementProblem) -> np.ndarray:
    """One HAPS exactly on the cone's boundary (elevation = mask seen from the centre)."""
    return prob.haps_at(np.array([45.0]), np.array([prob.elevation_mask_deg]), np.array([20e3]))


def test_a_boundary_haps_is_available_to_every_receiver_under_the_center_rule(demo) -> None:
    demo_problem = hm.PlacementProblem(demo)
    haps = _boundary_haps(demo_problem)
    _, alone = demo_problem.avg_peb([np.zeros((0, 3))], per_receiver=True)
    _, center = demo_problem.avg_peb([haps], per_receiver=True)
    receiver_rule = hm.PlacementProblem(demo, haps_availability="receiver")
    _, per_receiver = receiver_rule.avg_peb([haps], per_receiver=True)
    gain_center = alone[0] - center[0]  # (T, R): PEB lowered by the HAPS
    gain_receiver = alone[0] - per_receiver[0]
    assert np.all(gain_center > 0)  # every receiver-snapshot gains
    dropped = np.all(gain_receiver == 0, axis=0)  # receivers that do not see it at all
    assert 0 < dropped.sum() < demo_problem.receivers.n  # the cliff the method avoids
    np.testing.assert_array_equal(gain_center[:, ~dropped], gain_receiver[:, ~dropped])


@pytest.mark.parametrize("rule", ["center", "receiver"])
def test_the_kernel_equals_the_reference_under_both_rules(demo, rule: str) -> None:
    prob = hm.PlacementProblem(demo, snapshots=[int(demo.worst_epochs[0])], haps_availability=rule)
    rng = np.random.default_rng(2)
    configurations = [_boundary_haps(prob)] + [
        prob.haps_at(rng.uniform(0, 360, 3), rng.uniform(10, 30, 3), np.full(3, 20e3))
        for _ in range(3)
    ]
    np.testing.assert_allclose(
        prob.avg_peb(configurations), prob.avg_peb_reference(configurations), rtol=1e-9
    )


def test_the_rule_is_checked_and_recorded(demo, tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="haps_availability must be one of center"):
        hm.PlacementProblem(demo, haps_availability="zenith")
    prob = hm.PlacementProblem(demo, n_min=1, n_max=2, haps_availability="receiver")
    result = hm.solve(prob, "asdnsga2", generations=1, pop_size=8)
    path = tmp_path / "r.h5"
    result.save(path, prob, "scenarios/demo.h5")
    from hapsmodel.results.result import read_results

    run = read_results(path)
    assert run.settings.haps_availability == "receiver"
    assert run.make_problem(demo).haps_availability == "receiver"
    legacy = {k: v for k, v in prob.record().items() if k != "haps_availability"}
    assert hm.ProblemSettings.from_dict(legacy).haps_availability == "receiver"
    # a file written before the rule existed was made under the per-receiver rule
    assert hm.ProblemSettings.from_dict({**legacy, "haps_availability": "center"}) != (
        hm.ProblemSettings.from_dict(legacy)
    )


def test_first_populations_are_uniform_over_the_cone_by_sky_area(demo) -> None:
    prob = hm.PlacementProblem(demo)
    chart = prob.chart
    u = np.random.default_rng(0).random((200_000, 3))
    points = chart.sample(u)
    rho = np.hypot(points[:, 0], points[:, 1])
    assert rho.max() < 1.0 and np.all((points[:, 2] >= 0) & (points[:, 2] < 1))
    z_max = np.radians(90.0 - prob.elevation_mask_deg)
    zenith = rho * z_max
    for z1_deg in (20.0, 45.0, 70.0):
        z1 = np.radians(z1_deg)
        expected = (1 - np.cos(z1)) / (1 - np.cos(z_max))  # solid-angle fraction
        share = np.mean(zenith <= z1)
        assert abs(share - expected) < 4 * np.sqrt(expected * (1 - expected) / len(u))
    X, counts = initial_population(HapsSearchProblem(prob), 400, seed=1)
    active = np.arange(X.shape[1])[None, :] < counts[:, None]
    on_boundary = np.hypot(X[active][:, 0], X[active][:, 1]) >= 1.0 - 1e-12
    assert on_boundary.mean() < 1e-3  # a clipped box put about 21 % there


def test_worst_snapshots_are_reselected_under_another_error_preset(demo) -> None:
    own = hm.PlacementProblem(demo)
    assert not own.snapshots_reselected
    np.testing.assert_array_equal(own.snapshot_indices, demo.worst_epochs)
    other = next(p for p in ("extreme_nlos", "low_end_receiver") if p != demo.errors.name)
    prob = hm.PlacementProblem(demo, errors=other)
    assert prob.snapshots_reselected
    sat_only = hm.day_statistics(prob, np.zeros((0, 3))).per_epoch_m  # under that preset
    k = len(demo.worst_epochs)
    expected = np.argsort(-sat_only, kind="stable")[:k]
    np.testing.assert_array_equal(prob.snapshot_indices, expected)
    assert np.min(sat_only[prob.snapshot_indices]) >= np.max(np.delete(sat_only, expected))
    fixed = hm.PlacementProblem(demo, errors=other, snapshots=list(demo.worst_epochs))
    assert not fixed.snapshots_reselected  # explicit snapshots are kept as given
