"""What ``hapsmodel solve`` does once its options are parsed: plan, run with progress,
checkpoints, Ctrl-C and resume, and print the plan (imported when the command runs, so
``hapsmodel solve --help`` and option errors need none of it).

The library's run loop (:func:`hapsmodel.solvers.run`) does the work; this command turns its
callbacks into a progress bar per solver, result-file checkpoints
(:func:`hapsmodel.results.result.write_results`) and a Ctrl-C handler that finishes the current
round, saves, and says how to continue.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from hapsmodel.cli.common import (
    GRID_FLAGS,
    check_output,
    echo_summary,
    executor_from_options,
    grid_values,
    note,
    stderr_console,
)
from hapsmodel.cli.dry_run import NOTHING_RUN, budget_text, problem_text
from hapsmodel.cli.problem_options import (
    flag_of,
    settings_conflicts,
    settings_given,
)
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import Executor
from hapsmodel.files.hdf5 import file_sha256
from hapsmodel.files.lock import exclusive_locks
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.result import ResultFile, read_results, write_results
from hapsmodel.results.summaries import (
    elite_robustness,
    elite_robustness_lines,
    format_result_summary,
    result_summary,
)
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers import DEFAULT_SOLVERS, Checkpoint, run
from hapsmodel.solvers.run import check_resumable, solver_options
from hapsmodel.solvers.warm_start import check_warm_start, warm_start_options
from hapsmodel.validation import whole_number

__all__ = ["run_solve"]

_DEFAULT_CHECKPOINT_EVERY = 10


@dataclass
class _Plan:
    """Everything a solve needs, checked before anything runs or is written."""

    scenario_path: Path
    problem: PlacementProblem
    names: list[str]
    options: dict[str, Any]
    output: Path
    checkpoint_every: int
    resume: Checkpoint | None = None
    checkpoint_every_s: float = 60.0
    shard_receivers: int | None = None
    warm_start: str | None = None


def _plan_new(
    scenario_path: Path, given: dict[str, Any], output: Path | None, overwrite: bool
) -> _Plan:
    names = list(given["solvers"]) or list(DEFAULT_SOLVERS)
    common = {k: given[k] for k in ("generations", "pop_size", "seed") if given[k] is not None}
    common.update(grid_values(given))
    options = solver_options(names, common)
    every = given["checkpoint_every"]
    every = _DEFAULT_CHECKPOINT_EVERY if every is None else every
    whole_number("checkpoint_every", every, 0)
    problem = PlacementProblem(Scenario.load(scenario_path), **settings_given(given))
    output = output or Path.cwd() / f"{scenario_path.stem}_result.h5"
    hint = f", or --resume {output} to continue the run it holds"
    check_output(output, [scenario_path], overwrite, hint)
    return _Plan(
        scenario_path, problem, names, options, output, every, None, given["checkpoint_every_s"]
    )


def _conflict(flag: str, given: Any, recorded: Any) -> InvalidInputError:
    return InvalidInputError(
        f"{flag} {given} differs from the run being resumed ({recorded}); a resumed run keeps "
        f"its recorded settings: drop {flag}, or start a new run with -o NEW.h5"
    )


def _check_same_run(recorded: ResultFile, given: dict[str, Any]) -> None:
    names = recorded.solvers
    if given["solvers"] and list(given["solvers"]) != names:
        raise _conflict("--solver", " ".join(given["solvers"]), " ".join(names))
    first = recorded.results[names[0]].options
    for key, flag in (("pop_size", "--pop-size"), ("seed", "--seed")):
        if given[key] is not None and given[key] != first.get(key):
            raise _conflict(flag, given[key], first.get(key))
    for key, option, unit in GRID_FLAGS:
        values = {r.options.get(option) for r in recorded.results.values()} - {None}
        if given[key] is not None and {unit(given[key])} != values:
            raise _conflict(f"--{key.replace('_', '-')}", given[key], sorted(values) or "unset")
    for name in settings_conflicts(recorded.settings, settings_given(given)):
        raise _conflict(flag_of(name), given[name], recorded.settings.label(name))


def _plan_resume(
    scenario_path: Path, given: dict[str, Any], output: Path | None, resume: Path, overwrite: bool
) -> _Plan:
    scenario = Scenario.load(scenario_path)
    recorded = read_results(resume)
    sha = file_sha256(scenario_path)
    if sha != recorded.scenario_sha256:
        raise InvalidInputError(
            f"result file {resume} was made for scenario {recorded.scenario_file} (sha256 "
            f"{recorded.scenario_sha256[:16]}...), not {scenario_path} (sha256 {sha[:16]}...); "
            "pass the scenario it was made for"
        )
    _check_same_run(recorded, given)
    generations = given["generations"]
    per_solver = {}
    for name, result in recorded.results.items():
        options = dict(result.options)
        if generations is not None and "generations" in options:
            options["generations"] = generations
        per_solver[name] = options
    options = solver_options(recorded.solvers, per_solver)
    every = given["checkpoint_every"]
    every = recorded.checkpoint_every if every is None else every
    whole_number("checkpoint_every", every, 0)
    problem = recorded.make_problem(scenario)
    output = output or resume
    if output.resolve() != resume.resolve():
        check_output(output, [scenario_path, resume], overwrite)
    checkpoint = recorded.checkpoint()
    check_resumable(checkpoint, options)
    return _Plan(
        scenario_path,
        problem,
        recorded.solvers,
        options,
        output,
        every,
        checkpoint,
        given["checkpoint_every_s"],
    )


@contextmanager
def _deferred_interrupt() -> Iterator[dict[str, bool]]:
    """Turn the first Ctrl-C into a flag (checked between rounds); the second one aborts."""
    flag = {"set": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(_signum: int, _frame: Any) -> None:
        if flag["set"]:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt
        flag["set"] = True
        sys.stderr.write(
            "\ninterrupt: finishing this round to save a checkpoint (Ctrl-C again to abort "
            "without saving)\n"
        )

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _elite_text(entry: dict[str, Any], threshold_m: float) -> str:
    if "elite_count" not in entry:
        return ""
    mark = "meets tau" if entry["elite_meets_threshold"] else f"above tau {threshold_m:g} m"
    return f"elite {entry['elite_count']} HAPS {entry['elite_peb_m']:.3f} m ({mark})"


def _execute(plan: _Plan, executor: Executor) -> dict[str, Any]:
    """Run the plan with a progress bar per solver, checkpoints and the Ctrl-C handler;
    independent work of the solvers (greedy's candidate chunks, receiver shards of the
    objective) on ``executor``."""
    problem = plan.problem
    if plan.shard_receivers is not None:
        problem = problem.with_executor(executor, plan.shard_receivers)
    warm_start = _warm_start(plan)
    threshold_m = float(plan.problem.threshold_m)
    columns = (
        TextColumn("{task.description:<10}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[elite]}"),
        TimeElapsedColumn(),
    )

    def save(checkpoint: Checkpoint) -> None:
        write_results(
            plan.output,
            checkpoint.results,
            plan.scenario_path,
            plan.problem,
            checkpoint.states,
            status=checkpoint.status,
            checkpoint_every=plan.checkpoint_every,
        )

    done = {} if plan.resume is None else plan.resume.results
    bar = Progress(*columns, console=stderr_console())
    tasks = {
        name: bar.add_task(
            name,
            total=getattr(options, "generations", None),
            completed=done[name].generation if name in done else 0,
            elite="",
        )
        for name, options in plan.options.items()
    }

    def on_step(solver: Any, entry: dict[str, Any]) -> None:
        bar.start()  # only once the run is under way: checks fail with a clean stderr
        bar.update(
            tasks[solver.name],
            total=solver.total_steps,
            completed=entry["generation"],
            elite=_elite_text(entry, threshold_m),
        )

    def on_progress(solver: Any, steps: float) -> None:
        bar.start()
        bar.update(tasks[solver.name], total=solver.total_steps, completed=steps)

    try:
        with _deferred_interrupt() as stop:
            return run(
                problem,
                plan.names,
                plan.options,
                on_step=on_step,
                on_progress=on_progress,
                should_stop=lambda: stop["set"],
                on_checkpoint=save,
                checkpoint_every=plan.checkpoint_every,
                checkpoint_every_s=plan.checkpoint_every_s,
                resume=plan.resume,
                executor=executor,
                warm_start=warm_start,
            )
    finally:
        if bar.live.is_started:
            bar.stop()


def _print_plan(plan: _Plan, given: dict[str, Any]) -> None:
    """What ``--dry-run`` prints: the checked plan."""
    start = "new run" if plan.resume is None else f"resumes {plan.output}"
    workers = f"{given['workers']} local Dask workers" if given["workers"] else "this process"
    where = given["scheduler"] or workers
    lines = [
        NOTHING_RUN,
        f"problem       {problem_text(plan.problem)}",
        f"output        {plan.output} ({start}; checkpoint every {plan.checkpoint_every} steps)",
        *(f"{name:<14}{budget_text(plan.options[name])}" for name in plan.names),
        f"warm start    {plan.warm_start or 'none'}",
        f"executor      {where}",
    ]
    click.echo("\n".join(lines))


def _warm_start(plan: _Plan) -> Any:
    """The configurations that seed a new run's first population: the SDP relaxation's,
    solved here first (``--warm-start sdp``), or None."""
    if plan.warm_start is None:
        return None
    note("warm start: solving the SDP relaxation for every count ...")
    seed = next(iter(plan.options.values())).seed
    options = warm_start_options({}, seed)
    result = run(plan.problem, [plan.warm_start], {plan.warm_start: options})[plan.warm_start]
    peb = ", ".join(f"{c.count}: {c.avg_peb_m:.2f} m" for c in result.pareto)
    note(f"warm start: sdp configurations (average PEB) {peb}")
    return result


def _check_warm_start(plan: _Plan, warm_start: str | None) -> None:
    """``--warm-start`` only on a new run whose solvers all take one."""
    check_warm_start(plan.names, warm_start)
    plan.warm_start = warm_start


def _already_complete(resume: Checkpoint, options: dict[str, Any]) -> bool:
    """Whether every solver of a resumed run has made the steps now asked for."""
    for name, result in resume.results.items():
        planned = getattr(options[name], "generations", None)
        if result.status == "interrupted" or (planned is not None and result.generation < planned):
            return False
    return True


def run_solve(
    scenario_file: str,
    output: str | None,
    resume: str | None,
    overwrite: bool,
    as_json: bool,
    given: dict[str, Any],
) -> None:
    """Plan the solve (or the resume) the options ask for, run it and print the summary."""
    scenario_path = Path(scenario_file)
    out = None if output is None else Path(output)
    if resume is not None and given["warm_start"] is not None:
        raise InvalidInputError(
            "--warm-start seeds the first population of a new run; a resumed run already has "
            "one: drop --warm-start"
        )
    if resume is None:
        plan = _plan_new(scenario_path, given, out, overwrite)
    else:
        plan = _plan_resume(scenario_path, given, out, Path(resume), overwrite)
        if plan.resume is not None and _already_complete(plan.resume, plan.options):
            click.echo(
                f"the run in {resume} is already complete; pass --generations N above the "
                "recorded number to extend it",
                err=as_json,
            )
            echo_summary(result_summary(read_results(resume)), as_json, format_result_summary)
            return
    if given["shard_receivers"] is not None:
        whole_number("--shard-receivers", given["shard_receivers"], 1)
        plan.shard_receivers = given["shard_receivers"]
    _check_warm_start(plan, given["warm_start"])
    if given["dry_run"]:
        _print_plan(plan, given)
        return
    inputs = [] if resume is None else [Path(resume)]
    workers, scheduler = given["workers"], given["scheduler"]
    with (
        exclusive_locks([plan.output, *inputs]),
        executor_from_options(workers, scheduler) as executor,
    ):
        results = _execute(plan, executor)
    if any(r.status == "interrupted" for r in results.values()):
        step = min(r.generation for r in results.values())
        click.echo(
            f"interrupted after step {step}; the run is saved in {plan.output}; continue it "
            f"with `hapsmodel solve {scenario_path} --resume {plan.output}`",
            err=True,
        )
        raise KeyboardInterrupt
    click.echo(f"wrote {plan.output}", err=as_json)
    written = read_results(plan.output)
    summary = result_summary(written)
    beyond = elite_robustness(plan.problem, written)
    if as_json:
        click.echo(json.dumps({**summary, "beyond_the_method": beyond}, indent=2))
        return
    click.echo(format_result_summary(summary))
    click.echo("\n" + "\n".join(elite_robustness_lines(beyond)))
