"""Batches of independent solver runs on an executor, e.g. a solver x seed comparison matrix.

A :class:`RunJob` names one run: the solver, its options (the seed among them), the scenario
it runs on (an index into the batch's scenarios) and the problem's
:class:`~hapsmodel.model.problem_settings.ProblemSettings` (every setting; None fields take the
scenario's). :func:`run_batch` checks every job before any work starts,
scatters each scenario to the executor's workers once, runs each job as one task - the worker
builds the :class:`~hapsmodel.model.problem.PlacementProblem` from its scenario and the settings and
calls :func:`hapsmodel.solvers.run.run` with that one solver - and returns the results in job
order. A job's result is the one ``run`` gives in this process for the same problem and
options, bit for bit, whatever the backend and the worker count (tested).

With ``capture_errors=True`` a job that raises inside its task (a solver that finds no
feasible rounding, a grid without an allowed point, any other exception) gives a
:class:`JobFailure` in its place and the other jobs go on; without it the first such error
reaches the caller. Errors of the executor itself (a worker process that died) always reach
the caller. Every worker holds every scenario of the batch.

A job warm-started by the SDP relaxation (``warm_start="sdp"``) takes the configurations of
an SDP run with ``warm_options`` and the job's seed. Jobs whose SDP runs are the same (same
scenario, problem settings, options and seed: e.g. cells of one seed that differ in solver or
crossover threshold) share one: every distinct SDP run is solved once, as a task of its own,
before the jobs, and its Result goes to each job that needs it. The SDP run depends on the
seed (its k-means representatives and randomized roundings), so jobs of different seeds do not
share one. A failed SDP run fails every job that needs it (with ``capture_errors``, each
gives its JobFailure); without ``capture_errors`` its error reaches the caller before any job
runs.

User constraints are Python callables and do not travel to other processes: a batch solves the
scenario's problem with the built-in constraints (elevation mask, altitude band).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import Executor, InProcess
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.results.result import Result
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers.run import run, solver_options
from hapsmodel.solvers.warm_start import check_warm_start, warm_start_options

__all__ = ["JobFailure", "RunJob", "run_batch"]


@dataclass(frozen=True)
class RunJob:
    """One solver run of a batch.

    Attributes
    ----------
    solver : str
        A registered solver name.
    options : dict
        Its options (``seed``, ``generations``, ...); unknown keys are refused.
    settings : ProblemSettings
        The problem's settings (None fields: the scenario's).
    scenario : int
        Index of the job's scenario among those given to :func:`run_batch` (0: the first).
    warm_start : str or None
        ``"sdp"``: the SDP relaxation (``warm_options`` and the job's seed) is solved first
        and its configurations seed the solver's first population; None: no warm start.
    warm_options : dict
        Options of the warm-start solver.
    """

    solver: str
    options: dict[str, Any] = field(default_factory=dict)
    settings: ProblemSettings = field(default_factory=ProblemSettings)
    scenario: int = 0
    warm_start: str | None = None
    warm_options: dict[str, Any] = field(default_factory=dict)

    def problem(self, scenario: Scenario) -> PlacementProblem:
        """The job's placement problem over ``scenario``."""
        return PlacementProblem(scenario, self.settings)


@dataclass(frozen=True)
class JobFailure:
    """What a job that raised gives instead of a Result (``run_batch(capture_errors=True)``).

    Attributes
    ----------
    error : str
        The exception's type name, e.g. ``"InvalidInputError"``.
    message : str
        Its message.
    """

    error: str
    message: str

    def __str__(self) -> str:
        return f"{self.error}: {self.message}"


def run_batch(
    scenarios: Scenario | Sequence[Scenario],
    jobs: Sequence[RunJob],
    executor: Executor | None = None,
    on_done: Callable[[int, Result | JobFailure], None] | None = None,
    *,
    capture_errors: bool = False,
) -> list[Result | JobFailure]:
    """Run every job (see the module notes); ``on_done(index, outcome)`` as each one arrives,
    in job order.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        The scenarios the jobs run on (``RunJob.scenario`` indexes them).
    jobs : sequence of RunJob
    executor : Executor, optional
        Where the jobs run (this process by default).
    on_done : callable, optional
        Called with the job's index and its Result (or JobFailure) as each job arrives.
    capture_errors : bool
        Give a :class:`JobFailure` for a job that raises instead of raising.

    Returns
    -------
    list of Result or JobFailure
        In job order; JobFailure only with ``capture_errors``.

    Raises
    ------
    InvalidInputError
        Before any work, for an unknown solver, a bad option, bad problem settings or a
        scenario index out of range.
    """
    scenarios = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    if not scenarios:
        raise InvalidInputError("run_batch needs at least one scenario")
    for job in jobs:
        index = job.scenario
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(scenarios):
            raise InvalidInputError(
                f"job {job.solver!r} names scenario {job.scenario!r}, but the batch has "
                f"{len(scenarios)}; give an index in 0..{len(scenarios) - 1}"
            )
        job.problem(scenarios[job.scenario])
        solver_options([job.solver], {job.solver: job.options})
        check_warm_start([job.solver], job.warm_start, job.warm_options)
    executor = InProcess() if executor is None else executor
    task = _run_job_captured if capture_errors else _run_job
    shared = [executor.scatter(scenario) for scenario in scenarios]
    keys = [_warm_key(job) for job in jobs]
    starts = {key: job for key, job in zip(keys, jobs, strict=True) if key is not None}
    warm_jobs = [_warm_job(job) for job in starts.values()]
    solved = dict(zip(starts, executor.map(task, warm_jobs, *shared), strict=True))
    items = [
        (job, None if key is None else solved[key], capture_errors)
        for job, key in zip(jobs, keys, strict=True)
    ]
    outcomes: list[Result | JobFailure] = []
    for index, outcome in enumerate(executor.map(_with_warm_start, items, *shared)):
        outcomes.append(outcome)
        if on_done is not None:
            on_done(index, outcome)
    return outcomes


def _warm_key(job: RunJob) -> tuple[Any, ...] | None:
    """What identifies a job's SDP run (None: no warm start); equal keys, equal runs."""
    if job.warm_start is None:
        return None
    options = _warm_job(job).options
    settings = json.dumps(job.settings.to_dict(), sort_keys=True)
    return (job.scenario, settings, repr(sorted(options.items())))


def _warm_job(job: RunJob) -> RunJob:
    """The SDP run whose configurations warm-start ``job``: its warm options and seed."""
    options = warm_start_options(job.warm_options, job.options.get("seed"))
    return RunJob(str(job.warm_start), options, job.settings, job.scenario)


def _run_job(job: RunJob, *scenarios: Scenario, warm: Result | None = None) -> Result:
    """One job's result, warm-started by ``warm`` (a task of the executor)."""
    problem = job.problem(scenarios[job.scenario])
    return run(problem, [job.solver], {job.solver: job.options}, warm_start=warm)[job.solver]


def _run_job_captured(
    job: RunJob, *scenarios: Scenario, warm: Result | None = None
) -> Result | JobFailure:
    """One job's result, or what it raised (a task of the executor)."""
    try:
        return _run_job(job, *scenarios, warm=warm)
    except Exception as err:  # any failure of this one run; the batch goes on
        return JobFailure(type(err).__name__, str(err))


def _with_warm_start(
    item: tuple[RunJob, Result | JobFailure | None, bool], *scenarios: Scenario
) -> Result | JobFailure:
    """A job with the outcome of its SDP run (None: no warm start) and whether to capture
    its errors (a task of the executor); a failed SDP run is the job's failure."""
    job, warm, capture = item
    if isinstance(warm, JobFailure):
        return warm
    if capture:
        return _run_job_captured(job, *scenarios, warm=warm)
    return _run_job(job, *scenarios, warm=warm)
