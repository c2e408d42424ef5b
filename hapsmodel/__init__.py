"""hapsmodel: plan High-Altitude Platform Stations that augment GNSS positioning in cities.

The stable public surface is re-exported here; modules hold one responsibility each:

* :mod:`hapsmodel.geodesy` - WGS-84 transforms, azimuth/elevation, curvature-aware ray points
* :mod:`hapsmodel.orbits` - epochs, GPS positions from TLEs and the nominal 24-slot constellation
* :mod:`hapsmodel.ranging` - LOS/NLOS pseudorange error models, Fisher information, presets
* :mod:`hapsmodel.peb` - position error bound and GDOP kernels (reference and fast)
* :class:`Scenario` (data) -> :class:`PlacementProblem` (variables, named constraints,
  objectives) -> :func:`solve` by solver name (:mod:`hapsmodel.solvers`) -> :class:`Result`
  (values only; :meth:`Result.save` / :meth:`Result.load`, :func:`read_results`)
"""

from pathlib import Path

from hapsmodel._layout import map_source_solvers

map_source_solvers(Path(__file__).resolve().parent)

from hapsmodel import constraints, geodesy, orbits, peb, ranging  # noqa: E402
from hapsmodel._version import __version__  # noqa: E402
from hapsmodel.day import DayComparison, DayStatistics, day_comparison, day_statistics  # noqa: E402
from hapsmodel.exceptions import (  # noqa: E402
    DataFileError,
    ErrorModelError,
    GeometryError,
    HapsmodelError,
    InvalidInputError,
)
from hapsmodel.grid import CandidateGrid  # noqa: E402
from hapsmodel.objective_data import ObjectiveData  # noqa: E402
from hapsmodel.population import Elite, Evaluation, Population  # noqa: E402
from hapsmodel.problem import PlacementProblem  # noqa: E402
from hapsmodel.problem_settings import ProblemSettings  # noqa: E402
from hapsmodel.result import Configuration, Result, ResultFile, read_results  # noqa: E402
from hapsmodel.robust_objective import Drift, ObjectiveSpec  # noqa: E402
from hapsmodel.scenario import Scenario, Settings  # noqa: E402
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
