"""PEB/GDOP: closed forms, sigma x PDOP, and the fast kernel against the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import peb


def _enu_unit(az_deg: np.ndarray, el_deg: np.ndarray) -> np.ndarray:
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)], axis=-1)


def _pdop(az_deg: np.ndarray, el_deg: np.ndarray) -> float:
    """PDOP from the textbook design matrix [cos el sin az, cos el cos az, sin el, 1]."""
    az, el = np.radians(az_deg), np.radians(el_deg)
    g = np.column_stack(
        [np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el), np.ones_like(az)]
    )
    q = np.linalg.inv(g.T @ g)
    return float(np.sqrt(np.trace(q[:3, :3])))


def test_zenith_plus_three_horizon_closed_form() -> None:
    """Zenith + 3 horizon sources 120 deg apart: PDOP = sqrt(8/3), GDOP = sqrt(3) exactly."""
    u = _enu_unit(np.array([0.0, 0.0, 120.0, 240.0]), np.array([90.0, 0.0, 0.0, 0.0]))
    sigma_m = 7.0
    assert peb.peb_reference(u, np.full(4, sigma_m**-2)) == pytest.approx(
        sigma_m * np.sqrt(8 / 3), rel=1e-12
    )
    assert peb.gdop_reference(u, np.ones(4, bool)) == pytest.approx(np.sqrt(3.0), rel=1e-12)
    sat = peb.SatelliteFim.from_geometry(u[None, None], np.full((1, 1, 4), sigma_m**-2))
    no_haps = np.zeros((1, 0, 1, 3)), np.zeros((1, 0, 1))
    assert peb.population_peb(sat, *no_haps)[0] == pytest.approx(
        sigma_m * np.sqrt(8 / 3), rel=1e-12
    )
    sat1 = peb.SatelliteFim.from_geometry(u[None, None], np.ones((1, 1, 4)))
    assert peb.population_gdop(sat1, *no_haps)[0] == pytest.approx(np.sqrt(3.0), rel=1e-12)


def test_peb_is_sigma_times_pdop_for_equal_sigma_los() -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        k = rng.integers(4, 16)
        az, el = rng.uniform(0, 360, k), rng.uniform(10, 90, k)
        sigma_m = rng.uniform(1, 20)
        value = peb.peb_reference(_enu_unit(az, el), np.full(k, sigma_m**-2))
        assert value == pytest.approx(sigma_m * _pdop(az, el), rel=1e-10)


def _population_with_singular_cases(seed: int) -> tuple[np.ndarray, ...]:
    """Random geometry, plus receivers with 0..3 sources and a degenerate equal-elevation cone."""
    rng = np.random.default_rng(seed)
    n_t, n_r, n_s, n_p, n_h = 3, 40, 8, 6, 4
    su = _enu_unit(rng.uniform(0, 360, (n_t, n_r, n_s)), rng.uniform(10, 90, (n_t, n_r, n_s)))
    sw = rng.choice([0.0, 1e-2, 2.2e-3], size=(n_t, n_r, n_s))
    hu = _enu_unit(rng.uniform(0, 360, (n_p, n_h, n_r)), rng.uniform(10, 90, (n_p, n_h, n_r)))
    hw = rng.choice([0.0, 1 / 49, 4.7e-3], size=(n_p, n_h, n_r))
    # receivers 0..3 see exactly r sources in total (sats only), receiver 4 an equal-el cone
    hw[:, :, :5] = 0.0
    for r in range(4):
        sw[:, r] = 0.0
        sw[:, r, :r] = 1e-2
    sw[:, 4] = 1e-2
    su[:, 4] = _enu_unit(np.linspace(0, 315, n_s), np.full(n_s, 30.0))
    # individual 0 is all-singular-free apart from those receivers; individual 1 adds HAPS
    # to receivers 0..3 that make them regular again (3 sats + 1 HAPS at zenith etc.)
    hw[1, 0, 3] = 1 / 49
    hu[1, 0, 3] = [0.0, 0.0, 1.0]
    return su, sw, hu, hw


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_kernel_equals_reference_including_singular(seed: int) -> None:
    su, sw, hu, hw = _population_with_singular_cases(seed)
    sat = peb.SatelliteFim.from_geometry(su, sw)
    mean, each = peb.population_peb(sat, hu, hw, per_receiver=True)
    ref = peb.population_reference(su, sw, hu, hw)
    assert not np.isnan(each).any() and not np.isnan(mean).any()
    np.testing.assert_array_equal(np.isinf(each), np.isinf(ref))
    assert np.isinf(ref[:, :, :3]).all() and np.isinf(ref[:, :, 4]).all()
    assert np.isfinite(ref[1, :, 3]).all() and np.isinf(ref[0, :, 3]).all()
    finite = np.isfinite(ref)
    assert finite.mean() > 0.8
    np.testing.assert_allclose(each[finite], ref[finite], rtol=1e-9)
    assert np.isinf(mean).all()  # every individual has singular receivers
    # the average over regular receivers only, via a subset FIM
    keep = slice(5, None)
    sat_ok = peb.SatelliteFim(sat.terms[:, :, keep])
    mean_ok = peb.population_peb(sat_ok, hu[:, :, keep], hw[:, :, keep])
    np.testing.assert_allclose(mean_ok, ref[:, :, keep].mean(axis=(1, 2)), rtol=1e-9)
    # determinism check (not an independent one): a second call gives the same bits
    again = peb.population_peb(sat_ok, hu[:, :, keep], hw[:, :, keep])
    np.testing.assert_array_equal(again, mean_ok)


@pytest.mark.parametrize("seed", [3, 4])
def test_fast_gdop_equals_reference(seed: int) -> None:
    su, sw, hu, hw = _population_with_singular_cases(seed)
    sat1 = peb.SatelliteFim.from_geometry(su, sw > 0)
    mean, each = peb.population_gdop(sat1, hu, hw > 0, per_receiver=True)
    ref = peb.population_reference(su, sw, hu, hw, quantity="gdop")
    np.testing.assert_array_equal(np.isinf(each), np.isinf(ref))
    finite = np.isfinite(ref)
    np.testing.assert_allclose(each[finite], ref[finite], rtol=1e-9)
    assert not np.isnan(mean).any()


def test_invariances_of_the_fast_kernel() -> None:
    """Flipping all unit vectors, or permuting HAPS, leaves the PEB unchanged."""
    su, sw, hu, hw = _population_with_singular_cases(5)
    keep = slice(5, None)
    su, sw, hu, hw = su[:, keep], sw[:, keep], hu[:, :, keep], hw[:, :, keep]
    base = peb.population_peb(peb.SatelliteFim.from_geometry(su, sw), hu, hw)
    flipped = peb.population_peb(peb.SatelliteFim.from_geometry(-su, sw), -hu, hw)
    permuted = peb.population_peb(peb.SatelliteFim.from_geometry(su, sw), hu[:, ::-1], hw[:, ::-1])
    np.testing.assert_allclose(flipped, base, rtol=1e-12)
    np.testing.assert_allclose(permuted, base, rtol=1e-12)
    # adding information never increases the PEB
    more = peb.population_peb(peb.SatelliteFim.from_geometry(su, sw), hu, hw * 2.0)
    finite = np.isfinite(base)
    assert finite.sum() >= 2 and np.all(more[finite] < base[finite])
    np.testing.assert_array_equal(np.isinf(more), ~finite)


def test_fim_terms_match_reference_fim() -> None:
    rng = np.random.default_rng(9)
    u = _enu_unit(rng.uniform(0, 360, (5, 7)), rng.uniform(0, 90, (5, 7)))
    w = rng.uniform(0, 1, (5, 7))
    fim = peb.fim_reference(u, w)
    terms = peb.fim_terms(u, w)
    idx = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2), (0, 3), (1, 3), (2, 3), (3, 3)]
    for k, (i, j) in enumerate(idx):
        np.testing.assert_allclose(terms[k], fim[:, i, j], rtol=1e-13)


def test_shape_errors_are_clear() -> None:
    with pytest.raises(InvalidInputError, match=r"\(10, T, R\)"):
        peb.SatelliteFim(np.zeros((9, 2, 3)))
    with pytest.raises(InvalidInputError, match=r"\(T, R, S, 3\)"):
        peb.SatelliteFim.from_geometry(np.zeros((2, 3, 3)), np.zeros((2, 3)))
    sat = peb.SatelliteFim(np.zeros((10, 2, 3)))
    with pytest.raises(InvalidInputError, match=r"R=3"):
        peb.population_peb(sat, np.zeros((1, 1, 4, 3)), np.zeros((1, 1, 4)))
