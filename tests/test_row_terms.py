"""Rows assembled from per-constraint programs, and the SQP step of the batched projection.

The rows, Jacobians and curvatures of :class:`hapsmodel.model.repair.row_terms.RowTerms` against the
one dense CasADi function of every row (``first_order._build_rows``); the compiled projection
against the CasADi-driven loop it replaces when a program cannot be replayed; the SQP step
against a direct solve of its KKT system, also where the Lagrangian Hessian is indefinite.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.gnss import geodesy
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL
from hapsmodel.model.repair import first_order, row_terms
from hapsmodel.model.repair.first_order import first_order_projection
from hapsmodel.model.repair.row_terms import RowTerms, evaluate_rows


def _problem(demo: hm.Scenario) -> hm.PlacementProblem:
    """Per-HAPS, pair and configuration constraints, all of replayable operations."""
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    c = ca.DM(prob.region.center_ecef_m)
    prob.subject_to(lambda p: ca.norm_2(p - c) <= 100e3, name="range")
    prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= 30e3, name="sep")
    prob.subject_to_configuration(
        lambda P: ca.sum1(ca.sum2(ca.sqrt((P - c) ** 2 + 1.0))) <= 1e6, name="spread"
    )
    return prob


def _configurations(prob: hm.PlacementProblem, n: int, k: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    az, el = rng.uniform(0, 360, (k, n)), rng.uniform(5, 89, (k, n))
    alt = rng.uniform(15e3, 25e3, (k, n))
    return geodesy.point_at_azimuth_elevation(prob.region.center_lla, az, el, alt)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_row_terms_give_the_dense_rows_jacobian_and_curvature(demo, n: int) -> None:
    prob = _problem(demo)
    cs = prob.constraints
    terms = RowTerms.build(cs, n)
    assert terms is not None
    dense, equality = first_order._build_rows(cs, n)
    np.testing.assert_array_equal(terms.equality, equality)
    m, rng = equality.size, np.random.default_rng(n)
    program = (terms.code, terms.constants, terms.programs, terms.terms, terms.haps)
    for z in _configurations(prob, n, 6, seed=n).reshape(6, 3 * n):
        lam = rng.normal(0, 3e3, m) * (rng.uniform(size=m) < 0.5)  # some rows inactive
        g, jac, curvature = np.empty(m), np.empty((m, 3 * n)), np.empty((3 * n, 3 * n))
        evaluate_rows(*program, z, lam, g, jac, curvature)
        ref = [np.asarray(v) for v in dense(z.reshape(n, 3).T, lam)]
        np.testing.assert_allclose(g, ref[0].ravel(), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(jac, ref[1], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(curvature, ref[2], rtol=1e-8, atol=1e-12)


def test_curvature_of_terms_without_multipliers_is_not_evaluated(demo) -> None:
    cs = _problem(demo).constraints
    terms = RowTerms.build(cs, 3)
    assert terms is not None
    m = terms.equality.size
    z = _configurations(_problem(demo), 3, 1, seed=9).ravel()
    g, jac, curvature = np.empty(m), np.empty((m, 9)), np.full((9, 9), np.nan)
    program = (terms.code, terms.constants, terms.programs, terms.terms, terms.haps)
    evaluate_rows(*program, z, np.zeros(m), g, jac, curvature)
    assert np.all(curvature == 0.0)


def test_constraints_with_other_operations_take_the_casadi_loop(demo, monkeypatch) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=3)
    prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= 30e3, name="sep")
    center = prob.region.center_ecef_m
    prob.subject_to(lambda p: ca.cos(1e-6 * ca.norm_2(p - center)) >= np.cos(0.1), name="cosine")
    assert RowTerms.build(prob.constraints, 3) is None  # cos is not replayed
    starts = _configurations(prob, 3, 10, seed=4)
    moved = first_order_projection(starts, prob.constraints)
    settled = np.isfinite(moved).all(axis=(1, 2))
    assert settled.sum() >= 8
    for x in moved[settled]:
        assert prob.is_feasible(x)


def test_compiled_projection_agrees_with_the_casadi_loop(demo, monkeypatch) -> None:
    prob = _problem(demo)
    starts = _configurations(prob, 4, 24, seed=5)
    compiled = first_order_projection(starts, prob.constraints)
    monkeypatch.setattr(row_terms.RowTerms, "build", classmethod(lambda cls, cs, n: None))
    looped = first_order_projection(starts, _problem(demo).constraints)  # nothing cached
    np.testing.assert_array_equal(np.isnan(compiled), np.isnan(looped))
    assert np.isfinite(compiled).all(axis=(1, 2)).sum() >= 20
    np.testing.assert_allclose(compiled, looped, atol=1e-6)


def _kkt_step(anchor, z, g, jac, curvature, active):
    """The SQP step by a direct solve of the full KKT system (numpy)."""
    a, c = jac[active], z.size
    kkt = np.block([[np.eye(c) - curvature, -a.T], [a, np.zeros((a.shape[0], a.shape[0]))]])
    rhs = np.concatenate([-(z - anchor), -g[active]])
    return z + np.linalg.solve(kkt, rhs)[:c]


def test_sqp_step_solves_the_kkt_system_with_an_indefinite_lagrangian_hessian() -> None:
    # an active row x >= 1 whose curvature makes the Lagrangian Hessian diag(-1, 1, 1):
    # indefinite, but positive definite on the null space of the row (the y-z plane)
    anchor = np.array([[0.2, 0.3, -0.1]])
    z = np.array([[0.9, 0.5, 0.2]])
    g = np.array([[z[0, 0] - 1.0]])
    jac = np.array([[[1.0, 0.0, 0.0]]])
    curvature = np.diag([2.0, 0.0, 0.0])[None]
    hold, lam = np.ones((1, 1), np.int8), np.array([[0.5]])
    step = first_order._sqp_step(anchor, z, g, jac, curvature, hold, lam)
    expected = _kkt_step(anchor[0], z[0], g[0], jac[0], curvature[0], np.array([True]))
    np.testing.assert_allclose(step[0], expected, rtol=1e-12, atol=1e-12)
    # the multiplier is the KKT system's: H d - A^T lam = -(z - a) along the row
    d = expected - z[0]
    np.testing.assert_allclose(lam[0, 0], (-d[0] + z[0, 0] - anchor[0, 0]), rtol=1e-9)


def test_sqp_steps_move_no_coordinate_further_than_the_trust_radius() -> None:
    anchor = np.zeros((1, 3))
    z = np.array([[1.0, 0.0, 0.0]])
    g = np.array([[1.0 - 50e3]])  # x >= 50 km, violated by almost 50 km
    jac = np.array([[[1.0, 0.0, 0.0]]])
    hold, lam = np.zeros((1, 1), np.int8), np.zeros((1, 1))
    step = first_order._sqp_step(anchor, z, g, jac, np.zeros((1, 3, 3)), hold, lam)
    np.testing.assert_allclose(step[0], [1.0 + first_order._TRUST_M, 0.0, 0.0])


def test_far_violations_are_repaired_in_trusted_steps(demo) -> None:
    prob = _problem(demo)
    center = prob.region.center_lla
    pair = geodesy.point_at_azimuth_elevation(center, np.array([90.0, 90.0]), 60.0, 20e3)
    pair[1] += np.array([1.0, 2.0, 3.0])  # 4 m apart: both must move about 15 km
    moved = first_order_projection(pair[None], prob.constraints)[0]
    gap_m = np.linalg.norm(moved[1] - moved[0])
    assert np.isfinite(moved).all() and gap_m >= 30e3 - FEASIBILITY_TOL
    assert prob.is_feasible(moved)
    np.testing.assert_allclose(moved.mean(axis=0), pair.mean(axis=0), atol=1.0)
