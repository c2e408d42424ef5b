"""The search repair with user constraints: untouched when feasible, feasible when repaired.

Feasibility is checked independently of the compiled CasADi constraints: pair distances and
slant ranges with numpy, the cone and the altitude band with the numpy geodesy functions.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.repair.first_order import first_order_projection
from hapsmodel.model.repair.projection import REPAIR_PATHS, project_configuration, repair_tally
from hapsmodel.solvers import search
from hapsmodel.solvers.search import HapsSearchProblem

SEPARATION_M = 30e3
RANGE_M = 100e3
TOL = 1e-4  # FEASIBILITY_TOL, in metres here


def _problem(demo: hm.Scenario, *, per_haps: bool = True) -> hm.PlacementProblem:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= SEPARATION_M, name="sep")
    if per_haps:
        c = ca.DM(prob.region.center_ecef_m)
        prob.subject_to(lambda p: ca.norm_2(p - c) <= RANGE_M, name="range")
    return prob


def _population(seed: int, size: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Random chart blocks in (and around) the chart box, NaN-padded, 1..4 HAPS."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(1, 5, size)
    X = rng.uniform([-1.2, -1.2, -0.1], [1.2, 1.2, 1.1], (size, 4, 3))
    X[np.arange(4)[None, :] >= counts[:, None]] = np.nan
    return X, counts


def _clip_only(search_problem: HapsSearchProblem, X: np.ndarray, counts: np.ndarray):
    out = X.copy()
    active = np.arange(X.shape[1])[None, :] < counts[:, None]
    out[active] = search_problem.problem.chart.clip(X[active])
    return out


def _feasible_numpy(prob: hm.PlacementProblem, config: np.ndarray, per_haps: bool) -> bool:
    region, center = prob.region, prob.region.center_ecef_m
    _, el_deg = geodesy.azimuth_elevation(center, config)
    alt_m = geodesy.ecef_to_lla(config)[2]
    gaps_m = np.linalg.norm(config[:, None] - config[None], axis=-1)[
        np.triu_indices(len(config), 1)
    ]
    ok = np.all(el_deg >= region.elevation_mask_deg - 1e-4)
    ok &= np.all((alt_m >= region.alt_min_m - TOL) & (alt_m <= region.alt_max_m + TOL))
    ok &= np.all(gaps_m >= SEPARATION_M - TOL)
    if per_haps:
        ok &= np.all(np.linalg.norm(config - center, axis=-1) <= RANGE_M + TOL)
    return bool(ok)


def _decoded(s: HapsSearchProblem, X: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    positions = s.positions(X, counts)
    return [positions[i, :n] for i, n in enumerate(counts)]


def test_repair_leaves_feasible_children_untouched_and_fixes_the_others(demo) -> None:
    prob = _problem(demo)
    s = HapsSearchProblem(prob)
    X, counts = _population(1)
    clipped = _clip_only(s, X, counts)
    feasible = np.array([_feasible_numpy(prob, c, True) for c in _decoded(s, clipped, counts)])
    assert 5 <= feasible.sum() <= len(counts) - 5  # both kinds present
    before = dict(repair_tally(prob.constraints))
    out = s.repair(X, counts)
    for i in np.flatnonzero(feasible):
        np.testing.assert_array_equal(out[i], clipped[i])  # bit for bit, NaN padding too
    assert np.isnan(out[np.arange(4)[None, :] >= counts[:, None]]).all()
    repaired = _decoded(s, out, counts)
    assert all(_feasible_numpy(prob, c, True) for c in repaired)
    assert not any(np.array_equal(out[i], clipped[i]) for i in np.flatnonzero(~feasible))
    after = repair_tally(prob.constraints)
    moved = {p: after[p] - before[p] for p in REPAIR_PATHS}
    assert sum(moved.values()) == len(counts)
    assert moved["none_needed"] + moved["closed_form"] == feasible.sum()
    assert moved["first_order"] > 0 and moved["unrepaired"] == 0


def test_repair_is_deterministic(demo) -> None:
    prob = _problem(demo)
    X, counts = _population(2)
    first = HapsSearchProblem(prob).repair(X, counts)
    again = HapsSearchProblem(prob).repair(X, counts)
    np.testing.assert_array_equal(first, again)


def test_first_order_matches_closed_forms(demo) -> None:
    prob = _problem(demo)
    center = prob.region.center_lla
    # two HAPS 20 km apart, well inside the region: each moves 5 km along their line
    pair = geodesy.point_at_azimuth_elevation(center, np.array([90.0, 270.0]), 60.0, 20e3)
    mid, half = pair.mean(axis=0), (pair[1] - pair[0]) / np.linalg.norm(pair[1] - pair[0])
    start = np.stack([mid - 10e3 * half, mid + 10e3 * half])
    expected = np.stack([mid - 15e3 * half, mid + 15e3 * half])
    # one HAPS at 105 km slant range: pulled radially onto the 100 km sphere
    c = prob.region.center_ecef_m
    far = geodesy.point_at_azimuth_elevation(center, 30.0, 11.1, 21e3)
    far_expected = c + (far - c) * RANGE_M / np.linalg.norm(far - c)
    assert 104e3 < np.linalg.norm(far - c) < 106e3
    result = first_order_projection(start[None], prob.constraints)[0]
    np.testing.assert_allclose(result, expected, atol=1e-3)
    single = first_order_projection(far[None, None], prob.constraints)[0, 0]
    np.testing.assert_allclose(single, far_expected, atol=1e-3)
    for configuration, moved in ((start, result), (far[None], single[None])):
        np.testing.assert_allclose(
            project_configuration(configuration, prob.constraints), moved, atol=1e-2
        )


def test_first_order_agrees_with_ipopt_on_perturbed_feasible_configurations(demo) -> None:
    prob = _problem(demo)
    rng = np.random.default_rng(3)
    base = geodesy.point_at_azimuth_elevation(
        prob.region.center_lla, np.array([0.0, 120.0, 240.0]), 40.0, 20e3
    )  # three HAPS about 35 km from each other
    assert _feasible_numpy(prob, base, True)
    starts = base[None] + rng.normal(0.0, 4e3, (8, 3, 3))  # children of a feasible parent
    assert not any(_feasible_numpy(prob, x, True) for x in starts)
    result = first_order_projection(starts, prob.constraints)
    for x, moved in zip(starts, result, strict=True):
        assert np.isfinite(moved).all() and _feasible_numpy(prob, moved, True)
        np.testing.assert_allclose(moved, project_configuration(x, prob.constraints), atol=0.05)


def test_first_order_projection_refuses_bad_shapes(demo) -> None:
    prob = _problem(demo)
    with pytest.raises(InvalidInputError, match=r"\(K, n, 3\)"):
        first_order_projection(np.zeros((2, 3)), prob.constraints)
    with pytest.raises(InvalidInputError, match="finite"):
        first_order_projection(np.full((1, 2, 3), np.nan), prob.constraints)


def test_ipopt_takes_over_when_the_first_order_steps_do_not_settle(demo, monkeypatch) -> None:
    prob = _problem(demo)
    s = HapsSearchProblem(prob)
    X, counts = _population(4)
    for fake in (lambda x, cs: np.full(np.shape(x), np.nan), lambda x, cs: np.array(x)):
        monkeypatch.setattr(search, "first_order_projection", fake)
        before = dict(repair_tally(prob.constraints))
        out = s.repair(X, counts)
        assert all(_feasible_numpy(prob, c, True) for c in _decoded(s, out, counts))
        after = repair_tally(prob.constraints)
        assert after["first_order"] == before["first_order"]
        assert after["ipopt"] > before["ipopt"] and after["unrepaired"] == before["unrepaired"]


def test_an_impossible_constraint_keeps_the_projection_of_project(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=3)
    c = ca.DM(prob.region.center_ecef_m)
    prob.subject_to(lambda p: ca.norm_2(p - c) <= 5e3, name="too_near")  # below the band
    s = HapsSearchProblem(prob)
    X, counts = _population(5, size=3)
    X, counts = X[:, :3], np.minimum(counts, 3)
    out = s.repair(X, counts)
    chart = prob.chart
    for i, configuration in enumerate(_decoded(s, _clip_only(s, X, counts), counts)):
        expected = chart.clip(chart.encode(prob.project(configuration)))
        np.testing.assert_array_equal(out[i, : counts[i]], expected)
    assert repair_tally(prob.constraints)["unrepaired"] == len(counts)


def test_constrained_solve_is_deterministic_and_every_final_member_feasible(demo) -> None:
    prob = _problem(demo)
    runs = [hm.solve(prob, "asdnsga2", seed=4, pop_size=16, generations=4) for _ in range(2)]
    for name in ("X", "counts", "F", "CV"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name))
    assert len(runs[0].pareto) >= 2 and np.all(runs[0].CV == 0.0)
    assert all(_feasible_numpy(prob, c.ecef_m, True) for c in runs[0].pareto)


def test_nudged_moves_only_coincident_haps_as_the_pairwise_rule_does():
    from hapsmodel.model.repair.first_order import nudged

    def reference(start_m: np.ndarray) -> np.ndarray:  # HAPS i moves once per close j < i
        start_m = start_m.copy()
        for i in range(start_m.shape[-2]):
            for j in range(i):
                close = np.linalg.norm(start_m[..., i, :] - start_m[..., j, :], axis=-1) < 1.0
                angle = 2.399963 * i
                step = np.array([np.cos(angle), np.sin(angle), 0.3])
                start_m[..., i, :] += np.where(close[..., None], step, 0.0)
        return start_m

    rng = np.random.default_rng(0)
    for _ in range(200):
        k, n = int(rng.integers(1, 12)), int(rng.integers(1, 9))
        P = rng.normal(size=(k, n, 3)) * 1e4
        for _ in range(int(rng.integers(0, 3))):
            a, b = rng.integers(0, n, 2)
            P[rng.integers(0, k), a] = P[0, b] + rng.normal(size=3) * 0.3
        assert np.array_equal(nudged(P), reference(P))
