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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import ErrorModelError, InvalidInputError
from hapsmodel.gnss.error_models import GaussianError, GaussianMixtureError
from hapsmodel.gnss.error_models import finite_float as _finite_float
from hapsmodel.gnss.systems import SYSTEMS

__all__ = [
    "PRESET_NAMES",
    "ErrorPreset",
    "GaussianError",
    "GaussianMixtureError",
    "InformationWeights",
    "SystemErrors",
    "preset",
]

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
class SystemErrors:
    """Satellite error models of one GNSS system, where they differ from a preset's
    ``sat_los`` / ``sat_nlos``.

    Parameters
    ----------
    system : str
        One of :data:`hapsmodel.gnss.systems.SYSTEMS`.
    sat_los : GaussianError
    sat_nlos : GaussianMixtureError
    """

    system: str
    sat_los: GaussianError
    sat_nlos: GaussianMixtureError

    def __post_init__(self) -> None:
        if self.system not in SYSTEMS:
            raise ErrorModelError(
                f"per-system error models need a system among {', '.join(SYSTEMS)}, got "
                f"{self.system!r}"
            )
        _check_kinds(self, ("sat_los", "sat_nlos"), f"the {self.system} errors")


def _check_kinds(owner: Any, names: Sequence[str], what: str) -> None:
    for field in names:
        kind = GaussianError if field.endswith("_los") else GaussianMixtureError
        if not isinstance(getattr(owner, field), kind):
            raise ErrorModelError(
                f"{field} of {what} must be a {kind.__name__}, got "
                f"{type(getattr(owner, field)).__name__}"
            )


def _model_items(key: str, model: GaussianError | GaussianMixtureError) -> dict[str, Any]:
    """``to_dict`` entries of one model stored under ``key`` (e.g. ``sat_los``)."""
    if isinstance(model, GaussianError):
        return {f"{key}_mean_m": model.mean_m, f"{key}_std_m": model.std_m}
    return {
        f"{key}_means_m": list(model.means_m),
        f"{key}_stds_m": list(model.stds_m),
        f"{key}_weights": list(model.weights),
    }


def _los_from(data: Mapping[str, Any], key: str) -> GaussianError:
    return GaussianError(
        std_m=_require(data, f"{key}_std_m"), mean_m=_require(data, f"{key}_mean_m")
    )


def _nlos_from(data: Mapping[str, Any], key: str) -> GaussianMixtureError:
    return GaussianMixtureError(
        means_m=_as_list(data, f"{key}_means_m"),
        stds_m=_as_list(data, f"{key}_stds_m"),
        weights=_as_list(data, f"{key}_weights"),
    )


@dataclass(frozen=True)
class ErrorPreset:
    """Named set of the four pseudorange error models, and optional per-system satellite ones.

    Parameters
    ----------
    name : str
        Preset name.
    sat_los, haps_los : GaussianError
        LOS errors of satellites and HAPS.
    sat_nlos, haps_nlos : GaussianMixtureError
        NLOS errors of satellites and HAPS.
    systems : tuple of SystemErrors
        Satellite models of the GNSS systems whose errors differ from ``sat_los`` /
        ``sat_nlos`` (every other system uses those). Entries equal to them are dropped and
        the rest kept in :data:`~hapsmodel.gnss.systems.SYSTEMS` order, so a preset compares
        (and stores) the same however it was written.
    """

    name: str
    sat_los: GaussianError
    sat_nlos: GaussianMixtureError
    haps_los: GaussianError
    haps_nlos: GaussianMixtureError
    systems: tuple[SystemErrors, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _as_name(self.name))
        _check_kinds(self, _FIELDS, f"preset {self.name!r}")
        entries = tuple(self.systems)
        if not all(isinstance(entry, SystemErrors) for entry in entries):
            raise ErrorModelError(f"systems of preset {self.name!r} must hold SystemErrors")
        tags = [entry.system for entry in entries]
        if len(set(tags)) != len(tags):
            raise ErrorModelError(f"preset {self.name!r} gives models of a system twice: {tags}")
        differ = [e for e in entries if (e.sat_los, e.sat_nlos) != (self.sat_los, self.sat_nlos)]
        ordered = tuple(sorted(differ, key=lambda entry: SYSTEMS.index(entry.system)))
        object.__setattr__(self, "systems", ordered)

    def information_weights(self) -> InformationWeights:
        """psi (1/m^2) of the four models (Fisher information of each error density)."""
        return InformationWeights(
            **{field: getattr(self, field).fisher_information() for field in _FIELDS}
        )

    def system_information_weights(self) -> dict[str, tuple[float, float]]:
        """``{system: (psi_los, psi_nlos)}`` (1/m^2) of the systems with their own models."""
        return {
            entry.system: (entry.sat_los.fisher_information(), entry.sat_nlos.fisher_information())
            for entry in self.systems
        }

    def to_dict(self) -> dict[str, Any]:
        """Flat dict of a str, floats and lists of floats (storable as HDF5 attributes); a
        system with its own models adds its keys prefixed by its name (``galileo_sat_los_std_m``,
        ...)."""
        data: dict[str, Any] = {"name": self.name}
        for field in ("sat_los", "haps_los", "sat_nlos", "haps_nlos"):
            data |= _model_items(field, getattr(self, field))
        for entry in self.systems:
            for field in ("sat_los", "sat_nlos"):
                data |= _model_items(f"{entry.system}_{field}", getattr(entry, field))
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ErrorPreset:
        """Inverse of :meth:`to_dict`; accepts numpy scalars/arrays and bytes names (h5py).

        Raises
        ------
        ErrorModelError
            If a key is missing or a value is invalid.
        """
        models: dict[str, Any] = {
            field: _los_from(data, field) for field in ("sat_los", "haps_los")
        }
        models |= {field: _nlos_from(data, field) for field in ("sat_nlos", "haps_nlos")}
        systems = tuple(
            SystemErrors(s, _los_from(data, f"{s}_sat_los"), _nlos_from(data, f"{s}_sat_nlos"))
            for s in SYSTEMS
            if f"{s}_sat_los_std_m" in data
        )
        return cls(name=_as_name(_require(data, "name")), **models, systems=systems)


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
