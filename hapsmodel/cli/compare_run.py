"""What ``hapsmodel compare`` does once its options are parsed: the solver-comparison matrix
and its summary tables (imported when the command runs, so ``--help`` and option errors need
none of it).

Every cell (scenario x problem settings x solver x crossover threshold x seed; every setting
flag may be repeated, and the matrix runs the product of the values) is one solver run
(:func:`hapsmodel.solvers.matrix.plan_matrix`), run through the batch runner
(:func:`hapsmodel.solvers.batch.run_batch`) on the executor of ``--workers`` /
``--scheduler``. This process writes each cell's result file as the cell arrives
(:func:`hapsmodel.results.result.write_results`, atomic), skips cells whose file is already
complete, reports a failed cell and goes on, and at the end writes ``summary.csv`` and
``summary.md`` (:mod:`hapsmodel.results.comparison`, :mod:`hapsmodel.results.comparison_report`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from hapsmodel.cli.common import (
    check_not_input,
    check_writable_folder,
    executor_from_options,
    grid_values,
    same_file,
    stderr_console,
    warn,
)
from hapsmodel.cli.compare_options import DTH_SYNTAX
from hapsmodel.cli.dry_run import NOTHING_RUN, cells_text, problem_text
from hapsmodel.cli.problem_options import setting_value
from hapsmodel.exceptions import HapsmodelError, InvalidInputError
from hapsmodel.executor import Executor
from hapsmodel.files.hdf5 import file_sha256
from hapsmodel.files.lock import exclusive_locks
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.comparison import (
    CellOutcome,
    check_hypervolume_available,
    comparison_summary,
    finished_cell,
)
from hapsmodel.results.comparison_report import format_summary_markdown, write_summary
from hapsmodel.results.result import Result, write_results
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers import DEFAULT_SOLVERS
from hapsmodel.solvers.batch import JobFailure, RunJob, run_batch
from hapsmodel.solvers.matrix import SETTING_AXES, Cell, plan_matrix
from hapsmodel.solvers.registry import make_options

__all__ = ["run_compare"]

_CELLS = "cells"


@dataclass
class _Planned:
    """One cell of the matrix with everything its run and its file need."""

    cell: Cell
    job: RunJob
    path: Path
    problem: PlacementProblem
    scenario_path: Path
    done: Result | None = None
    error: str = ""


def _is_number(text: str) -> bool:
    """Whether ``text`` reads as a number (a ``--dth`` value taken for a scenario file)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def _scenarios(files: tuple[str, ...]) -> dict[str, tuple[Path, Scenario]]:
    """Every scenario by name (its file stem), loaded; a name or a file given twice refused."""
    out: dict[str, tuple[Path, Scenario]] = {}
    for given in files:
        path = Path(given)
        if not path.exists() and _is_number(path.name):
            raise InvalidInputError(
                f"scenario file {path} does not exist; several thresholds are written {DTH_SYNTAX}"
            )
        for name, (other, _) in out.items():
            if name == path.stem or same_file(other, path):
                raise InvalidInputError(
                    f"scenarios {other} and {path} would both be named {name!r} in the "
                    "comparison; give each scenario once, with distinct file names"
                )
        out[path.stem] = (path, Scenario.load(path))
    return out


def _common_options(given: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """The options for every solver that takes them: the flags, then ``--option`` values."""
    common = {k: given[k] for k in ("generations", "pop_size") if given[k] is not None}
    common.update(grid_values(given))
    twice = sorted(set(common) & set(extra))
    if twice:
        raise InvalidInputError(
            f"option(s) {', '.join(twice)} given both as a flag and as --option; give each once"
        )
    return {**common, **extra}


def _check_folder(folder: Path, inputs: list[Path]) -> None:
    """The output folder: not a file, in an existing folder, writable, not an input."""
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"-o {folder} is a file; -o takes a folder for the comparison")
    if not folder.exists():
        if not folder.parent.resolve().is_dir():
            raise InvalidInputError(f"folder {folder.parent} does not exist; create it first")
        check_writable_folder(folder)
        return
    cells = folder / _CELLS
    if cells.exists() and not cells.is_dir():
        raise InvalidInputError(f"{cells} is a file; the comparison keeps its cells there")
    for name in ("summary.csv", "summary.md"):
        check_not_input(folder / name, inputs)
    check_writable_folder(folder / "summary.csv")


@dataclass(frozen=True)
class _Matrix:
    """The scenarios of a comparison (in job order) and its cells."""

    scenarios: list[Scenario]
    cells: list[_Planned]


def _plan(scenario_files: tuple[str, ...], folder: Path, given: dict[str, Any]) -> _Matrix:
    """Every cell, checked, with its finished result if its file holds one (writes nothing)."""
    check_hypervolume_available()
    scenarios = _scenarios(scenario_files)
    inputs = [path for path, _ in scenarios.values()]
    _check_folder(folder, inputs)
    axes = {
        name: [setting_value(name, value) for value in given[name]]
        for name in SETTING_AXES
        if given[name]
    }
    cells = plan_matrix(
        {name: scenario for name, (_, scenario) in scenarios.items()},
        given["solvers"] or list(DEFAULT_SOLVERS),
        given["seeds"],
        settings=axes,
        dths=given["dth"],
        options=_common_options(given, given["option"]),
    )
    paths = list(scenarios.values())
    problems: dict[tuple[int, str], PlacementProblem] = {}
    sha = {index: file_sha256(path) for index, (path, _) in enumerate(paths)}
    planned = []
    for cell, job in cells:
        key = (job.scenario, json.dumps(job.settings.to_dict(), sort_keys=True))
        if key not in problems:
            problems[key] = job.problem(paths[job.scenario][1])
        path = folder / _CELLS / f"{cell.stem}.h5"
        check_not_input(path, inputs)
        options = make_options(job.solver, **job.options).to_dict()
        done = finished_cell(path, job.solver, sha[job.scenario], problems[key], options)
        planned.append(_Planned(cell, job, path, problems[key], paths[job.scenario][0], done))
    return _Matrix([scenario for _, scenario in paths], planned)


def _execute(matrix: _Matrix, executor: Executor) -> list[CellOutcome]:
    """Run the cells not yet finished, writing each one's result file as it arrives."""
    planned = matrix.cells
    pending = [p for p in planned if p.done is None]
    columns = (
        TextColumn("cells"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[last]}"),
        TimeElapsedColumn(),
    )
    bar = Progress(*columns, console=stderr_console())
    task = bar.add_task("cells", total=len(planned), completed=len(planned) - len(pending), last="")

    def on_done(index: int, outcome: Result | JobFailure) -> None:
        p = pending[index]
        if isinstance(outcome, JobFailure):
            p.error = str(outcome)
            warn(f"cell {p.cell.stem} failed: {outcome}", label="")
        else:
            write_results(p.path, {p.job.solver: outcome}, p.scenario_path, p.problem)
            p.done = outcome
        bar.update(task, advance=1, last=p.cell.stem)

    bar.start()
    try:
        jobs = [p.job for p in pending]
        run_batch(matrix.scenarios, jobs, executor, on_done, capture_errors=True)
    except KeyboardInterrupt:
        saved = sum(p.done is not None for p in planned)
        click.echo(
            f"\ninterrupted: {saved} of {len(planned)} cells are saved; run the same command "
            "again to continue (finished cells are skipped)",
            err=True,
        )
        raise
    finally:
        bar.stop()
    return [
        CellOutcome(
            scenario=p.cell.scenario,
            errors=p.cell.errors,
            solver=p.cell.solver,
            dth=p.cell.dth,
            seed=p.cell.seed,
            problem=p.problem,
            result=p.done,
            error=p.error,
            settings=p.cell.settings,
        )
        for p in planned
    ]


def _print_cells(matrix: _Matrix, folder: Path, finished: int) -> None:
    """What ``--dry-run`` prints: the problems and the cells still to run."""
    pending = [p for p in matrix.cells if p.done is None]
    options = [(p.job.solver, make_options(p.job.solver, **p.job.options)) for p in pending]
    problems = {id(p.problem): p.problem for p in matrix.cells}.values()
    lines = [NOTHING_RUN, *(f"problem       {problem_text(problem)}" for problem in problems)]
    lines += cells_text(options, len(matrix.cells), finished)
    lines.append(f"output        {folder / _CELLS}/*.h5, {folder}/summary.csv, summary.md")
    click.echo("\n".join(lines))


def run_compare(
    scenario_files: tuple[str, ...], output: str, as_json: bool, given: dict[str, Any]
) -> None:
    """Plan every cell the options ask for, run the unfinished ones, write the summary."""
    folder = Path(output)
    matrix = _plan(scenario_files, folder, given)
    finished = sum(p.done is not None for p in matrix.cells)
    if given["dry_run"]:
        _print_cells(matrix, folder, finished)
        return
    with executor_from_options(given["workers"], given["scheduler"]) as executor:
        (folder / _CELLS).mkdir(parents=True, exist_ok=True)
        with exclusive_locks([folder / "summary.csv"]):
            summary = comparison_summary(_execute(matrix, executor))
            csv_path, md_path = write_summary(folder, summary)
    cells = summary["cells"]
    click.echo(json.dumps(summary, indent=2) if as_json else format_summary_markdown(summary))
    click.echo(
        f"{cells['total']} cells: {finished} already finished (skipped), "
        f"{cells['total'] - finished - cells['failed']} run now, {cells['failed']} failed; "
        f"wrote {csv_path} and {md_path}",
        err=as_json,
    )
    if cells["failed"]:
        raise HapsmodelError(
            f"{cells['failed']} of {cells['total']} cells failed (listed in {md_path}); run the "
            "same command again to retry them (finished cells are skipped)"
        )
