"""What a report is made from: result files (``hapsmodel solve``) and comparison folders
(``hapsmodel compare``: ``DIR/cells/*.h5``), the scenario they were made for (checked by its
SHA-256) and the problem they solved, as one list of comparison cells.

Every solver of a result file becomes a cell (seed: the run's); a comparison cell keeps its
solver, threshold and seed from its file name. All inputs must have been made for one
scenario and one problem (count bounds, tau, error preset, snapshots); the scenario is the one
given, else the recorded file name looked up beside the inputs (and in a comparison folder's
parent) and in the working directory.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.comparison import CellOutcome
from hapsmodel.results.result import ResultFile, read_results
from hapsmodel.results.scenario_match import check_scenario_sha, find_scenario
from hapsmodel.scenario.scenario import Scenario

__all__ = ["ReportInputs", "load_inputs", "result_paths"]

@dataclass(frozen=True)
class ReportInputs:
    """The runs of a report with their scenario and problem.

    Attributes
    ----------
    scenario : Scenario
    scenario_path : Path
    problem : PlacementProblem
        Rebuilt from the recorded settings (user constraints are not recorded).
    cells : list of CellOutcome
        One per solver run (every cell completed).
    sources : list of Path
        The result files read.
    warnings : list of str
        What the report should say it accepted (e.g. a scenario that differs, with --force).
    """

    scenario: Scenario
    scenario_path: Path
    problem: PlacementProblem
    cells: list[CellOutcome]
    sources: list[Path]
    warnings: list[str] = field(default_factory=list)


def result_paths(inputs: list[str | Path]) -> list[Path]:
    """The result files of the inputs: a file as given, a folder's ``cells/*.h5`` (a
    comparison) or its ``*.h5``.

    Raises
    ------
    DataFileError
        For a missing input or a folder without result files.
    """
    if not inputs:
        raise InvalidInputError("give at least one result file or comparison folder to report")
    paths: list[Path] = []
    for given in map(Path, inputs):
        if given.is_file():
            paths.append(given)
        elif given.is_dir():
            found = sorted((given / "cells").glob("*.h5")) or sorted(given.glob("*.h5"))
            if not found:
                raise DataFileError(
                    f"{given} holds no result files (neither cells/*.h5 nor *.h5); pass a "
                    "result file of `hapsmodel solve` or a folder written by `hapsmodel compare`"
                )
            paths += found
        else:
            raise DataFileError(
                f"{given} does not exist; pass a result file or a comparison folder"
            )
    return paths


def _cell_key(path: Path, solver: str, run: ResultFile) -> tuple[float | None, int]:
    """The threshold and seed of a comparison cell's file (``...__SOLVER[__dthD]__seedK.h5``);
    for any other result file: no threshold and the run's seed."""
    parts = path.stem.split("__")
    seed = re.fullmatch(r"seed(\d+)", parts[-1])
    if seed is None or solver not in parts:
        return None, int(run.seed)
    dth = re.fullmatch(r"dth(.+)", parts[-2])
    try:
        return (None if dth is None else float(dth[1])), int(seed[1])
    except ValueError:
        return None, int(seed[1])


def _same(runs: list[ResultFile], what: str, key: Callable[[ResultFile], Any]) -> None:
    values = {json.dumps(key(run), sort_keys=True, default=str) for run in runs}
    if len(values) > 1:
        raise InvalidInputError(
            f"the inputs were made for {len(values)} different {what}; a report covers one "
            "scenario and one problem: report each set of result files separately"
        )


def load_inputs(
    inputs: list[str | Path], scenario: str | Path | None = None, force: bool = False
) -> ReportInputs:
    """Read the inputs of a report (see the module notes).

    Parameters
    ----------
    inputs : list of str or Path
        Result files and comparison folders.
    scenario : str or Path, optional
        The scenario file (default: the recorded one, looked up as the module notes say).
    force : bool
        Accept a scenario whose SHA-256 differs from the recorded one (with a warning).

    Raises
    ------
    DataFileError
        For an unreadable input, a missing scenario or one that differs (without ``force``).
    InvalidInputError
        For inputs of several scenarios or problems.
    """
    paths = result_paths(inputs)
    runs = [read_results(path) for path in paths]
    _same(runs, "scenarios (SHA-256)", lambda run: run.scenario_sha256)
    _same(runs, "problems (settings)", lambda run: run.settings.to_dict())
    _same(runs, "problems (snapshots)", lambda run: run.snapshot_indices)
    relpaths = [run.scenario_relpath for run in runs]
    scenario_path = find_scenario(runs[0].scenario_file, paths, scenario, relpaths)
    warning = check_scenario_sha(scenario_path, runs[0].scenario_sha256, force, "report")
    warnings = [warning] if warning else []
    loaded = Scenario.load(scenario_path)
    problem = runs[0].make_problem(loaded)
    cells = []
    for path, run in zip(paths, runs, strict=True):
        for solver, result in run.results.items():
            dth, seed = _cell_key(path, solver, run)
            cells.append(CellOutcome(scenario_path.stem, problem.errors.name, solver, dth,
                                     seed, problem, result))  # fmt: skip
    return ReportInputs(loaded, scenario_path, problem, cells, paths, warnings)
