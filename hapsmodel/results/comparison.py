"""The figures of a solver-comparison matrix: per solver and HAPS count, median and spread over
seeds.

Each cell of a comparison (a scenario, an error preset, a solver, a crossover threshold and a
seed) is one solver run, given here as a :class:`CellOutcome` (its Result, or the error that
stopped it). :func:`comparison_summary` groups the cells by scenario and preset, then by
solver and threshold, and reports, as plain JSON-able values:

* per HAPS count, the best configuration of each seed's Pareto set (the lowest feasible
  average PEB at that count, on the problem's snapshots - the worst ones by default) and its
  day statistics over all epochs (:mod:`hapsmodel.model.day`: mean, STD, RMS, CV, and the reductions
  of mean, STD and RMS in percent against the satellites alone);
* per solver, the hypervolume of each seed's (HAPS count, average PEB) front, its evaluations
  and its wall time;
* every figure as its median over the seeds and its spread, the smallest and largest value
  (``min``/``max``; with a handful of seeds an interquartile range says little), with the
  number of seeds behind it (a seed whose front has no feasible member at a count does not
  count there).

Hypervolume: both objectives are minimized; the reference point is (n_max + 1 HAPS, the
satellite-only average PEB on the problem's snapshots), so every configuration that improves
on the satellites alone contributes, and the value is divided by the area of
[n_min, n_max + 1] x [0, reference PEB]: the fraction of that box the front dominates (0..1).
If the satellite-only average PEB is infinite (a receiver-snapshot with fewer than four
satellites above the elevation mask), the reference PEB is 1.1 times the largest finite best
PEB of any front of that scenario and preset (the fronts' nadir, as the usual benchmarks take
it), and the summary says so. It is computed by pymoo's ``HV`` (imported when needed).
"""

from __future__ import annotations

import importlib.util
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.model.day import DayComparison, DayStatistics, day_statistics
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.result import Result, ResultFile, read_results

__all__ = [
    "COUNT_METRICS",
    "SOLVER_METRICS",
    "CellOutcome",
    "check_hypervolume_available",
    "comparison_summary",
    "finished_cell",
    "hypervolume",
    "spread",
]

COUNT_METRICS: tuple[str, ...] = (
    "avg_peb_m",
    "objective_m",
    "day_mean_m",
    "day_std_m",
    "day_rms_m",
    "day_cv",
    "day_mean_reduction_pct",
    "day_std_reduction_pct",
    "day_rms_reduction_pct",
    "day_cv_reduction_pct",
)
"""Figures per solver and HAPS count, of each seed's best configuration at that count (best by
the problem's objective, ``objective_m``; ``avg_peb_m`` is the method's average 3D PEB of the
same configuration, equal to it under the method's objective)."""

SOLVER_METRICS: tuple[str, ...] = ("hypervolume", "n_evaluations", "wall_time_s")
"""Figures per solver."""

PYMOO_INSTALL = 'pip install "hapsmodel[baselines]"'
NADIR_FACTOR = 1.1
"""The hypervolume's reference PEB over the fronts' nadir when the satellites alone have none."""


@dataclass(frozen=True)
class CellOutcome:
    """One cell of a comparison and how it ended.

    Attributes
    ----------
    scenario, errors, solver : str
        The scenario's name, the error preset's name and the solver.
    dth : float or None
        The crossover-assignment threshold (None: the solver has none).
    seed : int
    problem : PlacementProblem
        The problem the cell solved (cells of one scenario and preset share it).
    result : Result or None
        None when the cell failed.
    error : str
        Why it failed ("" when it did not).
    settings : tuple of (str, str)
        The swept settings other than the preset and their values as text
        (:attr:`hapsmodel.solvers.matrix.Cell.settings`); cells of one scenario, preset and
        settings share a problem and a section of the summary.
    """

    scenario: str
    errors: str
    solver: str
    dth: float | None
    seed: int
    problem: PlacementProblem
    result: Result | None = None
    error: str = ""
    settings: tuple[tuple[str, str], ...] = ()


def check_hypervolume_available() -> None:
    """Refuse a comparison without pymoo, which computes the hypervolume.

    Raises
    ------
    InvalidInputError
        Saying how to install it.
    """
    if importlib.util.find_spec("pymoo") is None:
        raise InvalidInputError(
            f"a comparison reports hypervolumes, computed by pymoo, which is not installed; "
            f"install it with `{PYMOO_INSTALL}`"
        )


def hypervolume(points: NDArray[np.float64], reference: tuple[float, float], n_min: int) -> float:
    """Normalized hypervolume of (HAPS count, average PEB) points (see the module notes).

    Parameters
    ----------
    points : ndarray (K, 2)
        (count, average PEB in metres); non-finite PEBs are left out.
    reference : (float, float)
        The reference point (count, PEB in metres).
    n_min : int
        The fewest HAPS: the box normalizing the value starts there.
    """
    from pymoo.indicators.hv import HV

    points = np.asarray(points, float).reshape(-1, 2)
    points = points[np.isfinite(points).all(axis=1)]
    ref = np.asarray(reference, float)
    if not np.isfinite(ref).all():
        return float("nan")
    if points.size == 0:
        return 0.0
    return float(HV(ref_point=ref)(points)) / float((ref[0] - n_min) * ref[1])


def spread(values: list[float]) -> dict[str, float | int] | None:
    """Median, smallest and largest value and their number; None for no values."""
    if not values:
        return None
    array = np.asarray(values, float)
    return {
        "median": float(np.median(array)),
        "min": float(array.min()),
        "max": float(array.max()),
        "seeds": int(array.size),
    }


def _plain(value: Any) -> Any:
    """``value`` as JSON gives it back (tuples as lists), for comparing recorded values."""
    return json.loads(json.dumps(value, default=str))


def finished_cell(
    path: Path, solver: str, scenario_sha256: str, problem: PlacementProblem, options: dict
) -> Result | None:
    """The Result a cell's file holds when the cell has finished, else None (no file, an
    unreadable one, or a run that did not complete: the cell runs again and replaces it).

    Parameters
    ----------
    path : Path
        The cell's result file.
    solver, scenario_sha256 : str
        The cell's solver and the SHA-256 of its scenario file.
    problem : PlacementProblem
        The cell's problem.
    options : dict
        The solver's complete options (``SolverOptions.to_dict()``).

    Raises
    ------
    InvalidInputError
        When the file holds a run of another solver, scenario, problem or options: it is
        another comparison's, and is never overwritten.
    """
    if not path.is_file():
        return None
    try:
        run = read_results(path)
    except DataFileError:
        return None
    if run.solvers != [solver]:
        raise _foreign(path, "solver")
    recorded = run.results[solver]
    differs = [
        what
        for what, same in (
            ("scenario", run.scenario_sha256 == scenario_sha256),
            ("problem settings", not _settings_differ(run, problem)),
            ("options", _plain(recorded.options) == _plain(options)),
        )
        if not same
    ]
    if differs:
        raise _foreign(path, ", ".join(differs))
    if run.status != "completed" or recorded.status == "interrupted":
        return None
    return recorded


def _settings_differ(run: ResultFile, problem: PlacementProblem) -> bool:
    """Whether a cell file's problem differs from the cell's: in a setting, or in the
    snapshots they give (compared as indices: files of every version record those)."""
    names = [name for name in run.settings.to_dict() if name != "snapshots"]
    same_epochs = list(run.snapshot_indices) == problem.snapshot_indices.tolist()
    return bool(run.settings.differences(problem.settings, names)) or not same_epochs


def _foreign(path: Path, what: str) -> InvalidInputError:
    """The refusal of a cell file that holds another comparison's run."""
    return InvalidInputError(
        f"{path} holds a run that differs from this comparison's cell in its {what}; it is "
        "not overwritten: write the comparison to another folder (-o), or remove that file to "
        "run the cell again"
    )


def _best_configurations(
    result: Result, problem: PlacementProblem, sat_only: DayStatistics
) -> dict[int, dict[str, float]]:
    """Per count of a cell's front, its best configuration's COUNT_METRICS."""
    out = {}
    for n, value_m in sorted(result.best_by_count().items()):
        chosen = (result.counts == n) & result.feasible & (result.F[:, 0] == value_m)
        configuration = result.positions["ecef_m"][np.flatnonzero(chosen)[0], :n]
        day = DayComparison(day_statistics(problem, configuration), sat_only)
        reduction = day.reduction_percent
        peb_m = value_m if problem.objective.is_method else problem.avg_peb([configuration])[0]
        out[n] = {
            "avg_peb_m": float(peb_m),
            "objective_m": float(value_m),
            "day_mean_m": day.haps.mean_m,
            "day_std_m": day.haps.std_m,
            "day_rms_m": day.haps.rms_m,
            "day_cv": day.haps.cv,
            "day_mean_reduction_pct": reduction["mean_m"],
            "day_std_reduction_pct": reduction["std_m"],
            "day_rms_reduction_pct": reduction["rms_m"],
            "day_cv_reduction_pct": reduction["cv"],
        }
    return out


def _reference(problem: PlacementProblem, sat_value_m: float, fronts: list[dict]) -> dict[str, Any]:
    """The hypervolume reference point of one scenario and problem (see the module notes): in
    the problem's objective, the satellites alone's value."""
    n_max = problem.count_bounds[1]
    if np.isfinite(sat_value_m):
        return {"n_haps": n_max + 1, "objective_m": sat_value_m, "source": "the satellites alone"}
    finite = [v["objective_m"] for front in fronts for v in front.values()]
    finite = [v for v in finite if np.isfinite(v)]
    value_m = NADIR_FACTOR * max(finite) if finite else float("nan")
    source = f"{NADIR_FACTOR:g} x the largest best value of the fronts; the satellites alone: inf"
    return {"n_haps": n_max + 1, "objective_m": value_m, "source": source}


def _solver_group(
    cells: list[CellOutcome], fronts: list[dict], reference: dict[str, Any], n_min: int
) -> dict[str, Any]:
    """The figures of one solver and threshold over its seeds."""
    done = [
        (cell, front) for cell, front in zip(cells, fronts, strict=True) if cell.result is not None
    ]
    ref = (float(reference["n_haps"]), float(reference["objective_m"]))
    volumes = [
        hypervolume(np.array([[n, v["objective_m"]] for n, v in front.items()]), ref, n_min)
        for _, front in done
    ]
    counts = sorted({n for _, front in done for n in front})
    return {
        "solver": cells[0].solver,
        "dth": cells[0].dth,
        "seeds": len(done),
        "failed": len(cells) - len(done),
        "hypervolume": spread(volumes),
        "n_evaluations": spread([float(cell.result.n_evaluations) for cell, _ in done]),
        "wall_time_s": spread([float(cell.result.wall_time_s) for cell, _ in done]),
        "counts": {
            n: {
                metric: spread([front[n][metric] for _, front in done if n in front])
                for metric in COUNT_METRICS
            }
            for n in counts
        },
    }


def _scenario_group(cells: list[CellOutcome]) -> dict[str, Any]:
    """The figures of one scenario and preset: the satellites alone, the hypervolume
    reference and every solver and threshold."""
    problem = cells[0].problem
    sat_only = day_statistics(problem, np.zeros((0, 3)))
    sat_peb_m = float(problem.avg_peb([np.zeros((0, 3))])[0])
    sat_value_m = float(problem.objective_value([np.zeros((0, 3))])[0])
    fronts = [
        {} if cell.result is None else _best_configurations(cell.result, problem, sat_only)
        for cell in cells
    ]
    reference = _reference(problem, sat_value_m, fronts)
    groups: dict[tuple[str, float | None], list[int]] = {}
    for i, cell in enumerate(cells):
        groups.setdefault((cell.solver, cell.dth), []).append(i)
    n_min = problem.count_bounds[0]
    return {
        "scenario": cells[0].scenario,
        "errors": cells[0].errors,
        "settings": dict(cells[0].settings),
        "problem": problem.settings.describe(),
        "snapshots_rule": problem.settings.snapshots_label,
        "n_min": n_min,
        "n_max": problem.count_bounds[1],
        "threshold_m": float(problem.threshold_m),
        "snapshots": int(problem.snapshot_indices.size),
        "epochs": int(sat_only.per_epoch_m.size),
        "sat_only": {
            "avg_peb_m": sat_peb_m,
            "objective_m": sat_value_m,
            "day_mean_m": sat_only.mean_m,
            "day_std_m": sat_only.std_m,
            "day_rms_m": sat_only.rms_m,
            "day_cv": sat_only.cv,
        },
        "hv_reference": reference,
        "solvers": [
            _solver_group([cells[i] for i in group], [fronts[i] for i in group], reference, n_min)
            for group in groups.values()
        ],
    }


def comparison_summary(outcomes: list[CellOutcome]) -> dict[str, Any]:
    """The figures of a comparison (see the module notes), as plain JSON-able values.

    Parameters
    ----------
    outcomes : list of CellOutcome
        Every cell, in the order the tables list them.

    Returns
    -------
    dict
        ``cells`` (total, completed, failed), ``spread`` (how it is measured), ``scenarios``
        (one entry per scenario and preset: its settings, ``sat_only`` figures,
        ``hv_reference`` and ``solvers``, one entry per solver and threshold with
        SOLVER_METRICS and ``counts`` of COUNT_METRICS, each a :func:`spread`) and
        ``failures`` (scenario, errors, solver, dth, seed, error of each failed cell).
    """
    by_scenario: dict[tuple[Any, ...], list[CellOutcome]] = {}
    for cell in outcomes:
        by_scenario.setdefault((cell.scenario, cell.errors, cell.settings), []).append(cell)
    failed = [cell for cell in outcomes if cell.result is None]
    return {
        "kind": "comparison",
        "cells": {
            "total": len(outcomes),
            "completed": len(outcomes) - len(failed),
            "failed": len(failed),
        },
        "spread": "min..max over seeds",
        "scenarios": [_scenario_group(cells) for cells in by_scenario.values()],
        "failures": [
            {
                "scenario": cell.scenario,
                "errors": cell.errors,
                "settings": dict(cell.settings),
                "solver": cell.solver,
                "dth": cell.dth,
                "seed": cell.seed,
                "error": cell.error,
            }
            for cell in failed
        ],
    }
