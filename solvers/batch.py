"""Batches of independent solver runs on an executor, e.g. a solver x seed comparison matrix.

A :class:`RunJob` names one run: the solver, its options (the seed among them) and the
problem's settings (HAPS count bounds, error preset, PEB threshold). :func:`run_batch` checks
every job before any work starts, scatters the scenario to the executor's workers once, runs
each job as one task - the worker builds the :class:`~hapsmodel.problem.PlacementProblem` from
the scenario and the settings and calls :func:`hapsmodel.solvers.run.run` with that one
solver - and returns the results in job order. A job's result is the one ``run`` gives in this
process for the same problem and options, bit for bit, whatever the backend and the worker
count (tested).

User constraints are Python callables and do not travel to other processes: a batch solves the
scenario's problem with the built-in constraints (elevation mask, altitude band).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from hapsmodel.executor import Executor, InProcess
from hapsmodel.problem import PlacementProblem
from hapsmodel.result import Result
from hapsmodel.scenario import Scenario
from hapsmodel.solvers.run import run, solver_options

__all__ = ["RunJob", "run_batch"]


@dataclass(frozen=True)
class RunJob:
    """One solver run of a batch.

    Attributes
    ----------
    solver : str
        A registered solver name.
    options : dict
        Its options (``seed``, ``generations``, ...); unknown keys are refused.
    n_haps : (int, int) or None
        HAPS count bounds; None: the scenario's.
    errors : str or None
        Error-model preset; None: the scenario's.
    threshold_m : float or None
        PEB threshold of the elite rule; None: the scenario's.
    """

    solver: str
    options: dict[str, Any] = field(default_factory=dict)
    n_haps: tuple[int | None, int | None] | None = None
    errors: str | None = None
    threshold_m: float | None = None

    def problem(self, scenario: Scenario) -> PlacementProblem:
        """The job's placement problem over ``scenario``."""
        return PlacementProblem(
            scenario, n_haps=self.n_haps, errors=self.errors, threshold_m=self.threshold_m
        )


def run_batch(
    scenario: Scenario,
    jobs: Sequence[RunJob],
    executor: Executor | None = None,
    on_done: Callable[[int, Result], None] | None = None,
) -> list[Result]:
    """Run every job (see the module notes); ``on_done(index, result)`` as each one arrives,
    in job order.

    Raises
    ------
    InvalidInputError
        Before any work, for an unknown solver, a bad option or bad problem settings.
    """
    for job in jobs:
        job.problem(scenario)
        solver_options([job.solver], {job.solver: job.options})
    executor = InProcess() if executor is None else executor
    results: list[Result] = []
    for index, result in enumerate(executor.map(_run_job, jobs, executor.scatter(scenario))):
        results.append(result)
        if on_done is not None:
            on_done(index, result)
    return results


def _run_job(job: RunJob, scenario: Scenario) -> Result:
    """One job's result (a task of the executor)."""
    return run(job.problem(scenario), [job.solver], {job.solver: job.options})[job.solver]
