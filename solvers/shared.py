"""Helpers more than one algorithm uses: which grid candidates the user constraints allow
(Greedy-Add, the SDP relaxation's rounding) and the Das-Dennis partitions of a population size
(NSGA-III, the Platypus NSGA-III baseline)."""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import NDArray

from hapsmodel.model.constraints.compiled import FEASIBILITY_TOL
from hapsmodel.model.constraints.constraint_set import ConstraintSet

__all__ = ["allowed", "default_partitions"]


def allowed(
    constraints: ConstraintSet,
    candidates_m: NDArray[np.float64],
    chosen_m: NDArray[np.float64],
    kinds: tuple[str, ...],
) -> NDArray[np.bool_]:
    """Which candidates (K, 3) complete the chosen HAPS (k, 3) into a configuration that
    satisfies every user constraint of the given kinds: per-HAPS ones on the candidate, pair
    ones between each chosen HAPS and the candidate (in configuration order: chosen first),
    configuration ones on the whole configuration. Grid candidates satisfy the built-ins by
    construction."""
    ok = np.ones(len(candidates_m), bool)
    p = np.ascontiguousarray(candidates_m.T)
    for constraint in (c for c in constraints.user_constraints if c.kind in kinds):
        if constraint.kind == "haps":
            amount = constraints.amounts(constraint, [p])
        elif constraint.kind == "pair":
            amount = np.zeros(len(candidates_m))
            for q in chosen_m:
                first = np.repeat(q[:, None], len(candidates_m), axis=1)
                amount = np.maximum(amount, constraints.amounts(constraint, [first, p]))
        else:
            n = len(chosen_m) + 1
            configurations = np.concatenate(
                [np.repeat(chosen_m[None], len(candidates_m), axis=0), candidates_m[:, None]], 1
            )
            stacked = np.ascontiguousarray(configurations.reshape(-1, 3).T)
            amount = constraints.amounts(constraint, [stacked], n)
        ok &= amount <= FEASIBILITY_TOL
    return ok


def default_partitions(n_obj: int, pop_size: int) -> int:
    """Partitions giving ``pop_size`` directions for 2 objectives, else at most ``pop_size``."""
    if n_obj <= 2:
        return max(int(pop_size) - 1, 1)
    p = 1
    while comb(p + 1 + n_obj - 1, n_obj - 1) <= pop_size:
        p += 1
    return p
