"""The problem-setting flags of ``solve``, ``evaluate`` and ``compare``, as ProblemSettings fields.

Every command that builds a :class:`~hapsmodel.model.problem.PlacementProblem` takes the same
flags (``--n-min``, ``--n-max``, ``--errors``, ``--threshold-m``, ``--haps-availability``,
``--haps-clock``, ``--snapshots``, ``--objective``), declared once here
(:func:`setting_options`; repeatable in a comparison); :func:`settings_given` turns the ones
given into :class:`~hapsmodel.model.problem_settings.ProblemSettings` fields, so a command never
spells the settings out one by one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from hapsmodel.choices import HAPS_AVAILABILITY, HAPS_CLOCKS, SNAPSHOT_RULES

if TYPE_CHECKING:
    from hapsmodel.model.problem_settings import ProblemSettings

__all__ = [
    "SETTING_FLAGS",
    "flag_of",
    "setting_options",
    "setting_value",
    "settings_conflicts",
    "settings_given",
]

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

_FLAGS: dict[str, dict[str, Any]] = {
    "n_min": {"type": int, "help": "Fewest HAPS (default the scenario's, at least 1)."},
    "n_max": {"type": int, "help": "Most HAPS (default the scenario's)."},
    "errors": {"metavar": "PRESET", "help": "Error-model preset (default the scenario's)."},
    "threshold_m": {
        "type": float,
        "help": "PEB threshold tau of the elite rule (default the scenario's).",
    },
    "haps_availability": {
        "type": click.Choice(HAPS_AVAILABILITY),
        "help": "A HAPS counts at every ROI receiver once it meets the mask at the center "
        "(center, the method's default) or only above the mask at each receiver (receiver).",
    },
    "haps_clock": {
        "type": click.Choice(HAPS_CLOCKS),
        "help": "The HAPS' time scale: GPS's (gps, the default, as the method) or a clock of "
        "their own (own).",
    },
    "snapshots": {
        "type": click.Choice(SNAPSHOT_RULES),
        "help": "Epochs the objective runs over: the scenario's worst snapshots (worst, the "
        "method's, default) or every epoch of the day (all).",
    },
    "objective": {
        "metavar": "WORDS",
        "help": "What to minimize instead of the method's average 3D PEB: comma-separated "
        "words peb|hpeb|vpeb, mean|pNN (over the snapshots), n-1-worst|n-1-mean, "
        "drift=RADIUS_M[:VERTICAL_M[:expected|worst]], e.g. hpeb,p95 (docs/beyond.md).",
    },
}


def setting_options(
    names: tuple[str, ...] = SETTING_FLAGS, sweep: bool = False
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """The click options of these settings, in :data:`SETTING_FLAGS` order; ``sweep``: each
    may be repeated (a comparison runs the product of the values)."""

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        for name in reversed([n for n in SETTING_FLAGS if n in names]):
            spec = dict(_FLAGS[name])
            if sweep:
                spec["help"] += " Repeat to sweep."
            fn = click.option(flag_of(name), name, multiple=sweep, **spec)(fn)
        return fn

    return decorate


def flag_of(name: str) -> str:
    """The command-line flag of a setting (``n_min`` -> ``--n-min``)."""
    return "--" + name.replace("_", "-")


def setting_value(name: str, value: Any) -> Any:
    """A flag's value as the ProblemSettings field takes it (``--objective`` words parsed)."""
    if name != "objective":
        return value
    from hapsmodel.model.objective.robust import ObjectiveSpec  # the numerical stack: lazily

    return ObjectiveSpec.parse(value)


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
    from hapsmodel.model.problem_settings import ProblemSettings  # lazily, as above

    return [
        name
        for name, value in given.items()
        if ProblemSettings(**{name: value}).differences(recorded, [name])
    ]
