"""Non-dominated sorting, crowding and de-duplication.

Hand-checked small cases, and the compiled implementations against the brute-force
definitions they replaced (peeling the fronts of the dense domination matrix,
``sorting.peeled_ranks``; kept here: one mask per front, the numpy crowding loop, a set of bytes
keys) on random and degenerate inputs.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hapsmodel.solvers.sorting import (
    crowding_distance,
    dominates_matrix,
    fast_non_dominated_sort,
    fronts,
    normalized_crowding,
    peeled_ranks,
    special_crowding_distance,
    unique_mask,
)

# six individuals: objectives and violations chosen so that each domination rule matters
F6 = np.array([[1.0, 1.0], [2.0, 2.0], [0.0, 0.0], [0.0, 3.0], [5.0, 5.0], [3.0, 0.0]])
CV6 = np.array([0.0, 0.0, 0.5, 0.0, 0.1, 0.0])


def test_pareto_dominance_matrix_by_hand():
    F = np.array([[1.0, 1.0], [1.0, 2.0], [1.0, 1.0], [0.0, 3.0]])
    D = dominates_matrix(F)
    expected = np.zeros((4, 4), bool)
    expected[0, 1] = expected[2, 1] = True  # equal in f1, better in f2
    np.testing.assert_array_equal(D, expected)  # equal points do not dominate each other


def test_constrained_domination_rules():
    D = dominates_matrix(F6, CV6)
    assert D[0, 2] and not D[2, 0]  # feasible beats infeasible despite worse objectives
    assert D[4, 2] and not D[2, 4]  # smaller violation wins among infeasible
    assert D[0, 1] and not D[1, 0]  # Pareto among feasible
    assert not D[0, 3] and not D[3, 0]
    assert not D.diagonal().any()


def test_fronts_with_constraints_by_hand():
    ranks = fast_non_dominated_sort(F6, CV6)
    np.testing.assert_array_equal(ranks, [0, 1, 3, 0, 2, 0])
    assert ranks.dtype == np.int64
    got = fronts(ranks)
    assert [f.tolist() for f in got] == [[0, 3, 5], [1], [4], [2]]


def test_fronts_without_constraints_by_hand():
    ranks = fast_non_dominated_sort(F6)
    np.testing.assert_array_equal(ranks, [1, 2, 0, 1, 3, 1])
    # zero violations behave as no constraints
    np.testing.assert_array_equal(fast_non_dominated_sort(F6, np.zeros(6)), ranks)


def test_fronts_empty():
    assert fronts(np.zeros(0, np.int64)) == []


def test_crowding_four_point_front_by_hand():
    F = np.array([[0.0, 5.0], [1.0, 3.0], [3.0, 1.0], [4.0, 0.0]])
    # f1 range 4: (3-0)/4, (4-1)/4 ; f2 range 5: (5-1)/5, (3-0)/5
    expected = np.array([np.inf, 0.75 + 0.8, 0.75 + 0.6, np.inf])
    np.testing.assert_allclose(crowding_distance(F), expected)
    perm = np.array([2, 0, 3, 1])
    np.testing.assert_allclose(crowding_distance(F[perm]), expected[perm])


def test_crowding_zero_range_and_small_fronts():
    F = np.array([[0.0, 2.0], [1.0, 2.0], [3.0, 2.0]])  # f2 constant: contributes nothing
    np.testing.assert_allclose(crowding_distance(F), [np.inf, 1.0, np.inf])
    np.testing.assert_allclose(crowding_distance(np.ones((3, 2))), [0.0, 0.0, 0.0])
    assert np.all(np.isinf(crowding_distance(np.zeros((2, 2)))))
    assert crowding_distance(np.zeros((0, 2))).shape == (0,)


def test_normalized_crowding():
    np.testing.assert_allclose(normalized_crowding([np.inf, 2.0, 1.0, np.inf]), [1, 1, 0.5, 1])
    np.testing.assert_allclose(normalized_crowding([np.inf, np.inf]), [1.0, 1.0])
    np.testing.assert_allclose(normalized_crowding([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(normalized_crowding([np.inf, 0.0]), [1.0, 0.0])
    assert normalized_crowding([]).shape == (0,)


def test_special_crowding_distance_both_branches():
    d_dec = np.array([0.2, 0.9, 0.5, 0.1, 0.4])  # mean 0.42
    d_obj = np.array([0.3, 0.1, 0.4, 1.0, 0.35])  # mean 0.43
    # 0, 4: below both means -> min; 1, 2: dec above -> max; 3: obj above -> max
    expected = [0.2, 0.9, 0.5, 1.0, 0.35]
    np.testing.assert_allclose(special_crowding_distance(d_dec, d_obj), expected)


def test_special_crowding_distance_shape_mismatch():
    with pytest.raises(ValueError, match="shapes differ"):
        special_crowding_distance([0.1, 0.2], [0.1])


def test_unique_mask_permuted_blocks_and_rounding():
    nan = np.nan
    base = [[1.0, 2.0], [3.0, 4.0], [nan, nan]]
    X = np.array(
        [
            base,
            [[3.0, 4.0], [1.0, 2.0], [nan, nan]],  # permuted blocks: duplicate
            [[1.0 + 1e-12, 2.0], [3.0, 4.0 - 1e-12], [nan, nan]],  # rounds equal: duplicate
            [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]],  # one more HAPS: distinct
            [[1.0 + 1e-6, 2.0], [3.0, 4.0], [nan, nan]],  # differs after rounding: distinct
            [[1.0, 2.0], [3.0, 4.0], [9.0, 9.0]],  # junk beyond the count: duplicate
            base,  # same blocks, other objectives: distinct
        ]
    )
    counts = np.array([2, 2, 2, 3, 2, 2, 2])
    F = np.array([[1.0, 2.0]] * 7)
    F[2, 0] += 1e-12
    F[6, 1] = 3.0
    np.testing.assert_array_equal(
        unique_mask(F, X, counts), [True, False, False, True, True, False, True]
    )
    # coarser rounding merges individual 4 with 0
    np.testing.assert_array_equal(
        unique_mask(F, X, counts, decimals=3), [True, False, False, True, False, False, True]
    )


def test_unique_mask_sorts_rows_lexicographically():
    # same first column, different second column: a sort on column 0 only would be ambiguous
    X = np.array([[[1.0, 5.0], [1.0, 2.0]], [[1.0, 2.0], [1.0, 5.0]], [[1.0, 2.0], [1.0, 6.0]]])
    F = np.zeros((3, 2))
    np.testing.assert_array_equal(unique_mask(F, X, [2, 2, 2]), [True, False, True])


# ---- brute-force references: the implementations the compiled ones replaced ----------------


def fronts_by_mask(ranks: np.ndarray) -> list[np.ndarray]:
    """One mask per rank from 0 to the largest."""
    ranks = np.asarray(ranks, dtype=np.int64)
    if ranks.size == 0:
        return []
    return [np.flatnonzero(ranks == r) for r in range(int(ranks.max()) + 1)]


def crowding_by_numpy(F: np.ndarray) -> np.ndarray:
    """NSGA-II crowding of one front, one numpy pass per objective."""
    d = np.zeros(len(F))
    if len(F) <= 2:
        return np.full(len(F), np.inf)
    for f in F.T:
        with np.errstate(invalid="ignore"):  # inf - inf
            span = f.max() - f.min()
            if not span > 0.0:
                continue
            order = np.argsort(f, kind="stable")
            fs = f[order]
            d[order[1:-1]] += (fs[2:] - fs[:-2]) / span
        d[order[[0, -1]]] = np.inf
    return d


def unique_by_bytes(F: np.ndarray, X: np.ndarray, counts: np.ndarray, decimals: int = 9):
    """First occurrences of the bytes keys: count, rounded objectives, sorted rounded blocks."""
    seen: set[bytes] = set()
    mask = np.zeros(len(counts), dtype=bool)
    for i, n in enumerate(np.asarray(counts, dtype=np.int64)):
        rows = np.round(X[i][:n], decimals) + 0.0
        rows = rows[np.lexsort(rows.T[::-1])] if n else rows
        obj = np.round(F[i], decimals) + 0.0
        key = np.int64(n).tobytes() + obj.tobytes() + np.ascontiguousarray(rows).tobytes()
        if key not in seen:
            seen.add(key)
            mask[i] = True
    return mask


# ---- the sort against the definition ---------------------------------------------------------

OBJ = [0.0, -0.0, 1.0, 2.0, 3.0, np.inf, -np.inf, np.nan]
VIOLATION = [0.0, -0.0, -1.0, 0.5, 1.0, 2.0, np.inf, np.nan]


@st.composite
def constrained_populations(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray | None]:
    """Small populations on a coarse grid (many ties) with inf, NaN and mixed violations."""
    P = draw(st.integers(0, 24))
    M = draw(st.integers(1, 5))
    values = st.sampled_from(OBJ if draw(st.booleans()) else OBJ[:5])
    F = draw(hnp.arrays(float, (P, M), elements=values))
    if draw(st.booleans()):
        return F, None
    return F, draw(hnp.arrays(float, P, elements=st.sampled_from(VIOLATION)))


@settings(max_examples=150, deadline=None)
@given(constrained_populations())
def test_sort_matches_peeling_on_degenerate_populations(pop):
    F, CV = pop
    ranks = fast_non_dominated_sort(F, CV)
    assert ranks.dtype == np.int64
    np.testing.assert_array_equal(ranks, peeled_ranks(F, CV))


@pytest.mark.parametrize("M", [2, 3, 5])
@pytest.mark.parametrize("P", [1, 2, 7, 60, 400])
def test_sort_matches_peeling_on_random_populations(P, M):
    rng = np.random.default_rng(10 * P + M)
    continuous = rng.random((P, M))
    gridded = rng.integers(0, 6, (P, M)).astype(float)  # ties in every objective
    CV = np.where(rng.random(P) < 0.3, rng.integers(1, 5, P) / 2.0, 0.0)  # tied violations
    for F in (continuous, gridded):
        np.testing.assert_array_equal(fast_non_dominated_sort(F), peeled_ranks(F))
        np.testing.assert_array_equal(fast_non_dominated_sort(F, CV), peeled_ranks(F, CV))


def test_sort_two_objectives_large_population_matches_peeling():
    rng = np.random.default_rng(1)
    F = np.round(rng.random((1200, 2)), 2)  # about 60 fronts, ties and duplicates
    CV = np.where(rng.random(1200) < 0.2, rng.integers(1, 30, 1200), 0.0)
    ranks = fast_non_dominated_sort(F, CV)
    np.testing.assert_array_equal(ranks, peeled_ranks(F, CV))
    assert ranks.max() > 40


def test_sort_degenerate_cases_by_hand():
    assert fast_non_dominated_sort(np.zeros((0, 2))).shape == (0,)
    assert fast_non_dominated_sort(np.zeros((0, 2)), np.zeros(0)).dtype == np.int64
    np.testing.assert_array_equal(fast_non_dominated_sort([[4.0, 1.0]], [3.0]), [0])
    np.testing.assert_array_equal(fast_non_dominated_sort(np.ones((5, 3))), np.zeros(5))
    # duplicates share their front; a tie in f1 or in f2 with one better value dominates
    F = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 3.0], [2.0, 2.0], [0.0, 5.0], [0.0, 5.0]])
    np.testing.assert_array_equal(fast_non_dominated_sort(F), [0, 0, 1, 1, 0, 0])
    # all infeasible: one front per distinct violation, increasing; NaN joins the first
    CV = np.array([3.0, 1.0, 2.0, 1.0, np.nan, np.inf])
    np.testing.assert_array_equal(fast_non_dominated_sort(np.zeros((6, 2)), CV), [2, 0, 1, 0, 0, 3])


def test_sort_infinite_and_nan_objectives_by_hand():
    F = np.array([[np.inf, 0.0], [0.0, np.inf], [np.inf, np.inf], [1.0, 1.0]])
    # (inf, 0) and (1, 1) both dominate (inf, inf); (inf, inf) equals nobody
    np.testing.assert_array_equal(fast_non_dominated_sort(F), [0, 0, 1, 0])
    # a NaN objective: no dominance either way within the feasible ones
    F = np.array([[np.nan, 0.0], [0.0, 0.0], [1.0, 1.0], [5.0, np.nan]])
    np.testing.assert_array_equal(fast_non_dominated_sort(F), [0, 0, 1, 0])
    # feasible ones still dominate the infeasible (NaN objective or NaN violation) ones
    CV = np.array([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(fast_non_dominated_sort(F, CV), [0, 0, 1, 2])
    CV = np.array([np.nan, 0.0, 0.5, 0.2])
    np.testing.assert_array_equal(fast_non_dominated_sort(F, CV), [1, 0, 2, 1])


@pytest.mark.parametrize("M", [2, 3])
def test_sort_builds_no_pairwise_array(M):
    F = np.random.default_rng(2).random((3000, M))
    tracemalloc.start()
    fast_non_dominated_sort(F, np.zeros(3000))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1_000_000  # a P x P boolean alone would be 9 MB


# ---- fronts, crowding and de-duplication against the replaced code -------------------------


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-1, 6), max_size=40))
def test_fronts_match_one_mask_per_rank(ranks):
    got, expected = fronts(np.array(ranks, np.int64)), fronts_by_mask(np.array(ranks))
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        assert a.dtype == np.int64
        np.testing.assert_array_equal(a, b)


@settings(max_examples=120, deadline=None)
@given(
    hnp.arrays(
        float,
        st.tuples(st.integers(0, 20), st.integers(0, 4)),
        elements=st.sampled_from([0.0, -0.0, 1.0, 2.5, 1e-300, np.inf, -np.inf, np.nan])
        | st.floats(0.0, 1.0),
    )
)
def test_crowding_bit_identical_to_numpy_loop(F):
    assert crowding_distance(F).tobytes() == crowding_by_numpy(F).tobytes()


@st.composite
def block_populations(draw: st.DrawFn):
    """Individuals drawn from a few distinct ones, their blocks permuted; signed zeros, values
    that round together, NaN inside and beyond the count, counts out of range."""
    n_max, d, M = draw(st.integers(0, 3)), draw(st.integers(1, 3)), draw(st.integers(1, 2))
    values = st.sampled_from([0.0, -0.0, 1.0, 1.0 + 1e-12, -1e-12, 2.0, np.nan, -np.nan])
    n_base = draw(st.integers(1, 5))
    X0 = draw(hnp.arrays(float, (n_base, n_max, d), elements=values))
    F0 = draw(hnp.arrays(float, (n_base, M), elements=values))
    c0 = draw(hnp.arrays(np.int64, n_base, elements=st.integers(-1, n_max + 1)))
    pick = draw(st.lists(st.integers(0, n_base - 1), max_size=14))
    X = np.array([X0[i][np.array(draw(st.permutations(range(n_max))), int)] for i in pick])
    return F0[pick], X.reshape(len(pick), n_max, d), c0[pick], draw(st.integers(0, 12))


@settings(max_examples=120, deadline=None)
@given(block_populations())
def test_unique_mask_matches_bytes_keys(pop):
    F, X, counts, decimals = pop
    np.testing.assert_array_equal(
        unique_mask(F, X, counts, decimals), unique_by_bytes(F, X, counts, decimals)
    )


def test_unique_mask_large_population_matches_bytes_keys():
    rng = np.random.default_rng(4)
    P = 1000
    counts = rng.integers(1, 7, P)
    X = np.round(rng.random((P, 6, 3)), 1)
    F = np.round(rng.random((P, 2)), 1)
    for src, dst in rng.integers(0, P, (200, 2)):  # copies with their blocks reversed
        F[dst], counts[dst] = F[src], counts[src]
        X[dst, : counts[src]] = X[src, : counts[src]][::-1]
    X[np.arange(6) >= counts[:, None]] = np.nan
    mask = unique_mask(F, X, counts)
    np.testing.assert_array_equal(mask, unique_by_bytes(F, X, counts))
    assert 100 < (~mask).sum() < 200


def test_unique_mask_signed_zeros_fold_and_nans_compare_by_bits():
    X = np.array([[[0.0, 1.0]], [[-0.0, 1.0]], [[-1e-12, 1.0]], [[np.nan, 1.0]], [[np.nan, 1.0]]])
    F = np.array([[0.0, np.nan], [-0.0, np.nan], [0.0, np.nan], [1.0, 1.0], [1.0, 1.0]])
    # -0.0 and -1e-12 (rounded to -0.0) fold into 0.0; NaNs of one bit pattern are equal
    np.testing.assert_array_equal(unique_mask(F, X, [1] * 5), [True, False, False, True, False])
    F[1, 1] = -F[1, 1]  # the other NaN bit pattern: a distinct key, as with the bytes
    np.testing.assert_array_equal(unique_mask(F, X, [1] * 5), unique_by_bytes(F, X, [1] * 5))
    assert unique_mask(F, X, [1] * 5).sum() == 3
