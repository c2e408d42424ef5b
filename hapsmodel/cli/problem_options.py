"""The problem-setting flags of ``solve``, ``evaluate`` and ``compare``, as ProblemSettings fields.

Every command that builds a :class:`~hapsmodel.model.problem.PlacementProblem` takes the same flags
(``--n-min``, ``--n-max``, ``--errors``, ``--threshold-m``, ``--haps-availability``,
``--haps-clock``, ``--snapshots``, ``--objective``); :func:`settings_given` turns the ones
given into :class:`~hapsmodel.model.problem_settings.ProblemSettings` fields, so a command never
spells the settings out one by one.
"""

from __future__ import annotations

from typing import Any

from hapsmodel.model.objective.robust import ObjectiveSpec
from hapsmodel.model.problem_settings import ProblemSettings

__all__ = ["SETTING_FLAGS", "flag_of", "setting_value", "settings_conflicts", "settings_given"]

SETTING_FLAGS: tuple[str, ...] = (
    "n_min",
    "n_max",
    "errors",
    "threshold_m",
    "haps_availability",
    "haps_clock",
    "snapshots",
    "objective",
)
"""The ProblemSettings fields with a command-line flag of the same name (``--n-min``, ...)."""


def flag_of(name: str) -> str:
    """The command-line flag of a setting (``n_min`` -> ``--n-min``)."""
    return "--" + name.replace("_", "-")


def setting_value(name: str, value: Any) -> Any:
    """A flag's value as the ProblemSettings field takes it (``--objective`` words parsed)."""
    return ObjectiveSpec.parse(value) if name == "objective" else value


def settings_given(given: dict[str, Any]) -> dict[str, Any]:
    """The ProblemSettings fields of the setting flags that were given (None: not given)."""
    return {
        name: setting_value(name, given[name])
        for name in SETTING_FLAGS
        if given.get(name) is not None
    }


def settings_conflicts(recorded: ProblemSettings, given: dict[str, Any]) -> list[str]:
    """The settings among ``given`` (ProblemSettings fields) whose values differ from the
    ``recorded`` ones."""
    return [
        name
        for name, value in given.items()
        if ProblemSettings(**{name: value}).differences(recorded, [name])
    ]
