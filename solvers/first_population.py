"""The shared first population and random trigger sequences of a fair comparison.

Every population-based solver of a run starts from the same first population
(:func:`initial_population` of the run's seed, optionally seeded with warm-start
configurations) and, because every solver gets the same seed and options, draws the same
crossover and mutation trigger sequences (:func:`crossover_triggers`,
:func:`mutation_triggers`): differences between them come from their selection and
variation rules, not from luck.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.base import SolverOptions
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.validation import one_of, real_number, whole_number

__all__ = [
    "MUTATION_RULES",
    "PopulationOptions",
    "TriggeredOptions",
    "crossover_triggers",
    "initial_population",
    "mutation_triggers",
    "pairwise_memory_bytes",
]


MUTATION_RULES = ("pair", "variable")


@dataclass(frozen=True)
class PopulationOptions(SolverOptions):
    """Options of the population-based metaheuristics; defaults are the method's Table II.

    Attributes
    ----------
    generations : int
        Generations after the initial population (which is not counted): the run makes
        ``pop_size * (generations + 1)`` evaluations.
    pop_size : int
        Even, >= 4.
    p_c, p_m : float
        Crossover and mutation probabilities.
    eta_c, eta_m : float
        Distribution indices of SBX and polynomial mutation.
    """

    generations: int = 200
    pop_size: int = 100
    p_c: float = 0.9
    p_m: float = 0.1
    eta_c: float = 20.0
    eta_m: float = 20.0

    def __post_init__(self) -> None:
        super().__post_init__()
        whole_number("generations", self.generations, 1)
        if whole_number("pop_size", self.pop_size, 4) % 2:
            raise InvalidInputError(f"pop_size must be an even number >= 4, got {self.pop_size}")
        for name in ("p_c", "p_m"):
            if not 0.0 <= real_number(name, getattr(self, name)) <= 1.0:
                raise InvalidInputError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        for name in ("eta_c", "eta_m"):
            if not real_number(name, getattr(self, name)) > 0.0:
                raise InvalidInputError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class TriggeredOptions(PopulationOptions):
    """Options of the solvers that draw the run's shared mutation triggers (the genetic ones
    and MOPSO; library baselines mutate by their own rules).

    Attributes
    ----------
    mutation_rule : str
        ``"pair"`` (the method's: one trigger ``rand < p_m`` per mating pair - per particle
        for MOPSO - then each variable of a triggered child mutates with the operator's
        per-variable probability) or ``"variable"`` (every variable of every child triggered
        with ``p_m`` on its own, our earlier reading, whose intensity grows with the count);
        see :func:`mutation_triggers`.
    """

    mutation_rule: str = "pair"

    def __post_init__(self) -> None:
        super().__post_init__()
        one_of("mutation_rule", self.mutation_rule, MUTATION_RULES)


def crossover_triggers(seed: int, generation: int, n_pairs: int, p_c: float) -> NDArray:
    """Which mating pairs recombine in a generation (shared by solvers in fair comparison)."""
    return np.random.default_rng([int(seed), int(generation), 1]).random(n_pairs) < p_c


def mutation_triggers(
    seed: int,
    generation: int,
    pop_size: int,
    n_max: int,
    p_m: float,
    rule: str = "pair",
    group: int = 2,
    fixed_count: bool = False,
) -> NDArray:
    """Which variables of which children mutate in a generation, (pop_size, n_max) bool
    (column 0 the count, column ``1 + j`` block ``j``; the caller passes ``n_max`` columns).

    ``rule="pair"`` (the method's): one draw ``rand < p_m`` per group of ``group``
    consecutive children (a mating pair: 2; a MOPSO particle: 1) decides whether they
    mutate; each variable of a triggered child then mutates with probability ``1 / k``, the
    polynomial operator's per-variable probability over the ``k`` mutable variables of the
    encoding (one variable on average for a full-length child): ``k = n_max`` columns, or
    ``n_max - 1`` with ``fixed_count`` (n_min == n_max: the count cannot mutate, column 0
    stays False). ``rule="variable"``: every variable of every child with ``p_m``
    independently.
    """
    rng = np.random.default_rng([int(seed), int(generation), 2])
    if rule == "variable":
        return rng.random((pop_size, n_max)) < p_m
    hit = np.repeat(rng.random(-(-pop_size // group)) < p_m, group)[:pop_size]
    mutable = n_max - 1 if fixed_count and n_max > 1 else n_max
    out = hit[:, None] & (rng.random((pop_size, n_max)) < 1.0 / mutable)
    if fixed_count and n_max > 1:
        out[:, 0] = False
    return out


def initial_population(
    problem: SearchProblem, pop_size: int, seed: int, warm_start: Any = None
) -> tuple[NDArray, NDArray]:
    """The shared first population: counts uniform in [n_min, n_max], blocks drawn by
    :meth:`SearchProblem.sample_blocks` (for HAPS: uniform over the feasible cone by sky
    area), repaired. Depends only on the seed (and the warm start), so every solver of a run
    starts from it.

    Parameters
    ----------
    problem : SearchProblem
    pop_size, seed : int
    warm_start : optional
        Configurations the problem can encode (:meth:`SearchProblem.encode`, e.g. a Result
        or a list of ECEF arrays): they replace the first members (at most ``pop_size``).
    """
    rng = np.random.default_rng([int(seed), 0, 0])
    counts = rng.integers(problem.n_min, problem.n_max + 1, pop_size).astype(np.int64)
    X = problem.sample_blocks(rng, (pop_size, problem.n_max))
    X[np.arange(problem.n_max)[None, :] >= counts[:, None]] = np.nan
    X = problem.repair(X, counts)
    if warm_start is not None:
        Xw, cw = problem.encode(warm_start)
        k = min(len(cw), pop_size)
        X[:k], counts[:k] = problem.repair(Xw[:k], cw[:k]), cw[:k]
    return X, counts


def pairwise_memory_bytes(n: int, n_obj: int) -> int:
    """Peak bytes of the pairwise work on ``n`` individuals: the constrained-domination
    relation (an (n, n, n_obj) comparison and a few (n, n) boolean masks) and the (n, n)
    float ANND matrix of a front as large as the whole set."""
    return int(n) * int(n) * (int(n_obj) + 16)
