"""Figures of scenarios, configurations, runs and comparisons (matplotlib, Agg only).

Every figure is a function returning a :class:`matplotlib.figure.Figure` built without
``pyplot`` (no display, no global state), so it can be shown in a notebook, saved with
``fig.savefig`` or turned into PNG bytes by :func:`png_bytes`. Inputs are hapsmodel's own
objects (:class:`~hapsmodel.scenario.scenario.Scenario`,
:class:`~hapsmodel.model.problem.PlacementProblem`, histories of
:class:`~hapsmodel.results.result.Result`, entries of
:func:`~hapsmodel.results.comparison.comparison_summary`) or plain arrays. ``hapsmodel report``
(:mod:`hapsmodel.reporting`) makes them all at once.
"""

from hapsmodel.figures.common import png_bytes
from hapsmodel.figures.fronts import pareto_fronts, reduction_bars
from hapsmodel.figures.history import convergence, elite_history, runtime_history
from hapsmodel.figures.maps import city_map, peb_maps, receiver_peb_m
from hapsmodel.figures.sky import configuration_skyplots, satellite_tracks, skyline_skyplots
from hapsmodel.figures.statistics import day_curves, peb_cdf

__all__ = [
    "city_map",
    "configuration_skyplots",
    "convergence",
    "day_curves",
    "elite_history",
    "pareto_fronts",
    "peb_cdf",
    "peb_maps",
    "png_bytes",
    "receiver_peb_m",
    "reduction_bars",
    "runtime_history",
    "satellite_tracks",
    "skyline_skyplots",
]
