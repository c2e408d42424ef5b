"""hapsmodel: plan High-Altitude Platform Stations that augment GNSS positioning in cities.

The stable public surface is re-exported here; the folders show the layers
(docs/architecture.md), bottom up:

* :mod:`hapsmodel.gnss` - WGS-84 geodesy, orbits, pseudorange error models, the PEB kernels
  (``hm.geodesy``, ``hm.orbits``, ``hm.ranging``, ``hm.peb``)
* :mod:`hapsmodel.scenario` - the :class:`Scenario` built once and stored in scenario.h5
* :mod:`hapsmodel.model` - :class:`PlacementProblem` (variables, named constraints,
  objectives; ``hm.constraints`` holds the shipped constraint factories) and its
  :class:`ProblemSettings`
* :mod:`hapsmodel.solvers` - :func:`solve` / :func:`run` by solver name
* :mod:`hapsmodel.results` - :class:`Result` (values only; :meth:`Result.save` /
  :meth:`Result.load`, :func:`read_results`)
"""

import importlib
from pathlib import Path
from typing import Any

from hapsmodel._layout import map_source_solvers

map_source_solvers(Path(__file__).resolve().parent)

from hapsmodel._version import __version__  # noqa: E402
from hapsmodel.exceptions import (  # noqa: E402
    DataFileError,
    ErrorModelError,
    GeometryError,
    HapsmodelError,
    InvalidInputError,
)

_PUBLIC: dict[str, tuple[str, str | None]] = {
    "CandidateGrid": ("hapsmodel.model.grid", "CandidateGrid"),
    "Configuration": ("hapsmodel.results.result", "Configuration"),
    "DayComparison": ("hapsmodel.model.day", "DayComparison"),
    "DayStatistics": ("hapsmodel.model.day", "DayStatistics"),
    "Drift": ("hapsmodel.model.objective.robust", "Drift"),
    "Elite": ("hapsmodel.model.population", "Elite"),
    "Evaluation": ("hapsmodel.model.population", "Evaluation"),
    "ObjectiveData": ("hapsmodel.model.objective.data", "ObjectiveData"),
    "ObjectiveSpec": ("hapsmodel.model.objective.robust", "ObjectiveSpec"),
    "PlacementProblem": ("hapsmodel.model.problem", "PlacementProblem"),
    "Population": ("hapsmodel.model.population", "Population"),
    "ProblemSettings": ("hapsmodel.model.problem_settings", "ProblemSettings"),
    "Result": ("hapsmodel.results.result", "Result"),
    "ResultFile": ("hapsmodel.results.result", "ResultFile"),
    "Scenario": ("hapsmodel.scenario.scenario", "Scenario"),
    "Settings": ("hapsmodel.scenario.scenario", "Settings"),
    "available_solvers": ("hapsmodel.solvers", "available_solvers"),
    "constraints": ("hapsmodel.model.constraints.constraint_set", None),
    "day_comparison": ("hapsmodel.model.day", "day_comparison"),
    "day_statistics": ("hapsmodel.model.day", "day_statistics"),
    "geodesy": ("hapsmodel.gnss.geodesy", None),
    "orbits": ("hapsmodel.gnss.orbits", None),
    "peb": ("hapsmodel.gnss.peb", None),
    "ranging": ("hapsmodel.gnss.ranging", None),
    "read_results": ("hapsmodel.results.result", "read_results"),
    "run": ("hapsmodel.solvers", "run"),
    "solve": ("hapsmodel.solvers", "solve"),
}
"""The public names, each imported from its module on first use: ``import hapsmodel`` (and
so every command that needs no kernel) stays light; ``hm.X`` and ``from hapsmodel import X``
work as for names defined here."""


def __getattr__(name: str) -> Any:
    if name not in _PUBLIC:
        raise AttributeError(f"module 'hapsmodel' has no attribute {name!r}")
    module_name, attribute = _PUBLIC[name]
    module = importlib.import_module(module_name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_PUBLIC})


__all__ = [
    "CandidateGrid",
    "Configuration",
    "DataFileError",
    "DayComparison",
    "DayStatistics",
    "Drift",
    "Elite",
    "ErrorModelError",
    "Evaluation",
    "GeometryError",
    "HapsmodelError",
    "InvalidInputError",
    "ObjectiveData",
    "ObjectiveSpec",
    "PlacementProblem",
    "Population",
    "ProblemSettings",
    "Result",
    "ResultFile",
    "Scenario",
    "Settings",
    "__version__",
    "available_solvers",
    "constraints",
    "day_comparison",
    "day_statistics",
    "geodesy",
    "orbits",
    "peb",
    "ranging",
    "read_results",
    "run",
    "solve",
]
