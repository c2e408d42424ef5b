"""Search chart and projections onto the feasible region, against brute-force sampling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy as g
from hapsmodel.model.chart import Chart
from hapsmodel.model.constraints.constraint_set import (
    ConstraintSet,
    max_slant_range_m,
    min_separation_m,
)
from hapsmodel.model.region import Region
from hapsmodel.model.repair.projection import project_builtin, project_configuration

WALL_STREET = (40.7066, -74.0105, 10.0)
SYDNEY = (-33.8688, 151.2093, 45.0)
MASK_DEG, ALT_MIN_M, ALT_MAX_M = 10.0, 18e3, 22e3
WALL_STREET_REGION = Region(WALL_STREET, MASK_DEG, ALT_MIN_M, ALT_MAX_M)
SYDNEY_REGION = Region(SYDNEY, 15.0, 17e3, 21e3)


def _region(center: tuple[float, float, float]) -> Region:
    return Region(center, MASK_DEG, ALT_MIN_M, ALT_MAX_M)


def _ray(center: tuple[float, float, float], az_deg: float, el_deg: float, range_m: float):
    az, el = np.radians(az_deg), np.radians(el_deg)
    enu = range_m * np.array([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)])
    return g.enu_to_ecef(enu, center)


def _test_points(center: tuple[float, float, float]) -> dict[str, np.ndarray]:
    """Points in every region of space around the feasible set, keyed by a label."""
    at = g.point_at_azimuth_elevation
    points = {}
    for az in (0.0, 137.0, 290.0):
        rot = g.enu_rotation(center[0], center[1])
        outward = np.sin(np.radians(az)) * rot[0] + np.cos(np.radians(az)) * rot[1]
        lower_corner, upper_corner = at(center, az, MASK_DEG, np.array([ALT_MIN_M, ALT_MAX_M]))
        points |= {
            f"inside {az}": at(center, az, 40.0, 20e3),
            f"above {az}": at(center, az, 40.0, 30e3),
            f"below {az}": at(center, az, 40.0, 10e3),
            f"outside cone {az}": at(center, az, 9.5, 19e3),
            f"outside cone at 20 km {az}": at(center, az, 5.0, 20e3),
            f"below the lower corner {az}": lower_corner + 3e3 * (0.1 * outward - rot[2]),
            f"above the upper corner {az}": upper_corner + 3e3 * (outward + rot[2]),
            f"outside cone, above {az}": at(center, az, 3.0, 40e3),
            f"outside cone, below {az}": at(center, az, 3.0, 12e3),
            f"beneath horizon {az}": _ray(center, az, -20.0, 30e3),
            f"steeply beneath {az}": _ray(center, az, -60.0, 3e3),
            f"far along the ground {az}": _ray(center, az, 5.0, 2e6),
            f"far in space {az}": _ray(center, az, 30.0, 3e7),
            f"deep inside the Earth {az}": _ray(center, az, -80.0, 5e6),
            f"near zenith, above {az}": _ray(center, az, 89.9, 50e3),
            f"near zenith, below {az}": _ray(center, az, 89.99, 10e3),
        }
    points |= {
        "the centre": g.lla_to_ecef(*center),
        "zenith above": _ray(center, 0.0, 90.0, 30e3),
        "zenith below band": _ray(center, 0.0, 90.0, 5e3),
        "straight down": _ray(center, 0.0, -90.0, 1e3),
    }
    return points


def _feasible(center: tuple[float, float, float], points: np.ndarray) -> np.ndarray:
    cs = ConstraintSet(_region(center))
    return cs.is_feasible(np.asarray(points)[:, None])


def _el_alt(center: tuple[float, float, float], points: np.ndarray):
    _, el_deg = g.azimuth_elevation(g.lla_to_ecef(*center), points)
    return el_deg, g.ecef_to_lla(points)[2]


# ---- chart ----------------------------------------------------------------------------------


@pytest.mark.parametrize("center", [WALL_STREET, SYDNEY])
def test_chart_round_trip(center: tuple[float, float, float]) -> None:
    chart = Chart(_region(center))
    rng = np.random.default_rng(0)
    coords = chart.clip(rng.uniform(-1, 1, (5000, 3)) * [1, 1, 0.5] + [0, 0, 0.5])
    coords[:3] = [[0.0, 0.0, 0.3], [0.0, 1.0, 0.0], [-1.0, 0.0, 1.0]]
    points = chart.decode(coords)
    np.testing.assert_allclose(chart.encode(points), coords, atol=1e-9)
    back = chart.decode(chart.encode(points))
    assert np.max(np.linalg.norm(back - points, axis=-1)) < 1e-3
    az, el = g.azimuth_elevation(g.lla_to_ecef(*center), points[:3])
    np.testing.assert_allclose(el, [90.0, MASK_DEG, MASK_DEG], atol=1e-9)
    np.testing.assert_allclose((az[1:] + 180.0) % 360.0 - 180.0, [0.0, -90.0], atol=1e-9)
    np.testing.assert_allclose(g.ecef_to_lla(points[:3])[2], [19.2e3, 18e3, 22e3], atol=1e-6)


def test_chart_clip_and_bounds() -> None:
    chart = Chart(SYDNEY_REGION)
    lower, upper = chart.bounds()
    np.testing.assert_array_equal(lower, [-1, -1, 0])
    np.testing.assert_array_equal(upper, [1, 1, 1])
    rng = np.random.default_rng(1)
    box = rng.uniform(lower - 0.5, upper + 0.5, (10000, 3))
    clipped = chart.clip(box)
    rho = np.hypot(box[:, 0], box[:, 1])
    np.testing.assert_allclose(np.hypot(clipped[:, 0], clipped[:, 1]), np.minimum(rho, 1.0))
    np.testing.assert_allclose(np.arctan2(clipped[:, 0], clipped[:, 1]), np.arctan2(*box[:, :2].T))
    np.testing.assert_array_equal(clipped[:, 2], np.clip(box[:, 2], 0, 1))
    np.testing.assert_array_equal(chart.clip(clipped), clipped)
    cs = ConstraintSet(SYDNEY_REGION)
    assert np.all(cs.is_feasible(chart.decode(box)[:, None]))
    np.testing.assert_array_equal(chart.decode(box), chart.decode(clipped))


# ---- project_builtin ------------------------------------------------------------------------


@pytest.mark.parametrize("center", [WALL_STREET, SYDNEY])
def test_project_builtin_is_no_farther_than_any_feasible_sample(
    center: tuple[float, float, float],
) -> None:
    chart = Chart(_region(center))
    rng = np.random.default_rng(2)
    uniform = chart.decode(rng.uniform([-1, -1, 0], [1, 1, 1], (10000, 3)))
    labels, points = zip(*_test_points(center).items(), strict=True)
    points = np.array(points)
    projected = project_builtin(points, _region(center))
    assert np.all(_feasible(center, projected))
    distance = np.linalg.norm(projected - points, axis=-1)
    for label, x, p, d in zip(labels, points, projected, distance, strict=True):
        scale = np.logspace(-7, -1, 3000)[:, None]
        near = chart.decode(chart.encode(p) + scale * rng.normal(size=(3000, 3)))
        samples = np.concatenate([uniform, near])
        best = np.min(np.linalg.norm(samples - x, axis=-1))
        assert d <= best * (1 + 1e-9) + 1e-9, label


@pytest.mark.parametrize("center", [WALL_STREET, SYDNEY])
def test_project_builtin_face_by_face(center: tuple[float, float, float]) -> None:
    pts = _test_points(center)
    proj = {k: project_builtin(v, _region(center)) for k, v in pts.items()}
    center_ecef = g.lla_to_ecef(*center)
    clamped = {
        "above": ALT_MAX_M,
        "below": ALT_MIN_M,
        "beneath horizon": ALT_MIN_M,
        "steeply beneath": ALT_MIN_M,
        "near zenith, above": ALT_MAX_M,
        "near zenith, below": ALT_MIN_M,
    }
    corners = {
        "outside cone at 20 km": ALT_MAX_M,
        "outside cone, above": ALT_MAX_M,
        "outside cone, below": ALT_MAX_M,
        "above the upper corner": ALT_MAX_M,
        "far along the ground": ALT_MAX_M,
        "far in space": ALT_MAX_M,
        "below the lower corner": ALT_MIN_M,
        "deep inside the Earth": ALT_MIN_M,
    }
    for az in (0.0, 137.0, 290.0):
        np.testing.assert_array_equal(proj[f"inside {az}"], pts[f"inside {az}"])
        for label, bound in clamped.items():  # same latitude/longitude, clamped height
            lat, lon, alt = g.ecef_to_lla(proj[f"{label} {az}"])
            lat0, lon0, _ = g.ecef_to_lla(pts[f"{label} {az}"])
            np.testing.assert_allclose([lat, lon], [lat0, lon0], rtol=0, atol=1e-12)
            assert alt == pytest.approx(bound, abs=1e-6)
            assert _el_alt(center, proj[f"{label} {az}"])[0] > MASK_DEG
        cone = proj[f"outside cone {az}"]  # foot of the perpendicular on the generator
        el, alt = _el_alt(center, cone)
        assert el == pytest.approx(MASK_DEG, abs=1e-9)
        assert ALT_MIN_M + 100 < alt < ALT_MAX_M - 100
        offset, generator = pts[f"outside cone {az}"] - cone, cone - center_ecef
        cos_angle = offset @ generator / np.linalg.norm(offset) / np.linalg.norm(generator)
        assert abs(cos_angle) < 1e-9
        for label, bound in corners.items():  # on a corner curve
            el, alt = _el_alt(center, proj[f"{label} {az}"])
            assert el == pytest.approx(MASK_DEG, abs=1e-9), label
            assert alt == pytest.approx(bound, abs=1e-6), label
    lat, lon, alt = g.ecef_to_lla(proj["the centre"])  # no NaN: the zenith at the lower bound
    np.testing.assert_allclose([lat, lon, alt], [center[0], center[1], ALT_MIN_M], atol=1e-6)
    np.testing.assert_allclose(g.ecef_to_lla(proj["straight down"])[2], ALT_MIN_M, atol=1e-6)
    assert np.all(np.isfinite(np.array(list(proj.values()))))


def test_corner_points_are_the_nearest_of_the_corner_curve() -> None:
    """The azimuth refinement on the corner curves is converged (a fixed azimuth is not)."""
    rng = np.random.default_rng(3)
    n = 40
    el = rng.uniform(-40, 8, n)
    az = rng.uniform(0, 360, n)
    points = np.array(
        [_ray(WALL_STREET, a, e, r) for a, e, r in zip(az, el, [60e3] * n, strict=True)]
    )
    points = np.concatenate([points, g.point_at_azimuth_elevation(WALL_STREET, az, 2.0, 35e3)])
    proj = project_builtin(points, WALL_STREET_REGION)
    el_p, alt_p = _el_alt(WALL_STREET, proj)
    on_corner = np.isclose(el_p, MASK_DEG, atol=1e-9) & (
        np.isclose(alt_p, ALT_MIN_M, atol=1e-6) | np.isclose(alt_p, ALT_MAX_M, atol=1e-6)
    )
    assert on_corner.sum() >= 10
    for x, p, alt in zip(points[on_corner], proj[on_corner], alt_p[on_corner], strict=True):
        bound = ALT_MIN_M if abs(alt - ALT_MIN_M) < 1 else ALT_MAX_M

        def dist(az: float, x: np.ndarray = x, bound: float = bound) -> float:
            corner = g.point_at_azimuth_elevation(WALL_STREET, az, MASK_DEG, bound)
            return float(np.linalg.norm(corner - x))

        az_p = g.azimuth_elevation(g.lla_to_ecef(*WALL_STREET), p)[0]
        best = minimize_scalar(
            dist, bounds=(az_p - 3, az_p + 3), method="bounded", options={"xatol": 1e-10}
        )
        d = np.linalg.norm(p - x)
        assert d <= best.fun * (1 + 1e-12) + 1e-7
        assert dist(float(g.azimuth_elevation(g.lla_to_ecef(*WALL_STREET), x)[0])) >= d


def test_project_builtin_is_idempotent_and_keeps_shapes() -> None:
    rng = np.random.default_rng(4)
    chart = Chart(WALL_STREET_REGION)
    feasible = chart.decode(rng.uniform([-1, -1, 0], [1, 1, 1], (2, 50, 3)))
    np.testing.assert_array_equal(project_builtin(feasible, WALL_STREET_REGION), feasible)
    points = np.array(list(_test_points(WALL_STREET).values()))
    once = project_builtin(points, WALL_STREET_REGION)
    np.testing.assert_array_equal(project_builtin(once, WALL_STREET_REGION), once)
    assert project_builtin(points[0], WALL_STREET_REGION).shape == (3,)
    with pytest.raises(InvalidInputError, match="last axis of length 3"):
        project_builtin(np.zeros((4, 2)), WALL_STREET_REGION)
    with pytest.raises(InvalidInputError, match=r"project_builtin needs a .*Region"):
        project_builtin(points, WALL_STREET)  # type: ignore[arg-type]


# ---- project_configuration ------------------------------------------------------------------


def _cluster(n: int, rng: np.random.Generator) -> np.ndarray:
    base = g.point_at_azimuth_elevation(WALL_STREET, 40.0, 60.0, 25e3)
    return base + rng.normal(0.0, 1e3, (n, 3))


def _square(start: np.ndarray, side_m: float) -> np.ndarray:
    """A feasible alternative: a square of side side_m around the start's centroid."""
    rot = g.enu_rotation(WALL_STREET[0], WALL_STREET[1])
    corners = 0.5 * side_m * np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) @ rot[:2]
    return project_builtin(start.mean(axis=0) + corners, WALL_STREET_REGION)


def test_project_configuration_with_only_builtins_is_the_closed_form() -> None:
    rng = np.random.default_rng(5)
    x = _cluster(5, rng)
    cs = ConstraintSet(WALL_STREET_REGION)
    cs.add(lambda P: P[0, 0] >= 0.0, "configuration", "not_geometry")
    result = project_configuration(x, cs)
    np.testing.assert_array_equal(result, project_builtin(x, WALL_STREET_REGION))


@pytest.mark.parametrize("coincident", [False, True])
def test_project_configuration_separates_a_cluster(coincident: bool) -> None:
    rng = np.random.default_rng(6)
    x = _cluster(4, rng)
    if coincident:
        x[:] = x[0]
    cs = ConstraintSet(WALL_STREET_REGION)
    cs.add(min_separation_m(30e3), "pair", "min_sep")
    result = project_configuration(x, cs)
    assert cs.is_feasible(result[None])[0]
    separation = np.linalg.norm(result[:, None] - result[None], axis=-1)[np.triu_indices(4, 1)]
    assert separation.min() == pytest.approx(30e3, abs=1e-3)  # active: moved no more than needed
    moves = np.sum((result - x) ** 2)
    start = project_builtin(x, WALL_STREET_REGION)
    alternative = _square(start, 30.1e3)
    assert cs.is_feasible(alternative[None])[0]
    assert np.sum((start - x) ** 2) <= moves <= np.sum((alternative - x) ** 2)
    assert np.isfinite(moves)


def test_project_configuration_keeps_user_haps_constraints() -> None:
    rng = np.random.default_rng(7)
    x = _cluster(8, rng)
    cs = ConstraintSet(WALL_STREET_REGION)
    cs.add(min_separation_m(30e3), "pair", "min_sep")
    cs.add(max_slant_range_m(60e3, WALL_STREET), "haps", "range")
    result = project_configuration(x, cs)
    amounts = cs.violations(result[None])
    assert all(amounts[name][0] == 0.0 for name in cs.names), amounts
    assert np.max(np.linalg.norm(result - g.lla_to_ecef(*WALL_STREET), axis=-1)) <= 60e3 + 1e-6


def test_project_configuration_does_not_raise_when_infeasible() -> None:
    cs = ConstraintSet(WALL_STREET_REGION)
    cs.add(max_slant_range_m(5e3, WALL_STREET), "haps", "too_near")  # below the band: impossible
    x = _cluster(2, np.random.default_rng(8))
    result = project_configuration(x, cs)
    amounts = cs.violations(result[None])
    assert amounts["elevation_mask"][0] == 0.0 and amounts["altitude_band"][0] == 0.0
    assert amounts["too_near"][0] > 10e3


def test_project_configuration_uses_the_region_of_the_set() -> None:
    x = _cluster(3, np.random.default_rng(9))  # about 25 km up: above the band of 18-22 km
    high = Region(WALL_STREET, 30.0, 26e3, 30e3)
    results = []
    for region in (WALL_STREET_REGION, high):
        results.append(project_configuration(x, ConstraintSet(region)))
        np.testing.assert_array_equal(results[-1], project_builtin(x, region))
    np.testing.assert_allclose(g.ecef_to_lla(results[0])[2], ALT_MAX_M, atol=1e-6)
    np.testing.assert_allclose(g.ecef_to_lla(results[1])[2], 26e3, atol=1e-6)
