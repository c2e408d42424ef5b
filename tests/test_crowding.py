"""Per-front crowding of a whole population against the front-by-front definitions."""

from __future__ import annotations

import numpy as np
import pytest

from hapsmodel.solvers.crowding import front_measures, pairwise_sum
from hapsmodel.solvers.matching import decision_crowding
from hapsmodel.solvers.sorting import (
    crowding_distance,
    fast_non_dominated_sort,
    fronts,
    normalized_crowding,
    special_crowding_distance,
)


def _reference(X, counts, F, rank):  # type: ignore[no-untyped-def]
    """The measures front by front, as the solvers computed them before."""
    out = [np.zeros(len(counts)) for _ in range(3)]
    for members in fronts(rank):
        d_dec = normalized_crowding(decision_crowding(X[members], counts[members]))
        d_obj = normalized_crowding(crowding_distance(F[members]))
        scd = special_crowding_distance(d_dec, d_obj)
        for o, v in zip(out, (d_dec, d_obj, scd), strict=True):
            o[members] = v
    return out


def test_numpy_pairwise_summation_is_reproduced_for_every_length():
    rng = np.random.default_rng(0)
    for n in [*range(0, 300), *range(300, 4000, 41)]:
        x = rng.random(n) * 10.0 ** rng.uniform(-6, 6, n)
        assert pairwise_sum(x, 0, n) == np.sum(x), n
        if n > 3:
            assert pairwise_sum(x, 2, n - 3) == np.sum(x[2:-1]), n


def _population(rng, P, n_min, n_max, d, M, ties):  # type: ignore[no-untyped-def]
    counts = rng.integers(n_min, n_max + 1, P)
    X = np.full((P, n_max, d), np.nan)
    for i in range(P):
        X[i, : counts[i]] = rng.random((counts[i], d))
    F = rng.random((P, M))
    if ties:
        F = np.round(F * 3) / 3  # many equal objective values, duplicates
        X[1::3] = X[::3][: len(X[1::3])]
        counts[1::3] = counts[::3][: len(counts[1::3])]
    if ties and P > 4:
        F[:2, 0] = np.inf
    return X, counts, F


@pytest.mark.parametrize("ties", [False, True])
def test_front_measures_equal_the_front_by_front_definitions(ties):
    rng = np.random.default_rng(4 + ties)
    for _ in range(60):
        P = int(rng.integers(1, 120))
        n_min = int(rng.integers(1, 3))
        shape = (n_min, n_min + int(rng.integers(0, 6)), int(rng.integers(1, 4)))
        X, counts, F = _population(rng, P, *shape, int(rng.integers(1, 4)), ties)
        CV = np.where(rng.random(P) < 0.3, rng.integers(0, 3, P).astype(float), 0.0)
        rank = fast_non_dominated_sort(F, CV)
        got = front_measures(X, counts, F, rank)
        for g, r in zip(got, _reference(X, counts, F, rank), strict=True):
            assert np.array_equal(g, r), (P, shape)


def test_one_front_in_the_given_order():
    rng = np.random.default_rng(9)
    X, counts, F = _population(rng, 50, 1, 5, 3, 2, False)
    members = np.array([7, 3, 41, 12, 30, 2])
    got = front_measures(X, counts, F, np.zeros(0), members=members)
    d_dec = normalized_crowding(decision_crowding(X[members], counts[members]))
    d_obj = normalized_crowding(crowding_distance(F[members]))
    assert np.array_equal(got[0][members], d_dec) and np.array_equal(got[1][members], d_obj)
    assert np.array_equal(got[2][members], special_crowding_distance(d_dec, d_obj))
    assert not np.any(np.delete(got[0], members))
