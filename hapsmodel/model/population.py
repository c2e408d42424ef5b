"""Populations of HAPS configurations and what evaluating them gives.

:class:`Population` pads configurations of different HAPS counts to one array,
:class:`Evaluation` holds a population's objectives and constraint amounts, :class:`Elite` the
configuration the decision rule picks; :func:`as_configurations` turns what a user passes
(one (n, 3) array or a list of them) into a population, or a clear error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError

__all__ = ["Elite", "Evaluation", "Population", "as_configurations", "pick_elite"]


@dataclass(frozen=True)
class Population:
    """A population of configurations with different HAPS counts, padded to a common width.

    Attributes
    ----------
    positions_ecef_m : ndarray (P, H, 3)
        HAPS positions; rows past ``counts[p]`` are NaN.
    counts : ndarray (P,) int
    """

    positions_ecef_m: NDArray[np.float64]
    counts: NDArray[np.int64]

    @classmethod
    def from_configurations(
        cls, configurations: Sequence[ArrayLike], width: int | None = None
    ) -> Population:
        """Pad a list of (n_i, 3) ECEF arrays (n_i may be 0 for satellites only).

        Raises
        ------
        InvalidInputError
            If an array does not hold rows of 3 coordinates.
        """
        arrays = [_configuration(c) for c in configurations]
        counts = np.array([len(a) for a in arrays], dtype=np.int64)
        h = max(int(counts.max(initial=0)), width or 0, 1)
        pos = np.full((len(arrays), h, 3), np.nan)
        for i, a in enumerate(arrays):
            pos[i, : len(a)] = a
        return cls(pos, counts)

    def __len__(self) -> int:
        return int(self.counts.size)

    def configuration(self, index: int) -> NDArray[np.float64]:
        """The (n, 3) ECEF positions of one individual."""
        return self.positions_ecef_m[index, : self.counts[index]]


@dataclass(frozen=True)
class Evaluation:
    """Objectives and constraint amounts of a population.

    Attributes
    ----------
    objective_m : ndarray (P,)
        The problem's objective, metres: the average 3D PEB over ROI receivers and snapshots
        for the method's (+inf if any FIM is singular).
    counts : ndarray (P,) int
        HAPS per configuration.
    violations : dict of name -> ndarray (P,)
        Violation amount of each named constraint, in its own units (0 when satisfied).
    total_violation : ndarray (P,)
        Sum of the amounts (the constrained-domination measure).
    feasible : ndarray (P,) bool
    """

    objective_m: NDArray[np.float64]
    counts: NDArray[np.int64]
    violations: dict[str, NDArray[np.float64]]
    total_violation: NDArray[np.float64]
    feasible: NDArray[np.bool_]

    @property
    def objectives(self) -> NDArray[np.float64]:
        """(P, 2): the objective and the HAPS count, both minimized."""
        return np.column_stack([self.objective_m, self.counts.astype(float)])


@dataclass(frozen=True)
class Elite:
    """The configuration the decision rule picks: its index, HAPS ``count`` and value of the
    problem's objective ``objective_m`` (metres; the average PEB for the method's).

    ``meets_threshold`` is True only for a feasible configuration whose average PEB is at
    most the threshold. When no feasible candidate reaches it, the elite is the lowest-PEB
    feasible one, flagged; when no candidate is feasible at all, it is the lowest-PEB one of
    all, with ``feasible`` False (and never meeting the threshold).
    """

    index: int
    count: int
    objective_m: float
    meets_threshold: bool
    feasible: bool = True


def _configuration(configuration: ArrayLike) -> NDArray[np.float64]:
    """One configuration as (n, 3) ECEF metres; an empty one as (0, 3)."""
    array = np.asarray(configuration, float)
    if array.size == 0:
        return np.zeros((0, 3))
    if array.ndim > 2 or array.shape[-1] != 3:
        raise InvalidInputError(
            f"a configuration must be an (n, 3) array of ECEF metres, got shape {array.shape}"
        )
    return array.reshape(-1, 3)


def as_configurations(population: Any) -> Population:
    """A population from one (n, 3) array or a sequence of them, or a clear error."""
    if isinstance(population, str | bytes) or not hasattr(population, "__len__"):
        raise InvalidInputError(
            "configurations must be an (n, 3) array of ECEF metres or a list of them, got "
            f"{type(population).__name__}"
        )
    single = isinstance(population, np.ndarray) and population.ndim == 2
    try:
        return Population.from_configurations([population] if single else list(population))
    except (TypeError, ValueError):
        raise InvalidInputError(
            "configurations must be (n, 3) arrays of ECEF metres (one row per HAPS); got "
            f"something else ({type(population).__name__})"
        ) from None


def pick_elite(
    objective_m: ArrayLike, counts: ArrayLike, threshold_m: float, feasible: ArrayLike | None = None
) -> Elite:
    """The decision rule: the fewest HAPS whose objective value is at most ``threshold_m``
    (tau), then the lowest value; ties go to the first candidate in the given order.

    If no (feasible) candidate meets tau, the lowest-value one is returned, flagged: among the
    feasible ones, or among all when none is feasible.

    Raises
    ------
    InvalidInputError
        For no candidate.
    """
    values_m = np.asarray(objective_m, float)
    counts = np.asarray(counts, np.int64)
    ok = np.ones(values_m.size, bool) if feasible is None else np.asarray(feasible, bool)
    if values_m.size == 0:
        raise InvalidInputError("the elite rule needs at least one candidate")
    meets = ok & (values_m <= threshold_m)
    pool = np.flatnonzero(meets if meets.any() else ok if ok.any() else np.ones_like(ok))
    key = (
        np.lexsort((values_m[pool], counts[pool]))
        if meets.any()
        else np.argsort(values_m[pool], kind="stable")
    )
    i = int(pool[key[0]])
    return Elite(i, int(counts[i]), float(values_m[i]), bool(meets.any()), bool(ok[i]))
