"""Running solvers: the one run loop, its history, callbacks, checkpoints and resume.

:func:`run` runs one or more registered solvers on one problem in fair-comparison mode and
returns one :class:`~hapsmodel.results.result.Result` per solver; :func:`solve` is the one-solver
case. Steps are interleaved round-robin - step 1 of every solver, then step 2, ... - so a
checkpoint holds every solver at the same step, and each solver's ``runtime_s`` counts only
its own work.

Fair comparison
---------------
Every population-based solver starts from the same shared first population
(:func:`~hapsmodel.solvers.first_population.initial_population` of the seed, seeded with the warm
start if one is given) and draws the same trigger sequences, so the solvers of a run must
share seed, population size, generations and evaluation budget wherever they take them
(:data:`FAIR_OPTIONS`).

Callbacks, not files or signals
-------------------------------
The loop writes no files and installs no signal handlers. ``on_step(solver, entry)`` is
called after every step of every solver with its history entry; ``should_stop()`` is asked
after every round and, when it returns True, the loop ends with ``"interrupted"`` results;
``on_checkpoint(checkpoint)`` receives a :class:`Checkpoint` (results, solver states, run
status) right after the start, every ``checkpoint_every`` steps, when stopped, and at the
end. The command line turns these into a progress bar, a Ctrl-C handler and result files.
A run continued from a :class:`Checkpoint` (``resume=``) ends bit-identical to an
uninterrupted one with the same seed (Pareto sets, evaluations and histories; only the wall
times differ).

Timings
-------
Every solver keeps cumulative seconds in ``solver.timings``: ``evaluation_s`` (the
objective), and for the metaheuristics ``selection_s`` (sorting, crowding, ANND,
environmental selection) and ``variation_s`` (mating, crossover, mutation, repair).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

import numpy as np

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import Executor
from hapsmodel.results.result import Checkpoint, FinalPopulation, Result
from hapsmodel.solvers.base import (
    RunHooks,
    Solver,
    SolverOptions,
    ThrottledSave,
    check_seed,
    real_number,
    whole_number,
)
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.registry import make_options, solver_info
from hapsmodel.solvers.search import SearchProblem, as_search_problem
from hapsmodel.solvers.warm_start import check_warm_start
from hapsmodel.versions import versions

__all__ = [
    "DEFAULT_SOLVERS",
    "FAIR_OPTIONS",
    "StepCallback",
    "available_memory_bytes",
    "check_memory",
    "check_resumable",
    "history_entry",
    "run",
    "solve",
    "solver_options",
]

_LOG = logging.getLogger(__name__)
"""Per-step debug messages (``hapsmodel solve -v``)."""

DEFAULT_SOLVERS: tuple[str, ...] = ("asdnsga2", "nsga3", "mopso")
"""The metaheuristics ``hapsmodel solve`` runs by default."""

FAIR_OPTIONS: tuple[str, ...] = ("seed", "pop_size", "generations", "max_evaluations")
"""Options that must be equal for every solver of a run that takes them."""

StepCallback = Callable[[Solver, dict[str, Any]], None]
"""``on_step(solver, history_entry)`` after every step of every solver."""


def solver_options(
    names: Sequence[str],
    options: SolverOptions | Mapping[str, Any] | None = None,
) -> dict[str, SolverOptions]:
    """Each solver's frozen options.

    Parameters
    ----------
    names : sequence of str
    options : SolverOptions, dict or None
        Common options for all solvers (a SolverOptions or a dict; each solver takes the
        keys it knows, and a key no solver knows is refused), or a dict keyed by solver name
        of per-solver options (SolverOptions or dicts, unknown keys refused). None: defaults.

    Raises
    ------
    InvalidInputError
        For an unknown or uninstalled solver, an unknown option, an out-of-range value, or
        when the solvers would not share the :data:`FAIR_OPTIONS` they take.
    """
    names = list(names)
    if not names:
        raise InvalidInputError("give at least one solver")
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise InvalidInputError(f"solver(s) named twice: {', '.join(duplicated)}")
    infos = {name: solver_info(name) for name in names}
    per_solver = isinstance(options, Mapping) and bool(options) and set(options) <= set(names)
    if not per_solver and isinstance(options, Mapping) and "seed" in options:
        options = {**options, "seed": check_seed(options["seed"])}  # drawn once, shared
    if not per_solver:
        _check_common(_values(options or {}), infos)
    out: dict[str, SolverOptions] = {}
    for name, info in infos.items():
        given = options.get(name, {}) if per_solver else options or {}  # type: ignore[union-attr]
        if isinstance(given, info.cls.Options):
            out[name] = given
            continue
        values = _values(given)
        if not per_solver:
            values = {k: v for k, v in values.items() if k in info.option_names}
        out[name] = make_options(name, **values)
    _check_fair(out)
    return out


def _values(given: SolverOptions | Mapping[str, Any]) -> dict[str, Any]:
    return given.to_dict() if isinstance(given, SolverOptions) else dict(given)


def _check_common(values: Mapping[str, Any], infos: Mapping[str, Any]) -> None:
    known = {key for info in infos.values() for key in info.option_names}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidInputError(
            f"unknown option(s) {', '.join(unknown)} for solver(s) {', '.join(infos)}; valid: "
            f"{', '.join(sorted(known))}"
        )


def _check_fair(options: Mapping[str, SolverOptions]) -> None:
    for key in FAIR_OPTIONS:
        values = {n: getattr(o, key) for n, o in options.items() if hasattr(o, key)}
        if len(set(values.values())) > 1:
            raise InvalidInputError(
                f"a fair comparison needs one {key} for every solver, got "
                + ", ".join(f"{name}={value}" for name, value in values.items())
            )


def available_memory_bytes() -> int | None:
    """Memory the system can give this process now (Linux ``MemAvailable``), None if unknown."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def check_memory(options: Mapping[str, SolverOptions], search: SearchProblem) -> None:
    """Refuse, before anything runs, a run whose solvers would need more memory than is free.

    Raises
    ------
    InvalidInputError
        With the estimate, the memory available and the fix.
    """
    available = available_memory_bytes()
    if available is None:
        return
    for name, opts in options.items():
        need = solver_info(name).cls.memory_estimate_bytes(opts, search)
        if need > available:
            size = f" (pop_size {opts.pop_size})" if hasattr(opts, "pop_size") else ""
            raise InvalidInputError(
                f"solver {name!r}{size} would need about {need / 2**30:.1f} GiB of memory for "
                f"its pairwise sorting and crowding, but {available / 2**30:.1f} GiB are "
                "available; use a smaller population"
            )


def history_entry(solver: Solver, elapsed_s: float) -> dict[str, Any]:
    """Per-step record: best objective-1 value per count, elite, evaluations, runtime."""
    X, counts, F, CV = solver.front()
    entry: dict[str, Any] = {
        "generation": solver.generation,
        "n_evals": solver.n_evaluations,
        "runtime_s": elapsed_s,
    }
    feasible = CV <= 0
    best = {}
    for n in range(solver.problem.n_min, solver.problem.n_max + 1):
        sel = feasible & (counts == n)
        best[n] = float(F[sel, 0].min()) if sel.any() else float("nan")
    entry["best_by_count"] = best
    entry.update(solver.step_notes())
    elite = solver.problem.elite(F, counts, CV)
    if elite is not None:
        entry.update(
            elite_count=elite.count,
            elite_peb_m=elite.objective_m,
            elite_meets_threshold=elite.meets_threshold,
        )
        entry.update(solver.problem.elite_details(X[elite.index], elite.count))
    _LOG.debug(
        "%s step %d: %d evaluations, %.2f s; elite %s",
        solver.name, solver.generation, solver.n_evaluations, elapsed_s,
        "none" if elite is None else f"{elite.count} HAPS {elite.objective_m:.3f} m",
    )  # fmt: skip
    return entry


class _Run:
    """The solvers of one run, their histories and their own run times."""

    def __init__(self, search: SearchProblem, options: dict[str, SolverOptions]) -> None:
        self.search = search
        self.options = options
        self.solvers: dict[str, Solver] = {}
        self.history: dict[str, list[dict[str, Any]]] = {name: [] for name in options}
        self.elapsed_s: dict[str, float] = {}

    def start(self, warm_start: Any) -> None:
        """Every solver set up; the population-based ones on the shared first population."""
        self.search.warm_up()
        shared = None
        for name, options in self.options.items():
            t0 = time.perf_counter()
            solver = solver_info(name).cls(self.search, options)
            if solver.population_based:
                if shared is None:
                    shared = initial_population(
                        self.search, options.pop_size, options.seed, warm_start
                    )
                solver.initialize(shared[0].copy(), shared[1].copy())
            else:
                solver.initialize()
            self.solvers[name] = solver
            self.elapsed_s[name] = time.perf_counter() - t0

    def restore(self, resume: Checkpoint) -> None:
        """Every solver rebuilt from a checkpoint of the same run."""
        check_resumable(resume, self.options)
        self.search.warm_up()
        for name, options in self.options.items():
            result = resume.results[name]
            t0 = time.perf_counter()
            solver = solver_info(name).cls(self.search, options)
            solver.set_state(resume.states[name])
            if solver.generation != result.generation:
                raise InvalidInputError(
                    f"the saved state of {name!r} is at step {solver.generation}, its result at "
                    f"{result.generation}; the checkpoint is inconsistent, start a new run"
                )
            self.solvers[name] = solver
            self.history[name] = list(result.history)
            self.elapsed_s[name] = float(result.wall_time_s) + time.perf_counter() - t0

    @property
    def generation(self) -> int:
        """Steps completed by every solver."""
        return min(solver.generation for solver in self.solvers.values())

    @property
    def done(self) -> bool:
        """Whether every solver has finished."""
        return all(solver.finished for solver in self.solvers.values())

    def round(self, on_step: StepCallback | None) -> bool:
        """One step of every solver that has not finished; False when a solver stopped
        within its step (asked to by ``should_stop``; its state is partial)."""
        for name, solver in self.solvers.items():
            if solver.finished:
                continue
            t0, before = time.perf_counter(), solver.generation
            solver.step()
            if solver.generation == before:
                self.elapsed_s[name] += time.perf_counter() - t0
                return False
            entry = history_entry(solver, self.elapsed_s[name] + time.perf_counter() - t0)
            self.history[name].append(entry)
            self.elapsed_s[name] += time.perf_counter() - t0
            if on_step is not None:
                on_step(solver, entry)
        return True

    def results(self) -> dict[str, Result]:
        """The Result of every solver now."""
        return {name: self._result(name, solver) for name, solver in self.solvers.items()}

    def checkpoint(self, status: str) -> Checkpoint:
        """Results and states of every solver now."""
        states = {name: solver.get_state() for name, solver in self.solvers.items()}
        return Checkpoint(self.results(), states, status)

    def _result(self, name: str, solver: Solver) -> Result:
        X, counts, F, CV = solver.front()
        positions, violations = self.search.decode(X, counts)
        status = "completed" if solver.finished else "interrupted"
        if status == "completed" and not np.any(CV <= 0):
            status = "no_feasible"
        return Result(
            solver=name,
            status=status,
            X=X,
            counts=counts,
            F=F,
            CV=CV,
            elite=self.search.elite(F, counts, CV),
            history=list(self.history[name]),
            options=solver.options.to_dict(),
            versions=versions(),
            wall_time_s=self.elapsed_s[name],
            n_evaluations=solver.n_evaluations,
            generation=solver.generation,
            positions=positions,
            violations=violations,
            population=FinalPopulation(*solver.population()),
        )


def check_resumable(resume: Checkpoint, options: Mapping[str, SolverOptions]) -> None:
    """Refuse to continue a checkpoint with other solvers or options.

    A resumed run keeps its recorded solvers (in order) and options; only ``generations``
    may grow, and every solver must be at the same step.

    Raises
    ------
    InvalidInputError
        Naming what differs.
    """
    names, recorded = list(options), list(resume.results)
    if names != recorded or set(resume.states) != set(names):
        raise InvalidInputError(
            f"the checkpoint holds solvers {', '.join(recorded)}, but the run asks for "
            f"{', '.join(names)}; resume with the recorded solvers"
        )
    steps = {name: int(r.generation) for name, r in resume.results.items()}
    if len(set(steps.values())) > 1:
        raise InvalidInputError(f"the checkpoint's solvers are at different steps: {steps}")
    for name, result in resume.results.items():
        _check_same_options(name, result, options[name])


def _check_same_options(name: str, result: Result, options: SolverOptions) -> None:
    recorded = {k: v for k, v in result.options.items() if k != "generations"}
    wanted = {k: v for k, v in options.to_dict().items() if k != "generations"}
    if recorded != wanted:
        keys = recorded.keys() | wanted.keys()
        changed = sorted(k for k in keys if recorded.get(k) != wanted.get(k))
        raise InvalidInputError(
            f"the options of {name!r} differ from the checkpoint's in {', '.join(changed)}; a "
            "resumed run keeps the recorded options (only generations may grow)"
        )
    planned = getattr(options, "generations", None)
    if planned is not None and result.generation > planned:
        raise InvalidInputError(
            f"the checkpoint of {name!r} is at generation {result.generation}, beyond the "
            f"{planned} generations asked for"
        )


def run(
    problem: Any,
    names: Sequence[str],
    options: SolverOptions | Mapping[str, Any] | None = None,
    *,
    warm_start: Any = None,
    on_step: StepCallback | None = None,
    should_stop: Callable[[], bool] | None = None,
    on_checkpoint: Callable[[Checkpoint], None] | None = None,
    checkpoint_every: int = 0,
    resume: Checkpoint | None = None,
    on_progress: Callable[[Solver, float], None] | None = None,
    checkpoint_every_s: float = 60.0,
    executor: Executor | None = None,
) -> dict[str, Result]:
    """Run several solvers side by side in fair-comparison mode (see the module notes).

    Parameters
    ----------
    problem : PlacementProblem or SearchProblem
    names : sequence of str
        Registered solvers, e.g. ``["asdnsga2", "nsga3", "mopso"]``.
    options : SolverOptions, dict or None
        Common or per-solver options (see :func:`solver_options`).
    warm_start : Result or sequence of (n, 3) ECEF arrays, optional
        Configurations that seed the shared first population (solvers that accept it only).
    on_step, should_stop, on_checkpoint : callable, optional
        See the module notes.
    checkpoint_every : int
        Also call ``on_checkpoint`` right after the start and every this many steps (0: only
        when stopped and at the end).
    resume : Checkpoint, optional
        Continue that run; the options must be the recorded ones except ``generations``.
    on_progress : callable, optional
        ``on_progress(solver, steps)`` with fractional steps, from solvers whose steps are
        long (see :class:`~hapsmodel.solvers.base.RunHooks`, which also hands them
        ``should_stop`` and a checkpoint save within a step).
    checkpoint_every_s : float
        Within a long step, call ``on_checkpoint`` at most this often (seconds), so a killed
        run resumes inside the step.
    executor : Executor, optional
        Where solvers may spread independent work (greedy: candidate chunks); this process
        by default. Results do not depend on it.

    Returns
    -------
    dict of str -> Result
        In the order of ``names``; statuses ``"interrupted"`` when ``should_stop`` ended it.

    Raises
    ------
    InvalidInputError
        For bad names, options, warm starts or checkpoints (before anything runs).
    """
    search = as_search_problem(problem)
    opts = solver_options(names, options)
    check_memory(opts, search)
    every = whole_number("checkpoint_every", checkpoint_every, 0)
    every_s = real_number("checkpoint_every_s", checkpoint_every_s)
    if not every_s >= 0.0:
        raise InvalidInputError(f"checkpoint_every_s must be >= 0 seconds, got {every_s}")
    periodic = every if on_checkpoint is not None else 0  # no periodic work without a receiver
    check_warm_start(list(opts), None if warm_start is None else "configurations")
    loop = _Run(search, opts)

    def save(status: str) -> dict[str, Result]:
        if on_checkpoint is None:  # nobody keeps the states: make only the results
            return loop.results()
        checkpoint = loop.checkpoint(status)
        on_checkpoint(checkpoint)
        return checkpoint.results

    if resume is None:
        loop.start(warm_start)
        if periodic:
            save("running")
    else:
        loop.restore(resume)
    within = ThrottledSave(save, every_s) if on_checkpoint is not None else None
    for solver in loop.solvers.values():
        solver.hooks = RunHooks(
            should_stop or solver.hooks.should_stop,
            within or solver.hooks.save,
            partial(on_progress, solver) if on_progress is not None else solver.hooks.progress,
            executor or solver.hooks.executor,
        )
    while not loop.done:
        whole = loop.round(on_step)
        if not whole or (should_stop is not None and should_stop() and not loop.done):
            return save("interrupted")
        if periodic and loop.generation % periodic == 0 and not loop.done:
            save("running")
    return save("completed")


def solve(
    problem: Any,
    name: str,
    *,
    warm_start: Any = None,
    on_step: StepCallback | None = None,
    **options: Any,
) -> Result:
    """Run solver ``name`` on a PlacementProblem (or a SearchProblem); return its Result.

    Keyword options are the solver's options (Table II defaults), e.g. ``seed=1,
    generations=200``; ``warm_start`` takes configurations (e.g. another solver's Result)
    that seed the first population of a solver that accepts them.
    """
    return run(problem, [name], {name: options}, warm_start=warm_start, on_step=on_step)[name]
