"""The constraint rows of a configuration assembled from small per-constraint programs.

Every constraint of a :class:`~hapsmodel.model.constraints.constraint_set.ConstraintSet` acts on one
HAPS (per-HAPS), on two (pair) or on all n (configuration). Its rows, their gradients and the
curvature of its multiplier-weighted rows depend only on those HAPS' coordinates, so each
constraint is compiled once into two small CasADi programs of its own inputs - ``x -> (g,
dg/dx)`` and ``(x, lam) -> d2(lam . g)/dx2`` - replayed in numba
(:func:`hapsmodel.model.constraints.sx_replay.replay_point`) for every HAPS, pair or configuration
it applies to (a *term*), and scattered into the rows of the whole configuration. The curvature
program runs only for terms with a non-zero multiplier, so a step of the batched projection of
:mod:`hapsmodel.model.repair.first_order` costs the rows and gradients plus the curvature of the
active terms, not the dense Hessian of every row. The rows come in the order of
:func:`term_members`, which :func:`hapsmodel.model.repair.first_order.constraint_rows` shares.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.model.constraints.compiled import Constraint
from hapsmodel.model.constraints.constraint_set import ConstraintSet
from hapsmodel.model.constraints.sx_replay import SxReplay, replay_point

__all__ = ["RowTerms", "evaluate_rows", "term_members"]


@dataclass(frozen=True)
class RowTerms:
    """The programs and terms of a constraint set's rows on configurations of n HAPS.

    Attributes
    ----------
    code, constants : ndarray
        Every program's instruction list (:class:`~hapsmodel.model.constraints.sx_replay.SxReplay`),
        one after the other.
    programs : ndarray (P, 3) int
        Per program: first and past-the-last instruction, work vector length.
    terms : ndarray (T, 5) int
        Per term: its value program, its curvature program, its first row, its row count and
        its HAPS count k.
    haps : ndarray (T, n) int
        The HAPS of each term in input order (first k entries).
    equality : ndarray (m,) bool
        Which rows are equalities.
    """

    code: NDArray[np.int64]
    constants: NDArray[np.float64]
    programs: NDArray[np.int64]
    terms: NDArray[np.int64]
    haps: NDArray[np.int64]
    equality: NDArray[np.bool_]

    @classmethod
    def build(cls, constraint_set: ConstraintSet, n: int) -> RowTerms | None:
        """The terms of ``constraint_set`` on n HAPS, or None when a program cannot be
        replayed (an operation :mod:`hapsmodel.model.constraints.sx_replay` does not know)."""
        replays: list[SxReplay] = []
        terms, haps, equality = [], [], []
        for constraint in constraint_set:
            pair = _programs(constraint, n)
            if pair is None:
                return None
            value_program, curvature_program = len(replays), len(replays) + 1
            replays.extend(pair)
            rows = constraint.is_equality_for(n)
            for members in term_members(constraint.kind, n):
                terms.append([value_program, curvature_program, len(equality), rows.size])
                terms[-1].append(len(members))
                haps.append(list(members) + [0] * (n - len(members)))
                equality.extend(rows)
        lengths = np.array([r.code.shape[0] for r in replays], np.int64)
        stops = np.cumsum(lengths)
        programs = np.stack([stops - lengths, stops, [r.n_work for r in replays]], axis=1)
        return cls(
            np.concatenate([r.code for r in replays]),
            np.concatenate([r.constants for r in replays]),
            programs.astype(np.int64),
            np.array(terms, np.int64).reshape(-1, 5),
            np.array(haps, np.int64).reshape(-1, n),
            np.array(equality, bool),
        )


def term_members(kind: str, n: int) -> list[tuple[int, ...]]:
    """The HAPS of each term of a constraint of ``kind`` on n HAPS, in row order: each HAPS
    (per-HAPS), each pair ``i < j`` (pair), all of them once (configuration). The rows of
    :func:`hapsmodel.model.repair.first_order.constraint_rows` come in this order too."""
    if kind == "haps":
        return [(i,) for i in range(n)]
    if kind == "pair":
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    return [tuple(range(n))]


def _programs(constraint: Constraint, n: int) -> tuple[SxReplay, SxReplay] | None:
    """The value program ``x -> (g, dg/dx)`` and the curvature program ``(x, lam) ->
    d2(lam . g)/dx2`` of one constraint (``x``: its HAPS' coordinates, 3 per HAPS)."""
    k = {"haps": 1, "pair": 2}.get(constraint.kind, n)
    x = ca.SX.sym("x", 3 * k)
    function = constraint.function_for(n)
    if constraint.kind == "configuration":
        g = function(ca.reshape(x, 3, n))
    else:
        g = function(*(x[3 * i : 3 * i + 3] for i in range(k)))
    lam = ca.SX.sym("lam", g.numel())
    value = ca.Function("value", [x], [g, ca.densify(ca.jacobian(g, x))])
    curvature = ca.Function("curvature", [x, lam], [ca.densify(ca.hessian(ca.dot(lam, g), x)[0])])
    replays = SxReplay.from_function(value), SxReplay.from_function(curvature)
    return None if replays[0] is None or replays[1] is None else (replays[0], replays[1])


@numba.njit(cache=True)
def evaluate_rows(code, constants, programs, terms, haps, z, lam, g, jac, curvature):  # type: ignore[no-untyped-def]
    """Rows ``g`` (m,), Jacobian ``jac`` (m, 3n) and curvature ``curvature`` (3n, 3n) of
    ``lam . g`` at one configuration ``z`` (3n,: HAPS after HAPS) with multipliers ``lam``
    (m,), written in place. A term's curvature is evaluated only when one of its
    multipliers is non-zero."""
    jac[:] = 0.0
    curvature[:] = 0.0
    widest = 3 * haps.shape[1]
    point = np.empty(widest + g.size)
    columns = np.empty(widest, np.int64)
    out = np.empty(g.size * (widest + 1) + widest * widest)
    for t in range(terms.shape[0]):
        value_program, curvature_program, row, n_rows, k = terms[t]
        width = 3 * k
        for a in range(width):
            columns[a] = 3 * haps[t, a // 3] + a % 3
            point[a] = z[columns[a]]
        start, stop, n_work = programs[value_program]
        replay_point(code[start:stop], constants[start:stop], point, np.empty(n_work), out)
        g[row : row + n_rows] = out[:n_rows]
        for a in range(width):
            for r in range(n_rows):
                jac[row + r, columns[a]] = out[n_rows + r + n_rows * a]
        if not (lam[row : row + n_rows] != 0.0).any():
            continue
        point[width : width + n_rows] = lam[row : row + n_rows]
        start, stop, n_work = programs[curvature_program]
        replay_point(code[start:stop], constants[start:stop], point, np.empty(n_work), out)
        for a in range(width):
            for b in range(width):
                curvature[columns[a], columns[b]] += out[a + width * b]
