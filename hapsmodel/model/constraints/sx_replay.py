"""A CasADi SX function replayed in numba over many points, bit for bit.

An SX :class:`casadi.Function` is a list of scalar instructions on a work vector. Replaying
that list with the same IEEE operations (``+ - * /``, ``sqrt`` exactly rounded, ``atan2`` and
``pow`` from the same C library CasADi calls) gives the same bits as
``function.map(n)(points)``, without CasADi's per-call conversions; :func:`replay` is the
compiled kernel, callable from other numba code (the batched SQP of
:mod:`hapsmodel.model.repair.first_order` evaluates its rows with it inside its own loop). Only
instruction lists made of the operations below are replayed (:meth:`SxReplay.from_function` returns
None for anything else), and none when numba maps loops of math calls to SVML (whose ``atan2`` and
``pow`` differ from the C library's in the last bit).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["SxReplay", "replay", "replay_point"]

_CONST, _INPUT, _OUTPUT, _ADD, _SUB, _MUL, _DIV, _NEG, _SQ, _TWICE, _INV, _SQRT = range(12)
_FABS, _ATAN2, _POW = 12, 13, 14
_OPCODES = {
    ca.OP_CONST: _CONST,
    ca.OP_INPUT: _INPUT,
    ca.OP_OUTPUT: _OUTPUT,
    ca.OP_ADD: _ADD,
    ca.OP_SUB: _SUB,
    ca.OP_MUL: _MUL,
    ca.OP_DIV: _DIV,
    ca.OP_NEG: _NEG,
    ca.OP_SQ: _SQ,
    ca.OP_TWICE: _TWICE,
    ca.OP_INV: _INV,
    ca.OP_SQRT: _SQRT,
    ca.OP_FABS: _FABS,
    ca.OP_ATAN2: _ATAN2,
    ca.OP_CONSTPOW: _POW,
    ca.OP_POW: _POW,
}


@dataclass(frozen=True)
class SxReplay:
    """The instruction list of one SX function with dense inputs and dense outputs.

    Attributes
    ----------
    code : ndarray (K, 4) int
        Per instruction: operation, destination, first and second operand. Work rows are
        destinations and operands; an input instruction's first operand is the row of the
        stacked inputs, an output instruction's destination the row of the stacked outputs
        (each output's elements in CasADi's column-major order, the outputs one after the
        other).
    constants : ndarray (K,)
        The value of each constant instruction.
    n_work, n_out : int
        Work vector length and the stacked outputs' length.
    """

    code: NDArray[np.int64]
    constants: NDArray[np.float64]
    n_work: int
    n_out: int

    @classmethod
    def from_function(cls, function: ca.Function) -> SxReplay | None:
        """The replay of ``function``, or None if it cannot be replayed exactly."""
        dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in()))
        dense &= all(function.sparsity_out(i).is_dense() for i in range(function.n_out()))
        if numba.config.USING_SVML or not function.is_a("SXFunction") or not dense:
            return None
        offsets = (
            np.cumsum([0] + [function.nnz_in(i) for i in range(function.n_in())]),
            np.cumsum([0] + [function.nnz_out(i) for i in range(function.n_out())]),
        )
        rows, constants = [], []
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            if op not in _OPCODES:
                return None
            rows.append(_row(function, k, op, offsets))
            constants.append(function.instruction_constant(k) if op == ca.OP_CONST else 0.0)
        return cls(
            np.array(rows, np.int64).reshape(-1, 4),
            np.array(constants, float),
            int(function.sz_w()),
            int(offsets[1][-1]),
        )

    def __call__(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Stacked outputs (n_out, N) at N points given as stacked inputs (n_in, N),
        C-contiguous."""
        work = np.empty((self.n_work, points.shape[1]))
        out = np.empty((self.n_out, points.shape[1]))
        replay(self.code, self.constants, points, work, out)
        return out


def _row(
    function: ca.Function, k: int, op: int, offsets: tuple[NDArray[np.int64], NDArray[np.int64]]
) -> list[int]:
    """``[operation, destination, operand, operand]`` of instruction ``k`` (``offsets``: where
    each input and each output starts in the stacked inputs and outputs)."""
    operands = list(function.instruction_input(k))
    destination = list(function.instruction_output(k))
    if op == ca.OP_INPUT:  # operands: input index, element; destination: work row
        return [_INPUT, destination[0], int(offsets[0][operands[0]] + operands[1]), 0]
    if op == ca.OP_OUTPUT:  # destination: output index, element; operand: work row
        return [_OUTPUT, int(offsets[1][destination[0]] + destination[1]), operands[0], 0]
    first, second = [*operands, 0, 0][:2]
    return [_OPCODES[op], destination[0], first, second]


@numba.njit(error_model="numpy", inline="always")
def _scalar(op, a, b):  # type: ignore[no-untyped-def]
    """One arithmetic instruction on scalars: the operations of :func:`_apply` one point at a
    time (both are tested against CasADi)."""
    if op == _MUL:  # the most frequent operations first
        return a * b
    if op == _ADD:
        return a + b
    if op == _DIV:
        return a / b
    if op == _SUB:
        return a - b
    if op == _TWICE:
        return 2.0 * a
    if op == _NEG:
        return -a
    if op == _SQ:
        return a * a
    if op == _INV:
        return 1.0 / a
    if op == _SQRT:
        return np.sqrt(a)
    if op == _FABS:
        return abs(a)
    if op == _ATAN2:
        return np.arctan2(a, b)
    return a**b  # _POW


@numba.njit(error_model="numpy", cache=True)
def _apply(op, dst, a, b, constant):  # type: ignore[no-untyped-def]
    """One instruction over all points; ``dst`` may be ``a`` or ``b`` (element-wise)."""
    n = dst.size
    if op == _CONST:
        dst[:] = constant
    elif op == _ADD:
        for i in range(n):
            dst[i] = a[i] + b[i]
    elif op == _SUB:
        for i in range(n):
            dst[i] = a[i] - b[i]
    elif op == _MUL:
        for i in range(n):
            dst[i] = a[i] * b[i]
    elif op == _DIV:
        for i in range(n):
            dst[i] = a[i] / b[i]
    elif op == _NEG:
        for i in range(n):
            dst[i] = -a[i]
    elif op == _SQ:
        for i in range(n):
            dst[i] = a[i] * a[i]
    elif op == _TWICE:
        for i in range(n):
            dst[i] = 2.0 * a[i]
    elif op == _INV:
        for i in range(n):
            dst[i] = 1.0 / a[i]
    elif op == _SQRT:
        for i in range(n):
            dst[i] = np.sqrt(a[i])
    elif op == _FABS:
        for i in range(n):
            dst[i] = abs(a[i])
    elif op == _ATAN2:
        for i in range(n):
            dst[i] = np.arctan2(a[i], b[i])
    else:  # _POW
        for i in range(n):
            dst[i] = a[i] ** b[i]


@numba.njit(error_model="numpy", cache=True)
def replay(code, constants, points, work, out):  # type: ignore[no-untyped-def]
    """Run the instruction list ``code`` (with ``constants``) at the N columns of ``points``
    (stacked inputs, n_in x N) into ``out`` (stacked outputs, n_out x N), using ``work``
    (n_work x N) as the work vector: one instruction over all points at a time (the
    operations of :func:`_apply`)."""
    for k in range(code.shape[0]):
        op, dst, a, b = code[k, 0], code[k, 1], code[k, 2], code[k, 3]
        if op == _INPUT:
            work[dst] = points[a]
        elif op == _OUTPUT:
            out[dst] = work[a]
        else:
            _apply(op, work[dst], work[a], work[b], constants[k])


@numba.njit(error_model="numpy", cache=True)
def replay_point(code, constants, point, work, out):  # type: ignore[no-untyped-def]
    """:func:`replay` at one point: ``point`` (n_in,), ``work`` (n_work,), ``out`` (n_out,);
    faster than :func:`replay` on one column, since no instruction takes a row view."""
    for k in range(code.shape[0]):
        op, dst, a, b = code[k, 0], code[k, 1], code[k, 2], code[k, 3]
        if op > _OUTPUT:
            work[dst] = _scalar(op, work[a], work[b])
        elif op == _INPUT:
            work[dst] = point[a]
        elif op == _OUTPUT:
            out[dst] = work[a]
        else:
            work[dst] = constants[k]
