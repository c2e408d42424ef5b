"""A named constraint compiled from a CasADi comparison, and its violation amount.

Every constraint is a compiled CasADi function normalised to ``g(x) >= 0`` (inequality
components) or ``g(x) == 0`` (equality components). One evaluation of a constraint is
satisfied when its *violation amount*

    amount = max over components of ( max(0, -g) for inequalities, |g| for equalities )

is at most :data:`FEASIBILITY_TOL`
(:meth:`hapsmodel.model.constraints.constraint_set.ConstraintSet.violations` then reports 0); the
amount is in the constraint's own units (``units``).

Kinds
-----
``"haps"``
    Applies to every HAPS of a configuration: ``fn(p) -> comparison`` with ``p`` the 3x1
    ECEF position in metres.
``"pair"``
    Applies to every pair ``i < j`` of HAPS of a configuration: ``fn(p, q) -> comparison``.
``"configuration"``
    Applies to a whole configuration of ``n`` HAPS: ``fn(P) -> comparison`` with ``P`` the
    3 x n matrix of positions (one column per HAPS). Compiled lazily per ``n``.

A user callable receives CasADi ``SX`` symbols and must return a CasADi comparison such as
``ca.norm_2(p - q) >= 20e3`` (``<=``, ``>=``, ``==``, ``<`` and ``>``; vector-valued
comparisons and ``ca.vertcat`` of comparisons work too). CasADi stores ``a >= b`` as
``b <= a``; the normalised value of ``lhs <= rhs`` (and of ``lhs == rhs``) is
``g = rhs - lhs``.
"""

from __future__ import annotations

import inspect
import re
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.region import Region

__all__ = ["FEASIBILITY_TOL", "KINDS", "Constraint", "compile_constraint"]

FEASIBILITY_TOL = 1e-4
"""Violation amounts at or below this value (in the constraint's units: 0.1 mm, 1e-4 deg) are
numerical noise of the projection and the chart round trip, and count as satisfied."""

KINDS = ("haps", "pair", "configuration")
"""The constraint kinds: per HAPS, per pair of HAPS, per whole configuration."""

_ARGUMENTS = {"haps": "(p)", "pair": "(p, q)", "configuration": "(P)"}
_ARGUMENT_SHAPES = {"haps": "p (3x1)", "pair": "p, q (3x1 each)", "configuration": "P (3 x n)"}
_EXAMPLES = {
    "haps": "ca.norm_2(p - c) <= 150e3",
    "pair": "ca.norm_2(p - q) >= 20e3",
    "configuration": "ca.sum2(P[2, :]) >= 0",
}
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_.:\-\[\]]*")
_COMPARISON_OPS = {ca.OP_LE: False, ca.OP_LT: False, ca.OP_EQ: True}
_MAP_CACHE_SIZE = 32


# --------------------------------------------------------------------------------------------
# Compilation of a user callable
# --------------------------------------------------------------------------------------------


def _check_name(name: object) -> str:
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise InvalidInputError(
            f"constraint name {name!r} is not valid; use a non-empty identifier-like string "
            "such as 'min_separation' (letters, digits, '_', '.', '-', ':', '[', ']')"
        )
    return name


def _check_kind(kind: object, name: str) -> str:
    if kind not in KINDS:
        raise InvalidInputError(
            f"constraint '{name}' has kind {kind!r}; use one of 'haps' (fn(p)), "
            "'pair' (fn(p, q)) or 'configuration' (fn(P))"
        )
    return str(kind)


def _check_arity(fn: Callable[..., Any], kind: str, name: str) -> None:
    if not callable(fn):
        raise InvalidInputError(
            f"constraint '{name}' must be a callable {_ARGUMENTS[kind]} returning a CasADi "
            f"comparison, got {type(fn).__name__}"
        )
    try:
        signature = inspect.signature(fn)
    except (TypeError, ValueError):  # some builtins and C callables have no signature
        return
    n_args = 2 if kind == "pair" else 1
    try:
        signature.bind(*range(n_args))
    except TypeError:
        raise InvalidInputError(
            f"constraint '{name}' of kind '{kind}' is called with {n_args} argument(s) "
            f"{_ARGUMENTS[kind]}, but its signature is {signature}; change the callable or "
            "the kind"
        ) from None


def _symbols(kind: str, n: int) -> list[ca.SX]:
    if kind == "haps":
        return [ca.SX.sym("p", 3)]
    if kind == "pair":
        return [ca.SX.sym("p", 3), ca.SX.sym("q", 3)]
    return [ca.SX.sym("P", 3, n)]


def _call(fn: Callable[..., Any], args: list[ca.SX], kind: str, name: str) -> Any:
    try:
        return fn(*args)
    except Exception as exc:
        raise InvalidInputError(
            f"constraint '{name}' failed when called with CasADi symbols: "
            f"{type(exc).__name__}: {' '.join(str(exc).split())}; it receives SX symbols "
            f"{_ARGUMENT_SHAPES[kind]} and must use CasADi operations (ca.norm_2, ca.dot, ...) "
            "on them"
        ) from exc


def _decompose(result: Any, kind: str, name: str) -> tuple[ca.SX, NDArray[np.bool_]]:
    """Split a CasADi comparison into ``g`` (column) and its equality mask."""
    hint = f"such as {_EXAMPLES[kind]}"
    if not isinstance(result, ca.SX):
        got = type(result).__name__ if result is not None else "None"
        raise InvalidInputError(
            f"constraint '{name}' must return a CasADi comparison {hint}, got {got}"
        )
    if result.numel() == 0:
        raise InvalidInputError(f"constraint '{name}' returned an empty expression; {hint}")
    if result.is_constant():
        raise InvalidInputError(
            f"constraint '{name}' is a constant comparison ({result}); it must depend on its "
            f"arguments {_ARGUMENTS[kind]}, {hint}"
        )
    flat = ca.vec(ca.densify(result))
    values, equality = [], []
    for k in range(flat.numel()):
        elem = flat[k]
        op = next((op for op in _COMPARISON_OPS if elem.is_op(op)), None)
        if op is None:
            raise InvalidInputError(
                f"constraint '{name}' must return a CasADi comparison {hint} (<=, >= or ==), "
                f"but component {k} is the expression {str(elem)[:80]}"
            )
        values.append(elem.dep(1) - elem.dep(0))
        equality.append(_COMPARISON_OPS[op])
    return ca.vertcat(*values), np.array(equality, dtype=bool)


def _function_name(name: str) -> str:
    return "g_" + (re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_") or "constraint")


def _constant_for_count(
    result: ca.SX, name: str, n: int
) -> tuple[ca.Function, NDArray[np.bool_]]:
    """A configuration rule that CasADi folds to a constant for ``n`` HAPS (e.g. a spread of
    one HAPS): always satisfied (``g = 0``), or refused when it can never hold."""
    if not np.all(np.asarray(ca.DM(result)) != 0):
        raise InvalidInputError(
            f"constraint '{name}' can never hold with {n} HAPS (it is the constant comparison "
            f"{result} for that count); exclude the count with n_min=... / n_max=..."
        )
    P = ca.SX.sym("P", 3, n)
    return ca.Function(_function_name(name), [P], [ca.SX.zeros(1)], ["P"], ["g"]), np.zeros(
        1, dtype=bool
    )


def _build(
    fn: Callable[..., Any], kind: str, name: str, n: int
) -> tuple[ca.Function, NDArray[np.bool_]]:
    args = _symbols(kind, n)
    result = _call(fn, args, kind, name)
    if kind == "configuration" and isinstance(result, ca.SX) and result.is_constant():
        return _constant_for_count(result, name, n)
    g, equality = _decompose(result, kind, name)
    if not ca.depends_on(g, ca.vertcat(*[ca.vec(a) for a in args])):
        raise InvalidInputError(
            f"constraint '{name}' compares constants; it must depend on its arguments "
            f"{_ARGUMENTS[kind]}, such as {_EXAMPLES[kind]}"
        )
    try:
        inputs = ["P"] if kind == "configuration" else ["p", "q"][: len(args)]
        function = ca.Function(_function_name(name), args, [g], inputs, ["g"])
    except RuntimeError as exc:
        raise InvalidInputError(
            f"constraint '{name}' uses CasADi symbols other than its arguments "
            f"{_ARGUMENTS[kind]}; build it only from the arguments and constants"
        ) from exc
    return function, equality


# --------------------------------------------------------------------------------------------
# Constraint
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Constraint:
    """A compiled constraint, normalised to ``g >= 0`` (and ``g == 0`` for equalities).

    Attributes
    ----------
    name : str
        Unique name within a :class:`ConstraintSet`; keys of the violations dictionary.
    kind : str
        ``"haps"`` (``function(p)``), ``"pair"`` (``function(p, q)``) or ``"configuration"``
        (built per HAPS count, see :meth:`function_for`).
    function : casadi.Function or None
        ``p -> g`` or ``(p, q) -> g`` with ``g`` of shape (m, 1); ``None`` for configuration
        constraints, whose function depends on the HAPS count.
    is_equality : ndarray of bool, shape (m,)
        Which components of ``g`` are equalities (empty for configuration constraints: use
        :meth:`is_equality_for`).
    builtin : bool
        True for the built-in elevation mask and altitude band.
    units : str
        Units of ``g`` and of the violation amount ("deg", "m", "" when unknown).
    source : callable or None
        The user callable a configuration constraint is compiled from.
    region : Region or None
        For built-in constraints: the region they describe.
    """

    name: str
    kind: str
    function: ca.Function | None
    is_equality: NDArray[np.bool_]
    builtin: bool = False
    units: str = ""
    source: Callable[..., Any] | None = field(default=None, repr=False)
    region: Region | None = field(default=None, repr=False)
    _compiled: dict[int, tuple[ca.Function, NDArray[np.bool_]]] = field(
        default_factory=dict, repr=False
    )
    _maps: OrderedDict[tuple[int, int], ca.Function] = field(
        default_factory=OrderedDict, repr=False
    )

    def _for(self, n: int | None) -> tuple[ca.Function, NDArray[np.bool_]]:
        if self.kind != "configuration":
            assert self.function is not None
            return self.function, self.is_equality
        if n is None or int(n) != n or n < 1:
            raise InvalidInputError(
                f"configuration constraint '{self.name}' needs a HAPS count n >= 1, got {n!r}"
            )
        n = int(n)
        if n not in self._compiled:
            assert self.source is not None
            try:
                self._compiled[n] = _build(self.source, self.kind, self.name, n)
            except InvalidInputError as exc:
                raise InvalidInputError(f"{exc} (compiled for n = {n} HAPS)") from exc
        return self._compiled[n]

    def function_for(self, n: int | None = None) -> ca.Function:
        """The CasADi function for configurations of ``n`` HAPS (``n`` ignored unless kind is
        ``"configuration"``, whose function ``P (3 x n) -> g`` is compiled once per ``n``)."""
        return self._for(n)[0]

    def is_equality_for(self, n: int | None = None) -> NDArray[np.bool_]:
        """Equality mask of the components of :meth:`function_for` ``(n)``."""
        return self._for(n)[1]

    def bounds_for(self, n: int | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper bounds of ``g`` for a solver: ``[0, inf)``, or ``[0, 0]`` (equality)."""
        equality = self.is_equality_for(n)
        lower = np.zeros(equality.size)
        return lower, np.where(equality, 0.0, np.inf)

    def mapped(self, count: int, n: int | None = None) -> ca.Function:
        """``function_for(n).map(count)``, cached (least recently used) per ``(count, n)``."""
        key = (int(count), int(n or 0) if self.kind == "configuration" else 0)
        if key in self._maps:
            self._maps.move_to_end(key)
        else:
            self._maps[key] = self.function_for(n).map(key[0])
            if len(self._maps) > _MAP_CACHE_SIZE:
                self._maps.popitem(last=False)
        return self._maps[key]

    def amounts(self, g: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
        """Violation amount of each evaluation from values ``g`` of shape (m, K).

        ``max(0, -g)`` for inequality and ``|g|`` for equality components, maximum over
        components; a NaN value counts as an infinite violation.
        """
        g = np.asarray(g, float).reshape(self.is_equality_for(n).size, -1)
        equality = self.is_equality_for(n)[:, None]
        amount = np.where(equality, np.abs(g), np.maximum(0.0, -g))
        amount = np.where(np.isnan(amount), np.inf, amount)
        return amount.max(axis=0, initial=0.0)


def compile_constraint(
    fn: Callable[..., Any],
    kind: str,
    name: str,
    *,
    units: str = "",
    counts: Iterable[int] | None = None,
) -> Constraint:
    """Compile a user callable into a :class:`Constraint`.

    Parameters
    ----------
    fn : callable
        ``fn(p)`` (kind ``"haps"``), ``fn(p, q)`` (``"pair"``) or ``fn(P)``
        (``"configuration"``), called with CasADi ``SX`` symbols (``p``, ``q`` 3x1 ECEF metres,
        ``P`` 3 x n); must return a CasADi comparison such as ``ca.norm_2(p - q) >= 20e3``.
    kind : {"haps", "pair", "configuration"}
    name : str
        Identifier-like name (``min_separation``, ``keep_out.airport``).
    units : str, optional
        Units of the constraint values, reported with the violation amounts.
    counts : iterable of int, optional
        For configuration constraints only: HAPS counts to compile (and so check) right away.
        Without it a configuration constraint is checked when first compiled for a count.

    Raises
    ------
    InvalidInputError
        Invalid name or kind, wrong number of arguments, the callable raising, or a result
        that is not a comparison depending on the arguments.
    """
    name = _check_name(name)
    kind = _check_kind(kind, name)
    _check_arity(fn, kind, name)
    if kind == "configuration":
        constraint = Constraint(
            name, kind, None, np.zeros(0, bool), builtin=False, units=units, source=fn
        )
        for n in counts or ():
            constraint.function_for(n)
        return constraint
    function, equality = _build(fn, kind, name, 0)
    return Constraint(name, kind, function, equality, builtin=False, units=units)
