"""The cells of a solver-comparison matrix: scenario x problem settings x solver x threshold x seed.

:func:`plan_matrix` turns the axes of a comparison into :class:`Cell` values (what a cell is,
for file names and tables) and the :class:`~hapsmodel.solvers.batch.RunJob` that computes each
one, checking everything before any run: solver names (registered and installed), problem
settings, options, seeds and thresholds.

Every :class:`~hapsmodel.model.problem_settings.ProblemSettings` field can be an axis
(:data:`SETTING_AXES`: the error preset, the objective, the HAPS clock, the availability rule,
the snapshots, tau and the count bounds): the matrix runs the product of the values given for
each, and a cell names the value of every axis given two or more values (its file name and
its table columns; a setting given one value applies to every cell, as the count bounds and
tau always did, and the cells keep the names they had).

Options given for the whole matrix go to every solver that takes them (as
:func:`~hapsmodel.solvers.run.solver_options` passes common options); a key no solver of the
matrix takes is refused.

The threshold axis ``dth`` is the crossover-assignment threshold of the method's Table II,
``d_th``: a first-front parent recombines by SBX only when its normalized crowding exceeds it
(:data:`DTH_OPTIONS`: ASDNSGA-II's ``d_dec_th`` and ``d_obj_th``, both set to ``dth`` as
Table II has them equal, and NSGA-III's ``d_dec_th``). Crowding is normalized to ``[0, 1]``
per front, so ``dth`` is a fraction of the front's crowding range. A solver without these
options has no threshold axis: it gets one cell per scenario, preset and seed, whose ``dth``
is None.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers.batch import RunJob
from hapsmodel.solvers.registry import available_solvers, make_options, solver_info
from hapsmodel.solvers.run import solver_options
from hapsmodel.solvers.warm_start import WARM_STARTS, check_warm_start
from hapsmodel.validation import real_number, whole_number

__all__ = ["DTH_OPTIONS", "SETTING_AXES", "Cell", "plan_matrix", "takes_dth"]

DTH_OPTIONS: tuple[str, ...] = ("d_dec_th", "d_obj_th")
"""Solver options the ``dth`` axis sets (every one of them a solver has)."""

SETTING_AXES: dict[str, str] = {
    "errors": "errors",
    "objective": "objective",
    "haps_clock": "clock",
    "haps_availability": "availability",
    "snapshots": "snapshots",
    "threshold_m": "tau",
    "n_min": "nmin",
    "n_max": "nmax",
}
"""The problem settings a comparison can sweep, in cell-name order, with their short names in
cell file names (the error preset is always named: ``demo__baseline__...``)."""


@dataclass(frozen=True)
class Cell:
    """One cell of a comparison matrix.

    Attributes
    ----------
    scenario : str
        The scenario's name in the comparison (its file name without the suffix).
    errors : str
        The error preset's name (the scenario's own when none was asked for).
    solver : str
    dth : float or None
        The crossover-assignment threshold; None for a solver without one.
    seed : int
    settings : tuple of (str, str)
        The swept settings other than the preset (:data:`SETTING_AXES` names given two or more
        values) and their values as text (:meth:`ProblemSettings.label`), in axis order;
        empty when none is swept.
    """

    scenario: str
    errors: str
    solver: str
    dth: float | None
    seed: int
    settings: tuple[tuple[str, str], ...] = ()

    @property
    def stem(self) -> str:
        """The cell's file name without the suffix (``demo__baseline__nsga3__dth0.3__seed1``;
        a swept setting adds e.g. ``objective-vpeb`` or ``clock-own`` after the preset)."""
        dth = [] if self.dth is None else [f"dth{float(self.dth)!r}"]  # repr: distinct values
        swept = [f"{SETTING_AXES[name]}-{_file_safe(label)}" for name, label in self.settings]
        parts = [self.scenario, self.errors, *swept, self.solver, *dth, f"seed{self.seed}"]
        return "__".join(parts)


def _file_safe(label: str) -> str:
    """A setting's text as part of a file name (``hpeb,p95`` -> ``hpeb+p95``)."""
    return label.replace(",", "+").replace("=", "").replace(":", "_").replace(" ", "")


def takes_dth(solver: str) -> bool:
    """Whether a registered solver has a crossover-assignment threshold (:data:`DTH_OPTIONS`)."""
    return any(name in solver_info(solver).option_names for name in DTH_OPTIONS)


def _distinct(kind: str, values: Sequence[Any]) -> list[Any]:
    """``values`` as a list, refusing one given twice."""
    values = list(values)
    twice = sorted({str(v) for v in values if values.count(v) > 1})
    if twice:
        raise InvalidInputError(f"{kind} given twice: {', '.join(twice)}; give each once")
    return values


def _thresholds(dths: Sequence[float], solvers: Sequence[str]) -> list[float | None]:
    """The threshold axis: the given values in [0, 1], or [None] when none is given."""
    if not dths:
        return [None]
    values = _distinct("dth", [real_number("dth", d) for d in dths])
    bad = [d for d in values if not 0.0 <= d <= 1.0]
    if bad:
        raise InvalidInputError(
            f"dth must lie in [0, 1] (a fraction of the normalized crowding), got {bad[0]:g}"
        )
    if not any(takes_dth(name) for name in solvers):
        having = ", ".join(info.name for info in available_solvers() if takes_dth(info.name))
        raise InvalidInputError(
            f"dth sets {' and '.join(DTH_OPTIONS)}, which none of {', '.join(solvers)} takes; "
            f"drop dth or add a solver that has them ({having})"
        )
    return values


def plan_matrix(
    scenarios: Mapping[str, Scenario],
    solvers: Sequence[str],
    seeds: int,
    settings: Mapping[str, Sequence[Any]] | None = None,
    dths: Sequence[float] = (),
    options: Mapping[str, Any] | None = None,
) -> list[tuple[Cell, RunJob]]:
    """Every cell of the matrix and the job that computes it (see the module notes).

    Parameters
    ----------
    scenarios : mapping of str -> Scenario
        The scenarios by name (the name appears in cell names); jobs index them in this order.
    solvers : sequence of str
        Registered, installed solver names; ``NAME+sdp`` for NAME warm-started by the SDP
        relaxation (its cells are apart from NAME's; :func:`~hapsmodel.solvers.batch.run_batch`
        solves the SDP once for all cells of a scenario, preset and seed).
    seeds : int
        Seeds ``0 .. seeds - 1`` for every solver whose result depends on the seed; seed 0
        only for a deterministic one (``seed_matters`` False, e.g. greedy).
    settings : mapping of str -> sequence, optional
        The values of each swept problem setting (:data:`SETTING_AXES`; values as
        :class:`~hapsmodel.model.problem_settings.ProblemSettings` takes them: preset names,
        ObjectiveSpec, ...); a setting not given takes the scenario's or the method's value.
    dths : sequence of float
        Crossover-assignment thresholds in [0, 1]; empty: each solver's default.
    options : mapping, optional
        Options for every solver that takes them (``generations``, ``pop_size``,
        ``az_step_deg``, ...); not ``seed``.

    Returns
    -------
    list of (Cell, RunJob)
        Ordered by scenario, the settings' product (in axis order), solver, threshold, seed.

    Raises
    ------
    InvalidInputError
        For no scenario or solver, an unknown or uninstalled solver, an unknown preset, an
        option no solver takes or out of range, a bad seed count or threshold, or a name
        given twice.
    """
    if not scenarios:
        raise InvalidInputError("give at least one scenario")
    labels = _distinct("solver", solvers)
    warm = {label: _warm_started(label) for label in labels}
    names = list(dict.fromkeys(base for base, _ in warm.values()))
    common = dict(options or {})
    if "seed" in common:
        raise InvalidInputError("a comparison sets the seed of every cell; give seeds instead")
    starts = sorted({start for _, start in warm.values() if start})
    solver_options([*names, *starts], common)  # registered, installed, every option known
    count = whole_number("seeds", seeds, 1)
    combinations = _setting_combinations(settings or {})
    thresholds = _thresholds(dths, names)
    axes = {solver: _solver_options(solver, common, thresholds) for solver in names}
    plan: list[tuple[Cell, RunJob]] = []
    for index, (scenario_name, scenario) in enumerate(scenarios.items()):
        for chosen, swept in combinations:
            PlacementProblem(scenario, chosen)  # checked against the scenario
            errors_label = chosen.errors_name or scenario.errors.name
            for name in labels:
                solver, start = warm[name]
                warm_own = _taken("sdp", common) if start else {}
                runs = count if solver_info(solver).seed_matters else 1  # deterministic: once
                for dth, own in axes[solver]:
                    for seed in range(runs):
                        job = RunJob(solver, {**own, "seed": seed}, chosen, scenario=index,
                                     warm_start=start, warm_options=warm_own)  # fmt: skip
                        cell = Cell(scenario_name, errors_label, name, dth, seed, swept)
                        plan.append((cell, job))
    return plan


def _setting_combinations(
    settings: Mapping[str, Sequence[Any]],
) -> list[tuple[ProblemSettings, tuple[tuple[str, str], ...]]]:
    """Every combination of the settings' values (axis order, each axis's values in the order
    given), as ProblemSettings and the labels of the swept axes (two or more values) other
    than the preset."""
    unknown = sorted(set(settings) - set(SETTING_AXES))
    if unknown:
        raise InvalidInputError(
            f"a comparison cannot sweep {', '.join(unknown)}; the settings it sweeps are "
            f"{', '.join(SETTING_AXES)}"
        )
    names = [name for name in SETTING_AXES if settings.get(name)]
    values = {}
    for name in names:
        checked = [ProblemSettings(**{name: value}) for value in settings[name]]
        _distinct(name, [c.label(name) for c in checked])
        values[name] = [getattr(c, name) for c in checked]
    out = []
    for chosen in itertools.product(*(values[name] for name in names)):
        given = ProblemSettings(**dict(zip(names, chosen, strict=True)))
        swept = tuple(
            (name, given.label(name))
            for name in names
            if name != "errors" and len(values[name]) > 1
        )
        out.append((given, swept))
    return out


def _taken(solver: str, common: Mapping[str, Any]) -> dict[str, Any]:
    """The common options ``solver`` takes."""
    return {k: v for k, v in common.items() if k in solver_info(solver).option_names}


def _warm_started(label: str) -> tuple[str, str | None]:
    """``(solver, warm start)`` of a matrix solver label: ``NAME`` or ``NAME+sdp`` (the SDP
    relaxation's configurations seed NAME's first population)."""
    solver, _, start = label.partition("+")
    if not start:
        return solver, None
    if start not in WARM_STARTS:
        raise InvalidInputError(
            f"solver {label!r}: the only warm start is sdp (e.g. asdnsga2+sdp), got {start!r}"
        )
    check_warm_start([solver], start)
    return solver, start


def _solver_options(
    solver: str, common: Mapping[str, Any], thresholds: list[float | None]
) -> list[tuple[float | None, dict[str, Any]]]:
    """Each threshold of a solver's axis (only None for a solver without one) with the
    solver's options: the common ones it takes, and the threshold as its DTH_OPTIONS."""
    info = solver_info(solver)
    own = _taken(solver, common)
    out = []
    for dth in thresholds if takes_dth(solver) else [None]:
        given = {k: dth for k in DTH_OPTIONS if k in info.option_names and dth is not None}
        make_options(solver, **own, **given)  # in range, before any run
        out.append((dth, {**own, **given}))
    return out
