"""``hapsmodel compare``: the solver-comparison matrix and its summary tables.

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
    executor_options,
    grid_options,
    grid_values,
    same_file,
    stderr_console,
)
from hapsmodel.cli.dry_run import NOTHING_RUN, cells_text, problem_text
from hapsmodel.cli.problem_options import setting_options, setting_value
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
from hapsmodel.solvers import DEFAULT_SOLVERS, available_solvers
from hapsmodel.solvers.batch import JobFailure, RunJob, run_batch
from hapsmodel.solvers.matrix import SETTING_AXES, Cell, plan_matrix
from hapsmodel.solvers.registry import make_options

__all__ = ["compare"]

_CELLS = "cells"
_DTH_SYNTAX = "--dth 0.3,0.5,0.7 (or --dth 0.3 --dth 0.5 --dth 0.7)"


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


def _split(_ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]) -> list[str]:
    """Repeated options and comma-separated lists as one list."""
    return [part.strip() for value in values for part in value.split(",") if part.strip()]


def _thresholds(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]) -> list[float]:
    """The ``--dth`` values as numbers (repeated, or comma-separated)."""
    out = []
    for part in _split(ctx, param, values):
        try:
            out.append(float(part))
        except ValueError:
            raise click.BadParameter(f"{part!r} is not a number; write {_DTH_SYNTAX}") from None
    return out


def _option_values(
    _ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]
) -> dict[str, Any]:
    """``KEY=VALUE`` pairs; a value is read as JSON (numbers, true, false, null), else text."""
    out: dict[str, Any] = {}
    for value in values:
        key, sep, text = value.partition("=")
        if not sep or not key.strip().isidentifier():
            raise click.BadParameter(f"{value!r} is not KEY=VALUE, e.g. coarse_az_step_deg=30")
        try:
            out[key.strip()] = json.loads(text)
        except json.JSONDecodeError:
            out[key.strip()] = text
    return out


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
                f"scenario file {path} does not exist; several thresholds are written {_DTH_SYNTAX}"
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
            click.echo(f"cell {p.cell.stem} failed: {outcome}", err=True)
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


@click.command()
@click.argument("scenario_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "--solver",
    "solvers",
    multiple=True,
    callback=_split,
    metavar="NAME",
    help=(
        f"Solver to compare (repeat, or a comma list; default {', '.join(DEFAULT_SOLVERS)}; "
        f"installed: {', '.join(info.name for info in available_solvers())})."
    ),
)
@click.option("--seeds", type=int, default=5, show_default=True, help="Seeds 0..K-1 per cell.")
@click.option(
    "--errors",
    multiple=True,
    callback=_split,
    metavar="PRESET",
    help="Error-model preset (repeat, or a comma list; default each scenario's).",
)
@click.option(
    "--dth",
    multiple=True,
    callback=_thresholds,
    metavar="D",
    help="Crossover-assignment thresholds d_th in [0, 1] to sweep (asdnsga2's d_dec_th and "
    f"d_obj_th, nsga3's d_dec_th), e.g. {_DTH_SYNTAX}; default the solvers' 0.5.",
)
@click.option("--generations", type=int, help="Generations of every solver that has them.")
@click.option("--pop-size", type=int, help="Population size of every solver that has one.")
@grid_options
@click.option(
    "--option",
    multiple=True,
    callback=_option_values,
    metavar="KEY=VALUE",
    help="Any other solver option, for every solver that takes it (repeat), e.g. "
    "coarse_az_step_deg=30 or max_evaluations=5000.",
)
@setting_options(tuple(n for n in SETTING_AXES if n != "errors"), sweep=True)
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(file_okay=False),
    metavar="DIR",
    help="Folder of the comparison: cells/*.h5, summary.csv, summary.md (created if absent).",
)
@click.option(
    "--dry-run",
    is_flag=True,
    help="Check the inputs and options and print the cells; run nothing, write nothing.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@executor_options
def compare(scenario_files: tuple[str, ...], output: str, as_json: bool, **given: Any) -> None:
    """Compare solvers over scenarios, problem settings, thresholds and seeds.

    Every cell - scenario x settings x solver x dth x seed - is one run, where the settings
    are the product of the values of every repeated setting flag (--errors, --objective,
    --haps-clock, --haps-availability, --snapshots, --threshold-m, --n-min, --n-max); its
    result file is
    saved in DIR/cells as it finishes, and DIR/summary.csv and DIR/summary.md hold, per solver
    and HAPS count, the best configuration's average PEB and day statistics, and per solver
    the hypervolume, evaluations and wall time: medians and min..max over seeds (see
    docs/compare.md). Solver options go to every solver that takes them.

    Running the command again skips the finished cells. A failed cell is reported and the
    others go on; the exit code is then 2 (also for bad input, before anything runs).
    """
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
