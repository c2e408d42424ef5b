"""Platypus baselines: NSGA-II, NSGA-III, OMOPSO and SMPSO of Platypus on the fixed-length
encoding (:mod:`~hapsmodel.solvers.baselines`).

Each solver builds the library's algorithm on a :class:`platypus.Problem` of ``n_var`` reals
(the encoding's box) with one inequality constraint (the total violation, ``<= 0``), seeds it
with the run's shared first population through :class:`platypus.InjectedPopulation` and makes
one library ``step()`` per generation (the first one, the library's initialization, evaluates
the first population). What each uses of :class:`~hapsmodel.solvers.first_population.
PopulationOptions` (``pop_size`` is always the population or swarm size, and ``generations``
the number of steps after the first):

* ``platypus-nsga2`` - :class:`platypus.NSGAII` with ``GAOperator(SBX(p_c, eta_c), PM(p_m,
  eta_m))``: SBX recombines a pair with probability ``p_c`` (each variable then with the
  library's fixed 0.5), PM mutates each variable with probability ``p_m``; binary tournament
  by Pareto dominance with constraints, survival by rank and crowding.
* ``platypus-nsga3`` - :class:`platypus.NSGAIII` with the same operator; Das-Dennis reference
  points of :func:`~hapsmodel.solvers.shared.default_partitions` (``pop_size`` points for two
  objectives) and the population size set to ``pop_size`` (the library would round the
  number of points up to a multiple of 4).
* ``platypus-omopso`` - :class:`platypus.OMOPSO` with ``p_m`` as its mutation probability per
  variable (a third of the swarm gets its uniform mutation, a third its non-uniform one, with
  the library's perturbation 0.5 and ``max_iterations = generations``); the leaders are
  ``pop_size`` members truncated by crowding; the library's own coefficients (inertia and
  accelerations drawn per particle). Ignores ``p_c``, ``eta_c`` and ``eta_m``. Its
  epsilon-dominance archive (epsilon 0.01 per objective) is the library's result, which no
  step reads; the solver's Pareto set is its own archive of every evaluation.
* ``platypus-smpso`` - :class:`platypus.SMPSO` with ``PM(p_m, eta_m)`` on every sixth particle
  (the library's rule), constriction and velocity bounds of the library. Ignores ``p_c`` and
  ``eta_c``.

Evaluation: the algorithms evaluate through ``evaluate_all``, which is overridden to hand all
the solutions it gets to the solver at once (one :meth:`LibrarySolver.evaluate_vectors`
batch: decode, repair, evaluate, write back). Platypus counts every solution it passes there
in ``nfe``, also a child that crossover and mutation left unchanged (it keeps its parent's
values); those are evaluated again too, to the same values, so a generation costs
``pop_size`` evaluations, as the library counts it and as our own solvers spend.

Determinism: Platypus draws from the global :mod:`random` module and has no way to pass a
private generator, so each solver keeps its own state (seeded ``random.Random(seed)``),
installs it for the duration of each library step and puts the caller's state back
afterwards: solvers side by side stay independent and each run is reproducible. The state
(the Mersenne Twister words and the cached Gaussian) is part of the checkpoint, with the
library's populations (variables, objectives, violations; the leaders' crowding, the
velocities, NSGA-III's ideal point) and its ``nfe``, from which ``set_state`` rebuilds the
algorithm.
"""

from __future__ import annotations

import functools
import random
from collections.abc import Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.solvers.base import SolverOptions
from hapsmodel.solvers.baselines import LibrarySolver
from hapsmodel.solvers.registry import register
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.solvers.shared import default_partitions

if TYPE_CHECKING:
    from platypus import Algorithm, GAOperator, InjectedPopulation, Problem, Solution

__all__ = ["PlatypusNSGA2", "PlatypusNSGA3", "PlatypusOMOPSO", "PlatypusSMPSO"]

OMOPSO_EPSILON = 0.01
"""Box size per objective of OMOPSO's epsilon-dominance archive (not read by the search)."""


@functools.cache
def _library() -> SimpleNamespace:
    """Platypus, imported on first use (``pip install "hapsmodel[baselines]"``), with its
    algorithms evaluated in batches: each one's ``evaluate_all`` gives every solution to
    ``evaluate_batch`` in one call and counts them in ``nfe`` (as the library does)."""
    import platypus

    def evaluate_all(self: Any, solutions: list[Solution]) -> None:
        solutions = list(solutions)
        self.evaluate_batch(solutions)
        self.nfe += len(solutions)

    batched = {
        name: type(f"_{name}", (getattr(platypus, name),), {"evaluate_all": evaluate_all})
        for name in ("NSGAII", "NSGAIII", "OMOPSO", "SMPSO")
    }
    return SimpleNamespace(platypus=platypus, **batched)


def _random_arrays(state: tuple) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """A :func:`random.getstate` tuple as its words and its cached Gaussian (NaN: none)."""
    _, words, gauss = state
    return np.array(words, np.int64), np.array([np.nan if gauss is None else gauss])


def _random_tuple(words: NDArray, gauss: NDArray) -> tuple:
    """Inverse of :func:`_random_arrays`."""
    cached = float(np.asarray(gauss).reshape(-1)[0])
    words = tuple(int(w) for w in np.asarray(words).reshape(-1))
    return (random.Random.VERSION, words, None if np.isnan(cached) else cached)


def _fill(solution: Solution, variables: list, objectives: list, violation: float) -> None:
    """Set an evaluated solution's values as :meth:`platypus.Problem.__call__` would."""
    solution.variables[:] = variables
    solution.objectives[:] = objectives
    solution.constraints[:] = [violation]
    solution.constraint_violation = violation
    solution.feasible = violation == 0.0
    solution.evaluated = True


class PlatypusSolver(LibrarySolver):
    """Base of the Platypus baselines (see the module notes).

    Subclasses give the algorithm (:meth:`_build`) and the solution lists of its state
    (:meth:`_lists`, :meth:`_set_lists`, plus :meth:`_extra_state` / :meth:`_set_extra` for
    other arrays).
    """

    requires: ClassVar[tuple[str, ...]] = ("platypus",)
    extra: ClassVar[str] = "baselines"
    LISTS: ClassVar[tuple[str, ...]] = ("population",)
    """Names of the solution lists of :meth:`_lists`, the population (or swarm) first."""

    def __init__(self, problem: SearchProblem, options: SolverOptions) -> None:
        super().__init__(problem, options)
        e = self.encoding
        lib = _library().platypus
        self._problem = lib.Problem(e.n_var, problem.n_obj, 1)
        bounds = zip(e.lower.tolist(), e.upper.tolist(), strict=True)
        self._problem.types[:] = [lib.Real(lo, hi) for lo, hi in bounds]
        self._problem.constraints[:] = "<=0"
        self._random = random.Random(self.options.seed).getstate()

    def _build(self, problem: Problem, generator: InjectedPopulation) -> Algorithm:
        """The library's algorithm on ``problem``, first population from ``generator``."""
        raise NotImplementedError

    def _lists(self) -> dict[str, list[Solution]]:
        """The algorithm's solution lists that make up its state (the population first)."""
        raise NotImplementedError

    def _set_lists(self, lists: dict[str, list[Solution]]) -> None:
        """Put restored solution lists into a freshly built algorithm."""
        raise NotImplementedError

    def _extra_state(self) -> dict[str, NDArray]:
        """Arrays of the algorithm's state besides its solutions (none by default)."""
        return {}

    def _set_extra(self, library: dict[str, Any]) -> None:
        """Restore :meth:`_extra_state` arrays (nothing by default)."""


    # ------------------------------------------------------------------ driving the library

    def _start(self, V: NDArray) -> None:
        """Build the algorithm on the first vectors and run its initialization step."""
        first = [self._solution(v) for v in V.tolist()]
        # InjectedPopulation hands its solutions out last first: reversed, the library's
        # population is in the order of the run's first population
        self._algorithm = self._new_algorithm(_library().platypus.InjectedPopulation(first[::-1]))
        self._advance()

    def _advance(self) -> None:
        """One library step under the solver's own random state."""
        with self._own_random():
            self._algorithm.step()

    def _new_algorithm(self, generator: InjectedPopulation) -> Algorithm:
        algorithm = self._build(self._problem, generator)
        algorithm.evaluate_batch = self._evaluate_solutions
        return algorithm

    @contextmanager
    def _own_random(self) -> Iterator[None]:
        """The global :mod:`random` state is the solver's inside, the caller's outside."""
        outside = random.getstate()
        random.setstate(self._random)
        try:
            yield
        finally:
            self._random = random.getstate()
            random.setstate(outside)

    def _evaluate_solutions(self, solutions: list[Solution]) -> None:
        """Evaluate solutions in one batch and write the results (and repairs) into them."""
        V = np.array([s.variables[:] for s in solutions], float).reshape(-1, self.encoding.n_var)
        V, F, CV = self.evaluate_vectors(V)
        for s, v, f, cv in zip(solutions, V.tolist(), F.tolist(), CV.tolist(), strict=True):
            _fill(s, v, f, cv)

    def _solution(self, variables: list[float]) -> Solution:
        """An unevaluated solution of the library's problem."""
        solution = _library().platypus.Solution(self._problem)
        solution.variables[:] = variables
        return solution

    def _solutions(self, V: NDArray, F: NDArray, CV: NDArray) -> list[Solution]:
        """Evaluated solutions from arrays (a restored list)."""
        V = np.asarray(V, float).reshape(-1, self.encoding.n_var)
        F = np.asarray(F, float).reshape(len(V), self.problem.n_obj)
        CV = np.asarray(CV, float).reshape(len(V))
        out = []
        for v, f, cv in zip(V.tolist(), F.tolist(), CV.tolist(), strict=True):
            solution = _library().platypus.Solution(self._problem)
            _fill(solution, v, f, cv)
            out.append(solution)
        return out

    def _arrays(self, solutions: list[Solution]) -> tuple[NDArray, NDArray, NDArray]:
        """Variables, objectives and violations of solutions."""
        V = np.array([s.variables[:] for s in solutions], float).reshape(-1, self.encoding.n_var)
        F = np.array([s.objectives[:] for s in solutions], float).reshape(-1, self.problem.n_obj)
        return V, F, np.array([s.constraint_violation for s in solutions], float)

    # ------------------------------------------------------------------ LibrarySolver hooks

    def _library_population(self) -> tuple[NDArray, NDArray, NDArray]:
        """The population (the swarm for the particle swarms)."""
        return self._arrays(self._lists()[self.LISTS[0]])

    def _library_state(self) -> dict[str, Any]:
        """Random state, ``nfe``, the solution lists as arrays and the extra arrays."""
        words, gauss = _random_arrays(self._random)
        state: dict[str, Any] = {
            "nfe": int(self._algorithm.nfe),
            "random_words": words,
            "random_gauss": gauss,
        }
        for name, solutions in self._lists().items():
            state[f"{name}_V"], state[f"{name}_F"], state[f"{name}_CV"] = self._arrays(solutions)
        state.update(self._extra_state())
        return state

    def _restore_library(self, library: dict[str, Any]) -> None:
        """A new algorithm holding the saved lists, counters and random state."""
        self._random = _random_tuple(library["random_words"], library["random_gauss"])
        random.Random().setstate(self._random)  # refuses a damaged state now, not later
        self._algorithm = self._new_algorithm(_library().platypus.InjectedPopulation([]))
        lists = {
            name: self._solutions(library[f"{name}_V"], library[f"{name}_F"], library[f"{name}_CV"])
            for name in self.LISTS
        }
        self._set_lists(lists)
        restored = self._lists()
        if any(len(restored[name]) != len(lists[name]) for name in self.LISTS):
            raise ValueError("a restored archive did not keep every saved member")
        self._algorithm.nfe = int(library["nfe"])
        self._set_extra(library)


def _ga_operator(options: Any) -> GAOperator:
    """SBX(p_c, eta_c) then PM(p_m, eta_m); floats, since Platypus divides an int PM
    probability by the number of variables."""
    o, lib = options, _library().platypus
    crossover = lib.SBX(float(o.p_c), float(o.eta_c))
    return lib.GAOperator(crossover, lib.PM(float(o.p_m), float(o.eta_m)))


@register
class PlatypusNSGA2(PlatypusSolver):
    """Platypus NSGA-II on the fixed-length encoding (see the module notes)."""

    name: ClassVar[str] = "platypus-nsga2"

    def _build(self, problem: Problem, generator: InjectedPopulation) -> Algorithm:
        """NSGAII with SBX and PM of the options."""
        o = self.options
        return _library().NSGAII(problem, o.pop_size, generator=generator, variator=_ga_operator(o))

    def _lists(self) -> dict[str, list[Solution]]:
        """The population."""
        return {"population": self._algorithm.population}

    def _set_lists(self, lists: dict[str, list[Solution]]) -> None:
        """The population."""
        self._algorithm.population = lists["population"]


@register
class PlatypusNSGA3(PlatypusNSGA2):
    """Platypus NSGA-III on the fixed-length encoding (see the module notes)."""

    name: ClassVar[str] = "platypus-nsga3"

    def _build(self, problem: Problem, generator: InjectedPopulation) -> Algorithm:
        """NSGAIII with the default partitions and ``pop_size`` members."""
        o = self.options
        divisions = default_partitions(self.problem.n_obj, o.pop_size)
        variator = _ga_operator(o)
        algorithm = _library().NSGAIII(problem, divisions, generator=generator, variator=variator)
        algorithm.population_size = o.pop_size
        return algorithm

    def _extra_state(self) -> dict[str, NDArray]:
        """The ideal point (kept across generations by the library)."""
        return {"ideal_point": np.array(self._algorithm.ideal_point, float)}

    def _set_extra(self, library: dict[str, Any]) -> None:
        """The ideal point."""
        ideal = np.asarray(library["ideal_point"], float).reshape(self.problem.n_obj)
        self._algorithm.ideal_point = ideal.tolist()


class _PlatypusSwarm(PlatypusSolver):
    """The state of Platypus's particle swarms: particles, local bests, leaders (with their
    crowding distances) and velocities."""

    LISTS: ClassVar[tuple[str, ...]] = ("particles", "local_best", "leaders")

    def _lists(self) -> dict[str, list[Solution]]:
        """Particles, local bests and leaders."""
        a = self._algorithm
        return {"particles": a.particles, "local_best": a.local_best, "leaders": list(a.leaders)}

    def _set_lists(self, lists: dict[str, list[Solution]]) -> None:
        """Particles, local bests, and the leaders archive made as the library's
        ``initialize`` makes it."""
        a = self._algorithm
        a.particles, a.local_best = lists["particles"], lists["local_best"]
        a.leaders = _library().platypus.FitnessArchive(
            a.fitness, larger_preferred=a.larger_preferred, getter=a.fitness_getter
        )
        a.leaders += lists["leaders"]  # mutually non-dominated: all kept, in order

    def _extra_state(self) -> dict[str, NDArray]:
        """Velocities and the leaders' crowding distances (read by leader selection)."""
        a = self._algorithm
        return {
            "velocities": np.array(a.velocities, float).reshape(-1, self.encoding.n_var),
            "leaders_crowding": np.array([s.crowding_distance for s in a.leaders], float),
        }

    def _set_extra(self, library: dict[str, Any]) -> None:
        """Velocities and the leaders' crowding distances."""
        a = self._algorithm
        velocities = np.asarray(library["velocities"], float)
        a.velocities = velocities.reshape(len(a.particles), self.encoding.n_var).tolist()
        crowding = np.asarray(library["leaders_crowding"], float).tolist()
        for leader, distance in zip(a.leaders, crowding, strict=True):
            leader.crowding_distance = distance


@register
class PlatypusOMOPSO(_PlatypusSwarm):
    """Platypus OMOPSO on the fixed-length encoding (see the module notes)."""

    name: ClassVar[str] = "platypus-omopso"
    LISTS: ClassVar[tuple[str, ...]] = (*_PlatypusSwarm.LISTS, "archive")

    def _build(self, problem: Problem, generator: InjectedPopulation) -> Algorithm:
        """OMOPSO with ``p_m`` as its mutation probability."""
        o = self.options
        return _library().OMOPSO(
            problem,
            [OMOPSO_EPSILON] * self.problem.n_obj,
            swarm_size=o.pop_size,
            leader_size=o.pop_size,
            generator=generator,
            mutation_probability=float(o.p_m),
            max_iterations=int(o.generations),
        )

    def _lists(self) -> dict[str, list[Solution]]:
        """The swarm's lists and the epsilon-dominance archive."""
        return {**super()._lists(), "archive": list(self._algorithm.archive)}

    def _set_lists(self, lists: dict[str, list[Solution]]) -> None:
        """The swarm's lists and the archive (empty in a new algorithm)."""
        super()._set_lists(lists)
        self._algorithm.archive += lists["archive"]


@register
class PlatypusSMPSO(_PlatypusSwarm):
    """Platypus SMPSO on the fixed-length encoding (see the module notes)."""

    name: ClassVar[str] = "platypus-smpso"

    def _build(self, problem: Problem, generator: InjectedPopulation) -> Algorithm:
        """SMPSO with PM(p_m, eta_m)."""
        o = self.options
        return _library().SMPSO(
            problem,
            swarm_size=o.pop_size,
            leader_size=o.pop_size,
            generator=generator,
            max_iterations=int(o.generations),
            mutate=_library().platypus.PM(float(o.p_m), float(o.eta_m)),
        )
