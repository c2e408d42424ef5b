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

from pathlib import Path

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
from hapsmodel.gnss import geodesy, orbits, peb, ranging  # noqa: E402
from hapsmodel.model.constraints import constraint_set as constraints  # noqa: E402
from hapsmodel.model.day import DayComparison, DayStatistics, day_comparison, day_statistics  # noqa: E402
from hapsmodel.model.grid import CandidateGrid  # noqa: E402
from hapsmodel.model.objective.data import ObjectiveData  # noqa: E402
from hapsmodel.model.objective.robust import Drift, ObjectiveSpec  # noqa: E402
from hapsmodel.model.population import Elite, Evaluation, Population  # noqa: E402
from hapsmodel.model.problem import PlacementProblem  # noqa: E402
from hapsmodel.model.problem_settings import ProblemSettings  # noqa: E402
from hapsmodel.results.result import Configuration, Result, ResultFile, read_results  # noqa: E402
from hapsmodel.scenario.scenario import Scenario, Settings  # noqa: E402
from hapsmodel.solvers import available_solvers, run, solve  # noqa: E402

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
