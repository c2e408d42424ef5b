"""Projection of HAPS positions onto the feasible region (nearest feasible point in ECEF).

:func:`project_builtin` is the exact nearest point of the built-in region of one HAPS, in
closed form and vectorised. :func:`project_configuration` projects a whole configuration,
adding the user constraints with IPOPT (:func:`ipopt_projection`, one compiled NLP per HAPS
count) when there are per-HAPS or pair constraints. :func:`repair_tally` counts the paths of
the solvers' repair (closed form, batched first-order steps of
:mod:`hapsmodel.model.repair.first_order`, IPOPT).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL
from hapsmodel.model.constraints.constraint_set import ConstraintSet
from hapsmodel.model.region import Region, require_region
from hapsmodel.model.repair.first_order import constraint_rows, nudged

__all__ = [
    "REPAIR_PATHS",
    "ipopt_projection",
    "project_builtin",
    "project_configuration",
    "repair_tally",
]

REPAIR_PATHS = ("none_needed", "closed_form", "first_order", "ipopt", "unrepaired")
"""The paths of the search repair (:meth:`hapsmodel.solvers.search.HapsSearchProblem.repair`),
the keys of :func:`repair_tally`."""

_EL_TOL_DEG = 1e-9  # feasibility tolerances of the candidates, far below FEASIBILITY_TOL
_ALT_TOL_M = 1e-7
_SCAN = 16  # coarse azimuth samples of a corner curve (22.5 deg apart)
_GOLDEN_STEPS = 44  # shrinks the 45 deg bracket below 1e-7 deg
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0
_KM = 1000.0
_IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "print_time": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-10,
    "ipopt.constr_viol_tol": 1e-9,
    "ipopt.max_iter": 500,
}


@dataclass(frozen=True)
class _Frame:
    """A region with its centre's frame (rows of ``rot``: east, north, up)."""

    region: Region
    rot: NDArray[np.float64]

    @classmethod
    def of(cls, region: Region) -> _Frame:
        # the frame of geodesy.azimuth_elevation, which the elevation constraint shares
        lat_deg, lon_deg, _ = geodesy.ecef_to_lla(region.center_ecef_m)
        return cls(region, geodesy.enu_rotation(lat_deg, lon_deg))

    def in_cone(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        _, el_deg = geodesy.azimuth_elevation(self.region.center_ecef_m, points)
        return el_deg >= self.region.elevation_mask_deg - _EL_TOL_DEG

    def in_band(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        _, _, alt_m = geodesy.ecef_to_lla(points)
        lower_m, upper_m = self.region.alt_min_m, self.region.alt_max_m
        return (alt_m >= lower_m - _ALT_TOL_M) & (alt_m <= upper_m + _ALT_TOL_M)


def _points(points_ecef_m: ArrayLike, what: str) -> NDArray[np.float64]:
    points = np.asarray(points_ecef_m, float)
    if points.shape[-1:] != (3,):
        raise InvalidInputError(f"{what} need a last axis of length 3 (ECEF x, y, z in metres)")
    if not np.all(np.isfinite(points)):
        raise InvalidInputError(f"{what} must be finite; got NaN or infinity")
    return points


def _altitude_clamp(frame: _Frame, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Nearest point of the altitude band: same latitude/longitude, altitude clipped."""
    lat_deg, lon_deg, alt_m = geodesy.ecef_to_lla(points)
    alt_m = np.clip(alt_m, frame.region.alt_min_m, frame.region.alt_max_m)
    return geodesy.lla_to_ecef(lat_deg, lon_deg, alt_m)


def _cone_projection(frame: _Frame, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Nearest point of the cone surface: foot on the generator in the point's azimuth plane."""
    center_ecef_m = frame.region.center_ecef_m
    enu = (points - center_ecef_m) @ frame.rot.T
    horizontal = np.hypot(enu[:, 0], enu[:, 1])
    on_axis = horizontal == 0.0  # any generator is nearest; take the northern one
    safe = np.where(on_axis, 1.0, horizontal)
    east = np.where(on_axis, 0.0, enu[:, 0] / safe)
    north = np.where(on_axis, 1.0, enu[:, 1] / safe)
    mask_rad = np.radians(frame.region.elevation_mask_deg)
    cos_m, sin_m = np.cos(mask_rad), np.sin(mask_rad)
    generator = np.stack([cos_m * east, cos_m * north, np.full_like(east, sin_m)], axis=-1)
    t_m = np.maximum(0.0, np.einsum("ij,ij->i", enu, generator))  # apex when behind it
    return center_ecef_m + (t_m[:, None] * generator) @ frame.rot


def _corner(frame: _Frame, az_deg: NDArray[np.float64], alt_m: float) -> NDArray[np.float64]:
    region = frame.region
    return geodesy.point_at_azimuth_elevation(
        region.center_lla, az_deg, region.elevation_mask_deg, alt_m
    )


def _nearest_corner(
    frame: _Frame, points: NDArray[np.float64], alt_m: float
) -> NDArray[np.float64]:
    """Nearest point of the corner curve (elevation = mask, altitude = alt_m) to each point.

    The distance is unimodal in azimuth around the curve: a coarse scan starting at the
    point's own azimuth picks the basin, golden-section search refines it.
    """
    enu = (points - frame.region.center_ecef_m) @ frame.rot.T
    az0_deg = np.degrees(np.arctan2(enu[:, 0], enu[:, 1]))
    step_deg = 360.0 / _SCAN
    grid = az0_deg[:, None] + step_deg * np.arange(_SCAN)[None, :]
    dist2 = np.sum((_corner(frame, grid, alt_m) - points[:, None, :]) ** 2, axis=-1)
    best = grid[np.arange(len(points)), np.argmin(dist2, axis=1)]

    def cost(az_deg: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.sum((_corner(frame, az_deg, alt_m) - points) ** 2, axis=-1)

    lo, hi = best - step_deg, best + step_deg
    c, d = hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo)
    fc, fd = cost(c), cost(d)
    for _ in range(_GOLDEN_STEPS):
        left = fc < fd  # the minimum lies in [lo, d]
        hi, lo = np.where(left, d, hi), np.where(left, lo, c)
        new = np.where(left, hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo))
        f_new = cost(new)
        c, fc, d, fd = (
            np.where(left, new, d),
            np.where(left, f_new, fd),
            np.where(left, c, new),
            np.where(left, fc, f_new),
        )
    refined = np.where(fc < fd, c, d)
    az_deg = np.where(np.minimum(fc, fd) <= cost(best), refined, best)
    return _corner(frame, az_deg, alt_m)


def _nearest(points: NDArray[np.float64], *candidates: NDArray[np.float64]) -> NDArray[np.float64]:
    stack = np.stack(candidates)
    dist2 = np.sum((stack - points[None]) ** 2, axis=-1)
    return stack[np.argmin(dist2, axis=0), np.arange(len(points))]


def project_builtin(points_ecef_m: ArrayLike, region: Region) -> NDArray[np.float64]:
    """Nearest point (Euclidean, ECEF) of the built-in feasible region, for every point.

    The region is ``F = K & S`` with the cone ``K = {el_deg >= elevation_mask_deg}`` (apex the
    centre ``c``, axis its geodetic up vector ``u``, exactly circular in the centre's frame)
    and the shell ``S = {alt_min_m <= h <= alt_max_m}`` of geodetic altitude ``h``.

    Derivation (closed form). Let ``x`` be a point and ``p*`` its nearest point of ``F``.

    * If ``x`` is in ``F``, ``p* = x``.
    * Altitude face. The nearest point of a surface of constant geodetic height ``H`` is
      the point of the same latitude and longitude at height ``H``: every surface of
      constant height shares the ellipsoid's normals, so the normal line through ``x`` is
      the one of its own latitude/longitude, and the distance is ``|h(x) - H|`` (a
      parallel-surface property, exact for points outside the ellipsoid's evolute). Hence
      ``proj_S(x)`` is ``x``'s latitude/longitude at ``clip(h, alt_min_m, alt_max_m)``.
    * Cone face. The outward normal of a circular cone at a point lies in the plane through
      the axis and that point, so the nearest point of ``K`` lies in ``x``'s azimuth plane:
      the foot ``c + t d`` on the generator ``d = cos(mask) e_az + sin(mask) u`` with
      ``t = max(0, (x - c) . d)`` (the apex when ``x`` is behind it).
    * Since ``F`` is a subset of ``S`` and of ``K``, ``proj_S(x)`` is ``p*`` when it lies in
      ``K`` and ``proj_K(x)`` is ``p*`` when it lies in ``S``. Otherwise the KKT conditions
      rule out a single active face (its only stationary point is that face's projection),
      so ``p*`` lies on a corner curve, the intersection of the cone's surface with the
      surface ``h = alt_min_m`` or ``h = alt_max_m``: points
      ``point_at_azimuth_elevation(center, az, mask, alt_bound)``. The ellipsoid breaks the
      exact rotational symmetry, so the azimuth is found numerically: a coarse scan of
      the curve starting at ``x``'s own azimuth, then a vectorised golden-section search;
      the nearer of the two curves' best points is ``p*``.

    Candidates are kept only if feasible (1e-9 deg, 1e-7 m), so the result is always
    feasible. A point at the centre itself or on the axis gets no NaN (its azimuth is taken
    as north, where every azimuth is equally near).

    Parameters
    ----------
    points_ecef_m : array_like, shape (..., 3)
        ECEF metres.
    region : Region
        Centre, elevation mask and geodetic altitude band.

    Returns
    -------
    ndarray, shape (..., 3)
        The nearest feasible points, ECEF metres; feasible inputs are returned unchanged.
    """
    frame = _Frame.of(require_region(region, "project_builtin"))
    points = _points(points_ecef_m, "points_ecef_m")
    flat = points.reshape(-1, 3)
    out = flat.copy()
    todo = ~(frame.in_cone(flat) & frame.in_band(flat))
    for project, accept in ((_altitude_clamp, frame.in_cone), (_cone_projection, frame.in_band)):
        index = np.flatnonzero(todo)
        if index.size == 0:
            break
        candidate = project(frame, flat[index])
        ok = accept(candidate)
        out[index[ok]] = candidate[ok]
        todo[index[ok]] = False
    index = np.flatnonzero(todo)
    if index.size:
        rest = flat[index]
        lower = _nearest_corner(frame, rest, region.alt_min_m)
        upper = _nearest_corner(frame, rest, region.alt_max_m)
        out[index] = _nearest(rest, lower, upper)
    return out.reshape(points.shape)


# --------------------------------------------------------------------------------------------
# Whole configurations with user constraints
# --------------------------------------------------------------------------------------------


def _build_solver(constraint_set: ConstraintSet, n: int) -> tuple[Any, NDArray, NDArray]:
    """IPOPT solver of min sum |p_i - a_i|^2 s.t. all constraints, in km offsets from ``a``."""
    offsets_km = ca.SX.sym("z", 3, n)
    anchor_m = ca.SX.sym("a", 3, n)
    g, lower, upper = constraint_rows(constraint_set, anchor_m + _KM * offsets_km, n)
    nlp = {"x": ca.vec(offsets_km), "p": ca.vec(anchor_m), "f": ca.sumsqr(offsets_km), "g": g}
    solver = ca.nlpsol(f"project_{n}", "ipopt", nlp, _IPOPT_OPTIONS)
    return solver, lower, upper


def ipopt_projection(
    anchor_m: NDArray, start_m: NDArray, constraint_set: ConstraintSet
) -> tuple[NDArray[np.float64], bool]:
    """IPOPT's nearest configuration to ``anchor_m`` (n, 3) under every constraint of the set,
    started from ``start_m`` (n, 3; coincident HAPS nudged 1 m apart), and whether IPOPT
    reports success. The solver is compiled once per HAPS count and cached on the set."""
    n = len(anchor_m)
    solver, lbg, ubg = constraint_set.cached(
        ("project_configuration", n), lambda: _build_solver(constraint_set, n)
    )
    x0_km = (nudged(start_m) - anchor_m) / _KM
    result = solver(x0=x0_km.ravel(), p=anchor_m.ravel(), lbg=lbg, ubg=ubg)
    solution = anchor_m + _KM * np.asarray(result["x"]).reshape(n, 3)
    return solution, bool(solver.stats()["success"])


def project_configuration(
    positions_ecef_m: ArrayLike, constraint_set: ConstraintSet
) -> NDArray[np.float64]:
    """Nearest configuration satisfying the built-in and the user geometry constraints.

    Without user per-HAPS or pair constraints this is :func:`project_builtin` per HAPS
    (exact) on the set's region. Otherwise the closed form is the start of an IPOPT solve of

        min sum_i |p_i - p0_i|^2  s.t.  every constraint of ``constraint_set``

    (built-in, per-HAPS, pair and configuration constraints), with the variables as
    kilometre offsets from the input ``p0`` for conditioning. The solver is compiled once
    per HAPS count and cached on the constraint set. IPOPT finds a local optimum; when it
    fails, its last iterate is returned if it satisfies the built-in constraints and
    violates the user constraints less than the closed form, else the closed form; nothing
    is raised, so the caller sees the remaining violations through
    :meth:`ConstraintSet.violations`. Pair and configuration constraints that remain violated
    are left to the solvers (constrained domination ranks such configurations).

    Parameters
    ----------
    positions_ecef_m : array_like, shape (n, 3)
        ECEF metres of the n HAPS.
    constraint_set : ConstraintSet
        Its region (:attr:`ConstraintSet.region`) is the built-in region of the projection.

    Returns
    -------
    ndarray, shape (n, 3)
        ECEF metres.
    """
    positions = _points(positions_ecef_m, "positions_ecef_m")
    if positions.ndim != 2:
        raise InvalidInputError(
            f"positions_ecef_m must have shape (n, 3) for one configuration, got {positions.shape}"
        )
    start = project_builtin(positions, constraint_set.region)
    n = len(positions)
    if n == 0 or not constraint_set.has_user_geometry:
        return start
    solution, success = ipopt_projection(positions, start, constraint_set)
    if not np.all(np.isfinite(solution)):
        return start
    if success:
        return solution
    return _better(constraint_set, solution, start)


def _better(constraint_set: ConstraintSet, solution: NDArray, start: NDArray) -> NDArray:
    """After an IPOPT failure: the last iterate if it keeps the built-in constraints and
    violates the user constraints less than the closed-form start, else the start."""
    amounts = constraint_set.violations(np.stack([solution, start]))
    builtin = sum(amounts[c.name] for c in constraint_set if c.builtin)
    user = sum((amounts[c.name] for c in constraint_set.user_constraints), np.zeros(2))
    if builtin[0] <= FEASIBILITY_TOL and user[0] < user[1]:
        return solution
    return start


def repair_tally(constraint_set: ConstraintSet) -> dict[str, int]:
    """How many configurations the search repair sent down each path (:data:`REPAIR_PATHS`)
    since the set last changed: ``none_needed`` (feasible as they came), ``closed_form``
    (feasible once clipped into the chart), ``first_order`` (:func:`first_order_projection`),
    ``ipopt`` (:func:`ipopt_projection`) and ``unrepaired`` (still violated after IPOPT).
    The dict is live: the repair adds to it, so copy it to keep a snapshot."""
    return constraint_set.cached(("repair_tally",), lambda: dict.fromkeys(REPAIR_PATHS, 0))
