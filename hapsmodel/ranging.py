"""Pseudorange error models and the information weights psi they give to the PEB.

A line-of-sight (LOS) pseudorange error is Gaussian; a non-line-of-sight (NLOS) error is a
Gaussian mixture whose positive means model the extra path length of reflections. The
position error bound (PEB) weighs every ranging source by the Fisher information of its error
density for a location (range) parameter,

.. math:: \\psi = J = \\int \\frac{p'(x)^2}{p(x)}\\,dx = \\int p(x)\\,s(x)^2\\,dx,
   \\qquad s(x) = \\frac{d}{dx}\\log p(x),

in 1/m^2. For a Gaussian ``psi = 1 / std_m**2``; for a mixture it has no closed form and is
integrated numerically (see :meth:`GaussianMixtureError.fisher_information`). It always obeys
``1 / variance_m2 <= psi <= sum_k weights[k] / stds_m[k]**2`` (Cramér-Rao and convexity).

The presets reproduce Table I of "A Metaheuristic Framework for Optimized HAPS-Aided
Localization in Urban Areas" (satellite and HAPS, LOS and NLOS).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from hapsmodel.exceptions import ErrorModelError, InvalidInputError
from hapsmodel.mixture_fisher import mixture_fisher_information

__all__ = [
    "PRESET_NAMES",
    "ErrorPreset",
    "GaussianError",
    "GaussianMixtureError",
    "InformationWeights",
    "preset",
]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_WEIGHT_SUM_TOL = 1e-6


def _finite_float(value: Any, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ErrorModelError(f"{what} must be a real number, got {value!r}") from None
    if not math.isfinite(number):
        raise ErrorModelError(f"{what} must be finite, got {number}")
    return number


def _positive_std(value: Any, what: str) -> float:
    std_m = _finite_float(value, what)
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
        object.__setattr__(self, "mean_m", _finite_float(self.mean_m, "mean_m"))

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
        :func:`hapsmodel.mixture_fisher.mixture_fisher_information`.

        Raises
        ------
        ErrorModelError
            If the quadrature cannot reach that accuracy (not seen for realistic mixtures).
        """
        return mixture_fisher_information(self.means_m, self.stds_m, self.weights)


_FIELDS = ("sat_los", "sat_nlos", "haps_los", "haps_nlos")


@dataclass(frozen=True)
class InformationWeights:
    """Information weights psi (1/m^2) of the four source/visibility classes for the PEB.

    Parameters
    ----------
    sat_los, sat_nlos, haps_los, haps_nlos : float
        psi of a satellite or HAPS pseudorange in line of sight or not, 1/m^2 (finite, > 0).
    """

    sat_los: float
    sat_nlos: float
    haps_los: float
    haps_nlos: float

    def __post_init__(self) -> None:
        for field in _FIELDS:
            psi_per_m2 = _finite_float(getattr(self, field), f"information weight {field}")
            if psi_per_m2 <= 0.0:
                raise ErrorModelError(
                    f"information weight {field} must be > 0 1/m^2, got {psi_per_m2}"
                )
            object.__setattr__(self, field, psi_per_m2)

    def to_dict(self) -> dict[str, float]:
        """Plain ``{"psi_<field>_per_m2": float}`` dict, e.g. for HDF5 attributes."""
        return {f"psi_{field}_per_m2": getattr(self, field) for field in _FIELDS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> InformationWeights:
        """Inverse of :meth:`to_dict` (extra keys are ignored); values are validated."""
        return cls(**{field: _require(data, f"psi_{field}_per_m2") for field in _FIELDS})

    def weights_for(self, is_haps: ArrayLike, is_los: ArrayLike) -> NDArray[np.float64]:
        """psi (1/m^2) of every pseudorange, elementwise.

        Parameters
        ----------
        is_haps, is_los : array_like of bool
            Broadcastable flags: the source is a HAPS (else a satellite); the path is LOS.

        Returns
        -------
        ndarray of float
            psi per pseudorange, of the broadcast shape of the flags.
        """
        haps = _as_flags(is_haps, "is_haps")
        los = _as_flags(is_los, "is_los")
        try:
            haps, los = np.broadcast_arrays(haps, los)
        except ValueError:
            raise InvalidInputError(
                f"is_haps (shape {haps.shape}) and is_los (shape {los.shape}) do not broadcast"
            ) from None
        table = np.array([self.sat_nlos, self.sat_los, self.haps_nlos, self.haps_los])
        return table[2 * haps.astype(np.intp) + los.astype(np.intp)]


def _as_flags(values: ArrayLike, name: str) -> NDArray[np.bool_]:
    flags = np.asarray(values)
    if flags.dtype != np.bool_:
        if flags.dtype.kind not in "iuf" or not np.all((flags == 0) | (flags == 1)):
            raise InvalidInputError(f"{name} must be an array of booleans (or 0/1)")
        flags = flags.astype(bool)
    return flags


def _require(data: Mapping[str, Any], key: str) -> Any:
    if key not in data:
        raise ErrorModelError(f"error-model dict has no key {key!r}; keys are {sorted(data)}")
    return data[key]


def _as_list(data: Mapping[str, Any], key: str) -> list[Any]:
    return np.atleast_1d(np.asarray(_require(data, key), dtype=object)).tolist()


def _as_name(value: Any) -> str:
    if isinstance(value, bytes | np.bytes_):
        value = value.decode()
    if not isinstance(value, str) or not value.strip():
        raise ErrorModelError(f"an error preset name must be a non-empty string, got {value!r}")
    return str(value)


@dataclass(frozen=True)
class ErrorPreset:
    """Named set of the four pseudorange error models.

    Parameters
    ----------
    name : str
        Preset name.
    sat_los, haps_los : GaussianError
        LOS errors of satellites and HAPS.
    sat_nlos, haps_nlos : GaussianMixtureError
        NLOS errors of satellites and HAPS.
    """

    name: str
    sat_los: GaussianError
    sat_nlos: GaussianMixtureError
    haps_los: GaussianError
    haps_nlos: GaussianMixtureError

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _as_name(self.name))
        for field in _FIELDS:
            kind = GaussianError if field.endswith("_los") else GaussianMixtureError
            if not isinstance(getattr(self, field), kind):
                raise ErrorModelError(
                    f"{field} of preset {self.name!r} must be a {kind.__name__}, got "
                    f"{type(getattr(self, field)).__name__}"
                )

    def information_weights(self) -> InformationWeights:
        """psi (1/m^2) of the four models (Fisher information of each error density)."""
        return InformationWeights(
            **{field: getattr(self, field).fisher_information() for field in _FIELDS}
        )

    def to_dict(self) -> dict[str, Any]:
        """Flat dict of a str, floats and lists of floats (storable as HDF5 attributes)."""
        data: dict[str, Any] = {"name": self.name}
        for field in ("sat_los", "haps_los"):
            model = getattr(self, field)
            data[f"{field}_mean_m"] = model.mean_m
            data[f"{field}_std_m"] = model.std_m
        for field in ("sat_nlos", "haps_nlos"):
            model = getattr(self, field)
            data[f"{field}_means_m"] = list(model.means_m)
            data[f"{field}_stds_m"] = list(model.stds_m)
            data[f"{field}_weights"] = list(model.weights)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ErrorPreset:
        """Inverse of :meth:`to_dict`; accepts numpy scalars/arrays and bytes names (h5py).

        Raises
        ------
        ErrorModelError
            If a key is missing or a value is invalid.
        """
        models: dict[str, Any] = {}
        for field in ("sat_los", "haps_los"):
            models[field] = GaussianError(
                std_m=_require(data, f"{field}_std_m"), mean_m=_require(data, f"{field}_mean_m")
            )
        for field in ("sat_nlos", "haps_nlos"):
            models[field] = GaussianMixtureError(
                means_m=_as_list(data, f"{field}_means_m"),
                stds_m=_as_list(data, f"{field}_stds_m"),
                weights=_as_list(data, f"{field}_weights"),
            )
        return cls(name=_as_name(_require(data, "name")), **models)


def _table_preset(
    name: str,
    los_std_m: tuple[float, float],
    nlos_means_m: tuple[Sequence[float], Sequence[float]],
    nlos_stds_m: tuple[Sequence[float], Sequence[float]],
    nlos_weights: Sequence[float],
) -> ErrorPreset:
    """Preset from (satellite, HAPS) pairs of Table I."""
    return ErrorPreset(
        name=name,
        sat_los=GaussianError(los_std_m[0]),
        sat_nlos=GaussianMixtureError(nlos_means_m[0], nlos_stds_m[0], nlos_weights),
        haps_los=GaussianError(los_std_m[1]),
        haps_nlos=GaussianMixtureError(nlos_means_m[1], nlos_stds_m[1], nlos_weights),
    )


_MEANS_M = ((20.0, 40.0, 120.0), (14.0, 28.0, 84.0))
_STDS_M = ((15.0, 20.0, 50.0), (10.0, 15.0, 35.0))
_WEIGHTS = (0.5, 0.4, 0.1)

_PRESETS = {
    preset_.name: preset_
    for preset_ in (
        _table_preset("baseline", (10.0, 7.0), _MEANS_M, _STDS_M, _WEIGHTS),
        _table_preset(
            "extreme_reflection",
            (10.0, 7.0),
            ((30.0, 60.0, 180.0), (21.0, 42.0, 126.0)),
            _STDS_M,
            _WEIGHTS,
        ),
        _table_preset("extreme_nlos", (10.0, 7.0), _MEANS_M, _STDS_M, (0.2, 0.4, 0.4)),
        _table_preset(
            "low_end_receiver",
            (15.0, 10.5),
            _MEANS_M,
            ((22.5, 30.0, 75.0), (15.0, 22.5, 52.5)),
            _WEIGHTS,
        ),
    )
}

PRESET_NAMES: tuple[str, ...] = tuple(_PRESETS)
"""Names of the Table I presets."""


def preset(name: str) -> ErrorPreset:
    """Table I error preset by name (case-insensitive; ``-`` may replace ``_``).

    Raises
    ------
    ErrorModelError
        If the name is not one of :data:`PRESET_NAMES`.
    """
    key = name.strip().lower().replace("-", "_") if isinstance(name, str) else None
    if key not in _PRESETS:
        raise ErrorModelError(
            f"unknown error preset {name!r}; choose one of {', '.join(PRESET_NAMES)}"
        )
    return _PRESETS[key]
