"""The constraint rows of whole configurations, and the batched first-order projection.

:func:`constraint_rows` stacks every constraint of a :class:`ConstraintSet` on the HAPS of
one configuration (the constraints of the IPOPT projection in :mod:`hapsmodel.projection`).
:func:`first_order_projection` moves many configurations of one HAPS count at once towards
their nearest feasible configuration with a few SQP steps on those rows: the rows, their
Jacobians and the curvature of the multiplier-weighted rows come from CasADi in one mapped
call per step, the active-set step itself is a numba kernel over all configurations.
"""

from __future__ import annotations

import casadi as ca
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.compiled_constraint import FEASIBILITY_TOL
from hapsmodel.constraints import ConstraintSet
from hapsmodel.exceptions import InvalidInputError

__all__ = ["constraint_rows", "first_order_projection", "nudged"]

_STEPS = 30  # SQP steps at most
_SETTLED_M = 1e-3  # a configuration has settled when no coordinate moves more than this
_RIDGE = 1e-12  # keeps the normal equations of dependent active rows regular
_MIN_CURVATURE = 1e-6  # smallest Cholesky pivot of the Lagrangian Hessian taken as convex


def constraint_rows(
    constraint_set: ConstraintSet, positions_m: ca.SX, n: int
) -> tuple[ca.SX, NDArray[np.float64], NDArray[np.float64]]:
    """Every constraint of the set on the n columns of ``positions_m`` (3 x n) as one column.

    Per-HAPS rows (built-ins first) for every HAPS, pair rows for every pair ``i < j``,
    configuration rows once; with their lower and upper bounds (``[0, inf)``, or ``[0, 0]``
    for equalities).
    """
    columns = [positions_m[:, i] for i in range(n)]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    values, lower, upper = [], [], []
    for constraint in constraint_set:
        if constraint.kind == "haps":
            calls = [constraint.function_for()(p) for p in columns]
        elif constraint.kind == "pair":
            calls = [constraint.function_for()(columns[i], columns[j]) for i, j in pairs]
        else:
            calls = [constraint.function_for(n)(positions_m)]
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
    if not (gaps[..., np.triu_indices(n, 1)[0], np.triu_indices(n, 1)[1]] < 1.0).any():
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
        low, convex = _cholesky(eye - curvature[k], _MIN_CURVATURE)
        if not convex:
            low = eye.copy()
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
        out[k] = z[k] + inv_at @ mu - inv_r
        for a in range(rows.size):
            hold[k, rows[a]] = 1 if mu[a] > 0.0 else -1
            lam[k, rows[a]] = mu[a] / scale[rows[a]]
    return out


def first_order_projection(
    positions_ecef_m: ArrayLike, constraint_set: ConstraintSet
) -> NDArray[np.float64]:
    """Nearest feasible configurations by batched SQP steps, all of one HAPS count.

    Solves the problem of :func:`hapsmodel.projection.project_configuration`,
    ``min sum_i |p_i - p0_i|^2`` s.t. every constraint row of the set (built-in, per-HAPS,
    pair and configuration), for K configurations at once. Each step evaluates the rows,
    their Jacobians and the multiplier-weighted curvature (CasADi, one mapped call over the
    running configurations) and moves every configuration to the solution of its quadratic
    model with the active rows linearised (violated or at the boundary, plus those with a
    positive multiplier in the last step; equalities always). The first step, without
    multipliers, is a plain Gauss-Newton projection. A configuration has settled when no
    coordinate moves more than 1 mm in a step: such a fixed point is a KKT point of the
    projection, so on well-posed cases it agrees with IPOPT's local optimum. Feasibility is
    not checked here: the search repair keeps a result only when every constraint holds.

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
    rows, equality = constraint_set.cached(
        ("first_order_rows", n), lambda: _build_rows(constraint_set, n)
    )
    flat, z = anchor.reshape(k, 3 * n), nudged(anchor).reshape(k, 3 * n)
    hold, lam = np.zeros((k, equality.size), np.int8), np.zeros((k, equality.size))
    settled, running = np.zeros(k, bool), np.arange(k)
    for _ in range(_STEPS):
        if running.size == 0:
            break
        g, jac, curvature = _rows(constraint_set, rows, z[running], lam[running])
        finite = np.isfinite(g).all(axis=1) & np.isfinite(jac).all(axis=(1, 2))
        finite &= np.isfinite(curvature).all(axis=(1, 2))
        running = running[finite]
        held, multipliers = np.where(equality, 1, hold[running]).astype(np.int8), lam[running]
        model = (flat[running], z[running], g[finite], jac[finite], curvature[finite])
        step = _sqp_step(*model, held, multipliers)
        hold[running], lam[running] = held, multipliers
        done = np.abs(step - z[running]).max(axis=1, initial=0.0) <= _SETTLED_M
        z[running] = step
        settled[running[done]] = True
        running = running[~done & np.isfinite(step).all(axis=1)]
    z[~settled] = np.nan
    return z.reshape(k, n, 3)
