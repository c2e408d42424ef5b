"""pymoo baseline: pymoo's NSGA-II on the fixed-length encoding
(:mod:`~hapsmodel.solvers.baselines`), driven by its ask-and-tell interface.

``pymoo-nsga2`` builds :class:`pymoo.algorithms.moo.nsga2.NSGA2` on a
:class:`pymoo.core.problem.Problem` of ``n_var`` reals in the encoding's box with one
inequality constraint (the total violation, ``G <= 0``), with ``pop_size`` members, the run's
shared first population as its sampling, ``SBX(prob=p_c, eta=eta_c)`` (each variable of a
recombined pair with pymoo's default 0.5) and ``PM(prob=1, prob_var=p_m, eta=eta_m)`` (every
child goes through mutation, each variable mutated with probability ``p_m``); pymoo's defaults
otherwise: binary tournament by constraint violation, domination and crowding, survival by
rank and crowding, duplicate elimination. The first ``ask()`` gives the first population, each
later one a generation's offspring; the solver decodes, repairs and evaluates them in one
batch (:meth:`LibrarySolver.evaluate_vectors`), writes the repaired variables back into the
individuals, sets their objectives and violation through pymoo's evaluator (a
:class:`pymoo.problems.static.StaticProblem` holding the values) and ``tell()``\\ s them.

pymoo's duplicate elimination drops offspring equal to a member or to each other and mates
again (up to 100 times) to make them up, so a generation has ``pop_size`` offspring unless it
cannot find that many distinct ones; a first population with duplicates loses them too.

Determinism: pymoo draws every random number from the algorithm's ``random_state``, a numpy
Generator; the solver sets it to its own generator (``default_rng(seed)``, what pymoo makes of
the same seed), so the checkpoint's generator state is pymoo's. The checkpoint also holds the
population (variables, objectives, violations, rank and crowding, which the next tournament
reads), pymoo's iteration and evaluation counters; ``set_state`` builds a new algorithm and
gives it that population. pymoo is optional (a development extra): without it the registry
reports the solver as missing.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.solvers.baselines import LibrarySolver
from hapsmodel.solvers.registry import register

__all__ = ["PymooNSGA2"]


@register
class PymooNSGA2(LibrarySolver):
    """pymoo NSGA-II on the fixed-length encoding (see the module notes)."""

    name: ClassVar[str] = "pymoo-nsga2"
    requires: ClassVar[tuple[str, ...]] = ("pymoo",)
    extra: ClassVar[str] = "baselines"

    def _start(self, V: NDArray) -> None:
        """Build the algorithm with ``V`` as its sampling and evaluate its first population."""
        self._algorithm = self._new_algorithm(V)
        self._advance()

    def _advance(self) -> None:
        """One ask-evaluate-tell round (the first one evaluates the first population)."""
        infills = self._algorithm.ask()
        if infills is None:  # mating found no new offspring: pymoo ends; nothing to evaluate
            return
        V, F, CV = self.evaluate_vectors(infills.get("X"))
        infills.set("X", V)
        self._set_values(infills, F, CV)
        self._algorithm.tell(infills=infills)

    def _new_algorithm(self, V: NDArray) -> Any:
        """NSGA2 set up on the encoding's problem, drawing from the solver's generator."""
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.problem import Problem
        from pymoo.core.termination import NoTermination
        from pymoo.operators.crossover.sbx import SBX
        from pymoo.operators.mutation.pm import PM

        o, e = self.options, self.encoding
        problem = Problem(
            n_var=e.n_var, n_obj=self.problem.n_obj, n_ieq_constr=1, xl=e.lower, xu=e.upper
        )
        algorithm = NSGA2(
            pop_size=o.pop_size,
            sampling=np.array(V, float),
            crossover=SBX(prob=float(o.p_c), eta=float(o.eta_c)),
            mutation=PM(prob=1.0, prob_var=float(o.p_m), eta=float(o.eta_m)),
        )
        algorithm.setup(problem, termination=NoTermination(), seed=o.seed)
        algorithm.random_state = self.rng  # the same stream as default_rng(seed), checkpointed
        return algorithm

    def _set_values(self, population: Any, F: NDArray, CV: NDArray) -> None:
        """Objectives and violations into a pymoo population, through pymoo's evaluator."""
        from pymoo.problems.static import StaticProblem

        static = StaticProblem(self._algorithm.problem, F=F, G=CV.reshape(-1, 1))
        self._algorithm.evaluator.eval(static, population)

    # ------------------------------------------------------------------ LibrarySolver hooks

    def _library_population(self) -> tuple[NDArray, NDArray, NDArray]:
        """pymoo's current population."""
        X, F, CV = self._algorithm.pop.get("X", "F", "CV")
        return X, F, CV.reshape(-1)

    def _library_state(self) -> dict[str, Any]:
        """The population with its rank and crowding, and pymoo's counters."""
        pop = self._algorithm.pop
        X, F, CV, rank, crowding = pop.get("X", "F", "CV", "rank", "crowding")
        return {
            "population_V": np.array(X, float),
            "population_F": np.array(F, float),
            "population_CV": np.array(CV, float).reshape(-1),
            "population_rank": np.array(rank, np.int64).reshape(-1),
            "population_crowding": np.array(crowding, float).reshape(-1),
            "n_iter": int(self._algorithm.n_iter),
            "n_eval": int(self._algorithm.evaluator.n_eval),
        }

    def _restore_library(self, library: dict[str, Any]) -> None:
        """A new algorithm, initialized, holding the saved population and counters."""
        from pymoo.core.population import Population

        V = np.asarray(library["population_V"], float).reshape(-1, self.encoding.n_var)
        F = np.asarray(library["population_F"], float).reshape(len(V), self.problem.n_obj)
        CV = np.asarray(library["population_CV"], float).reshape(len(V))
        self._algorithm = self._new_algorithm(V)
        pop = Population.new("X", V)
        self._set_values(pop, F, CV)
        rank = np.asarray(library["population_rank"], np.int64).reshape(len(V))
        crowding = np.asarray(library["population_crowding"], float).reshape(len(V))
        pop.set("rank", rank, "crowding", crowding)
        self._algorithm.pop = pop
        self._algorithm.is_initialized = True
        self._algorithm.n_iter = int(library["n_iter"])
        self._algorithm.evaluator.n_eval = int(library["n_eval"])
