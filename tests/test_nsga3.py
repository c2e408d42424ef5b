"""NSGA-III: reference directions, normalization, association, niching, the adaptive
perpendicular threshold, the crossover-type rule, HAPS runs and state."""

from __future__ import annotations

import numpy as np
import pytest
from _problems import small_zdt1, start

import hapsmodel as hm
import hapsmodel.solvers.nsga3 as n3
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.genetic import GeneticOptions
from hapsmodel.solvers.registry import make_options, solver_info
from hapsmodel.solvers.run import solve
from hapsmodel.solvers.search import HapsSearchProblem
from hapsmodel.solvers.sorting import fast_non_dominated_sort


def _solver(pop_size: int = 8, **options: float) -> n3.NSGA3:
    solver = n3.NSGA3(small_zdt1(), make_options("nsga3", pop_size=pop_size, **options))
    solver.initialize()
    return solver


# --------------------------------------------------------------------------- options


def test_options_defaults_and_validation() -> None:
    o = make_options("nsga3")
    assert isinstance(o, n3.NSGA3Options) and isinstance(o, GeneticOptions)
    info = solver_info("nsga3")
    assert info.cls is n3.NSGA3 and info.population_based and info.accepts_warm_start
    assert (o.d_dec_th, o.blx_alpha, o.n_partitions) == (0.5, 0.5, None)
    with pytest.raises(InvalidInputError, match="d_dec_th"):
        n3.NSGA3Options(d_dec_th=1.2)
    with pytest.raises(InvalidInputError, match="n_partitions"):
        n3.NSGA3Options(n_partitions=0)


# --------------------------------------------------------------------------- reference points


def test_das_dennis_two_objectives_99_partitions() -> None:
    W = n3.das_dennis(99, 2)
    assert W.shape == (100, 2)
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.sort(W[:, 0]), np.arange(100) / 99)


def test_das_dennis_three_objectives_and_defaults() -> None:
    W = n3.das_dennis(12, 3)
    assert W.shape == (91, 3) and len(np.unique(W, axis=0)) == 91
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    assert np.all(W >= 0)
    assert n3.default_partitions(2, 100) == 99
    assert n3.default_partitions(3, 100) == 12  # 91 directions; 13 partitions would give 105
    assert len(_solver(pop_size=8).directions) == 8


def test_das_dennis_matches_pymoo() -> None:
    ref_dirs = pytest.importorskip("pymoo.util.ref_dirs")
    ours = n3.das_dennis(6, 3)
    theirs = ref_dirs.get_reference_directions("das-dennis", 3, n_partitions=6)
    key = np.lexsort(ours.T[::-1])
    np.testing.assert_allclose(ours[key], theirs[np.lexsort(theirs.T[::-1])], atol=1e-12)


# --------------------------------------------------------------------------- normalization


def test_normalize_uses_ideal_and_hyperplane_intercepts() -> None:
    F = np.array([[1.0, 5.0], [3.0, 1.0], [2.0, 3.0]])
    Fn, ideal, intercepts = n3.normalize(F, np.arange(3))
    np.testing.assert_allclose(ideal, [1.0, 1.0])
    np.testing.assert_allclose(intercepts, [2.0, 4.0])  # extremes (0, 4) and (2, 0)
    np.testing.assert_allclose(Fn, [[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])


def test_normalize_falls_back_to_the_worst_point_of_the_first_front() -> None:
    # both extreme points coincide: the hyperplane is degenerate
    F = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 3.0]])
    _, _, intercepts = n3.normalize(F, np.array([0, 1, 2]))
    np.testing.assert_allclose(intercepts, [2.0, 3.0])
    # a hyperplane with a non-positive intercept is rejected as well
    assert n3._intercepts(np.array([[1.0, 0.0], [2.0, 1.0]])) is None
    np.testing.assert_allclose(n3._intercepts(np.array([[2.0, 0.0], [0.0, 4.0]])), [2.0, 4.0])


def test_associate_perpendicular_distance() -> None:
    W = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    Fn = np.array([[1.0, 0.1], [0.4, 0.6], [0.0, 2.0]])
    ref, dist = n3.associate(Fn, W)
    np.testing.assert_array_equal(ref, [0, 1, 2])
    np.testing.assert_allclose(dist, [0.1, 0.2 / np.sqrt(2), 0.0], atol=1e-12)


# --------------------------------------------------------------------------- niching


def test_niching_picks_the_closest_member_of_the_least_crowded_point() -> None:
    rng = np.random.default_rng(0)
    niche = np.array([2, 0, 1])
    ref = np.array([0, 0, 1, 1, 2])
    dist = np.array([0.1, 0.2, 0.5, 0.3, 0.0])
    assert n3.niching(1, niche, ref, dist, rng).tolist() == [3]


def test_niching_skips_points_without_candidates_and_random_in_crowded_niche() -> None:
    rng = np.random.default_rng(1)
    # point 0 has the smallest niche count but no candidate in the last front
    picks = n3.niching(2, np.array([0, 3, 5]), np.array([1, 1, 2]), np.zeros(3), rng)
    assert sorted(picks.tolist()) == [0, 1]
    # a non-empty niche gets a random member: over draws both members are taken
    firsts = {
        int(n3.niching(1, np.array([1]), np.array([0, 0]), np.array([0.0, 1.0]), rng)[0])
        for _ in range(40)
    }
    assert firsts == {0, 1}


def test_niching_fills_with_round_robin_over_points() -> None:
    rng = np.random.default_rng(2)
    ref = np.array([0, 0, 0, 1, 1, 2])
    dist = np.array([0.3, 0.1, 0.2, 0.9, 0.4, 0.5])
    picks = n3.niching(3, np.zeros(3, np.int64), ref, dist, rng)
    assert sorted(picks.tolist()) == [1, 4, 5]  # the closest member of every empty niche


def test_survival_fills_the_last_front_by_niching() -> None:
    solver = _solver(pop_size=4, n_partitions=2)  # directions (0,1), (.5,.5), (1,0)
    F = np.array([[0.0, 1.0], [1.0, 0.0], [0.45, 0.55], [0.5, 0.5], [0.1, 0.9], [2.0, 2.0]])
    X = np.arange(6.0).reshape(6, 1, 1)
    counts, CV = np.ones(6, np.int64), np.zeros(6)
    chosen = solver._survival_rule(X, counts, F, CV)(np.arange(6), 3)
    # one per reference point, the closest to the middle line among 2, 3
    assert sorted(chosen.tolist()) == [0, 1, 3]


# --------------------------------------------------------------------------- adaptive threshold


def test_adaptive_threshold_counts_unique_distances() -> None:
    dist = np.array([0.3, 0.1, 0.1, 0.2, 0.5, 0.3, 0.0, 0.4])
    # unique: 0, .1, .2, .3, .4, .5 -> the floor(8 / 2) = 4th is 0.3 (not .2 with duplicates)
    assert n3.adaptive_threshold(dist, 8) == pytest.approx(0.3)
    assert n3.adaptive_threshold(dist, 5) == pytest.approx(0.1)
    assert n3.adaptive_threshold(np.full(4, 0.2), 4) == pytest.approx(0.2)  # too few unique
    assert n3.adaptive_threshold(dist, 100) == pytest.approx(0.5)


def test_crossover_type_rule_uses_rank_decision_crowding_and_distance() -> None:
    solver = _solver(pop_size=6)
    solver.rank = np.array([0, 0, 0, 1, 0, 0])
    solver.d_dec = np.array([0.9, 0.9, 0.4, 0.9, 0.6, 0.7])
    solver.rho = np.array([0.1, 0.5, 0.1, 0.0, 0.2, 0.3])
    # threshold: unique (0, .1, .2, .3, .5), floor(6 / 2) = 3rd -> 0.2
    kinds = solver._crossover_kinds(np.column_stack([np.arange(6), np.arange(6)]))
    assert kinds.tolist() == ["sbx", "blx", "blx", "blx", "sbx", "blx"]
    pairs = np.array([[0, 4], [4, 1], [2, 0]])  # both must qualify
    assert solver._crossover_kinds(pairs).tolist() == ["sbx", "blx", "blx"]


def test_tournament_ties_broken_by_decision_crowding() -> None:
    solver = _solver(pop_size=20)
    solver.rank, solver.d_dec = np.array([1, 1]), np.array([0.2, 0.7])
    assert np.all(solver._mating_selection() == 1)
    solver.rank, solver.d_dec = np.array([0, 1]), np.array([0.0, 1.0])
    assert np.all(solver._mating_selection() == 0)


# --------------------------------------------------------------------------- runs


def test_step_population_size_front_and_timings() -> None:
    solver = _solver(pop_size=10)
    for _ in range(5):
        solver.step()
    assert len(solver.counts) == 10 and solver.n_evaluations == 60
    _, _, F, CV = solver.front()
    np.testing.assert_array_equal(fast_non_dominated_sort(F, CV), 0)
    assert len(np.unique(F, axis=0)) == len(F)
    assert all(v > 0 for v in solver.timings.values())


def test_haps_run_keeps_counts_in_range_and_everyone_feasible(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo, n_min=2, n_max=5, snapshots=list(demo.worst_epochs[:2]))
    search = HapsSearchProblem(prob)
    solver = start(search, make_options("nsga3", pop_size=12, seed=3), "nsga3")
    for _ in range(4):
        solver.step()
        assert np.all((solver.counts >= 2) & (solver.counts <= 5))
        pos = search.positions(solver.X, solver.counts)
        for p, n in zip(pos, solver.counts, strict=True):
            assert prob.is_feasible(p[:n])
        assert np.all(solver.CV == 0)


def test_demo_three_generations_feasible_front_and_elite(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo)
    result = solve(prob, "nsga3", generations=3, pop_size=8, seed=1)
    assert result.generation == 3 and result.n_evaluations == 32
    np.testing.assert_array_equal(fast_non_dominated_sort(result.F, result.CV), 0)
    positions = HapsSearchProblem(prob).positions(result.X, result.counts)
    assert all(prob.is_feasible(p[:n]) for p, n in zip(positions, result.counts, strict=True))
    np.testing.assert_array_equal(result.positions["ecef_m"], positions)
    elite = prob.elite(result.F[:, 0], result.counts, result.CV <= 0)
    assert result.elite == elite and result.elite.feasible
    assert result.elite.count == result.counts[elite.index]


def test_same_seed_identical_and_resume_bit_identical() -> None:
    a, b = _solver(pop_size=10, seed=4), _solver(pop_size=10, seed=4)
    for _ in range(3):
        a.step()
        b.step()
    np.testing.assert_array_equal(a.X, b.X)
    state = a.get_state()
    for _ in range(3):
        a.step()
    c = n3.NSGA3(small_zdt1(), make_options("nsga3", pop_size=10, seed=4))
    c.set_state(state)
    for _ in range(3):
        c.step()
    assert n3.NSGA3.STATE == ("X", "counts", "F", "CV", "rank", "d_dec", "rho")
    for name in n3.NSGA3.STATE:
        np.testing.assert_array_equal(getattr(c, name), getattr(a, name))
    assert c.generation == a.generation == 6
