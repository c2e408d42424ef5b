"""hapsmodel: plan High-Altitude Platform Stations that augment GNSS positioning in cities.

The stable public surface is re-exported here; modules hold one responsibility each:

* :mod:`hapsmodel.gnss.geodesy` - WGS-84 transforms, azimuth/elevation, curvature-aware ray points
* :mod:`hapsmodel.gnss.orbits` - epochs, GPS positions from TLEs and the nominal 24-slot
  constellation
* :mod:`hapsmodel.gnss.ranging` - LOS/NLOS pseudorange error models, Fisher information, presets
* :mod:`hapsmodel.gnss.peb` - position error bound and GDOP kernels (reference and fast)
* :class:`Scenario` (data) -> :class:`PlacementProblem` (variables, named constraints,
  objectives) -> :func:`solve` by solver name (:mod:`hapsmodel.solvers`) -> :class:`Result`
  (values only; :meth:`Result.save` / :meth:`Result.load`, :func:`read_results`)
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
