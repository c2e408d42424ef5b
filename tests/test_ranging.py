"""Tests of hapsmodel.gnss.ranging: error densities, Fisher information and presets."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hapsmodel.exceptions import ErrorModelError, InvalidInputError
from hapsmodel.gnss.ranging import (
    PRESET_NAMES,
    ErrorPreset,
    GaussianError,
    GaussianMixtureError,
    InformationWeights,
    preset,
)

BOUND_SLACK = 1e-9
WIDE = GaussianMixtureError([0.0, 50.0], [0.01, 1000.0], [0.5, 0.5])
"""Two components whose widths differ by 1e5."""


def _preset_mixtures() -> list[tuple[str, GaussianMixtureError]]:
    return [
        (f"{name}.{field}", getattr(preset(name), field))
        for name in PRESET_NAMES
        for field in ("sat_nlos", "haps_nlos")
    ]


def _mpmath_fisher(mixture: GaussianMixtureError) -> float:
    """Independent reference: mpmath.quad of p'^2 / p from the density and its derivative."""
    with mpmath.workdps(30):
        comps = [
            (mpmath.mpf(m), mpmath.mpf(s), mpmath.mpf(w))
            for m, s, w in zip(mixture.means_m, mixture.stds_m, mixture.weights, strict=True)
        ]

        def integrand(x: mpmath.mpf) -> mpmath.mpf:
            p = mpmath.mpf(0)
            dp = mpmath.mpf(0)
            for mean, std, weight in comps:
                density = weight * mpmath.npdf(x, mean, std)
                p += density
                dp -= density * (x - mean) / std**2
            return dp**2 / p

        points = [-mpmath.inf, *sorted({c[0] for c in comps}), mpmath.inf]
        value, error = mpmath.quad(integrand, points, error=True, maxdegree=10)
        assert error < 1e-12 * value  # the reference itself is converged
        return float(value)


# ----------------------------------------------------------------------------- Gaussian


@pytest.mark.parametrize("std_m", [0.01, 1.0, 7.0, 1000.0])
def test_gaussian_fisher_is_inverse_variance(std_m: float) -> None:
    error = GaussianError(std_m, mean_m=3.0)
    assert error.fisher_information() == pytest.approx(1.0 / std_m**2, rel=1e-15)
    assert error.variance_m2 == pytest.approx(std_m**2, rel=1e-15)


def test_gaussian_pdf_values() -> None:
    error = GaussianError(2.0, mean_m=1.0)
    expected = np.exp(-0.5 * np.array([0.0, 1.0, 4.0])) / (2.0 * math.sqrt(2.0 * math.pi))
    np.testing.assert_allclose(error.pdf([1.0, 3.0, 5.0]), expected, rtol=1e-14)
    assert error.score(5.0) == pytest.approx(-1.0, rel=1e-15)


@pytest.mark.parametrize("std_m", [0.0, -1.5, math.nan, math.inf])
def test_gaussian_rejects_bad_std(std_m: float) -> None:
    with pytest.raises(ErrorModelError, match=str(std_m)):
        GaussianError(std_m)


# ----------------------------------------------------------------------------- mixture basics


def test_mixture_density_matches_direct_sum() -> None:
    mixture = preset("baseline").sat_nlos
    x_m = np.linspace(-100.0, 400.0, 51)
    direct = sum(
        w * np.exp(-0.5 * ((x_m - m) / s) ** 2) / (s * math.sqrt(2.0 * math.pi))
        for m, s, w in zip(mixture.means_m, mixture.stds_m, mixture.weights, strict=True)
    )
    np.testing.assert_allclose(mixture.pdf(x_m), direct, rtol=1e-13)
    np.testing.assert_allclose(mixture.log_pdf(x_m), np.log(direct), rtol=1e-13)


def test_mixture_log_pdf_and_score_are_stable_far_in_the_tail() -> None:
    mixture = GaussianMixtureError([0.0, 10.0], [1.0, 2.0], [0.5, 0.5])
    x_m = 1e4
    assert mixture.pdf(x_m) == 0.0
    expected_log = math.log(0.5) - 0.5 * ((x_m - 10.0) / 2.0) ** 2 - math.log(2.0)
    expected_log -= 0.5 * math.log(2.0 * math.pi)
    assert mixture.log_pdf(x_m) == pytest.approx(expected_log, rel=1e-12)
    assert mixture.score(x_m) == pytest.approx(-(x_m - 10.0) / 4.0, rel=1e-12)


def test_score_matches_finite_difference_of_log_pdf() -> None:
    mixture = preset("extreme_nlos").haps_nlos
    x_m = np.array([-40.0, 0.0, 17.0, 90.0, 300.0])
    h_m = 1e-4
    numeric = (mixture.log_pdf(x_m + h_m) - mixture.log_pdf(x_m - h_m)) / (2.0 * h_m)
    np.testing.assert_allclose(mixture.score(x_m), numeric, rtol=1e-7)


def test_mixture_mean_and_variance() -> None:
    mixture = GaussianMixtureError([0.0, 10.0], [1.0, 2.0], [0.25, 0.75])
    assert mixture.mean_m == pytest.approx(7.5, rel=1e-15)
    # E[x^2] = 0.25 * 1 + 0.75 * (4 + 100) = 78.25
    assert mixture.variance_m2 == pytest.approx(78.25 - 7.5**2, rel=1e-14)


def test_mixture_fields_are_tuples_of_floats() -> None:
    mixture = GaussianMixtureError(np.array([1, 2]), [3, 4], (0.5, 0.5))
    assert mixture.means_m == (1.0, 2.0)
    assert all(type(v) is float for v in mixture.means_m + mixture.stds_m + mixture.weights)


# ----------------------------------------------------------------------------- Fisher information


@pytest.mark.parametrize("mean_m", [-250.0, 0.0, 3.0, 1234.5])
@pytest.mark.parametrize("std_m", [0.01, 1.0, 7.0, 1000.0])
def test_single_component_fisher_is_inverse_variance(std_m: float, mean_m: float) -> None:
    mixture = GaussianMixtureError([mean_m], [std_m], [1.0])
    assert mixture.fisher_information() == pytest.approx(1.0 / std_m**2, rel=1e-9)


def test_zero_weight_component_is_ignored() -> None:
    mixture = GaussianMixtureError([0.0, 5.0], [2.0, 0.01], [1.0, 0.0])
    assert mixture.fisher_information() == pytest.approx(0.25, rel=1e-9)


def _assert_fisher_bounds(mixture: GaussianMixtureError) -> None:
    fisher = mixture.fisher_information()
    lower = 1.0 / mixture.variance_m2
    upper = sum(w / s**2 for s, w in zip(mixture.stds_m, mixture.weights, strict=True))
    assert lower * (1.0 - BOUND_SLACK) <= fisher <= upper * (1.0 + BOUND_SLACK)


@pytest.mark.parametrize(("label", "mixture"), _preset_mixtures())
def test_preset_fisher_within_cramer_rao_and_convexity_bounds(
    label: str, mixture: GaussianMixtureError
) -> None:
    _assert_fisher_bounds(mixture)
    # A genuine mixture lies strictly inside both bounds.
    assert 1.0 / mixture.variance_m2 < 0.9 * mixture.fisher_information()
    assert mixture.fisher_information() < 0.9 * mixture.information_upper_bound()


@st.composite
def _mixtures(draw: st.DrawFn) -> GaussianMixtureError:
    n = draw(st.integers(1, 4))
    means = draw(st.lists(st.floats(-1e3, 1e3), min_size=n, max_size=n))
    log_stds = draw(st.lists(st.floats(-2.0, 3.0), min_size=n, max_size=n))
    raw = draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n))
    total = sum(raw)
    return GaussianMixtureError(means, [10.0**v for v in log_stds], [w / total for w in raw])


@settings(max_examples=40, deadline=None, database=None, derandomize=True)
@given(_mixtures())
@example(GaussianMixtureError([0.0, 0.0], [0.01, 100.0], [0.5, 0.5]))
@example(GaussianMixtureError([0.0, 3.0], [0.1, 1000.0], [0.01, 0.99]))
@example(GaussianMixtureError([-5.0, 0.0, 500.0], [1.0, 1e4, 1.0], [0.3, 0.4, 0.3]))
@example(WIDE)
def test_random_mixture_fisher_within_bounds(mixture: GaussianMixtureError) -> None:
    _assert_fisher_bounds(mixture)


def test_seeded_random_mixtures_with_1e4_width_ratio_within_bounds() -> None:
    rng = np.random.default_rng(20240611)
    for _ in range(25):
        n = int(rng.integers(2, 5))
        stds_m = 10.0 ** rng.uniform(-2.0, 2.0, n)
        stds_m[:2] = [0.05, 500.0]  # always a 1e4 ratio of widths
        mixture = GaussianMixtureError(
            rng.uniform(-100.0, 100.0, n), stds_m, rng.dirichlet(np.ones(n))
        )
        _assert_fisher_bounds(mixture)


@pytest.mark.parametrize(
    ("label", "mixture"),
    [*_preset_mixtures(), ("wide", WIDE)],
)
def test_fisher_agrees_with_mpmath_reference(label: str, mixture: GaussianMixtureError) -> None:
    assert mixture.fisher_information() == pytest.approx(_mpmath_fisher(mixture), rel=1e-6)


def test_wide_mixture_fisher_value() -> None:
    # The narrow component dominates: J is just below its share 0.5 / 0.01^2 = 5000.
    assert 4998.0 < WIDE.fisher_information() < 4999.0


@pytest.mark.parametrize("shift_m", [-1000.0, 37.5, 5000.0])
def test_fisher_is_location_invariant(shift_m: float) -> None:
    mixture = preset("baseline").haps_nlos
    shifted = GaussianMixtureError(
        [m + shift_m for m in mixture.means_m], mixture.stds_m, mixture.weights
    )
    assert shifted.fisher_information() == pytest.approx(mixture.fisher_information(), rel=1e-9)


@pytest.mark.parametrize("scale", [1e-3, 0.5, 3.0, 1e3])
def test_fisher_scales_with_inverse_square_of_scale(scale: float) -> None:
    mixture = preset("extreme_reflection").sat_nlos
    scaled = GaussianMixtureError(
        [m * scale for m in mixture.means_m],
        [s * scale for s in mixture.stds_m],
        mixture.weights,
    )
    expected = mixture.fisher_information() / scale**2
    assert scaled.fisher_information() == pytest.approx(expected, rel=1e-9)


def test_separated_equal_width_components_give_single_component_information() -> None:
    mixture = GaussianMixtureError([0.0, 1e4], [1.0, 1.0], [0.5, 0.5])
    assert mixture.fisher_information() == pytest.approx(1.0, rel=1e-6)
    assert 1.0 / mixture.variance_m2 < 1e-7  # the Cramér-Rao bound is far from tight here


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"weights": [0.5, 0.3, 0.1]}, "0.9"),
        ({"stds_m": [1.0, 0.0, 2.0]}, "0.0"),
        ({"stds_m": [1.0, -2.5, 2.0]}, "-2.5"),
        ({"stds_m": [1.0, math.inf, 2.0]}, "inf"),
        ({"weights": [0.7, -0.2, 0.5]}, "-0.2"),
        ({"means_m": [0.0, math.nan, 1.0]}, "nan"),
        ({"stds_m": [1.0, 2.0]}, "3, 2 and 3"),
        ({"means_m": [], "stds_m": [], "weights": []}, "at least one component"),
    ],
)
def test_mixture_validation(kwargs: dict[str, list[float]], fragment: str) -> None:
    args = {"means_m": [0.0, 1.0, 2.0], "stds_m": [1.0, 1.0, 1.0], "weights": [0.2, 0.3, 0.5]}
    with pytest.raises(ErrorModelError, match=fragment.replace(".", r"\.")) as info:
        GaussianMixtureError(**{**args, **kwargs})
    if fragment == "0.9":
        assert "normalise" in str(info.value)


def test_unknown_preset_name_lists_valid_names() -> None:
    with pytest.raises(ErrorModelError, match="urban_canyon") as info:
        preset("urban_canyon")
    for name in PRESET_NAMES:
        assert name in str(info.value)


def test_preset_names_are_normalised() -> None:
    assert preset("Low-End-Receiver") is preset("low_end_receiver")
    assert preset(" EXTREME_NLOS ").name == "extreme_nlos"


# ----------------------------------------------------------------------------- presets


def test_preset_names() -> None:
    assert PRESET_NAMES == ("baseline", "extreme_reflection", "extreme_nlos", "low_end_receiver")


def test_baseline_values() -> None:
    base = preset("baseline")
    assert base.sat_los == GaussianError(10.0)
    assert base.haps_los == GaussianError(7.0)
    assert base.sat_nlos.means_m == (20.0, 40.0, 120.0)
    assert base.sat_nlos.stds_m == (15.0, 20.0, 50.0)
    assert base.haps_nlos.means_m == (14.0, 28.0, 84.0)
    assert base.haps_nlos.stds_m == (10.0, 15.0, 35.0)
    assert base.sat_nlos.weights == base.haps_nlos.weights == (0.5, 0.4, 0.1)
    assert preset("extreme_nlos").sat_nlos.weights == (0.2, 0.4, 0.4)
    assert preset("extreme_reflection").haps_nlos.means_m == (21.0, 42.0, 126.0)


def test_low_end_receiver_stds_are_one_and_a_half_times_baseline() -> None:
    base, low = preset("baseline"), preset("low_end_receiver")
    for field in ("sat_los", "haps_los"):
        assert getattr(low, field).std_m == pytest.approx(1.5 * getattr(base, field).std_m)
    for field in ("sat_nlos", "haps_nlos"):
        np.testing.assert_allclose(
            getattr(low, field).stds_m, np.multiply(1.5, getattr(base, field).stds_m)
        )
        assert getattr(low, field).means_m == getattr(base, field).means_m


def test_baseline_information_weights() -> None:
    psi = preset("baseline").information_weights()
    assert psi.haps_los == pytest.approx(1.0 / 49.0, rel=1e-15)
    assert psi.sat_los == pytest.approx(1.0 / 100.0, rel=1e-15)
    # Reference values (agree with mpmath to ~1e-15).
    assert psi.sat_nlos == pytest.approx(0.0022286726246374, rel=1e-9)
    assert psi.haps_nlos == pytest.approx(0.0046784548641275, rel=1e-9)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_nlos_information_is_below_los(name: str) -> None:
    psi = preset(name).information_weights()
    assert psi.sat_nlos < psi.sat_los
    assert psi.haps_nlos < psi.haps_los
    assert psi.sat_los < psi.haps_los


def test_harsher_presets_lower_nlos_information() -> None:
    base = preset("baseline").information_weights()
    for name in ("extreme_reflection", "extreme_nlos", "low_end_receiver"):
        psi = preset(name).information_weights()
        assert psi.sat_nlos < base.sat_nlos
        assert psi.haps_nlos < base.haps_nlos


# ----------------------------------------------------------------------------- weights, dicts


def test_weights_for_is_elementwise() -> None:
    psi = InformationWeights(sat_los=1.0, sat_nlos=2.0, haps_los=3.0, haps_nlos=4.0)
    is_haps = np.array([[False, False, True, True]])
    is_los = np.array([[True, False, True, False]])
    np.testing.assert_array_equal(psi.weights_for(is_haps, is_los), [[1.0, 2.0, 3.0, 4.0]])
    grid = psi.weights_for(np.array([False, True])[:, None], np.array([True, False]))
    np.testing.assert_array_equal(grid, [[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(psi.weights_for([1, 0], [0, 1]), [4.0, 1.0])


def test_weights_for_rejects_bad_flags() -> None:
    psi = preset("baseline").information_weights()
    with pytest.raises(InvalidInputError, match="is_los"):
        psi.weights_for([True], [0.5])
    with pytest.raises(InvalidInputError, match="broadcast"):
        psi.weights_for([True, False], [True, False, True])


def test_information_weights_round_trip_and_validation() -> None:
    psi = preset("low_end_receiver").information_weights()
    data = psi.to_dict()
    assert data["psi_haps_los_per_m2"] == pytest.approx(1.0 / 10.5**2, rel=1e-15)
    assert InformationWeights.from_dict(data) == psi
    with pytest.raises(ErrorModelError, match="psi_sat_nlos_per_m2"):
        InformationWeights.from_dict({k: v for k, v in data.items() if "sat_nlos" not in k})
    with pytest.raises(ErrorModelError, match=r"-1\.0"):
        InformationWeights(1.0, -1.0, 1.0, 1.0)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_preset_dict_round_trip(name: str) -> None:
    original = preset(name)
    data = original.to_dict()
    assert all(isinstance(v, str | float | list) for v in data.values())
    assert ErrorPreset.from_dict(data) == original


def test_preset_from_dict_accepts_numpy_values_as_h5py_returns_them() -> None:
    original = preset("extreme_reflection")
    data = {
        k: (np.bytes_(v.encode()) if isinstance(v, str) else np.asarray(v))
        for k, v in original.to_dict().items()
    }
    assert ErrorPreset.from_dict(data) == original


def test_preset_from_dict_validates() -> None:
    data = preset("baseline").to_dict()
    with pytest.raises(ErrorModelError, match=r"0\.95"):
        ErrorPreset.from_dict({**data, "haps_nlos_weights": [0.5, 0.4, 0.05]})
    with pytest.raises(ErrorModelError, match="sat_los_std_m"):
        ErrorPreset.from_dict({k: v for k, v in data.items() if k != "sat_los_std_m"})
    with pytest.raises(ErrorModelError, match=r"-3\.0"):
        ErrorPreset.from_dict({**data, "haps_los_std_m": -3.0})
