"""Library baselines: the fixed-length encoding and the solver base they share.

The baselines answer "why not just use a library": Platypus's NSGA-II, NSGA-III, OMOPSO and
SMPSO (:mod:`~hapsmodel.solvers.baselines_platypus`) and pymoo's NSGA-II
(:mod:`~hapsmodel.solvers.baselines_pymoo`) run on the problem as a library sees it, a vector
of reals of fixed length, with the library's own operators and selection.

Encoding
--------
One individual is ``[count gene, slot 0, ..., slot n_max - 1]``: the count gene is a real in
``[n_min - 0.5, n_max + 0.5]`` whose nearest whole number (halves rounded up), clipped to
``[n_min, n_max]``, is the HAPS count; each slot is ``block_dim`` reals in the search box
``[block_lower, block_upper]``, and only the first ``count`` slots are active. The inactive
slots are carried along (the library recombines and mutates them like any variable) but
decode to NaN rows. When the count is fixed (``n_min = n_max``, e.g. a ZDT problem) there is
no count gene, so the library sees exactly the problem's own variables. Encoding a population
of the run (the shared first population) puts each count at the centre of its interval and
fills the inactive slots with uniform draws in the box from the solver's generator.

Evaluation
----------
Every batch the library asks for - a whole generation - is decoded, repaired by the
problem's own repair (:meth:`~hapsmodel.solvers.search.SearchProblem.repair`, as for our
solvers, so constraints are treated alike), evaluated in one :meth:`Solver.evaluate` call and
the repaired active slots are written back into the library's individuals. The violation is
the library's one inequality constraint (``CV <= 0`` is feasible). Every evaluated individual
also enters the solver's archive: its Pareto set (:meth:`LibrarySolver.front`) is the unique
first front, under constrained domination, of everything evaluated so far.

State
-----
``get_state`` holds the archive (``STATE``), the generator, the counters, and under
``"library"`` the arrays from which the subclass rebuilds the library's algorithm (its
populations, objectives, violations, its random state and counters), so that a resumed run
continues bit-identically.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.base import Solver, SolverOptions
from hapsmodel.solvers.first_population import PopulationOptions, initial_population
from hapsmodel.solvers.search import SearchProblem
from hapsmodel.solvers.sorting import fast_non_dominated_sort, unique_mask

__all__ = ["FixedLengthEncoding", "LibrarySolver", "merge_front"]

LIBRARY_STATE = "library"
"""Key of the library's arrays in :meth:`LibrarySolver.get_state`."""


@dataclass(frozen=True)
class FixedLengthEncoding:
    """The fixed-length real encoding of a search problem (see the module notes).

    Attributes
    ----------
    n_min, n_max : int
        HAPS count bounds.
    block_lower, block_upper : ndarray (block_dim,)
        The search box of one slot.
    """

    n_min: int
    n_max: int
    block_lower: NDArray[np.float64]
    block_upper: NDArray[np.float64]

    @classmethod
    def of(cls, problem: SearchProblem) -> FixedLengthEncoding:
        """The encoding of ``problem``."""
        lower = np.asarray(problem.block_lower, float).reshape(-1)
        upper = np.asarray(problem.block_upper, float).reshape(-1)
        return cls(int(problem.n_min), int(problem.n_max), lower, upper)

    @property
    def count_genes(self) -> int:
        """1 when the count varies, 0 when it is fixed."""
        return int(self.n_min < self.n_max)

    @property
    def block_dim(self) -> int:
        """Reals per slot."""
        return self.block_lower.size

    @property
    def n_var(self) -> int:
        """Length of the vector."""
        return self.count_genes + self.n_max * self.block_dim

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower bounds of the vector (n_var,)."""
        count = [self.n_min - 0.5] * self.count_genes
        return np.concatenate([count, np.tile(self.block_lower, self.n_max)])

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper bounds of the vector (n_var,)."""
        count = [self.n_max + 0.5] * self.count_genes
        return np.concatenate([count, np.tile(self.block_upper, self.n_max)])

    def counts(self, V: NDArray) -> NDArray[np.int64]:
        """The HAPS counts of vectors ``V (P, n_var)``."""
        if not self.count_genes:
            return np.full(len(V), self.n_min, np.int64)
        return np.clip(np.floor(V[:, 0] + 0.5), self.n_min, self.n_max).astype(np.int64)

    def active(self, counts: NDArray) -> NDArray[np.bool_]:
        """Active-slot mask (P, n_max)."""
        return np.arange(self.n_max)[None, :] < np.asarray(counts)[:, None]

    def decode(self, V: NDArray) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Blocks ``X (P, n_max, block_dim)``, inactive rows NaN, and counts of ``V``."""
        V = np.asarray(V, float).reshape(-1, self.n_var)
        counts = self.counts(V)
        X = V[:, self.count_genes :].reshape(len(V), self.n_max, self.block_dim).copy()
        X[~self.active(counts)] = np.nan
        return X, counts

    def encode(self, X: NDArray, counts: NDArray, rng: np.random.Generator) -> NDArray[np.float64]:
        """Vectors of a NaN-padded population; the inactive slots drawn uniformly from ``rng``
        (nothing is drawn when every slot is active)."""
        counts = np.asarray(counts, np.int64)
        lo, hi = self.block_lower, self.block_upper
        active = self.active(counts)
        slots = np.array(X, float).reshape(len(counts), self.n_max, self.block_dim)
        slots[~active] = lo + (hi - lo) * rng.random((int((~active).sum()), self.block_dim))
        genes = counts[:, None].astype(float)[:, : self.count_genes]
        return np.hstack([genes, slots.reshape(len(counts), -1)])

    def write_back(self, V: NDArray, X: NDArray, counts: NDArray) -> NDArray[np.float64]:
        """``V`` with its active slots replaced by those of ``X`` (the count genes kept)."""
        out = np.array(V, float).reshape(-1, self.n_var)
        slots = out[:, self.count_genes :].reshape(len(out), self.n_max, self.block_dim)
        active = self.active(counts)
        slots[active] = np.asarray(X, float)[active]
        out[:, self.count_genes :] = slots.reshape(len(out), -1)
        return out


def merge_front(
    archive: tuple[NDArray, NDArray, NDArray, NDArray],
    batch: tuple[NDArray, NDArray, NDArray, NDArray],
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The unique first front (constrained domination) of an archive and a batch.

    Parameters
    ----------
    archive, batch : tuple of (X, counts, F, CV)
        Archive members come first, so a duplicate keeps the archive's copy.

    Returns
    -------
    X, counts, F, CV
    """
    X, counts, F, CV = (np.concatenate([a, b]) for a, b in zip(archive, batch, strict=True))
    first = np.flatnonzero(fast_non_dominated_sort(F, CV) == 0)
    first = first[unique_mask(F[first], X[first], counts[first])]
    return X[first], counts[first], F[first], CV[first]


class LibrarySolver(Solver):
    """Base of the library baselines (see the module notes).

    Subclasses build and drive the library's algorithm: :meth:`_start` (build it on the first
    vectors and evaluate them), :meth:`_advance` (one generation), :meth:`_library_population`
    and the state hooks :meth:`_library_state` / :meth:`_restore_library`. They evaluate
    through :meth:`evaluate_vectors`.

    Attributes
    ----------
    encoding : FixedLengthEncoding
    archive_X, archive_counts, archive_F, archive_CV : ndarray
        The Pareto set of everything evaluated so far.
    timings : dict of str -> float
        Cumulative ``evaluation_s``, ``repair_s`` and ``library_s`` (the rest of a step: the
        library's selection and variation, the encoding and the archive).
    """

    Options: ClassVar[type[SolverOptions]] = PopulationOptions
    population_based: ClassVar[bool] = True
    accepts_warm_start: ClassVar[bool] = True
    STATE: ClassVar[tuple[str, ...]] = ("archive_X", "archive_counts", "archive_F", "archive_CV")
    INT_STATE: ClassVar[tuple[str, ...]] = ("archive_counts",)

    def __init__(self, problem: SearchProblem, options: SolverOptions) -> None:
        super().__init__(problem, options)
        self.timings.update(repair_s=0.0, library_s=0.0)
        self.encoding = FixedLengthEncoding.of(problem)
        e = self.encoding
        self.archive_X = np.zeros((0, e.n_max, e.block_dim))
        self.archive_counts = np.zeros(0, np.int64)
        self.archive_F = np.zeros((0, problem.n_obj))
        self.archive_CV = np.zeros(0)

    @property
    def total_steps(self) -> int:
        """The planned generations."""
        return int(self.options.generations)

    # ------------------------------------------------------------------ the contract

    def initialize(self, X: NDArray | None = None, counts: NDArray | None = None) -> None:
        """Build the library's algorithm on the first population (the shared one of the seed
        when none is given) and evaluate it."""
        if X is None or counts is None:
            X, counts = initial_population(self.problem, self.options.pop_size, self.options.seed)
        V = self.encoding.encode(X, counts, self.rng)
        self._timed(lambda: self._start(V))

    def step(self) -> None:
        """One generation of the library's algorithm."""
        self._timed(self._advance)
        self.generation += 1

    def front(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The archive: the unique first front of every evaluation (X, counts, F, CV), copies."""
        return (
            self.archive_X.copy(),
            self.archive_counts.copy(),
            self.archive_F.copy(),
            self.archive_CV.copy(),
        )

    def population(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The library's current population or swarm, decoded (X, counts, F, CV)."""
        V, F, CV = self._library_population()
        X, counts = self.encoding.decode(V)
        return X, counts, np.array(F, float), np.array(CV, float)

    def get_state(self) -> dict[str, Any]:
        """The base state plus the library's arrays under ``"library"``."""
        state = super().get_state()
        state[LIBRARY_STATE] = self._library_state()
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output and rebuild the library's algorithm from it.

        Raises
        ------
        InvalidInputError
            If an item is missing or does not fit the problem.
        """
        library = state.get(LIBRARY_STATE)
        if not isinstance(library, dict):
            raise InvalidInputError(
                f"the saved state of solver {self.name!r} lacks {LIBRARY_STATE}; it was not "
                "written by this solver"
            )
        super().set_state(state)
        try:
            self._restore_library(library)
        except (KeyError, ValueError, TypeError, IndexError) as err:
            raise InvalidInputError(
                f"the saved library state of solver {self.name!r} is unusable ({err!r}); the "
                "checkpoint is damaged or of another problem, start a new run"
            ) from None

    # ------------------------------------------------------------------ shared services

    def evaluate_vectors(self, V: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Decode, repair, evaluate (one batch) and archive vectors ``V (P, n_var)``.

        Returns
        -------
        V : ndarray (P, n_var)
            The vectors with their repaired active slots written back.
        F, CV : ndarray
            Objectives (P, n_obj) and total violations (P,).
        """
        X, counts = self.encoding.decode(V)
        t0 = time.perf_counter()
        X = np.asarray(self.problem.repair(X, counts), float)
        self.timings["repair_s"] += time.perf_counter() - t0
        F, CV = self.evaluate(X, counts)
        archive = (self.archive_X, self.archive_counts, self.archive_F, self.archive_CV)
        merged = merge_front(archive, (X, counts, F, CV))
        self.archive_X, self.archive_counts, self.archive_F, self.archive_CV = merged
        return self.encoding.write_back(V, X, counts), F, CV

    def _timed(self, work: Callable[[], None]) -> None:
        """Run ``work()`` and add its time, less evaluation and repair, to ``library_s``."""
        before = self.timings["evaluation_s"] + self.timings["repair_s"]
        t0 = time.perf_counter()
        work()
        inside = self.timings["evaluation_s"] + self.timings["repair_s"] - before
        self.timings["library_s"] += time.perf_counter() - t0 - inside

    # ------------------------------------------------------------------ subclass hooks

    def _start(self, V: NDArray) -> None:
        """Build the library's algorithm on the first vectors and evaluate them."""
        raise NotImplementedError

    def _advance(self) -> None:
        """One generation of the library's algorithm."""
        raise NotImplementedError

    def _library_population(self) -> tuple[NDArray, NDArray, NDArray]:
        """The library's current population as vectors, objectives and violations."""
        raise NotImplementedError

    def _library_state(self) -> dict[str, Any]:
        """Arrays and numbers from which :meth:`_restore_library` rebuilds the algorithm."""
        raise NotImplementedError

    def _restore_library(self, library: dict[str, Any]) -> None:
        """Rebuild the library's algorithm from :meth:`_library_state` output."""
        raise NotImplementedError
