"""The solver contract: base options and the :class:`Solver` every backend derives from.

A solver works on a :class:`~hapsmodel.solvers.search.SearchProblem` in *steps*: a generation
for the metaheuristics, one added HAPS for a greedy search, one round of whatever a solver
does. The run loop (:mod:`hapsmodel.solvers.run`) calls :meth:`Solver.initialize` once, then
:meth:`Solver.step` until :attr:`Solver.finished`, reading :meth:`Solver.front` (the current
Pareto set) after every step for the history and at the end for the Result. It never looks
inside a solver beyond that, so a solver need not be population-based or generational.

What a solver declares about itself (class attributes, read by the registry and the CLI):
``population_based`` (it starts from the shared first population of the run's seed and
takes ``pop_size``), ``accepts_warm_start`` (configurations may seed that population),
``handles_user_constraints`` (it respects the problem's user CasADi constraints),
``requires`` (optional packages it imports, installed by the hapsmodel ``extra``) and
``seed_matters`` (its result depends on the
seed; a comparison runs a deterministic search once).

Checkpoints: :meth:`Solver.get_state` returns the attributes named in ``STATE`` (numpy
arrays; ``INT_STATE`` among them are restored as int64), the Generator state, the counters and
the timings; :meth:`Solver.set_state` restores them so that a resumed run continues
bit-identically. The step history belongs to the run loop and the result file, not to the
state.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import Executor, InProcess
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.validation import real_number, whole_number  # re-exported for the solvers

__all__ = [
    "RunHooks",
    "Solver",
    "SolverOptions",
    "ThrottledSave",
    "check_seed",
    "real_number",
    "whole_number",
]

_SEED_MAX = 2**63 - 1


def check_seed(seed: Any) -> int:
    """The seed as a non-negative 64-bit integer, or an InvalidInputError saying so.

    An int is taken as it is. A ``numpy.random.Generator``, a ``numpy.random.SeedSequence`` or
    None (fresh entropy) is drawn once into such an integer, which is what the run records:
    the run can be repeated with it.
    """
    if seed is None:
        seed = np.random.SeedSequence()
    if isinstance(seed, np.random.SeedSequence):
        return int(seed.generate_state(1, np.uint64)[0]) & _SEED_MAX
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, _SEED_MAX, endpoint=True))
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InvalidInputError(
            "seed must be a whole number in 0..2**63-1, a numpy Generator or SeedSequence, or "
            f"None, got {seed!r}"
        )
    if not 0 <= int(seed) <= _SEED_MAX:
        raise InvalidInputError(f"seed must lie in 0..2**63-1, got {seed}")
    return int(seed)


@dataclass(frozen=True)
class SolverOptions:
    """Options every solver has.

    Attributes
    ----------
    seed : int
        Seed of the solver's random numbers (and of the run's shared first population); a
        numpy Generator, SeedSequence or None given here is drawn once into the int recorded
        (:func:`check_seed`).
    max_evaluations : int or None
        Evaluation budget: the run loop stops the solver after the step that reaches it.
        None: the solver's own stopping rule only (e.g. its number of generations).
    """

    seed: int = 0
    max_evaluations: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", check_seed(self.seed))
        budget = self.max_evaluations
        if budget is not None and (isinstance(budget, bool) or int(budget) < 1):
            raise InvalidInputError(f"max_evaluations must be >= 1 (or None), got {budget}")

    def to_dict(self) -> dict[str, Any]:
        """Plain values (for result files)."""
        return asdict(self)


def _never() -> bool:
    return False


def _nothing(*_: Any) -> None:
    return None


@dataclass
class RunHooks:
    """What the run loop offers a solver whose steps are long (e.g. one greedy step over
    14.4 M candidates): ``should_stop()`` (the run was asked to stop: end the step early and
    keep its partial state in ``STATE``), ``save()`` (a point within the step where a
    checkpoint may be written; the run loop writes one when its time interval has passed)
    and ``progress(steps)`` (steps done so far, fractional within a step). The defaults do
    nothing; the run loop sets them."""

    should_stop: Callable[[], bool] = _never
    save: Callable[[], None] = _nothing
    progress: Callable[[float], None] = _nothing
    executor: Executor = field(default_factory=InProcess)


class ThrottledSave:
    """The run loop's ``save`` hook for long steps: ``save("running")`` once ``every_s``
    seconds have passed since the last one written within a step."""

    def __init__(self, save: Callable[[str], Any], every_s: float) -> None:
        self.save, self.every_s, self.last = save, every_s, time.monotonic()

    def __call__(self) -> None:
        if time.monotonic() - self.last >= self.every_s:
            self.save("running")
            self.last = time.monotonic()


class Solver:
    """Base class of every solver (see the module notes for the contract).

    Subclasses set ``name`` and ``Options``, their capabilities, ``STATE``, and implement
    :meth:`initialize`, :meth:`step`, :meth:`front` and :attr:`total_steps`.

    Attributes
    ----------
    problem : SearchProblem
    options : SolverOptions
    rng : numpy.random.Generator
        Seeded by ``options.seed``.
    generation : int
        Steps completed.
    n_evaluations : int
    timings : dict of str -> float
        Cumulative seconds; ``evaluation_s`` is kept by :meth:`evaluate`, subclasses add
        their own phases.
    """

    name: ClassVar[str] = ""
    Options: ClassVar[type[SolverOptions]] = SolverOptions
    population_based: ClassVar[bool] = False
    accepts_warm_start: ClassVar[bool] = False
    handles_user_constraints: ClassVar[bool] = True
    requires: ClassVar[tuple[str, ...]] = ()
    extra: ClassVar[str] = ""  # the hapsmodel extra that installs ``requires``
    seed_matters: ClassVar[bool] = True
    STATE: ClassVar[tuple[str, ...]] = ()
    INT_STATE: ClassVar[tuple[str, ...]] = ()

    def __init__(self, problem: SearchProblem, options: SolverOptions) -> None:
        if not isinstance(options, self.Options):
            options = self.Options(**options.to_dict())
        self.problem = problem
        self.options = options
        self.rng = np.random.default_rng(options.seed)
        self.generation = 0
        self.n_evaluations = 0
        self.timings: dict[str, float] = {"evaluation_s": 0.0}
        self.hooks = RunHooks()

    # ------------------------------------------------------------------ the contract

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Set up before the first step; population-based solvers get the first population."""
        raise NotImplementedError

    def step(self) -> None:
        """Run one step (one generation)."""
        raise NotImplementedError

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The current Pareto set (X, counts, F, CV)."""
        raise NotImplementedError

    def step_notes(self) -> dict[str, Any]:
        """Figures of the step just completed that only this solver has, recorded in its
        history entry beside the common ones (none by default)."""
        return {}

    def population(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The whole current population (X, counts, F, CV), copies; the Pareto set for a
        solver without one."""
        return self.front()

    @property
    def total_steps(self) -> int:
        """Steps the solver plans to make (e.g. its generations)."""
        raise NotImplementedError

    @property
    def finished(self) -> bool:
        """Whether the solver has made its planned steps or used its evaluation budget."""
        budget = self.options.max_evaluations
        spent = budget is not None and self.n_evaluations >= budget
        return spent or self.generation >= self.total_steps

    @classmethod
    def memory_estimate_bytes(cls, options: SolverOptions, problem: SearchProblem) -> int:
        """Peak working memory the solver will need beyond the problem's (0: negligible)."""
        return 0

    # ------------------------------------------------------------------ shared services

    def evaluate(self, X: NDArray, counts: NDArray) -> tuple[NDArray, NDArray]:
        """Objectives and violations of a population, counted and timed."""
        t0 = time.perf_counter()
        F, CV = self.problem.evaluate(X, counts)
        self.n_evaluations += len(counts)
        self.timings["evaluation_s"] += time.perf_counter() - t0
        return np.asarray(F, float), np.asarray(CV, float).reshape(-1)

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically (a deep copy)."""
        state: dict[str, Any] = {k: np.array(getattr(self, k)) for k in self.STATE}
        state.update(
            rng_state=copy.deepcopy(self.rng.bit_generator.state),
            generation=self.generation,
            n_evaluations=self.n_evaluations,
            timings=dict(self.timings),
        )
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output.

        Raises
        ------
        InvalidInputError
            If an item is missing.
        """
        missing = [k for k in (*self.STATE, "rng_state", "generation") if k not in state]
        if missing:
            raise InvalidInputError(
                f"the saved state of solver {self.name!r} lacks {', '.join(missing)}; it was "
                "not written by this solver"
            )
        for k in self.STATE:
            value = np.array(state[k])
            setattr(self, k, value.astype(np.int64) if k in self.INT_STATE else value)
        try:
            self.rng.bit_generator.state = copy.deepcopy(state["rng_state"])
        except (TypeError, ValueError, KeyError) as err:
            raise InvalidInputError(
                f"the saved random-generator state of solver {self.name!r} is unusable ({err}); "
                "the checkpoint is damaged, start a new run"
            ) from None
        self.generation = int(state["generation"])
        self.n_evaluations = int(state.get("n_evaluations", 0))
        self.timings = dict(state.get("timings", self.timings))
        self._check_population_arrays()

    def _check_population_arrays(self) -> None:
        """Restored ``<prefix>X``, ``<prefix>counts``, ``<prefix>F`` and ``<prefix>CV`` fit the
        problem: (K, n_max, block_dim), (K,) in [n_min, n_max], (K, n_obj), (K,)."""
        p = self.problem
        for prefix in {k[: -len("counts")] for k in self.STATE if k.endswith("counts")}:
            counts = getattr(self, prefix + "counts")
            k = len(counts) if counts.ndim == 1 else -1
            expected = {
                "X": (k, p.n_max, p.block_dim),
                "F": (k, p.n_obj),
                "CV": (k,),
            }
            bad = [
                f"{prefix}{name} {getattr(self, prefix + name).shape} (expected {shape})"
                for name, shape in expected.items()
                if prefix + name in self.STATE and getattr(self, prefix + name).shape != shape
            ]
            if k < 0 or bad or (k and not (p.n_min <= counts.min() <= counts.max() <= p.n_max)):
                raise InvalidInputError(
                    f"the saved state of solver {self.name!r} does not fit the problem: "
                    f"{', '.join(bad) or f'{prefix}counts outside {p.n_min}..{p.n_max}'}; the "
                    "checkpoint is damaged or of another problem, start a new run"
                )
