"""Constraint compilation, built-in constraints, batched violation amounts and errors."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy as g
from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL, compile_constraint
from hapsmodel.model.constraints.constraint_set import (
    ConstraintSet,
    azimuth_keep_out,
    max_slant_range_m,
    min_separation_deg,
    min_separation_m,
)
from hapsmodel.model.constraints.region import builtin_constraints
from hapsmodel.model.region import Region

WALL_STREET = (40.7066, -74.0105, 10.0)
REGION = Region(WALL_STREET)
CENTER_ECEF = g.lla_to_ecef(*WALL_STREET)


def _at(az_deg: float, el_deg: float, alt_m: float) -> np.ndarray:
    return g.point_at_azimuth_elevation(WALL_STREET, az_deg, el_deg, alt_m)


def _horizontal_m(p: np.ndarray) -> float:
    enu = g.ecef_to_enu(p, WALL_STREET)
    return float(np.hypot(enu[0], enu[1]))


def _amounts(cs: ConstraintSet, *positions: np.ndarray) -> dict[str, float]:
    result = cs.violations(np.stack(positions)[None])
    return {name: float(value[0]) for name, value in result.items()}


# ---- built-in constraints -------------------------------------------------------------------


def test_builtin_values_equal_the_geodesy_functions() -> None:
    rng = np.random.default_rng(0)
    az = rng.uniform(0, 360, 1000)
    el = rng.uniform(-30, 90, 1000)
    rng_m = rng.uniform(1e3, 600e3, 1000)
    enu = rng_m[:, None] * np.stack(
        [
            np.cos(np.radians(el)) * np.sin(np.radians(az)),
            np.cos(np.radians(el)) * np.cos(np.radians(az)),
            np.sin(np.radians(el)),
        ],
        axis=-1,
    )
    points = g.enu_to_ecef(enu, WALL_STREET)
    region = Region(WALL_STREET, 12.5, 18e3, 22e3)
    elevation, band = builtin_constraints(region)
    assert (elevation.name, elevation.units, band.name, band.units) == (
        "elevation_mask",
        "deg",
        "altitude_band",
        "m",
    )
    assert elevation.builtin and band.builtin
    assert elevation.region is region and band.region is region
    _, el_deg = g.azimuth_elevation(CENTER_ECEF, points)
    _, _, alt_m = g.ecef_to_lla(points)
    g_el = np.asarray(elevation.function.map(1000)(points.T)).ravel()
    g_band = np.asarray(band.function.map(1000)(points.T))
    np.testing.assert_allclose(g_el, el_deg - 12.5, rtol=0, atol=1e-9)
    np.testing.assert_allclose(g_band[0], alt_m - 18e3, rtol=0, atol=1e-6)
    np.testing.assert_allclose(g_band[1], 22e3 - alt_m, rtol=0, atol=1e-6)


def test_elevation_and_altitude_amounts() -> None:
    cs = ConstraintSet(REGION)
    low = _amounts(cs, _at(30.0, 5.0, 20e3))
    assert low["elevation_mask"] == pytest.approx(5.0, abs=1e-9)
    assert low["altitude_band"] == 0.0
    high = _amounts(cs, _at(30.0, 45.0, 25e3))
    assert high == {"elevation_mask": 0.0, "altitude_band": pytest.approx(3000.0, abs=1e-6)}
    under = _amounts(cs, _at(200.0, 45.0, 15e3))
    assert under["altitude_band"] == pytest.approx(3000.0, abs=1e-6)
    both = cs.total_violation(np.stack([_at(30.0, 5.0, 25e3)])[None])
    np.testing.assert_allclose(both, [3005.0], atol=1e-6)


def test_min_separation_amount_in_metres() -> None:
    cs = ConstraintSet(REGION)
    cs.add(min_separation_m(20e3), "pair", "min_sep")
    p = _at(0.0, 60.0, 20e3)
    east = g.enu_rotation(WALL_STREET[0], WALL_STREET[1])[0]
    amounts = _amounts(cs, p, p + 10e3 * east)
    assert amounts["min_sep"] == pytest.approx(10000.0, abs=1e-6)
    assert _amounts(cs, p, p + 25e3 * east)["min_sep"] == 0.0
    # with three HAPS the worst pair counts
    assert _amounts(cs, p, p + 25e3 * east, p + 4e3 * east)["min_sep"] == pytest.approx(16e3)


def test_min_separation_deg_uses_the_angle_at_the_center() -> None:
    cs = ConstraintSet(REGION)
    cs.add(min_separation_deg(20.0, WALL_STREET), "pair", "min_angle")
    p, q = _at(0.0, 45.0, 20e3), _at(10.0, 45.0, 20e3)
    u, v = p - CENTER_ECEF, q - CENTER_ECEF
    cos_theta = u @ v / np.linalg.norm(u) / np.linalg.norm(v)
    assert np.degrees(np.arccos(cos_theta)) < 20.0
    expected = cos_theta - np.cos(np.radians(20.0))
    assert _amounts(cs, p, q)["min_angle"] == pytest.approx(expected, rel=1e-9)
    assert _amounts(cs, p, _at(90.0, 45.0, 20e3))["min_angle"] == 0.0


@pytest.mark.parametrize(
    ("sector", "az_deg", "angle_from_mid_deg", "half_deg"),
    [
        ((350.0, 20.0), 5.0, 0.0, 15.0),  # crosses north, at the mid direction
        ((350.0, 20.0), 355.0, 10.0, 15.0),
        ((350.0, 20.0), 18.0, 13.0, 15.0),
        ((90.0, 180.0), 100.0, 35.0, 45.0),
        ((300.0, 60.0), 10.0, 10.0, 60.0),
    ],
)
def test_azimuth_keep_out_inside_the_sector(
    sector: tuple[float, float], az_deg: float, angle_from_mid_deg: float, half_deg: float
) -> None:
    cs = ConstraintSet(REGION)
    cs.add(azimuth_keep_out(*sector, WALL_STREET), "haps", "keep_out")
    p = _at(az_deg, 40.0, 20e3)
    expected = _horizontal_m(p) * (
        np.cos(np.radians(angle_from_mid_deg)) - np.cos(np.radians(half_deg))
    )
    assert expected > 0.0
    assert _amounts(cs, p)["keep_out"] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(
    ("sector", "az_deg"),
    [((350.0, 20.0), 340.0), ((350.0, 20.0), 25.0), ((350.0, 20.0), 180.0), ((90.0, 180.0), 200.0)],
)
def test_azimuth_keep_out_outside_the_sector(sector: tuple[float, float], az_deg: float) -> None:
    cs = ConstraintSet(REGION)
    cs.add(azimuth_keep_out(*sector, WALL_STREET), "haps", "keep_out")
    assert _amounts(cs, _at(az_deg, 40.0, 20e3))["keep_out"] == 0.0
    assert _amounts(cs, _at(0.0, 90.0, 20e3))["keep_out"] == 0.0  # the zenith has no azimuth


def test_max_slant_range_amount() -> None:
    cs = ConstraintSet(REGION)
    cs.add(max_slant_range_m(100e3, WALL_STREET), "haps", "range")
    p = _at(77.0, 10.0, 20e3)
    slant_m = np.linalg.norm(p - CENTER_ECEF)
    assert slant_m > 100e3
    assert _amounts(cs, p)["range"] == pytest.approx(slant_m - 100e3, abs=1e-6)
    assert _amounts(cs, _at(77.0, 60.0, 20e3))["range"] == 0.0


# ---- populations ----------------------------------------------------------------------------


def test_padded_population_with_different_counts() -> None:
    cs = ConstraintSet(REGION)
    cs.add(min_separation_m(20e3), "pair", "min_sep")
    east = g.enu_rotation(WALL_STREET[0], WALL_STREET[1])[0]
    ok = [_at(az, 50.0, 20e3) for az in (0.0, 90.0, 180.0, 270.0)]
    pop = np.full((4, 4, 3), np.nan)
    pop[0, :1] = ok[:1]
    pop[1] = [ok[0], ok[1], ok[2], ok[2] + 10e3 * east]  # HAPS 2 and 3 are 10 km apart
    pop[2, :2] = [ok[3], _at(10.0, 5.0, 25e3)]  # HAPS 1 at el 5 deg, 25 km
    pop[3, 0] = ok[1]  # count 0: ignored
    counts = np.array([1, 4, 2, 0])
    amounts = cs.violations(pop, counts)
    assert list(amounts) == ["elevation_mask", "altitude_band", "min_sep"]
    np.testing.assert_allclose(amounts["elevation_mask"], [0, 0, 5, 0], atol=1e-9)
    np.testing.assert_allclose(amounts["altitude_band"], [0, 0, 3000, 0], atol=1e-6)
    np.testing.assert_allclose(amounts["min_sep"], [0, 10000, 0, 0], atol=1e-6)
    np.testing.assert_array_equal(cs.is_feasible(pop, counts), [True, False, False, True])


def test_batched_violations_equal_one_configuration_at_a_time() -> None:
    cs = ConstraintSet(REGION)
    cs.add(min_separation_m(60e3), "pair", "min_sep")
    cs.add(azimuth_keep_out(350.0, 20.0, WALL_STREET), "haps", "keep_out")
    cs.add(lambda P: ca.sum2(P[2, :]) / P.shape[1] <= CENTER_ECEF[2] + 1e3, "configuration", "z")
    rng = np.random.default_rng(5)
    n_pop, n_max = 40, 6
    pop = _at(rng.uniform(0, 360, (n_pop, n_max)), rng.uniform(2, 90, (n_pop, n_max)), 21e3)
    pop = pop + rng.normal(0, 2e3, pop.shape)
    counts = rng.integers(1, n_max + 1, n_pop)
    counts[:3] = [1, 2, n_max]
    for k, n in enumerate(counts):
        pop[k, n:] = np.nan
    batched = cs.violations(pop, counts)
    for k, n in enumerate(counts):
        single = cs.violations(pop[k : k + 1, :n])
        for name in cs.names:
            assert batched[name][k] == pytest.approx(single[name][0], rel=1e-12, abs=1e-12)
    assert all(np.any(batched[name] > 0) for name in cs.names)


def test_equality_constraints_and_vector_comparisons() -> None:
    cs = ConstraintSet(REGION)
    alt = g.geodetic_altitude_m_casadi
    cs.add(lambda p: alt(p) == 20e3, "haps", "alt_20km")
    mixed = cs.add(lambda p: ca.vertcat(alt(p) <= 21e3, alt(p) == 19e3), "haps", "mixed")
    np.testing.assert_array_equal(mixed.is_equality, [False, True])
    amounts = _amounts(cs, _at(0.0, 60.0, 20.5e3))
    assert amounts["alt_20km"] == pytest.approx(500.0, abs=1e-6)
    assert amounts["mixed"] == pytest.approx(1500.0, abs=1e-6)
    assert _amounts(cs, _at(0.0, 60.0, 20e3))["alt_20km"] < 1e-7
    low = _amounts(cs, _at(0.0, 60.0, 18.5e3))
    assert low["alt_20km"] == pytest.approx(1500.0, abs=1e-6)
    assert low["mixed"] == pytest.approx(500.0, abs=1e-6)  # |h - 19 km| on the equality


def test_configuration_equality_is_evaluated_per_count() -> None:
    cs = ConstraintSet(REGION)
    alt = g.geodetic_altitude_m_casadi

    def mean_altitude(P: ca.SX) -> ca.SX:
        return sum(alt(P[:, i]) for i in range(P.shape[1])) / P.shape[1] == 20e3

    cs.add(mean_altitude, "configuration", "mean_alt")
    pop = np.full((3, 3, 3), np.nan)
    pop[0, :1] = [_at(0.0, 60.0, 21e3)]
    pop[1, :3] = [_at(0.0, 60.0, 21e3), _at(90.0, 60.0, 18e3), _at(180.0, 60.0, 19.5e3)]
    pop[2, :2] = [_at(0.0, 60.0, 21e3), _at(90.0, 60.0, 19e3)]
    amounts = cs.violations(pop, [1, 3, 2])["mean_alt"]
    np.testing.assert_allclose(amounts, [1000.0, 500.0, 0.0], atol=1e-6)
    assert cs["mean_alt"].is_equality_for(3).tolist() == [True]
    assert not cs.has_user_geometry


def test_feasibility_tolerance() -> None:
    cs = ConstraintSet(REGION)
    inside = _at(0.0, 60.0, 22e3 + 0.5 * FEASIBILITY_TOL)
    outside = _at(0.0, 60.0, 22e3 + 2.0 * FEASIBILITY_TOL)
    pop = np.stack([inside, outside])[:, None]
    np.testing.assert_array_equal(cs.is_feasible(pop), [True, False])
    total = cs.total_violation(pop)
    assert total[0] == 0.0  # amounts within the tolerance are reported as satisfied
    assert total[1] == pytest.approx(2.0 * FEASIBILITY_TOL, rel=1e-3)


def test_set_contents() -> None:
    cs = ConstraintSet(REGION)
    assert cs.names == ["elevation_mask", "altitude_band"]
    assert not cs.has_user_geometry
    cs.add(min_separation_m(1e3), "pair", "sep")
    cs.add(lambda P: ca.sum2(P[2, :]) >= 0, "configuration", "cfg")
    assert cs.names == ["elevation_mask", "altitude_band", "sep", "cfg"]
    assert cs.has_user_geometry
    assert [c.name for c in cs.user_constraints] == ["sep", "cfg"]
    assert cs["sep"].kind == "pair" and cs["sep"].units == ""
    lower, upper = cs["sep"].bounds_for()
    np.testing.assert_array_equal([lower, upper], [[0.0], [np.inf]])


def test_set_of_a_region() -> None:
    cs = ConstraintSet(Region(WALL_STREET, 12.0, 17e3, 21e3))
    assert cs.names == ["elevation_mask", "altitude_band"]
    assert cs.region == Region(WALL_STREET, 12.0, 17e3, 21e3)
    assert all(c.region is cs.region for c in cs if c.builtin)
    amounts = _amounts(cs, _at(0.0, 11.0, 21.5e3))
    assert amounts["elevation_mask"] == pytest.approx(1.0, abs=1e-9)
    assert amounts["altitude_band"] == pytest.approx(500.0, abs=1e-6)


# ---- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fn", "kind", "fragment"),
    [
        (lambda p: True, "haps", "got bool"),
        (lambda p: 3.0, "haps", "got float"),
        (lambda p: None, "haps", "got None"),
        (lambda p: np.zeros(3) <= 1.0, "haps", "got ndarray"),
        (lambda p: ca.norm_2(p) - 5.0, "haps", "must return a CasADi comparison"),
        (lambda p, q: ca.SX(3.0) <= 4.0, "pair", "constant comparison"),
        (lambda p: p[0] * 0 <= 1.0, "haps", "constant comparison"),
        (lambda p: 1 / 0, "haps", "failed when called with CasADi symbols: ZeroDivisionError"),
        (lambda p: p[7] >= 1.0, "haps", "failed when called with CasADi symbols"),
        (lambda p: p[0] >= ca.SX.sym("z"), "haps", "symbols other than its arguments"),
        (lambda p: p[0] >= 1.0, "pair", "is called with 2 argument(s)"),
        (lambda p, q: p[0] >= q[0], "haps", "is called with 1 argument(s)"),
        (lambda p: p[0] >= 1.0, "triple", "has kind 'triple'"),
    ],
)
def test_bad_constraints_raise_naming_the_constraint(fn: object, kind: str, fragment: str) -> None:
    cs = ConstraintSet(REGION)
    with pytest.raises(InvalidInputError) as info:
        cs.add(fn, kind, "my_rule")
    assert "'my_rule'" in str(info.value)
    assert fragment in str(info.value)
    assert cs.names == ["elevation_mask", "altitude_band"]


def test_bool_message_suggests_a_comparison() -> None:
    with pytest.raises(InvalidInputError, match=r"'min_sep' must return a CasADi comparison such"):
        compile_constraint(lambda p, q: True, "pair", "min_sep")


def test_duplicate_and_invalid_names() -> None:
    cs = ConstraintSet(REGION)
    cs.add(min_separation_m(1e3), "pair", "sep")
    with pytest.raises(InvalidInputError, match="a constraint named 'sep' already exists"):
        cs.add(min_separation_m(2e3), "pair", "sep")
    with pytest.raises(InvalidInputError, match="already exists"):
        cs.add(min_separation_m(2e3), "pair", "altitude_band")
    for bad in ("", "2fast", "has space", None):
        with pytest.raises(InvalidInputError, match="not valid"):
            cs.add(min_separation_m(2e3), "pair", bad)


def test_configuration_errors_name_the_constraint_and_count() -> None:
    cs = ConstraintSet(REGION)
    third = cs.add(lambda P: P[2, 2] >= 0.0, "configuration", "third_haps")
    assert third.function_for(3).n_in() == 1
    with pytest.raises(
        InvalidInputError,
        match=r"'third_haps' failed .* out of bounds .* \(compiled for n = 2 HAPS\)$",
    ):
        third.function_for(2)
    with pytest.raises(InvalidInputError, match=r"'flag' must return .* got bool"):
        cs.add(lambda P: True, "configuration", "flag", counts=[2])
    assert "flag" not in cs


def test_factory_arguments_are_checked() -> None:
    with pytest.raises(InvalidInputError, match="distance_m must be a positive"):
        min_separation_m(-1.0)
    with pytest.raises(InvalidInputError, match="sector 10 -> 10 deg is empty"):
        azimuth_keep_out(10, 10, WALL_STREET)
    with pytest.raises(InvalidInputError, match="center_lla"):
        max_slant_range_m(1e3, (1.0, 2.0))
    with pytest.raises(InvalidInputError, match=r"latitude 95\.0 deg"):
        min_separation_deg(10.0, (95.0, 0.0, 0.0))


def test_set_needs_a_region() -> None:
    with pytest.raises(InvalidInputError, match=r"ConstraintSet needs a "
                                                r"hapsmodel\.model\.region\.Region"):
        ConstraintSet(WALL_STREET)  # type: ignore[arg-type]


def test_population_shape_errors() -> None:
    cs = ConstraintSet(REGION)
    with pytest.raises(InvalidInputError, match=r"shape \(P, n_max, 3\)"):
        cs.violations(np.zeros((4, 3)))
    pop = np.full((1, 2, 3), np.nan)
    pop[0, 0] = _at(0.0, 60.0, 20e3)
    with pytest.raises(InvalidInputError, match="non-finite position for HAPS 1"):
        cs.violations(pop, [2])
    with pytest.raises(InvalidInputError, match=r"counts must lie in \[0, 2\]"):
        cs.violations(pop, [3])
