"""ProblemSettings: every setting of a HAPS placement problem, in one frozen value.

A :class:`ProblemSettings` is what a :class:`~hapsmodel.model.problem.PlacementProblem` is made of
besides its scenario and its user constraints: the HAPS count bounds, the PEB threshold tau,
the error model, the snapshots, the HAPS availability rule, the objective and the HAPS clock.
The same value travels everywhere a problem is described - result files (:meth:`to_dict` /
:meth:`from_dict`), the resume check, ``solve`` / ``evaluate`` / ``compare`` options, batch
jobs, dry runs and summaries - so no layer spells the settings out field by field.

A field left at None takes the scenario's value (:meth:`resolve`); a problem always holds its
settings resolved. :meth:`from_dict` is the one place that says what files written before a
setting existed were made with.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hapsmodel.choices import HAPS_AVAILABILITY, HAPS_CLOCKS, SNAPSHOT_RULES
from hapsmodel.exceptions import ErrorModelError, InvalidInputError
from hapsmodel.gnss.ranging import ErrorPreset, preset
from hapsmodel.model.objective.robust import ObjectiveSpec
from hapsmodel.validation import one_of

__all__ = ["ProblemSettings"]


_OLD_FILE_DEFAULTS: dict[str, Any] = {
    # files written before the setting existed were made under the per-receiver rule
    "haps_availability": "receiver",
    # ... for the method's objective, with the HAPS on GPS time
    "objective": None,
    "haps_clock": "gps",
}


@dataclass(frozen=True)
class ProblemSettings:
    """The settings of a HAPS placement problem (see the module notes).

    Attributes
    ----------
    n_min, n_max : int or None
        Bounds of the HAPS count; None: the scenario's (``n_min`` at least 1, or 2 under an
        outage objective; 1..8 by default).
    errors : str, ErrorPreset or None
        Error model (a preset name or an :class:`~hapsmodel.gnss.ranging.ErrorPreset`); None: the
        scenario's.
    snapshots : "worst", "all" or tuple of int
        Epochs the objective runs over: the worst snapshots (the scenario's, or re-selected
        under an error model other than the scenario's, as the method selects them), every
        epoch, or these epoch indices.
    threshold_m : float or None
        PEB threshold tau of the elite rule (metres, > 0); None: the scenario's (18 m).
    haps_availability : {"center", "receiver"}
        ``"center"`` (the method's): a HAPS that meets the elevation mask at the region
        centre counts at every ROI receiver; ``"receiver"``: only where it meets the mask
        seen from that receiver.
    objective : ObjectiveSpec
        What the solvers minimize (default the method's average 3D PEB).
    haps_clock : {"gps", "own"}
        The HAPS share the reference system's clock, or have one of their own.
    """

    n_min: int | None = None
    n_max: int | None = None
    errors: str | ErrorPreset | None = None
    snapshots: str | tuple[int, ...] = "worst"
    threshold_m: float | None = None
    haps_availability: str = "center"
    objective: ObjectiveSpec = field(default_factory=ObjectiveSpec)
    haps_clock: str = "gps"

    def __post_init__(self) -> None:
        for name in ("n_min", "n_max"):
            object.__setattr__(self, name, _count(name, getattr(self, name)))
        if self.n_min is not None and self.n_max is not None:
            _check_bounds(self.n_min, self.n_max)
        if self.errors is not None and not isinstance(self.errors, str | ErrorPreset):
            raise InvalidInputError(
                f"errors must be a preset name or a hapsmodel ErrorPreset, got {self.errors!r}"
            )
        if isinstance(self.errors, str):  # a known name (as the presets spell it), or the error
            object.__setattr__(self, "errors", preset(self.errors).name)
        object.__setattr__(self, "snapshots", _snapshots(self.snapshots))
        if self.threshold_m is not None:
            object.__setattr__(self, "threshold_m", _threshold(self.threshold_m))
        one_of("haps_availability", self.haps_availability, HAPS_AVAILABILITY)
        one_of("haps_clock", self.haps_clock, HAPS_CLOCKS)
        if not isinstance(self.objective, ObjectiveSpec):
            raise InvalidInputError(
                f"objective must be a hapsmodel.ObjectiveSpec, got {self.objective!r}"
            )

    # ------------------------------------------------------------------ resolution

    @property
    def is_resolved(self) -> bool:
        """Whether no field is left to the scenario (counts, tau and the error preset set)."""
        return (
            self.n_min is not None
            and self.n_max is not None
            and self.threshold_m is not None
            and isinstance(self.errors, ErrorPreset)
        )

    @property
    def fewest_haps(self) -> int:
        """The smallest count the objective admits: 2 under an outage rule (with one HAPS
        down only the satellites are left), else 1."""
        return 2 if self.objective.outage != "none" else 1

    def resolve(self, scenario: Any) -> ProblemSettings:
        """These settings with every None field taken from ``scenario`` (a Scenario: its
        ``settings`` and ``errors``), and the error preset as an :class:`ErrorPreset`."""
        s = scenario.settings
        n_min = max(self.fewest_haps, int(s.n_min)) if self.n_min is None else self.n_min
        n_max = int(s.n_max) if self.n_max is None else self.n_max
        _check_bounds(n_min, n_max)
        errors = self.errors
        errors = scenario.errors if errors is None else preset(errors) if isinstance(
            errors, str) else errors  # fmt: skip
        tau = float(s.peb_threshold_m) if self.threshold_m is None else self.threshold_m
        return dataclasses.replace(
            self, n_min=n_min, n_max=n_max, errors=errors, threshold_m=_threshold(tau)
        )

    def replace(self, **changes: Any) -> ProblemSettings:
        """A copy with some fields changed (checked as the constructor checks them)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise InvalidInputError(
                f"unknown problem setting(s) {', '.join(unknown)}; the settings are "
                f"{', '.join(f.name for f in dataclasses.fields(self))}"
            )
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ words

    @property
    def errors_name(self) -> str | None:
        """The error preset's name (None: the scenario's)."""
        if self.errors is None:
            return None
        return self.errors if isinstance(self.errors, str) else self.errors.name

    @property
    def snapshots_label(self) -> str:
        """``worst``, ``all`` or ``N epochs`` (given indices)."""
        if isinstance(self.snapshots, str):
            return self.snapshots
        return f"{len(self.snapshots)} epochs"

    def label(self, name: str) -> str:
        """The value of one setting as a short text (cell names, table columns)."""
        value = getattr(self, name)
        if name == "errors":
            return self.errors_name or "scenario"
        if name == "objective":
            return value.words()
        if name == "snapshots":
            return self.snapshots_label
        if value is None:
            return "scenario"
        return f"{value:g}" if isinstance(value, float) else str(value)

    def describe(self) -> str:
        """The settings in one line (dry runs, summaries)."""
        counts = f"{self.label('n_min')}..{self.label('n_max')} HAPS"
        return (
            f"{counts}, tau {self.label('threshold_m')} m, errors {self.label('errors')}, "
            f"snapshots {self.snapshots_label}, HAPS availability {self.haps_availability}, "
            f"HAPS clock {self.haps_clock}, objective {self.objective.describe()}"
        )

    # ------------------------------------------------------------------ plain values

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values (the error preset as its full models when resolved)."""
        errors = self.errors.to_dict() if isinstance(self.errors, ErrorPreset) else self.errors
        snapshots = self.snapshots if isinstance(self.snapshots, str) else list(self.snapshots)
        return {
            "n_min": self.n_min,
            "n_max": self.n_max,
            "threshold_m": self.threshold_m,
            "errors": errors,
            "snapshots": snapshots,
            "haps_availability": self.haps_availability,
            "objective": self.objective.to_dict(),
            "haps_clock": self.haps_clock,
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ProblemSettings:
        """The settings :meth:`to_dict` wrote; a key missing from an older file takes what
        files of that time were made with (the per-receiver availability rule, the method's
        objective, GPS time). Keys it does not know are ignored (a result file's record also
        holds the snapshot indices).

        Raises
        ------
        InvalidInputError
            If a value is unusable.
        """
        given = {**_OLD_FILE_DEFAULTS, **values}
        try:
            errors = given.get("errors")
            objective = given["objective"]
            return cls(
                n_min=given.get("n_min"),
                n_max=given.get("n_max"),
                errors=ErrorPreset.from_dict(errors) if isinstance(errors, Mapping) else errors,
                snapshots=given.get("snapshots", "worst"),
                threshold_m=given.get("threshold_m"),
                haps_availability=str(given["haps_availability"]),
                objective=ObjectiveSpec.from_dict(objective or {}),
                haps_clock=str(given["haps_clock"]),
            )
        except (KeyError, TypeError, ValueError, ErrorModelError, InvalidInputError) as err:
            raise InvalidInputError(f"the problem settings are unusable ({err})") from None

    def differences(self, other: ProblemSettings, names: Sequence[str] | None = None) -> list[str]:
        """The fields (of ``names``, default all) whose values differ from ``other``'s; error
        presets compare by their models."""
        names = [f.name for f in dataclasses.fields(self)] if names is None else list(names)
        plain, theirs = self.to_dict(), other.to_dict()
        if isinstance(self.errors, str) and isinstance(other.errors, ErrorPreset):
            plain["errors"] = preset(self.errors).to_dict()
        if isinstance(other.errors, str) and isinstance(self.errors, ErrorPreset):
            theirs["errors"] = preset(other.errors).to_dict()
        return [name for name in names if plain[name] != theirs[name]]


def _check_bounds(n_min: int, n_max: int) -> None:
    """Refuse count bounds outside ``1 <= n_min <= n_max``."""
    if not 1 <= n_min <= n_max:
        raise InvalidInputError(
            f"the HAPS count bounds must satisfy 1 <= n_min <= n_max, got n_min={n_min}, "
            f"n_max={n_max}; give n_min <= n_max"
        )


def _count(name: str, value: Any) -> int | None:
    """A HAPS count bound: None or a whole number >= 1."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInputError(f"{name} must be a whole number of HAPS, got {value!r}")
    if value < 1:
        raise InvalidInputError(
            f"the HAPS count bounds must satisfy 1 <= n_min <= n_max, got {name}={value}"
        )
    return int(value)


def _snapshots(value: Any) -> str | tuple[int, ...]:
    """``"worst"``, ``"all"`` or a non-empty tuple of epoch indices >= 0."""
    if isinstance(value, str):
        if value not in SNAPSHOT_RULES:
            raise InvalidInputError(
                f"snapshots must be 'worst', 'all' or a list of epoch indices, got {value!r}"
            )
        return value
    try:
        indices = np.asarray(value)
    except (TypeError, ValueError):
        indices = np.zeros(0)
    if (
        indices.ndim != 1
        or indices.size == 0
        or not np.issubdtype(indices.dtype, np.integer)
        or indices.min() < 0
    ):
        raise InvalidInputError(
            f"snapshots must be 'worst', 'all' or a list of epoch indices >= 0, got {value!r}"
        )
    return tuple(int(i) for i in indices)


def _threshold(value: Any) -> float:
    """The PEB threshold tau as a positive, finite number of metres."""
    try:
        tau = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"threshold_m must be a positive number of metres, got {value!r}"
        ) from None
    if not (np.isfinite(tau) and tau > 0):
        raise InvalidInputError(f"threshold_m must be a positive number of metres, got {value}")
    return tau
