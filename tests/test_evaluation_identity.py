"""The evaluation path around the kernel gives the bits it gave before.

Constraint amounts against the CasADi evaluation of every constraint (``Function.map`` on
``casadi.DM``, as the path did before), the numba replay of SX instruction lists against
CasADi on regions and inputs of every kind, and chart decoding against
:func:`hapsmodel.gnss.geodesy.point_at_azimuth_elevation`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hapsmodel.gnss import geodesy
from hapsmodel.model.chart import Chart, clip
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL
from hapsmodel.model.constraints.constraint_set import (
    ConstraintSet,
    azimuth_keep_out,
    max_slant_range_m,
    min_separation_m,
)
from hapsmodel.model.constraints.region import builtin_constraints
from hapsmodel.model.constraints.sx_replay import SxReplay, replay_point
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.model.region import Region
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers.search import HapsSearchProblem

REGIONS = [
    Region((40.7075, -74.0113, 10.0)),
    Region((0.0, 0.0, 0.0), 0.0, 1000.0, 50e3),
    Region((-33.86, 151.21, 120.0), 25.0, 17e3, 17.5e3),
    Region((89.5, 45.0, 3000.0), 5.0, 20e3, 30e3),
]


def _casadi(function: ca.Function, *args: np.ndarray) -> np.ndarray:
    return np.asarray(function.map(args[0].shape[1])(*[ca.DM(a) for a in args]))


def _points(region: Region, n: int, seed: int) -> np.ndarray:
    """(3, n) ECEF points around the region: inside, below the mask, outside the band, far."""
    rng = np.random.default_rng(seed)
    az, el = rng.uniform(0, 360, n), rng.uniform(0, 90, n)
    alt = rng.uniform(region.alt_min_m - 5e3, region.alt_max_m + 5e3, n)
    pos = geodesy.point_at_azimuth_elevation(
        region.center_lla, az, el, np.maximum(alt, region.center_lla[2] + 1.0)
    )
    pos[: n // 4] += rng.normal(0, 2e5, (n // 4, 3))
    pos[-1] = region.center_ecef_m + np.array([0.0, 0.0, 1e4])
    return pos.T.copy()


@pytest.mark.parametrize("region", REGIONS, ids=range(len(REGIONS)))
def test_builtin_constraints_replay_bit_for_bit(region: Region) -> None:
    points = _points(region, 2000, seed=1)
    for constraint in builtin_constraints(region):
        replay = SxReplay.from_function(constraint.function)
        assert replay is not None
        np.testing.assert_array_equal(replay(points), _casadi(constraint.function, points))


def test_every_replayed_operation_matches_casadi() -> None:
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2)
    g = ca.vertcat(
        ca.fabs(x[0]) - x[1] / x[2],
        -x[0] * x[2] + 2 * x[1],
        x[0] ** x[1],
        ca.sqrt(x[2]) ** (1.0 / 3.0),
        ca.atan2(x[1], x[0]) - 1 / x[2],
        ca.sqrt(x[0] ** 2 + y[0] * y[1]) - y[1],
        -x[1],
    )
    function = ca.Function("all_ops", [x, y], [g])
    ops = {function.instruction_id(k) for k in range(function.n_instructions())}
    expected = {ca.OP_FABS, ca.OP_DIV, ca.OP_NEG, ca.OP_MUL, ca.OP_TWICE, ca.OP_POW, ca.OP_SQ}
    assert expected | {ca.OP_CONSTPOW, ca.OP_ATAN2, ca.OP_INV, ca.OP_SQRT, ca.OP_ADD} <= ops
    rng = np.random.default_rng(2)
    xs = rng.normal(0, 3, (3, 3000))
    xs[:, :20] = 0.0  # zeros: divisions by zero, atan2(0, 0), 0 ** 0
    ys = rng.normal(0, 3, (2, 3000))
    replay = SxReplay.from_function(function)
    assert replay is not None
    stacked = np.ascontiguousarray(np.vstack([xs, ys]))
    out = replay(stacked)
    ref = _casadi(function, xs, ys)
    np.testing.assert_array_equal(out, ref)
    assert np.isnan(ref).any() and np.isinf(ref).any()  # the special values are exercised
    one = np.empty(replay.n_out)  # the point-at-a-time kernel gives the same bits
    for i in range(0, 3000, 7):
        point, work = stacked[:, i].copy(), np.empty(replay.n_work)
        replay_point(replay.code, replay.constants, point, work, one)
        np.testing.assert_array_equal(one, ref[:, i])


def test_functions_with_several_outputs_replay_them_stacked() -> None:
    x = ca.SX.sym("x", 3)
    g = ca.vertcat(ca.norm_2(x) - 1.0, x[0] * x[1])
    function = ca.Function("rows", [x], [g, ca.densify(ca.jacobian(g, x)), ca.sqrt(x[2])])
    replay = SxReplay.from_function(function)
    assert replay is not None and replay.n_out == 2 + 6 + 1
    xs = np.random.default_rng(4).normal(0, 2, (3, 500))
    out = replay(np.ascontiguousarray(xs))
    value, jac, root = (np.asarray(e) for e in function.map(500)(ca.DM(xs)))
    # a point's Jacobian is columns 3i..3i+2 of the mapped output; stacked column-major
    jac_rows = jac.reshape(2, 500, 3).transpose(2, 0, 1).reshape(6, 500)
    np.testing.assert_array_equal(out, np.vstack([value, jac_rows, root]))


def test_functions_with_other_operations_are_not_replayed() -> None:
    p = ca.SX.sym("p", 3)
    assert SxReplay.from_function(ca.Function("f", [p], [ca.sin(p[0])])) is None
    q = ca.MX.sym("q", 3)
    assert SxReplay.from_function(ca.Function("f", [q], [q[0] * 2])) is None


def _reference_violations(cs: ConstraintSet, pos: np.ndarray, counts: np.ndarray) -> dict:
    """Every constraint through ``Function.map`` on DM arguments, amounts scattered by max."""
    n_pop, n_max, _ = pos.shape
    hk, hi = np.nonzero(np.arange(n_max)[None] < counts[:, None])
    pi, pj = np.triu_indices(n_max, k=1)
    pk, idx = np.nonzero(pj[None] < counts[:, None])
    pi, pj = pi[idx], pj[idx]
    out = {}
    for c in cs:
        amount = np.zeros(n_pop)
        if c.kind == "haps":
            g = np.asarray(c.mapped(hk.size)(ca.DM(pos[hk, hi].T)))
            np.maximum.at(amount, hk, c.amounts(g))
        elif c.kind == "pair" and pk.size:
            g = np.asarray(c.mapped(pk.size)(ca.DM(pos[pk, pi].T), ca.DM(pos[pk, pj].T)))
            np.maximum.at(amount, pk, c.amounts(g))
        elif c.kind == "configuration":
            for n in np.unique(counts[counts > 0]):
                members = np.flatnonzero(counts == n)
                stacked = ca.DM(pos[members, :n].reshape(-1, 3).T)
                amount[members] = c.amounts(np.asarray(c.mapped(members.size, n)(stacked)), n)
        out[c.name] = np.where(amount <= FEASIBILITY_TOL, 0.0, amount)
    return out


def test_violations_equal_the_casadi_evaluation(demo: Scenario) -> None:
    prob = PlacementProblem(demo)
    center = demo.center_lla
    prob.subject_to_pairs(min_separation_m(15e3))
    prob.subject_to(max_slant_range_m(60e3, center))
    prob.subject_to(azimuth_keep_out(350, 20, center))
    prob.subject_to(lambda p: p[0] ** 2 == 1.7e12, name="on_a_plane")
    prob.subject_to_configuration(lambda P: ca.sum2(P[2, :]) >= 4.5e6, name="spread", units="m")
    rng = np.random.default_rng(3)
    counts = rng.integers(1, 9, 64)
    az, el = rng.uniform(0, 360, (64, 8)), rng.uniform(0, 90, (64, 8))
    pos = prob.haps_at(az, el, rng.uniform(15e3, 25e3, (64, 8)))
    pos[:8] = prob.chart.decode(rng.uniform(-1.2, 1.2, (8, 8, 3)))  # feasible and edge ones
    pos[np.arange(8)[None] >= counts[:, None]] = np.nan
    got = prob.constraints.violations(pos, counts)
    ref = _reference_violations(prob.constraints, pos, counts)
    replayed = [c.name for c in prob.constraints.user_constraints if c.kind != "configuration"]
    assert all(SxReplay.from_function(prob.constraints[name].function) for name in replayed)
    assert list(got) == list(ref)
    for name in ref:
        np.testing.assert_array_equal(got[name], ref[name], err_msg=name)
    assert all(np.any(v > 0) for v in ref.values())  # every constraint is violated somewhere
    assert all(np.any(v == 0) for k, v in ref.items() if k != "on_a_plane")
    evaluation = prob.evaluate(prob.as_population([pos[i, :c] for i, c in enumerate(counts)]))
    np.testing.assert_array_equal(evaluation.total_violation, np.sum(list(ref.values()), axis=0))


def test_chart_decoding_equals_the_point_at_azimuth_elevation(demo: Scenario) -> None:
    prob = PlacementProblem(demo)
    rng = np.random.default_rng(4)
    chart = np.concatenate([rng.uniform(-1.4, 1.4, (3000, 3)), [[0, 0, 0], [1, 0, 1]]])
    c = clip(chart)
    region = prob.region
    el_deg = 90.0 - np.hypot(c[:, 0], c[:, 1]) * (90.0 - region.elevation_mask_deg)
    az_deg = np.degrees(np.arctan2(c[:, 0], c[:, 1]))
    alt_m = region.alt_min_m + c[:, 2] * (region.alt_max_m - region.alt_min_m)
    ref = geodesy.point_at_azimuth_elevation(region.center_lla, az_deg, el_deg, alt_m)
    np.testing.assert_array_equal(Chart(region).decode(chart), ref)
    search = HapsSearchProblem(prob)
    counts = np.array([3, 0, 8])
    X = rng.uniform(-1, 1, (3, 8, 3))
    pos = search.positions(X, counts)
    np.testing.assert_array_equal(pos[0, :3], Chart(region).decode(X[0, :3]))
    assert np.isnan(pos[0, 3:]).all() and np.isnan(pos[1]).all()
