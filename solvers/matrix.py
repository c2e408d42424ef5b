"""The cells of a solver-comparison matrix: solver x scenario x error preset x threshold x seed.

:func:`plan_matrix` turns the axes of a comparison into :class:`Cell` values (what a cell is,
for file names and tables) and the :class:`~hapsmodel.solvers.batch.RunJob` that computes each
one, checking everything before any run: solver names (registered and installed), presets,
options, seeds and thresholds.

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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.problem import PlacementProblem
from hapsmodel.ranging import preset
from hapsmodel.scenario import Scenario
from hapsmodel.solvers.batch import RunJob
from hapsmodel.solvers.registry import available_solvers, make_options, solver_info
from hapsmodel.solvers.run import solver_options
from hapsmodel.validation import real_number, whole_number

__all__ = ["DTH_OPTIONS", "Cell", "plan_matrix", "takes_dth"]

DTH_OPTIONS: tuple[str, ...] = ("d_dec_th", "d_obj_th")
"""Solver options the ``dth`` axis sets (every one of them a solver has)."""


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
    """

    scenario: str
    errors: str
    solver: str
    dth: float | None
    seed: int

    @property
    def stem(self) -> str:
        """The cell's file name without the suffix (``demo__baseline__nsga3__dth0.3__seed1``)."""
        dth = [] if self.dth is None else [f"dth{float(self.dth)!r}"]  # repr: distinct values
        return "__".join([self.scenario, self.errors, self.solver, *dth, f"seed{self.seed}"])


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
    errors: Sequence[str] = (),
    dths: Sequence[float] = (),
    options: Mapping[str, Any] | None = None,
    n_haps: tuple[int | None, int | None] | None = None,
    threshold_m: float | None = None,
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
    errors : sequence of str
        Error presets; empty: each scenario's own.
    dths : sequence of float
        Crossover-assignment thresholds in [0, 1]; empty: each solver's default.
    options : mapping, optional
        Options for every solver that takes them (``generations``, ``pop_size``,
        ``az_step_deg``, ...); not ``seed``.
    n_haps, threshold_m : optional
        HAPS count bounds and PEB threshold of every problem (None: the scenario's).

    Returns
    -------
    list of (Cell, RunJob)
        Ordered by scenario, preset, solver, threshold, seed.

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
    presets = [preset(name) for name in errors]
    _distinct("error preset", [p.name for p in presets])
    thresholds = _thresholds(dths, names)
    axes = {solver: _solver_options(solver, common, thresholds) for solver in names}
    plan: list[tuple[Cell, RunJob]] = []
    for index, (scenario_name, scenario) in enumerate(scenarios.items()):
        for chosen in presets or [None]:
            errors_name = None if chosen is None else chosen.name
            settings = {"n_haps": n_haps, "errors": errors_name, "threshold_m": threshold_m}
            PlacementProblem(scenario, n_haps, errors_name, threshold_m=threshold_m)  # checked
            label = scenario.errors.name if chosen is None else chosen.name
            for name in labels:
                solver, start = warm[name]
                warm_own = _taken("sdp", common) if start else {}
                runs = count if solver_info(solver).seed_matters else 1  # deterministic: once
                for dth, own in axes[solver]:
                    for seed in range(runs):
                        job = RunJob(solver, {**own, "seed": seed}, **settings, scenario=index,
                                     warm_start=start, warm_options=warm_own)  # fmt: skip
                        plan.append((Cell(scenario_name, label, name, dth, seed), job))
    return plan


def _taken(solver: str, common: Mapping[str, Any]) -> dict[str, Any]:
    """The common options ``solver`` takes."""
    return {k: v for k, v in common.items() if k in solver_info(solver).option_names}


def _warm_started(label: str) -> tuple[str, str | None]:
    """``(solver, warm start)`` of a matrix solver label: ``NAME`` or ``NAME+sdp`` (the SDP
    relaxation's configurations seed NAME's first population)."""
    solver, _, start = label.partition("+")
    if not start:
        return solver, None
    if start != "sdp":
        raise InvalidInputError(
            f"solver {label!r}: the only warm start is sdp (e.g. asdnsga2+sdp), got {start!r}"
        )
    if not solver_info(solver).accepts_warm_start:
        raise InvalidInputError(f"solver {solver!r} takes no warm start; drop +sdp from {label!r}")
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
