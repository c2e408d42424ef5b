"""Constraint sets: the built-in constraints of a region plus user constraints, evaluated in
batch over populations, and the shipped constraint factories.

A :class:`ConstraintSet` holds the built-in constraints of one
:class:`~hapsmodel.model.region.Region`
(:func:`hapsmodel.model.constraints.region.builtin_constraints`) followed by user constraints
compiled with :func:`hapsmodel.model.constraints.compiled.compile_constraint`;
:meth:`ConstraintSet.violations` reports every constraint's violation amount for a whole population,
each constraint in one batched call: per-HAPS and pair constraints replayed in numba
(:class:`~hapsmodel.model.constraints.sx_replay.SxReplay`, bit for bit what CasADi computes),
configuration constraints and those of operations the replay does not know by CasADi on numpy
memory. The factories (:func:`min_separation_m`, :func:`min_separation_deg`,
:func:`azimuth_keep_out`, :func:`max_slant_range_m`) build named user constraints.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from typing import Any

import casadi as ca
import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL, Constraint, compile_constraint
from hapsmodel.model.constraints.region import builtin_constraints
from hapsmodel.model.constraints.sx_replay import SxReplay
from hapsmodel.model.region import Region, require_region, validated_center_lla

__all__ = [
    "ConstraintSet",
    "azimuth_keep_out",
    "max_slant_range_m",
    "min_separation_deg",
    "min_separation_m",
]


def _population(
    positions_ecef_m: ArrayLike, counts: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    positions = np.asarray(positions_ecef_m, float)
    if positions.ndim != 3 or positions.shape[-1] != 3:
        raise InvalidInputError(
            "positions_ecef_m must have shape (P, n_max, 3) (configurations, HAPS, xyz; NaN "
            f"padding beyond each count), got {positions.shape}; use x[None] for one "
            "configuration"
        )
    n_pop, n_max, _ = positions.shape
    if counts is None:
        counts_arr = np.full(n_pop, n_max, dtype=np.int64)
    else:
        raw = np.asarray(counts)
        counts_arr = raw.astype(np.int64).reshape(-1)
        if counts_arr.shape != (n_pop,) or np.any(counts_arr != raw.reshape(-1)):
            raise InvalidInputError(
                f"counts must hold one integer HAPS count per configuration ({n_pop}), got {raw!r}"
            )
    if np.any((counts_arr < 0) | (counts_arr > n_max)):
        raise InvalidInputError(f"counts must lie in [0, {n_max}] (n_max of positions)")
    active = np.arange(n_max)[None, :] < counts_arr[:, None]
    if not np.all(np.isfinite(positions[active])):
        k, i = np.argwhere(active & ~np.isfinite(positions).all(axis=-1))[0]
        raise InvalidInputError(
            f"configuration {k} has a non-finite position for HAPS {i} < its count "
            f"{counts_arr[k]}; put the active HAPS first and NaN only in the padding"
        )
    return positions, counts_arr


class ConstraintSet:
    """The built-in constraints of one region plus user constraints, in insertion order.

    Parameters
    ----------
    region : Region
        Where a HAPS may fly; its two built-in constraints come first.

    Notes
    -----
    :meth:`total_violation` adds the amounts of all constraints with a scale of 1 each, so a
    violation of 1 deg of elevation weighs like 1 m of altitude; it is meant for ranking
    infeasible configurations (constrained domination), where only "0 or not" and the order
    of magnitude matter.
    """

    def __init__(self, region: Region) -> None:
        self._region = require_region(region, "ConstraintSet")
        self._constraints: list[Constraint] = builtin_constraints(self._region)
        self._derived: dict[Hashable, Any] = {}
        self._replays = {c.name: SxReplay.from_function(c.function) for c in self._constraints}

    @property
    def region(self) -> Region:
        """The region of the built-in constraints."""
        return self._region

    # ---- contents ----------------------------------------------------------------------------

    def add(
        self,
        fn: Callable[..., Any],
        kind: str,
        name: str,
        *,
        units: str = "",
        counts: Iterable[int] | None = None,
    ) -> Constraint:
        """Compile and append a user constraint (see :func:`compile_constraint`)."""
        if isinstance(name, str) and name in self.names:
            raise InvalidInputError(
                f"a constraint named '{name}' already exists; pick another name"
            )
        constraint = compile_constraint(fn, kind, name, units=units, counts=counts)
        self._constraints.append(constraint)
        if constraint.kind != "configuration":  # compiled per count: CasADi evaluates it
            self._replays[constraint.name] = SxReplay.from_function(constraint.function)
        self._derived.clear()
        return constraint

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        """All constraints, built-ins first, then user constraints in insertion order."""
        return tuple(self._constraints)

    @property
    def names(self) -> list[str]:
        """Constraint names in order (the keys of :meth:`violations`)."""
        return [c.name for c in self._constraints]

    @property
    def user_constraints(self) -> tuple[Constraint, ...]:
        """The user constraints in insertion order."""
        return tuple(c for c in self._constraints if not c.builtin)

    @property
    def has_user_geometry(self) -> bool:
        """True when a user constraint of kind ``"haps"`` or ``"pair"`` exists."""
        return any(c.kind in ("haps", "pair") for c in self.user_constraints)

    def __len__(self) -> int:
        return len(self._constraints)

    def __iter__(self) -> Iterator[Constraint]:
        return iter(self._constraints)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __getitem__(self, name: str) -> Constraint:
        for constraint in self._constraints:
            if constraint.name == name:
                return constraint
        raise KeyError(f"no constraint named {name!r}; the set holds {self.names}")

    def cached(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """A derived object (e.g. a solver) cached until the next :meth:`add`."""
        if key not in self._derived:
            self._derived[key] = build()
        return self._derived[key]

    # ---- evaluation --------------------------------------------------------------------------

    def violations(
        self, positions_ecef_m: ArrayLike, counts: ArrayLike | None = None
    ) -> dict[str, NDArray[np.float64]]:
        """Violation amount of every constraint for every configuration of a population.

        Parameters
        ----------
        positions_ecef_m : array_like, shape (P, n_max, 3)
            ECEF metres; configuration k uses its first ``counts[k]`` rows (the rest may be
            NaN).
        counts : array_like of int, shape (P,), optional
            HAPS per configuration (default: all ``n_max``).

        Returns
        -------
        dict of str to ndarray, shape (P,)
            For each constraint name, the largest amount over the configuration's HAPS (or
            pairs ``i < j``, or the configuration itself). Amounts at or below
            :data:`FEASIBILITY_TOL` are reported as 0 (satisfied), as are constraints that do
            not apply (no HAPS, no pair), so a configuration is feasible exactly when all its
            amounts are 0.
            Each constraint is evaluated in one batched call over all HAPS or pairs of the
            whole population (replayed in numba when its operations allow, else with
            ``Function.map``); configuration constraints once per count.
        """
        positions, counts_arr = _population(positions_ecef_m, counts)
        n_pop, n_max, _ = positions.shape
        haps_k, haps_i = np.nonzero(np.arange(n_max)[None, :] < counts_arr[:, None])
        haps = np.ascontiguousarray(positions[haps_k, haps_i].T)
        pairs = None  # built for the first pair constraint
        out: dict[str, NDArray[np.float64]] = {}
        for constraint in self._constraints:
            amount = np.zeros(n_pop)
            if constraint.kind == "haps" and haps_k.size:
                _scatter_max(amount, haps_k, self.amounts(constraint, [haps]))
            elif constraint.kind == "pair":
                pair_k, first, second = pairs = pairs or _pairs(positions, counts_arr)
                if pair_k.size:
                    _scatter_max(amount, pair_k, self.amounts(constraint, [first, second]))
            elif constraint.kind == "configuration":
                _configuration_amounts(constraint, positions, counts_arr, amount)
            out[constraint.name] = np.where(amount <= FEASIBILITY_TOL, 0.0, amount)
        return out

    def amounts(
        self, constraint: Constraint, args: Sequence[NDArray[np.float64]], n: int | None = None
    ) -> NDArray[np.float64]:
        """Violation amounts (K,) of one constraint of the set at column-stacked arguments:
        ``[p]`` (3, K) for a per-HAPS constraint, ``[p, q]`` for a pair, ``[P]`` (3, K n) for
        configurations of n HAPS; replayed in numba when it can be, else by CasADi (amounts
        not clipped at the tolerance). :meth:`violations` evaluates every constraint by it."""
        replay = self._replays.get(constraint.name)
        if replay is None or constraint.kind == "configuration":
            return _evaluate(constraint, args, n)
        return _replayed_amounts(
            replay(np.ascontiguousarray(np.vstack(args))), constraint.is_equality
        )

    def total_violation(
        self, positions_ecef_m: ArrayLike, counts: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Sum over constraints of amount / scale per configuration (scale 1 for every
        constraint, see the class notes), shape (P,)."""
        amounts = self.violations(positions_ecef_m, counts)
        return np.sum(list(amounts.values()), axis=0)

    def is_feasible(
        self, positions_ecef_m: ArrayLike, counts: ArrayLike | None = None
    ) -> NDArray[np.bool_]:
        """True for configurations whose every amount is at most :data:`FEASIBILITY_TOL`
        (equivalently, whose :meth:`total_violation` is 0), shape (P,)."""
        return self.total_violation(positions_ecef_m, counts) == 0.0


def _pairs(
    positions: NDArray[np.float64], counts: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Configuration of every pair ``i < j`` of active HAPS and the two positions (3, K)."""
    pair_i, pair_j = np.triu_indices(positions.shape[1], k=1)
    pair_k, pair_idx = np.nonzero(pair_j[None, :] < counts[:, None])
    return pair_k, positions[pair_k, pair_i[pair_idx]].T, positions[pair_k, pair_j[pair_idx]].T


def _evaluate(
    constraint: Constraint, args: Sequence[NDArray[np.float64]], n: int | None = None
) -> NDArray[np.float64]:
    """Amounts of ``constraint`` on column-stacked arguments in one mapped call.

    The call reads and writes numpy memory directly (``Function.buffer``): a dense (3, K)
    argument is its transpose's C-ordered memory, CasADi's column-major layout.
    """
    count = args[0].shape[1] // (n or 1)
    buffer, call = constraint.mapped(count, n).buffer()
    inputs = [np.ascontiguousarray(np.asarray(a, float).T) for a in args]
    g = np.empty((count, constraint.is_equality_for(n).size))  # its transpose, column-major
    for i, a in enumerate(inputs):
        buffer.set_arg(i, memoryview(a))
    buffer.set_res(0, memoryview(g))
    call()
    return constraint.amounts(g.T, n)


@numba.njit(cache=True)
def _replayed_amounts(g, equality):  # type: ignore[no-untyped-def]
    """Amount of every column of ``g`` (m, K) as in :meth:`Constraint.amounts`:
    ``max(0, -g)`` or ``|g|`` over the components, NaN as infinite."""
    out = np.zeros(g.shape[1])
    for j in range(g.shape[1]):
        amount = 0.0
        for c in range(g.shape[0]):
            v = abs(g[c, j]) if equality[c] else -g[c, j]
            v = np.inf if np.isnan(v) else v
            amount = v if v > amount else amount
        out[j] = amount
    return out


def _scatter_max(out: NDArray[np.float64], index: NDArray[np.int64], values: ArrayLike) -> None:
    np.maximum.at(out, index, np.asarray(values, float))


def _configuration_amounts(
    constraint: Constraint,
    positions: NDArray[np.float64],
    counts: NDArray[np.int64],
    out: NDArray[np.float64],
) -> None:
    """Configuration constraints are evaluated once per HAPS count (count 0 is skipped)."""
    for n in np.unique(counts[counts > 0]):
        members = np.flatnonzero(counts == n)
        stacked = positions[members, :n].reshape(-1, 3).T  # column block k holds member k
        out[members] = _evaluate(constraint, [stacked], int(n))


# --------------------------------------------------------------------------------------------
# Shipped constraint factories
# --------------------------------------------------------------------------------------------


def _center(center_lla: ArrayLike) -> tuple[tuple[float, float, float], NDArray[np.float64]]:
    """The validated centre ``(lat_deg, lon_deg, alt_m)`` and its ECEF metres."""
    center = validated_center_lla(center_lla)
    return center, geodesy.lla_to_ecef(*center)


def _positive(value: float, what: str, unit: str) -> float:
    value = float(value)
    if not (np.isfinite(value) and value > 0.0):
        raise InvalidInputError(f"{what} must be a positive number of {unit}, got {value}")
    return value


def _named(fn: Callable[..., Any], name: str, doc: str) -> Callable[..., Any]:
    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = doc
    return fn


def min_separation_m(distance_m: float) -> Callable[[ca.SX, ca.SX], ca.SX]:
    """Pair constraint: two HAPS are at least ``distance_m`` apart, ``|p - q| >= distance_m``.

    Violation amount in metres.
    """
    distance_m = _positive(distance_m, "distance_m", "metres")

    def constraint(p: ca.SX, q: ca.SX) -> ca.SX:
        return ca.norm_2(p - q) >= distance_m

    return _named(constraint, "min_separation_m", f"|p - q| >= {distance_m} m")


def min_separation_deg(angle_deg: float, center_lla: ArrayLike) -> Callable[[ca.SX, ca.SX], ca.SX]:
    """Pair constraint: the angle at the centre between the two HAPS directions is at least
    ``angle_deg``.

    Smooth dot-product form ``u . v <= cos(angle_deg)`` with ``u``, ``v`` the unit vectors
    from the centre to the HAPS; the violation amount is the excess of the cosine
    (dimensionless).
    """
    angle_deg = _positive(angle_deg, "angle_deg", "degrees")
    if angle_deg > 180.0:
        raise InvalidInputError(f"angle_deg = {angle_deg} exceeds 180 deg; no pair can satisfy it")
    _, center = _center(center_lla)
    cos_angle = float(np.cos(np.radians(angle_deg)))
    c = ca.DM(center)

    def constraint(p: ca.SX, q: ca.SX) -> ca.SX:
        u, v = p - c, q - c
        return ca.dot(u, v) / (ca.norm_2(u) * ca.norm_2(v)) <= cos_angle

    return _named(constraint, "min_separation_deg", f"angle(p, q) at centre >= {angle_deg} deg")


def azimuth_keep_out(
    az_from_deg: float, az_to_deg: float, center_lla: ArrayLike
) -> Callable[[ca.SX], ca.SX]:
    """Per-HAPS constraint: the azimuth from the centre avoids the clockwise sector
    ``[az_from_deg, az_to_deg]`` (sectors may cross north, e.g. 350 -> 20).

    Smooth form on the horizontal east/north components ``h`` of ``p - c`` in the centre's
    frame: with ``m`` the unit vector of the sector's mid azimuth and ``w`` its half width,
    ``h . m <= cos(w) |h|``. The violation amount is ``|h| (cos(angle(h, m)) - cos(w))``,
    metres of horizontal distance times a cosine difference; a HAPS at the zenith (``h = 0``)
    satisfies it.
    """
    width_deg = (float(az_to_deg) - float(az_from_deg)) % 360.0
    if not np.isfinite(width_deg) or width_deg == 0.0:
        raise InvalidInputError(
            f"azimuth sector {az_from_deg} -> {az_to_deg} deg is empty; give two different "
            "azimuths (clockwise from az_from_deg to az_to_deg)"
        )
    center, center_ecef = _center(center_lla)
    rot = geodesy.enu_rotation(center[0], center[1])
    mid = np.radians(float(az_from_deg) + 0.5 * width_deg)
    mid_ecef = ca.DM(np.sin(mid) * rot[0] + np.cos(mid) * rot[1])
    horizontal = ca.DM(rot[:2])
    cos_half = float(np.cos(np.radians(0.5 * width_deg)))
    c = ca.DM(center_ecef)

    def constraint(p: ca.SX) -> ca.SX:
        los = p - c
        return ca.dot(mid_ecef, los) <= cos_half * ca.norm_2(horizontal @ los)

    return _named(
        constraint, "azimuth_keep_out", f"azimuth outside {az_from_deg} -> {az_to_deg} deg"
    )


def max_slant_range_m(range_m: float, center_lla: ArrayLike) -> Callable[[ca.SX], ca.SX]:
    """Per-HAPS constraint: slant range from the centre at most ``range_m`` (amount in m)."""
    range_m = _positive(range_m, "range_m", "metres")
    _, center = _center(center_lla)
    c = ca.DM(center)

    def constraint(p: ca.SX) -> ca.SX:
        return ca.norm_2(p - c) <= range_m

    return _named(constraint, "max_slant_range_m", f"|p - c| <= {range_m} m")
