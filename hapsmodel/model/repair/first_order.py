"""The constraint rows of whole configurations, and the batched first-order projection.

:func:`constraint_rows` stacks every constraint of a :class:`ConstraintSet` on the HAPS of
one configuration (the constraints of the IPOPT projection in
:mod:`hapsmodel.model.repair.projection`). :func:`first_order_projection` moves many configurations
of one HAPS count at once towards their nearest feasible configuration with a few SQP steps on those
rows. The whole loop is one numba call: the rows, their Jacobians and the curvature of the
multiplier-weighted rows come from the per-constraint programs of
:mod:`hapsmodel.model.repair.row_terms`, replayed in numba. When a constraint uses an operation the
replay does not know, the same steps run in a Python loop on one dense CasADi function of every row
(one mapped call per step).
"""

from __future__ import annotations

import casadi as ca
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL
from hapsmodel.model.constraints.constraint_set import ConstraintSet
from hapsmodel.model.repair.row_terms import RowTerms, evaluate_rows, term_members

__all__ = ["constraint_rows", "first_order_projection", "nudged"]

_STEPS = 30  # SQP steps at most
_SETTLED_M = 1e-3  # a configuration has settled when no coordinate moves more than this
_RIDGE = 1e-12  # keeps the normal equations of dependent active rows regular
_MIN_CURVATURE = 1e-6  # smallest Cholesky pivot of the Lagrangian Hessian taken as convex
_PENALTIES = (1.0, 10.0, 100.0, 1000.0)  # augmented-Lagrangian weights tried when it is not
_TRUST_M = 10e3  # a step moves no coordinate further: the linearised rows are trusted that far


def constraint_rows(
    constraint_set: ConstraintSet, positions_m: ca.SX, n: int
) -> tuple[ca.SX, NDArray[np.float64], NDArray[np.float64]]:
    """Every constraint of the set on the n columns of ``positions_m`` (3 x n) as one column.

    Per-HAPS rows (built-ins first) for every HAPS, pair rows for every pair ``i < j``,
    configuration rows once; with their lower and upper bounds (``[0, inf)``, or ``[0, 0]``
    for equalities).
    """
    values, lower, upper = [], [], []
    for constraint in constraint_set:
        if constraint.kind == "configuration":
            calls = [constraint.function_for(n)(positions_m)]
        else:
            calls = [
                constraint.function_for()(*(positions_m[:, i] for i in members))
                for members in term_members(constraint.kind, n)
            ]
        lo, hi = constraint.bounds_for(n)
        values.extend(calls)
        lower.extend([lo] * len(calls))
        upper.extend([hi] * len(calls))
    return ca.vertcat(*values), np.concatenate(lower), np.concatenate(upper)


def nudged(start_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Configurations (..., n, 3) with coincident HAPS nudged 1 m apart, since distance
    constraints have no gradient at zero separation."""
    start_m = start_m.copy()
    n = start_m.shape[-2]
    gaps = np.linalg.norm(start_m[..., :, None, :] - start_m[..., None, :, :], axis=-1)
    if not np.triu(gaps < 1.0, 1).any():
        return start_m  # nothing coincides: no nudge (the common case, checked at once)
    for i in range(n):
        for j in range(i):
            close = np.linalg.norm(start_m[..., i, :] - start_m[..., j, :], axis=-1) < 1.0
            angle = 2.399963 * i  # golden angle: distinct directions
            start_m[..., i, :] += np.where(
                close[..., None], np.array([np.cos(angle), np.sin(angle), 0.3]) * 1.0, 0.0
            )
    return start_m


def _build_rows(constraint_set: ConstraintSet, n: int) -> tuple[ca.Function, NDArray[np.bool_]]:
    """``(P (3 x n), lam (m)) -> (g, dg/dvec(P), d2(lam . g)/dvec(P)^2)`` (dense) and which
    rows are equalities."""
    positions_m = ca.SX.sym("P", 3, n)
    g, _, upper = constraint_rows(constraint_set, positions_m, n)
    lam, z = ca.SX.sym("lam", g.numel()), ca.vec(positions_m)
    curvature = ca.hessian(ca.dot(lam, g), z)[0]
    out = [g, ca.densify(ca.jacobian(g, z)), ca.densify(curvature)]
    return ca.Function(f"rows_{n}", [positions_m, lam], out), upper == 0.0


def _rows(
    constraint_set: ConstraintSet, rows: ca.Function, z: NDArray, lam: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """Rows (K, m), Jacobians (K, m, 3n) and curvatures (K, 3n, 3n) at iterates ``z`` (K, 3n)
    with multipliers ``lam`` (K, m): one mapped call writing straight into numpy buffers
    (CasADi's column-major layouts are these arrays' row-major ones)."""
    (k, c), m = z.shape, rows.size1_out(0)
    mapped = constraint_set.cached(("first_order_map", c, k), lambda: rows.map(k))
    args = [np.ascontiguousarray(z), np.ascontiguousarray(lam)]
    g, jac_t, curvature = np.empty((k, m)), np.empty((k, c, m)), np.empty((k, c, c))
    buffer, evaluate = mapped.buffer()
    for i, arg in enumerate(args):
        buffer.set_arg(i, memoryview(arg))
    for i, res in enumerate((g, jac_t, curvature)):
        buffer.set_res(i, memoryview(res))
    evaluate()
    transposed = (np.ascontiguousarray(a.transpose(0, 2, 1)) for a in (jac_t, curvature))
    return g, *transposed


@numba.njit(cache=True)
def _cholesky(a: NDArray, floor: float) -> tuple[NDArray, bool]:
    """Lower Cholesky factor of a symmetric matrix; False when a pivot is below ``floor``."""
    size = a.shape[0]
    low = np.zeros_like(a)
    for j in range(size):
        pivot = a[j, j]
        for p in range(j):
            pivot -= low[j, p] * low[j, p]
        if not pivot > floor:
            return low, False
        low[j, j] = np.sqrt(pivot)
        for i in range(j + 1, size):
            value = a[i, j]
            for p in range(j):
                value -= low[i, p] * low[j, p]
            low[i, j] = value / low[j, j]
    return low, True


@numba.njit(cache=True)
def _cho_solve(low: NDArray, b: NDArray) -> NDArray:
    """``(low low^T)^-1 b`` for b of shape (size, r)."""
    size, r = b.shape
    y = b.copy()
    for col in range(r):
        for i in range(size):  # forward: low y = b
            value = y[i, col]
            for j in range(i):
                value -= low[i, j] * y[j, col]
            y[i, col] = value / low[i, i]
        for i in range(size - 1, -1, -1):  # backward: low^T x = y
            value = y[i, col]
            for j in range(i + 1, size):
                value -= low[j, i] * y[j, col]
            y[i, col] = value / low[i, i]
    return y


@numba.njit(cache=True)
def _lagrangian_factor(hessian: NDArray, unit: NDArray) -> tuple[NDArray, float]:
    """Cholesky factor of the Lagrangian Hessian for the step, and the penalty ``rho``.

    ``hessian`` itself when convex; else ``hessian + rho unit^T unit`` for the first of
    ``rho`` = 1, 10, 100, 1000 that is: that matrix is positive definite when the Hessian
    is on the null space of the active rows, and gives the same step (the multipliers shift
    by ``rho`` times the active rows' values). The identity (a Gauss-Newton step) when none
    is.
    """
    low, convex = _cholesky(hessian, _MIN_CURVATURE)
    if convex:
        return low, 0.0
    penalty = unit.T @ unit
    for rho in _PENALTIES:
        low, convex = _cholesky(hessian + rho * penalty, _MIN_CURVATURE)
        if convex:
            return low, rho
    return np.eye(hessian.shape[0]), 0.0


@numba.njit(cache=True)
def _sqp_step(
    anchor: NDArray,
    z: NDArray,
    g: NDArray,
    jac: NDArray,
    curvature: NDArray,
    hold: NDArray,
    lam: NDArray,
) -> NDArray:
    """One SQP step of ``min |z - anchor|^2 / 2`` s.t. the active rows, per configuration.

    A row is active when ``hold`` kept it (+1: positive multiplier in the last step, or an
    equality), when violated beyond the tolerance, or when at the boundary (below the
    tolerance) and not just released (``hold`` -1: multiplier <= 0). Active rows are scaled
    to unit gradients. The step solves the KKT system of the quadratic model with the
    Lagrangian Hessian ``I - curvature`` (the identity, a Gauss-Newton step, when that is
    not convex). Updates ``hold`` and ``lam`` (multipliers of ``g``) in place and returns
    the new iterates; NaN where the active rows are degenerate.
    """
    k_count, _, c = jac.shape
    out = np.empty_like(z)
    eye = np.eye(c)
    for k in range(k_count):
        scale = np.sqrt(np.sum(jac[k] ** 2, axis=1))
        near = (g[k] < FEASIBILITY_TOL) & (hold[k] >= 0)
        active = (scale > 0.0) & ((hold[k] > 0) | (g[k] < -FEASIBILITY_TOL) | near)
        rows = np.flatnonzero(active)
        unit = jac[k][rows] / scale[rows][:, None]
        low, rho = _lagrangian_factor(eye - curvature[k], unit)
        inv_at = _cho_solve(low, unit.T.copy())  # H^-1 A^T, (c, w)
        inv_r = _cho_solve(low, (z[k] - anchor[k]).reshape(c, 1)).ravel()
        normal = unit @ inv_at + _RIDGE * np.eye(rows.size)
        rhs = unit @ inv_r - g[k][rows] / scale[rows]
        low_n, regular = _cholesky(normal, 0.0)
        hold[k] = 0
        lam[k] = 0.0
        if not regular:
            out[k] = np.nan
            continue
        mu = _cho_solve(low_n, rhs.reshape(-1, 1)).ravel()
        move = inv_at @ mu - inv_r
        longest = np.abs(move).max()
        if longest > _TRUST_M:
            move *= _TRUST_M / longest
        out[k] = z[k] + move
        mu += rho * g[k][rows] / scale[rows]  # the multipliers of the Hessian itself
        for a in range(rows.size):
            hold[k, rows[a]] = 1 if mu[a] > 0.0 else -1
            lam[k, rows[a]] = mu[a] / scale[rows[a]]
    return out


def first_order_projection(
    positions_ecef_m: ArrayLike, constraint_set: ConstraintSet
) -> NDArray[np.float64]:
    """Nearest feasible configurations by batched SQP steps, all of one HAPS count.

    Solves the problem of :func:`hapsmodel.model.repair.projection.project_configuration`,
    ``min sum_i |p_i - p0_i|^2`` s.t. every constraint row of the set (built-in, per-HAPS,
    pair and configuration), for K configurations at once. Each step evaluates the rows,
    their Jacobians and the multiplier-weighted curvature at the running configurations
    (see the module notes) and moves every configuration to the solution of its quadratic
    model with the active rows linearised (violated or at the boundary, plus those with a
    positive multiplier in the last step; equalities always). The model's Hessian is the
    Lagrangian's when that is convex, else the Lagrangian's plus ``rho A^T A`` of the active
    rows (same step; convex when the Lagrangian is on their null space), else the identity
    (a Gauss-Newton step); the first step, without multipliers, is a plain Gauss-Newton
    projection. No coordinate moves more than 10 km in a step (a trust radius: far
    violations are repaired in several linearisations, not one long extrapolation). A
    configuration has settled when no coordinate moves more than 1 mm in a step: such a
    fixed point is a KKT point of the projection, so on well-posed cases it agrees with
    IPOPT's local optimum. Feasibility is not checked here: the search repair keeps a
    result only when every constraint holds.

    Parameters
    ----------
    positions_ecef_m : array_like, shape (K, n, 3)
        K configurations of n HAPS, ECEF metres.
    constraint_set : ConstraintSet

    Returns
    -------
    ndarray, shape (K, n, 3)
        ECEF metres; NaN for a configuration that did not settle within 30 steps or met a
        non-finite row, Jacobian or degenerate active set.
    """
    anchor = np.asarray(positions_ecef_m, float)
    if anchor.ndim != 3 or anchor.shape[-1] != 3 or not np.isfinite(anchor).all():
        raise InvalidInputError(
            "positions_ecef_m must be finite with shape (K, n, 3) for K configurations of n "
            f"HAPS, got shape {anchor.shape}"
        )
    k, n, _ = anchor.shape
    if k == 0 or n == 0:
        return anchor.copy()
    terms = constraint_set.cached(("row_terms", n), lambda: RowTerms.build(constraint_set, n))
    if terms is None:
        rows, equality = constraint_set.cached(
            ("first_order_rows", n), lambda: _build_rows(constraint_set, n)
        )
    else:
        equality = terms.equality
    flat, z = anchor.reshape(k, 3 * n), nudged(anchor).reshape(k, 3 * n)
    hold, lam = np.zeros((k, equality.size), np.int8), np.zeros((k, equality.size))
    settled = np.zeros(k, bool)
    if terms is not None:
        program = (terms.code, terms.constants, terms.programs, terms.terms, terms.haps)
        _drive(program, flat, z, hold, lam, equality, settled)
    else:
        running = np.arange(k)
        for _ in range(_STEPS):
            if running.size == 0:
                break
            g, jac, curvature = _rows(constraint_set, rows, z[running], lam[running])
            running = _advance(flat, z, g, jac, curvature, hold, lam, equality, running, settled)
    z[~settled] = np.nan
    return z.reshape(k, n, 3)


@numba.njit(cache=True)
def _advance(flat, z, g, jac, curvature, hold, lam, equality, running, settled):  # type: ignore[no-untyped-def]
    """One SQP step (:func:`_sqp_step`) of the configurations ``running``, whose rows,
    Jacobians and curvatures at ``z[running]`` are ``g``, ``jac`` and ``curvature``; updates
    ``z``, ``hold``, ``lam`` and ``settled`` in place and returns the configurations still
    running (not settled, finite)."""
    finite = np.empty(running.size, np.bool_)
    for a in range(running.size):
        finite[a] = np.isfinite(g[a]).all() and np.isfinite(jac[a]).all()
        finite[a] = finite[a] and np.isfinite(curvature[a]).all()
    kept = np.flatnonzero(finite)
    run = running[kept]
    held, multipliers = hold[run], lam[run]
    for r in np.flatnonzero(equality):
        held[:, r] = 1
    step = _sqp_step(flat[run], z[run], g[kept], jac[kept], curvature[kept], held, multipliers)
    still = np.zeros(run.size, np.bool_)
    for a in range(run.size):
        hold[run[a]], lam[run[a]] = held[a], multipliers[a]
        done = np.abs(step[a] - z[run[a]]).max() <= _SETTLED_M
        z[run[a]] = step[a]
        settled[run[a]] = done
        still[a] = not done and np.isfinite(step[a]).all()
    return run[still]


@numba.njit(cache=True)
def _drive(program, flat, z, hold, lam, equality, settled):  # type: ignore[no-untyped-def]
    """The SQP loop of :func:`first_order_projection` with the rows of every running
    configuration assembled from the row terms ``program`` (code, constants, programs,
    terms, HAPS of :class:`~hapsmodel.model.repair.row_terms.RowTerms`) at every step."""
    c, m = z.shape[1], equality.size
    running = np.arange(z.shape[0])
    for _ in range(_STEPS):
        if running.size == 0:
            break
        g, jac = np.empty((running.size, m)), np.empty((running.size, m, c))
        curvature = np.empty((running.size, c, c))
        for a in range(running.size):
            k = running[a]
            evaluate_rows(*program, z[k], lam[k], g[a], jac[a], curvature[a])
        running = _advance(flat, z, g, jac, curvature, hold, lam, equality, running, settled)
