"""Modified ASDNSGA-II: options, tournament, crossover-type rule, survival, HAPS runs, state."""

from __future__ import annotations

import numpy as np
import pytest
from _problems import small_zdt1, start

import hapsmodel as hm
import hapsmodel.solvers.asdnsga2 as asd
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.genetic import GeneticOptions, binary_tournament, select_unique_first
from hapsmodel.solvers.registry import make_options, solver_info
from hapsmodel.solvers.run import solve
from hapsmodel.solvers.search import HapsSearchProblem
from hapsmodel.solvers.sorting import fast_non_dominated_sort


def _solver(pop_size: int = 8, **options: float) -> asd.ASDNSGA2:
    solver = asd.ASDNSGA2(small_zdt1(), make_options("asdnsga2", pop_size=pop_size, **options))
    solver.initialize()
    return solver


# --------------------------------------------------------------------------- options


@pytest.mark.parametrize("field", ["d_dec_th", "d_obj_th"])
@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_thresholds_outside_unit_interval_are_refused(field: str, value: float) -> None:
    with pytest.raises(InvalidInputError, match=field):
        asd.ASDNSGA2Options(**{field: value})


def test_defaults_and_registry() -> None:
    o = make_options("asdnsga2")
    assert isinstance(o, asd.ASDNSGA2Options) and isinstance(o, GeneticOptions)
    assert (o.d_dec_th, o.d_obj_th, o.blx_alpha, o.pop_size, o.p_c) == (0.5, 0.5, 0.5, 100, 0.9)
    info = solver_info("asdnsga2")
    assert info.cls is asd.ASDNSGA2 and info.population_based and info.accepts_warm_start
    assert {"d_dec_th", "d_obj_th", "blx_alpha", "generations", "seed"} <= set(info.option_names)


# --------------------------------------------------------------------------- tournament


def test_tournament_lower_rank_wins_whatever_the_crowding() -> None:
    rng = np.random.default_rng(0)
    winners = binary_tournament(rng, 50, np.array([0, 1]), np.array([0.0, 1.0]))
    assert np.all(winners == 0)


def test_tournament_equal_rank_larger_scd_wins() -> None:
    rng = np.random.default_rng(0)
    winners = binary_tournament(rng, 50, np.array([3, 3]), np.array([0.2, 0.9]))
    assert np.all(winners == 1)


def test_tournament_full_tie_is_random() -> None:
    rng = np.random.default_rng(0)
    winners = binary_tournament(rng, 200, np.array([1, 1]), np.array([0.5, 0.5]))
    assert 60 < np.count_nonzero(winners == 0) < 140


def test_solver_tournament_uses_rank_then_scd_state() -> None:
    solver = _solver(pop_size=4)
    # individual 0: rank 0; 1 and 2: rank 1 (2 sparser); 3: rank 2
    solver.rank = np.array([0, 1, 1, 2])
    solver.scd = np.array([0.0, 0.1, 0.8, 1.0])
    rng = np.random.default_rng(5)
    solver.rng = np.random.default_rng(5)
    winners = solver._mating_selection()
    a = rng.integers(0, 4, 4)
    b = (a + rng.integers(1, 4, 4)) % 4
    expected = [
        {(0, 1): 0, (0, 2): 0, (0, 3): 0, (1, 2): 2, (1, 3): 1, (2, 3): 2}[tuple(sorted(p))]
        for p in zip(a.tolist(), b.tolist(), strict=True)
    ]
    np.testing.assert_array_equal(winners, expected)


# --------------------------------------------------------------------------- crossover type


def test_crossover_type_rule() -> None:
    solver = _solver(pop_size=6)
    solver.rank = np.array([0, 0, 0, 1, 0, 0])
    solver.d_dec = np.array([0.9, 0.9, 0.4, 0.9, 0.6, 0.5])
    solver.d_obj = np.array([0.9, 0.3, 0.9, 0.9, 0.51, 0.9])
    kinds = solver._crossover_kinds(np.column_stack([np.arange(6), np.arange(6)]))
    # only first-front parents above BOTH thresholds (strictly) qualify
    assert kinds.tolist() == ["sbx", "blx", "blx", "blx", "sbx", "blx"]
    pairs = np.array([[0, 4], [0, 1], [1, 0], [4, 3]])
    # the method's rule: SBX only when both parents qualify, whichever comes first
    assert solver._crossover_kinds(pairs).tolist() == ["sbx", "blx", "blx", "blx"]
    first = _solver(pop_size=6, crossover_rule="first")
    first.rank, first.d_dec, first.d_obj = solver.rank, solver.d_dec, solver.d_obj
    assert first._crossover_kinds(pairs).tolist() == ["sbx", "sbx", "blx", "sbx"]


def test_crossover_type_follows_the_option_thresholds() -> None:
    solver = _solver(pop_size=4, d_dec_th=0.2, d_obj_th=0.8)
    solver.rank = np.zeros(4, np.int64)
    solver.d_dec = np.array([0.3, 0.3, 0.1, 1.0])
    solver.d_obj = np.array([0.9, 0.7, 0.9, 1.0])
    pairs = np.column_stack([np.arange(4), np.arange(4)])
    assert solver._crossover_kinds(pairs).tolist() == ["sbx", "blx", "blx", "sbx"]


# --------------------------------------------------------------------------- survival


def test_last_front_is_cut_by_scd_with_index_ties() -> None:
    # front 0: one point; front 1: four points on a line, two must go.
    F = np.array([[0.0, 0.0], [1.0, 4.0], [2.0, 3.0], [3.0, 2.0], [4.0, 1.0]])
    X = np.array([[[0.0]], [[0.0]], [[1.0]], [[2.0]], [[3.0]]])
    counts = np.ones(5, np.int64)
    CV = np.zeros(5)
    solver = _solver(pop_size=4)
    rule = solver._survival_rule(X, counts, F, CV)
    chosen = rule(np.arange(5), 3)
    # d_obj is 1 for all four (boundaries inf, interior equal); d_dec is 1 at the ends and
    # 2/3 inside, so SCD = (1, 2/3, 2/3, 1): the two ends survive
    assert sorted(chosen.tolist()) == [0, 1, 4]
    F2, X2 = F[:3], np.array([[[0.0]], [[1.0]], [[2.0]]])
    chosen2 = solver._survival_rule(X2, counts[:3], F2, CV[:3])(np.arange(3), 2)
    assert sorted(chosen2.tolist()) == [0, 1]  # both of front 1 have SCD 1: lowest index


def test_duplicates_are_used_only_to_fill_up() -> None:
    F = np.array([[0.0, 1.0], [0.0, 1.0], [1.0, 0.0], [2.0, 2.0]])
    X = np.array([[[0.0]], [[0.0]], [[1.0]], [[2.0]]])
    counts = np.ones(4, np.int64)
    rule = _solver(pop_size=4)._survival_rule(X, counts, F, np.zeros(4))
    # 3 unique individuals: the dominated unique one is preferred to the duplicate
    assert select_unique_first(F, X, counts, 3, rule).tolist() == [0, 2, 3]
    assert select_unique_first(F, X, counts, 4, rule).tolist() == [0, 1, 2, 3]


def test_step_keeps_the_population_size_and_unique_first_front() -> None:
    solver = _solver(pop_size=10)
    for _ in range(5):
        solver.step()
    assert len(solver.counts) == 10 and solver.generation == 5
    assert solver.n_evaluations == 10 * 6
    _, _, F, CV = solver.front()
    assert len(np.unique(F, axis=0)) == len(F)
    np.testing.assert_array_equal(fast_non_dominated_sort(F, CV), 0)
    assert set(solver.timings) == {"evaluation_s", "selection_s", "variation_s"}
    assert all(v > 0 for v in solver.timings.values())


# --------------------------------------------------------------------------- HAPS runs


def test_haps_run_keeps_counts_in_range_and_everyone_feasible(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo, n_min=2, n_max=5, snapshots=list(demo.worst_epochs[:2]))
    search = HapsSearchProblem(prob)
    solver = start(search, make_options("asdnsga2", pop_size=12, seed=3), "asdnsga2")
    seen: set[int] = set()
    for _ in range(4):
        solver.step()
        assert np.all((solver.counts >= 2) & (solver.counts <= 5))
        seen.update(solver.counts.tolist())
        pos = search.positions(solver.X, solver.counts)
        for p, n in zip(pos, solver.counts, strict=True):
            assert prob.is_feasible(p[:n])
            assert np.all(np.isnan(p[n:]))
        assert np.all(solver.CV == 0)
    assert len(seen) > 1


def test_demo_three_generations_feasible_front_and_elite(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo)
    result = solve(prob, "asdnsga2", generations=3, pop_size=8, seed=1)
    assert result.status == "completed" and result.generation == 3
    assert result.n_evaluations == 8 * 4 and len(result.history) == 3
    np.testing.assert_array_equal(fast_non_dominated_sort(result.F, result.CV), 0)
    positions = HapsSearchProblem(prob).positions(result.X, result.counts)
    assert all(prob.is_feasible(p[:n]) for p, n in zip(positions, result.counts, strict=True))
    np.testing.assert_array_equal(result.positions["ecef_m"], positions)
    elite = prob.elite(result.F[:, 0], result.counts, result.CV <= 0)
    assert result.elite == elite
    i = result.elite.index
    assert result.elite.count == result.counts[i] and result.elite.objective_m == result.F[i, 0]
    assert result.elite.feasible
    meets = result.F[:, 0] <= prob.threshold_m
    if result.elite.meets_threshold:
        assert result.counts[i] == result.counts[meets].min()
    else:
        assert not meets.any() and result.F[i, 0] == result.F[:, 0].min()


def test_same_seed_gives_identical_results(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo, snapshots=list(demo.worst_epochs[:2]))
    a = solve(prob, "asdnsga2", generations=3, pop_size=8, seed=7)
    b = solve(prob, "asdnsga2", generations=3, pop_size=8, seed=7)
    np.testing.assert_array_equal(a.F, b.F)
    np.testing.assert_array_equal(a.counts, b.counts)
    np.testing.assert_array_equal(a.X, b.X)
    c = solve(prob, "asdnsga2", generations=3, pop_size=8, seed=8)
    assert not np.array_equal(c.X, a.X)


def test_resumed_run_is_bit_identical() -> None:
    solver = _solver(pop_size=10)
    for _ in range(3):
        solver.step()
    state = solver.get_state()
    for _ in range(3):
        solver.step()
    other = asd.ASDNSGA2(small_zdt1(), make_options("asdnsga2", pop_size=10))
    other.set_state(state)
    for _ in range(3):
        other.step()
    assert asd.ASDNSGA2.STATE == ("X", "counts", "F", "CV", "rank", "d_dec", "d_obj", "scd")
    for name in asd.ASDNSGA2.STATE:
        np.testing.assert_array_equal(getattr(other, name), getattr(solver, name))
    assert other.generation == solver.generation == 6
    assert other.n_evaluations == solver.n_evaluations
