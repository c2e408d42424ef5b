"""Pseudorange error densities: the Gaussian LOS model and the Gaussian-mixture NLOS model.

Their Fisher information for a location (range) parameter is the information weight psi of
:mod:`hapsmodel.gnss.ranging` (which re-exports both classes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from hapsmodel.exceptions import ErrorModelError
from hapsmodel.gnss.mixture_fisher import mixture_fisher_information

__all__ = ["GaussianError", "GaussianMixtureError", "finite_float"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_WEIGHT_SUM_TOL = 1e-6


def finite_float(value: Any, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ErrorModelError(f"{what} must be a real number, got {value!r}") from None
    if not math.isfinite(number):
        raise ErrorModelError(f"{what} must be finite, got {number}")
    return number


def _positive_std(value: Any, what: str) -> float:
    std_m = finite_float(value, what)
    if std_m <= 0.0:
        raise ErrorModelError(f"{what} must be > 0 metres, got {std_m}; pass a positive std")
    return std_m


def _as_scalar(values: NDArray[np.float64]) -> Any:
    """0-d arrays become numpy scalars; other arrays are returned unchanged."""
    return values[()] if values.ndim == 0 else values


@dataclass(frozen=True)
class GaussianError:
    """Gaussian pseudorange error N(mean_m, std_m^2), the LOS model.

    Parameters
    ----------
    std_m : float
        Standard deviation, metres (> 0).
    mean_m : float, optional
        Mean (bias), metres. Default 0.
    """

    std_m: float
    mean_m: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "std_m", _positive_std(self.std_m, "std_m"))
        object.__setattr__(self, "mean_m", finite_float(self.mean_m, "mean_m"))

    @property
    def variance_m2(self) -> float:
        """Variance, m^2."""
        return self.std_m**2

    def log_pdf(self, x_m: ArrayLike) -> Any:
        """Log-density at errors ``x_m`` (metres), elementwise."""
        z = (np.asarray(x_m, float) - self.mean_m) / self.std_m
        return _as_scalar(-0.5 * z * z - math.log(self.std_m) - _HALF_LOG_2PI)

    def pdf(self, x_m: ArrayLike) -> Any:
        """Density (1/m) at errors ``x_m`` (metres), elementwise."""
        return np.exp(self.log_pdf(x_m))

    def score(self, x_m: ArrayLike) -> Any:
        """d/dx log p(x) (1/m) at errors ``x_m`` (metres), elementwise."""
        return _as_scalar(-(np.asarray(x_m, float) - self.mean_m) / self.variance_m2)

    def fisher_information(self) -> float:
        """Fisher information for a location parameter, ``1 / std_m**2`` in 1/m^2."""
        return 1.0 / self.variance_m2


def _mixture_arrays(
    means_m: Any, stds_m: Any, weights: Any
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    arrays = []
    for name, values in (("means_m", means_m), ("stds_m", stds_m), ("weights", weights)):
        try:
            array = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ErrorModelError(f"{name} must be a sequence of numbers, got {values!r}") from None
        if array.ndim != 1:
            raise ErrorModelError(
                f"{name} must be a 1-D sequence (one value per component), got shape {array.shape}"
            )
        arrays.append(array)
    means, stds, weights_ = arrays
    if not len(means) == len(stds) == len(weights_):
        raise ErrorModelError(
            f"means_m, stds_m and weights have lengths {len(means)}, {len(stds)} and "
            f"{len(weights_)}; give one mean, std and weight per mixture component"
        )
    if len(means) == 0:
        raise ErrorModelError(
            "a Gaussian mixture needs at least one component; all lists are empty"
        )
    return means, stds, weights_


def _check_mixture(
    means: NDArray[np.float64], stds: NDArray[np.float64], weights: NDArray[np.float64]
) -> None:
    if not np.all(np.isfinite(means)):
        raise ErrorModelError(f"means_m must be finite, got {means.tolist()}")
    bad_std = ~(np.isfinite(stds) & (stds > 0.0))
    if np.any(bad_std):
        raise ErrorModelError(
            f"stds_m must be finite and > 0 metres, got {stds[bad_std][0]} in {stds.tolist()}; "
            "pass positive standard deviations"
        )
    bad_weight = ~(np.isfinite(weights) & (weights >= 0.0))
    if np.any(bad_weight):
        raise ErrorModelError(
            f"weights must be finite and >= 0, got {weights[bad_weight][0]} in {weights.tolist()}"
        )
    total = float(weights.sum())
    if abs(total - 1.0) > _WEIGHT_SUM_TOL:
        raise ErrorModelError(
            f"mixture weights sum to {total:.10g}, not 1 (tolerance {_WEIGHT_SUM_TOL:g}); "
            "normalise them (divide each weight by their sum)"
        )


@dataclass(frozen=True)
class GaussianMixtureError:
    """Gaussian-mixture pseudorange error, the NLOS model.

    ``p(x) = sum_k weights[k] * N(x; means_m[k], stds_m[k]**2)``. The fields are stored as
    tuples of floats, so instances are hashable and compare by value. Weights must sum to 1
    within 1e-6; computations use them divided by their sum.

    Parameters
    ----------
    means_m : sequence of float
        Component means, metres (finite).
    stds_m : sequence of float
        Component standard deviations, metres (finite, > 0).
    weights : sequence of float
        Component weights (>= 0, summing to 1).
    """

    means_m: tuple[float, ...]
    stds_m: tuple[float, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        means, stds, weights = _mixture_arrays(self.means_m, self.stds_m, self.weights)
        _check_mixture(means, stds, weights)
        object.__setattr__(self, "means_m", tuple(float(v) for v in means))
        object.__setattr__(self, "stds_m", tuple(float(v) for v in stds))
        object.__setattr__(self, "weights", tuple(float(v) for v in weights))

    def _params(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        weights = np.array(self.weights)
        return np.array(self.means_m), np.array(self.stds_m), weights / weights.sum()

    def _component_log_pdf(self, x_m: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """Per-component ``log(w_k N_k(x))``, shape (..., K), and ``(x - mu_k) / std_k**2``."""
        means, stds, weights = self._params()
        x = np.asarray(x_m, float)[..., None]
        z = (x - means) / stds
        with np.errstate(divide="ignore"):
            log_w = np.log(weights)
        return log_w - 0.5 * z * z - np.log(stds) - _HALF_LOG_2PI, z / stds

    def log_pdf(self, x_m: ArrayLike) -> Any:
        """Log-density at errors ``x_m`` (metres), elementwise, by a stable logsumexp."""
        log_comp, _ = self._component_log_pdf(x_m)
        return _as_scalar(np.asarray(special.logsumexp(log_comp, axis=-1)))

    def pdf(self, x_m: ArrayLike) -> Any:
        """Density (1/m) at errors ``x_m`` (metres), elementwise."""
        return np.exp(self.log_pdf(x_m))

    def score(self, x_m: ArrayLike) -> Any:
        """d/dx log p(x) (1/m), elementwise.

        Computed as ``-sum_k r_k(x) (x - mu_k) / std_k**2`` with the responsibilities
        ``r_k = softmax_k(log w_k N_k(x))``, which stays finite far in the tails.
        """
        log_comp, z_over_std = self._component_log_pdf(x_m)
        resp = special.softmax(log_comp, axis=-1)
        return _as_scalar(-np.sum(resp * z_over_std, axis=-1))

    @property
    def mean_m(self) -> float:
        """Mixture mean, metres."""
        means, _, weights = self._params()
        return float(weights @ means)

    @property
    def variance_m2(self) -> float:
        """Mixture variance ``sum_k w_k (std_k^2 + (mu_k - mean)^2)``, m^2."""
        means, stds, weights = self._params()
        return float(weights @ (stds**2 + (means - self.mean_m) ** 2))

    def information_upper_bound(self) -> float:
        """``sum_k w_k / std_k**2`` (1/m^2), an upper bound of the Fisher information."""
        _, stds, weights = self._params()
        return float(weights @ stds**-2)

    def fisher_information(self) -> float:
        """Fisher information for a location parameter, J = int p'(x)^2 / p(x) dx, in 1/m^2.

        Integrated numerically with a relative accuracy better than 1e-8 (typically 1e-11)
        and cached per set of parameters; see
        :func:`hapsmodel.gnss.mixture_fisher.mixture_fisher_information`.

        Raises
        ------
        ErrorModelError
            If the quadrature cannot reach that accuracy (not seen for realistic mixtures).
        """
        return mixture_fisher_information(self.means_m, self.stds_m, self.weights)
