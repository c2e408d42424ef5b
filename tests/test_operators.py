"""Variable-length variation operators (operators.py) and the ANND distance (matching.py),
hand-checked small cases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hapsmodel
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.constraints.constraint_set import min_separation_m
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.matching import annd, annd_matrix, decision_crowding
from hapsmodel.solvers.operators import (
    mutate_count,
    polynomial_mutation,
    variable_blx,
    variable_sbx,
)
from hapsmodel.solvers.search import ContinuousProblem, HapsSearchProblem
from hapsmodel.solvers.variation import variation

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
LO2, HI2 = np.zeros(2), np.full(2, 10.0)


def _population(rng, P, n_min, n_max, lo, hi):
    counts = rng.integers(n_min, n_max + 1, P)
    X = lo + (hi - lo) * rng.random((P, n_max, len(lo)))
    X[np.arange(n_max)[None, :] >= counts[:, None]] = np.nan
    return X, counts


def _toy(n_min=1, n_max=8, d=2):
    return ContinuousProblem(
        lambda x: x[:, :2], np.zeros(d), np.full(d, 10.0), n_min=n_min, n_max=n_max
    )


# --------------------------------------------------------------------------- ANND


def test_annd_hand_case_unequal_counts():
    s = np.array([[0.0, 0.0], [0.1, 0.0]])
    l = np.array([[0.0, 0.05], [5.0, 5.0], [0.2, 0.0]])  # noqa: E741
    dist, m = annd(s, l)
    # s0 -> l0 (0.05); s1 -> l2 (0.1 < |(0.1, -0.05)| = 0.1118)
    np.testing.assert_array_equal(m, [0, 2])
    assert dist == pytest.approx(0.05 + 0.1)
    dist_ba, m_ba = annd(l, s)  # the smaller set is matched whatever the argument order
    assert dist_ba == pytest.approx(dist)
    np.testing.assert_array_equal(m_ba, m)


def test_annd_greedy_does_not_reuse_a_block():
    s = np.array([[0.0, 0.0], [0.01, 0.0]])
    l = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])  # noqa: E741
    # both blocks of s are nearest to l0; s0 (first in index order) takes it, s1 gets l1
    dist, m = annd(s, l)
    np.testing.assert_array_equal(m, [0, 1])
    assert dist == pytest.approx(0.0 + 0.99)


def test_annd_ties_take_a_as_the_smaller_and_lowest_index():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.5, 0.0], [3.0, 0.0]])
    dist, m = annd(a, b)  # equal counts: a plays s; a0 -> b0 (0.5), a1 -> b1 (2.0)
    np.testing.assert_array_equal(m, [0, 1])
    assert dist == pytest.approx(2.5)
    dist, m = annd(b, a)  # b is now s: b0 -> a0 (0.5 tie with a1, lowest index), b1 -> a1
    np.testing.assert_array_equal(m, [0, 1])
    assert dist == pytest.approx(0.5 + 2.0)


def test_annd_refuses_nan_rows():
    with pytest.raises(InvalidInputError):
        annd([[0.0, np.nan]], [[0.0, 0.0]])


def test_annd_matrix_symmetric_and_consistent():
    rng = np.random.default_rng(1)
    X, counts = _population(rng, 30, 1, 5, LO2, HI2)
    D = annd_matrix(X, counts)
    np.testing.assert_array_equal(D, D.T)
    np.testing.assert_array_equal(np.diag(D), 0.0)
    for i, j in [(0, 1), (3, 17), (29, 4)]:
        a, b = (i, j) if i < j else (j, i)
        assert D[i, j] == pytest.approx(annd(X[a, : counts[a]], X[b, : counts[b]])[0])


def test_annd_matrix_equals_the_pairwise_annd_on_every_pair():
    """The compiled matrix against the one-pair function on all 40 x 40 pairs of HAPS-like
    individuals (its speed is a benchmark's business, not a test's)."""
    rng = np.random.default_rng(2)
    X, counts = _population(rng, 40, 1, 8, np.array([-1.0, -1, 0]), np.ones(3))
    D = annd_matrix(X, counts)
    for i in range(40):
        for j in range(i + 1, 40):
            pair = annd(X[i, : counts[i]], X[j, : counts[j]])[0]
            assert D[i, j] == pytest.approx(pair, rel=1e-12)


def test_decision_crowding_collinear_points():
    X = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[3.0, 0.0]]])
    # distances 0-1: 1, 0-2: 3, 1-2: 2; mean of the two nearest = mean of both others
    np.testing.assert_allclose(decision_crowding(X, [1, 1, 1]), [2.0, 1.5, 2.5])
    X4 = np.concatenate([X, [[[10.0, 0.0]]]])
    np.testing.assert_allclose(decision_crowding(X4, [1, 1, 1, 1]), [2.0, 1.5, 2.5, 8.0])


def test_decision_crowding_small_fronts():
    np.testing.assert_allclose(decision_crowding(np.zeros((1, 2, 2)), [2]), [1.0])
    X = np.array([[[0.0, 0.0], [np.nan, np.nan]], [[3.0, 4.0], [1.0, 1.0]]])
    np.testing.assert_allclose(decision_crowding(X, [1, 2]), [np.sqrt(2.0)] * 2)


# --------------------------------------------------------------------------- crossover


def test_sbx_children_centered_on_parents_and_in_bounds():
    rng = np.random.default_rng(4)
    a, b = np.array([[3.0, 4.0]]), np.array([[5.0, 7.0]])
    kids = []
    for _ in range(20000):
        (c1, _), (c2, _) = variable_sbx(a, 1, b, 1, 2.0, LO2, HI2, 1, 1, rng)
        kids += [c1[0], c2[0]]
    kids = np.array(kids)
    np.testing.assert_allclose(kids.mean(axis=0), [4.0, 5.5], atol=0.02)
    assert np.all((kids >= LO2) & (kids <= HI2))
    # half of the variables are recombined, the rest copied from a parent
    copied = np.isin(kids[:, 0], [3.0, 5.0]).mean()
    assert copied == pytest.approx(0.5, abs=0.02)


def test_sbx_spread_factor_distribution():
    # far from the bounds: P(beta <= q) = 0.5 q^(eta+1) for q <= 1
    rng = np.random.default_rng(5)
    eta, x1, x2 = 2.0, 4.9, 5.1
    beta = []
    for _ in range(20000):
        (c1, _), (c2, _) = variable_sbx([[x1]], 1, [[x2]], 1, eta, [0.0], [10.0], 1, 1, rng)
        if c1[0, 0] != x1:
            beta.append(abs(c2[0, 0] - c1[0, 0]) / (x2 - x1))
    beta = np.array(beta)
    assert np.mean(beta <= 1.0) == pytest.approx(0.5, abs=0.02)
    assert np.mean(beta <= 0.5) == pytest.approx(0.5 * 0.5**3, abs=0.01)


def test_sbx_counts_centered_and_within_bounds():
    rng = np.random.default_rng(6)
    a = np.full((8, 2), 5.0)
    b = np.full((8, 2), 5.0)
    n = []
    for _ in range(5000):
        (c1, n1), (c2, n2) = variable_sbx(a, 3, b, 7, 1.0, LO2, HI2, 2, 8, rng)
        n += [n1, n2]
        for c, k in ((c1, n1), (c2, n2)):
            assert np.all(np.isfinite(c[:k])) and np.all(np.isnan(c[k:]))
    n = np.array(n)
    assert n.min() >= 2 and n.max() <= 8
    assert n.mean() == pytest.approx(5.0, abs=0.1)
    assert len(np.unique(n)) > 3  # the count does recombine


def test_blx_range():
    rng = np.random.default_rng(7)
    a, b = np.array([[2.0, 4.0]]), np.array([[4.0, 4.5]])
    kids = []
    for _ in range(5000):
        (c1, _), (c2, _) = variable_blx(a, 1, b, 1, 0.5, LO2, HI2, 1, 1, rng)
        kids += [c1[0], c2[0]]
    kids = np.array(kids)
    # [min - alpha I, max + alpha I] = [1, 5] and [3.75, 4.75]
    np.testing.assert_allclose(kids.min(axis=0), [1.0, 3.75], atol=0.01)
    np.testing.assert_allclose(kids.max(axis=0), [5.0, 4.75], atol=0.01)
    assert np.all((kids >= [1.0, 3.75]) & (kids <= [5.0, 4.75]))
    # clipped to the bounds near the edge
    (c1, _), (c2, _) = variable_blx([[0.0, 9.0]], 1, [[1.0, 10.0]], 1, 5.0, LO2, HI2, 1, 1, rng)
    assert np.all((c1 >= LO2) & (c1 <= HI2)) and np.all((c2 >= LO2) & (c2 <= HI2))


def test_blx_counts_range():
    rng = np.random.default_rng(8)
    a = np.full((8, 2), 5.0)
    n = [variable_blx(a, 3, a, 5, 0.5, LO2, HI2, 1, 8, rng)[0][1] for _ in range(3000)]
    # reals uniform in [2, 6], rounded half-up
    assert set(n) == {2, 3, 4, 5, 6}


def test_crossover_pairs_blocks_by_matching_and_copies_unmatched():
    rng = np.random.default_rng(9)
    a = np.array([[9.0, 9.0], [1.0, 1.0]])
    b = np.array([[1.0, 1.2], [5.0, 5.0], [9.0, 9.1]])
    for _ in range(200):
        (c1, n1), (c2, n2) = variable_blx(a, 2, b, 3, 0.0, LO2, HI2, 3, 3, rng)
        assert n1 == n2 == 3
        for c in (c1, c2):
            # in b's order: b0 with a1, b1 copied, b2 with a0 (alpha 0: between the pair)
            assert c[0, 0] == 1.0 and 1.0 <= c[0, 1] <= 1.2
            np.testing.assert_array_equal(c[1], [5.0, 5.0])
            assert c[2, 0] == 9.0 and 9.0 <= c[2, 1] <= 9.1


def test_crossover_trims_and_extends_to_the_count():
    rng = np.random.default_rng(10)
    a = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]])
    seen = set()
    for _ in range(300):
        (c1, n1), (_, n2) = variable_blx(a, 4, a, 4, 0.0, LO2, HI2, 1, 6, rng)
        assert n1 == n2 == 4  # identical counts stay
        np.testing.assert_array_equal(c1[:4], a)
        (c1, n1), _ = variable_sbx(a, 1, a, 4, 0.5, LO2, HI2, 1, 6, rng)
        rows = c1[:n1]
        if n1 < 4:  # trimmed: a random ordered subset of a's rows
            assert all(any(np.array_equal(r, q) for q in a) for r in rows)
            seen.add(tuple(rows[:, 0]))
        if n1 > 4:  # extended: a's rows then new blocks in the box
            assert np.all((rows >= LO2) & (rows <= HI2))
    assert len(seen) > 3


@pytest.mark.parametrize("kind", ["sbx", "blx"])
def test_fixed_length_identical_parents_give_the_parents(kind):
    rng = np.random.default_rng(11)
    x = np.array([[1.5, 7.25, 3.0]])
    lo, hi = np.zeros(3), np.full(3, 10.0)
    for _ in range(100):
        if kind == "sbx":
            (c1, n1), (c2, n2) = variable_sbx(x, 1, x, 1, 15.0, lo, hi, 1, 1, rng)
        else:
            (c1, n1), (c2, n2) = variable_blx(x, 1, x, 1, 0.5, lo, hi, 1, 1, rng)
        assert n1 == n2 == 1
        np.testing.assert_array_equal(c1, x)
        np.testing.assert_array_equal(c2, x)


def test_variable_length_identical_parents_give_the_parents():
    rng = np.random.default_rng(12)
    x = np.full((5, 2), np.nan)
    x[:3] = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]
    (c1, n1), (c2, n2) = variable_sbx(x, 3, x, 3, 20.0, LO2, HI2, 1, 5, rng)
    assert n1 == n2 == 3
    np.testing.assert_array_equal(c1, x)
    np.testing.assert_array_equal(c2, x)


# --------------------------------------------------------------------------- mutation


def test_polynomial_mutation_rows_bounds_and_spread():
    rng = np.random.default_rng(13)
    blocks = np.full((4000, 2), 0.5)
    rows = np.arange(4000) % 2 == 0
    out = polynomial_mutation(blocks, rows, 20.0, np.zeros(2), np.ones(2), rng)
    np.testing.assert_array_equal(out[~rows], 0.5)
    assert np.all(out[rows] != 0.5) and np.all((out >= 0.0) & (out <= 1.0))
    # |delta| median: u = 1/4 -> 1 - (1/2)^(1/21) (for x at the centre the bound terms vanish)
    med = np.median(np.abs(out[rows] - 0.5))
    assert med == pytest.approx(1.0 - 0.5 ** (1 / 21), rel=0.1)
    assert np.mean(out[rows] > 0.5) == pytest.approx(0.5, abs=0.03)


def test_polynomial_mutation_at_the_bounds():
    rng = np.random.default_rng(14)
    blocks = np.tile([0.0, 1.0], (2000, 1))
    out = polynomial_mutation(blocks, np.ones(2000, bool), 5.0, np.zeros(2), np.ones(2), rng)
    assert np.all((out >= 0.0) & (out <= 1.0))
    assert np.mean(out[:, 0] > 0.0) > 0.4 and np.mean(out[:, 1] < 1.0) > 0.4


def test_mutate_count_resizes_and_stays_in_bounds():
    rng = np.random.default_rng(15)
    blocks = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    counts = []
    for _ in range(3000):
        new, n = mutate_count(blocks, 3, 1.0, 1, 8, LO2, HI2, rng)
        assert new.shape == (n, 2) and 1 <= n <= 8
        assert np.all((new >= LO2) & (new <= HI2))
        if n <= 3:
            assert all(any(np.array_equal(r, q) for q in blocks) for r in new)
        else:
            np.testing.assert_array_equal(new[:3], blocks)
        counts.append(n)
    assert {1, 2, 3, 4, 5} <= set(counts)
    new, n = mutate_count(blocks[:1], 1, 1.0, 1, 1, LO2, HI2, rng)  # fixed length: unchanged
    assert n == 1
    np.testing.assert_array_equal(new, blocks[:1])


# --------------------------------------------------------------------------- variation


def _triggers(rng, K, n_max, p_c=0.9, p_m=0.3):
    kinds = np.where(rng.random(K) < 0.5, "sbx", "blx")
    cross = rng.random(K) < p_c
    mut = rng.random((2 * K, 1 + n_max)) < p_m
    return kinds, cross, mut


def test_variation_counts_stay_in_bounds_over_10000_children():
    rng = np.random.default_rng(16)
    problem = _toy(n_min=2, n_max=6)
    X, counts = _population(rng, 100, 2, 6, problem.lower, problem.upper)
    pairs = rng.integers(0, 100, (5000, 2))
    kinds, cross, mut = _triggers(rng, 5000, 6, p_m=0.5)
    Xc, nc = variation(X, counts, pairs, kinds, cross, mut, 1.0, 1.0, problem, rng)
    assert Xc.shape == (10000, 6, 2) and nc.dtype == np.int64
    assert nc.min() >= 2 and nc.max() <= 6 and len(np.unique(nc)) == 5
    active = np.arange(6)[None, :] < nc[:, None]
    assert np.all(np.isfinite(Xc[active])) and np.all(np.isnan(Xc[~active]))
    assert np.all((Xc[active] >= 0.0) & (Xc[active] <= 10.0))


def test_variation_copies_without_crossover_and_mutation():
    rng = np.random.default_rng(17)
    problem = _toy()
    X, counts = _population(rng, 6, 1, 8, problem.lower, problem.upper)
    pairs = np.array([[0, 1], [2, 3], [5, 4]])
    mut = np.zeros((6, 9), bool)
    Xc, nc = variation(X, counts, pairs, "sbx", np.zeros(3, bool), mut, 20, 20, problem, rng)
    order = pairs.reshape(-1)
    np.testing.assert_array_equal(nc, counts[order])
    np.testing.assert_array_equal(Xc, X[order])
    mut[1, 1] = True  # only block 0 of child 1 mutates
    Xc, nc = variation(X, counts, pairs, "sbx", np.zeros(3, bool), mut, 20, 20, problem, rng)
    assert np.any(Xc[1, 0] != X[1, 0])
    np.testing.assert_array_equal(Xc[1, 1:], X[1, 1:])
    np.testing.assert_array_equal(np.delete(Xc, 1, 0), np.delete(X[order], 1, 0))


def test_variation_fixed_length_identical_parents():
    rng = np.random.default_rng(18)
    problem = _toy(n_min=1, n_max=1, d=4)
    X = np.tile([[[1.0, 2.0, 3.0, 4.0]]], (4, 1, 1))
    pairs = np.array([[0, 1], [2, 3]])
    kinds = np.array(["sbx", "blx"])
    Xc, nc = variation(
        X, np.ones(4, int), pairs, kinds, np.ones(2, bool), np.zeros((4, 2), bool), 20, 20,
        problem, rng,
    )  # fmt: skip
    np.testing.assert_array_equal(nc, 1)
    np.testing.assert_array_equal(Xc, X)


def test_variation_children_feasible_for_clipping_problem():
    rng = np.random.default_rng(19)
    problem = _toy(n_min=1, n_max=4)
    X, counts = _population(rng, 40, 1, 4, problem.lower, problem.upper)
    pairs = rng.integers(0, 40, (200, 2))
    kinds, cross, mut = _triggers(rng, 200, 4, p_m=1.0)
    Xc, nc = variation(X, counts, pairs, kinds, cross, mut, 1.0, 1.0, problem, rng, alpha=3.0)
    active = np.arange(4)[None, :] < nc[:, None]
    assert np.all((Xc[active] >= problem.lower) & (Xc[active] <= problem.upper))


def test_variation_children_feasible_for_haps_problem():
    rng = np.random.default_rng(20)
    problem = HapsSearchProblem(hapsmodel.PlacementProblem(hapsmodel.Scenario.load(DEMO)))
    X, counts = initial_population(problem, 40, seed=3)
    pairs = rng.integers(0, 40, (100, 2))
    kinds, cross, mut = _triggers(rng, 100, problem.n_max, p_m=0.6)
    Xc, nc = variation(X, counts, pairs, kinds, cross, mut, 5.0, 5.0, problem, rng, alpha=1.0)
    assert nc.min() >= problem.n_min and nc.max() <= problem.n_max
    active = np.arange(problem.n_max)[None, :] < nc[:, None]
    # valid chart points (decode would clip silently, so check the chart itself)
    np.testing.assert_array_equal(problem.problem.chart.clip(Xc[active]), Xc[active])
    pos = problem.positions(Xc, nc)
    assert all(problem.problem.is_feasible(pos[i, : nc[i]]) for i in range(len(nc)))


def test_variation_children_feasible_with_user_pair_constraint():
    placement = hapsmodel.PlacementProblem(hapsmodel.Scenario.load(DEMO), n_min=1, n_max=4)
    placement.subject_to_pairs(min_separation_m(50000.0))
    problem = HapsSearchProblem(placement)  # repair projects with IPOPT
    rng = np.random.default_rng(22)
    X, counts = initial_population(problem, 20, seed=4)
    pairs = rng.integers(0, 20, (30, 2))
    kinds, cross, mut = _triggers(rng, 30, problem.n_max, p_m=0.6)
    Xc, nc = variation(X, counts, pairs, kinds, cross, mut, 5.0, 5.0, problem, rng, alpha=1.0)
    assert nc.min() >= 1 and nc.max() <= 4
    pos = problem.positions(Xc, nc)
    # IPOPT's tolerance (then the chart clip) can leave micrometre-level violations
    worst = [max(placement.violations(pos[i, : nc[i]]).values()) for i in range(len(nc))]
    assert max(worst) < 1e-3


def test_variation_refuses_bad_inputs():
    rng = np.random.default_rng(21)
    problem = _toy(n_max=2)
    X, counts = _population(rng, 4, 1, 2, problem.lower, problem.upper)
    pairs = np.array([[0, 1]])
    with pytest.raises(InvalidInputError, match="mut must have shape"):
        variation(X, counts, pairs, "sbx", [True], np.zeros((2, 2), bool), 1, 1, problem, rng)
    with pytest.raises(InvalidInputError, match="unknown crossover"):
        variation(X, counts, pairs, "de", [True], np.zeros((2, 3), bool), 1, 1, problem, rng)
