"""MOPSO: hand-checked archive, leaders and ANND-matched flight, bounds and feasibility on the
demo, reproducibility and checkpoints, and hypervolume against pymoo's NSGA-II."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from _problems import start

import hapsmodel.solvers.mopso as mp
import hapsmodel.solvers.swarm as sw
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.first_population import PopulationOptions
from hapsmodel.solvers.registry import available_solvers, make_options, solver_info
from hapsmodel.solvers.run import Checkpoint, run, solve
from hapsmodel.solvers.search import ContinuousProblem, HapsSearchProblem, SearchProblem
from hapsmodel.solvers.sorting import dominates_matrix, unique_mask

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"


@dataclass
class ToyProblem(SearchProblem):
    """A variable-length problem in the unit square: (mean squared distance to a target, n)."""

    n_min: int = 1
    n_max: int = 4
    n_obj: int = 2
    block_dim: int = 2
    block_lower: np.ndarray = None  # type: ignore[assignment]
    block_upper: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.block_lower = np.zeros(2)
        self.block_upper = np.ones(2)

    def evaluate(self, X: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        f1 = np.nanmean(np.sum((X - 0.3) ** 2, axis=2), axis=1) + 1.0 / counts
        return np.column_stack([f1, counts.astype(float)]), np.zeros(len(counts))

    def repair(self, X: np.ndarray, counts: np.ndarray) -> np.ndarray:
        return np.clip(X, 0.0, 1.0)


def _blocks(rows: list[list[list[float]]], n_max: int) -> np.ndarray:
    """Padded (K, n_max, d) array from per-individual lists of blocks."""
    d = len(rows[0][0])
    out = np.full((len(rows), n_max, d), np.nan)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


# --------------------------------------------------------------------------- options, registry


def test_registered_with_table_ii_defaults_and_checked_options() -> None:
    assert "mopso" in [info.name for info in available_solvers()]
    info = solver_info("mopso")
    assert info.cls is mp.MOPSO and info.population_based and info.accepts_warm_start
    assert {"w", "c1", "c2", "archive_size", "v_max_fraction"} <= set(info.option_names)
    o = make_options("mopso")
    assert isinstance(o, mp.MOPSOOptions) and isinstance(o, PopulationOptions)
    assert (o.w, o.c1, o.c2, o.archive_size, o.v_max_fraction) == (0.5, 1.5, 2.0, None, 0.5)
    assert (o.pop_size, o.p_m, o.eta_m) == (100, 0.1, 20.0)
    assert o.capacity == 100 and make_options("mopso", archive_size=7).capacity == 7
    for bad in ({"w": -1.0}, {"v_max_fraction": 0.0}, {"archive_size": 0}, {"c2": -0.1}):
        with pytest.raises(InvalidInputError):
            make_options("mopso", **bad)


# --------------------------------------------------------------------------- archive


def test_stratified_archive_update_by_hand() -> None:
    # (PEB, count) like the HAPS problem; X are one-row-per-HAPS blocks in 1-D
    rows = [
        [[0.1]],  # 0: n=1, PEB 40                       -> kept
        [[0.1], [0.2]],  # 1: n=2, PEB 30                -> kept (best of n=2)
        [[0.3], [0.4]],  # 2: n=2, PEB 35                -> worse PEB of the same count
        [[0.1], [0.2], [0.3]],  # 3: n=3, PEB 32         -> dominated by entry 1
        [[0.5], [0.6], [0.7]],  # 4: n=3, PEB 20         -> kept
        [[0.7], [0.5], [0.6]],  # 5: duplicate of 4 (HAPS order differs) -> removed
        [[0.1], [0.2], [0.3], [0.4]],  # 6: n=4, PEB 10, infeasible: the only n=4 -> kept
        [[0.8], [0.9]],  # 7: n=2, PEB 30 tie with 1, other blocks -> one per count: 1 kept
    ]
    X = _blocks(rows, 4)
    counts = np.array([1, 2, 2, 3, 3, 3, 4, 2])
    F = np.column_stack([[40, 30, 35, 32, 20, 20, 10, 30], counts]).astype(float)
    CV = np.array([0, 0, 0, 0, 0, 0, 0.5, 0])
    keep = sw.update_archive(X, counts, F, CV, size=10)
    np.testing.assert_array_equal(keep, [0, 1, 4, 6])  # every count, from its first front
    assert len(np.unique(counts[keep])) == len(keep)  # one member per count

    # without 4 and 5, count 3's best (entry 3) is dominated by entry 1: it stays, from front 1
    rest = np.array([0, 1, 2, 3, 6, 7])
    kept = rest[sw.update_archive(X[rest], counts[rest], F[rest], CV[rest], size=10)]
    np.testing.assert_array_equal(kept, [0, 1, 3, 6])

    # nothing feasible: per count the least-violating front that has it, best PEB there
    CV_all = np.array([3.0, 2.0, 2.0, 5.0, 4.0, 4.0, 1.0, 2.5])
    np.testing.assert_array_equal(sw.update_archive(X, counts, F, CV_all, size=10), [0, 1, 4, 6])


def test_single_count_archive_is_the_truncated_non_dominated_set() -> None:
    rng = np.random.default_rng(3)
    f1 = np.sort(rng.random(40))
    F = np.vstack([np.column_stack([f1, 1.0 - np.sqrt(f1)]), rng.random((20, 2)) + 1.0])
    X = rng.random((60, 1, 5))
    counts = np.ones(60, np.int64)
    CV = np.zeros(60)
    # the dominated extras are gone; every non-dominated point stays when there is room
    np.testing.assert_array_equal(sw.update_archive(X, counts, F, CV, size=100), np.arange(40))
    # too many: truncated by crowding, the two extremes (infinite crowding) survive
    keep = sw.update_archive(X, counts, F, CV, size=10)
    assert len(keep) == 10 and {0, 39} <= set(keep.tolist())
    assert not dominates_matrix(F[keep]).any()


# --------------------------------------------------------------------------- leaders


def test_leader_has_the_particles_count_and_wins_on_crowding() -> None:
    rng = np.random.default_rng(0)
    archive_counts = np.array([1, 2, 2, 3, 3, 3])
    crowding = np.array([0.5, np.inf, 0.1, 0.2, 0.3, 0.4])
    counts = rng.integers(1, 5, 200)
    leaders = sw.select_leaders(counts, archive_counts, crowding, rng)
    has = counts <= 3
    np.testing.assert_array_equal(archive_counts[leaders[has]], counts[has])
    assert np.all(leaders[~has] == -1)
    # with two candidates the infinitely crowded one always wins the tournament
    assert np.all(leaders[counts == 2] == 1)
    # with three, the least crowded (index 3) can never win a tournament of distinct ones
    assert not np.any(leaders[counts == 3] == 3)


def test_a_valid_leader_is_kept_and_an_invalid_one_redrawn() -> None:
    archive_counts = np.array([1, 2, 2, 3, 3, 3])
    crowding = np.array([0.5, np.inf, 0.1, 0.2, 0.3, 0.4])
    counts = np.array([2, 3, 3, 2, 1, 4])
    current = np.array([2, 3, 0, -1, 0, 5])
    rng = np.random.default_rng(1)
    state = rng.bit_generator.state
    leaders = sw.select_leaders(counts, archive_counts, crowding, rng, current)
    # kept: member 2 (count 2, even though the least crowded) and member 3 (count 3)
    # redrawn: particle 2 (its leader has count 1) and particle 3 (none) by the tournament,
    # particle 4's leader is kept; particle 5 has no same-count member at all
    np.testing.assert_array_equal(leaders[[0, 1, 3, 4, 5]], [2, 3, 1, 0, -1])
    assert leaders[2] in (4, 5)
    # only the redrawn particles consume draws: the same as drawing for them alone
    rng.bit_generator.state = state
    alone = sw.select_leaders(counts[[2, 3]], archive_counts, crowding, rng)
    np.testing.assert_array_equal(leaders[[2, 3]], alone)


def test_leaders_persist_through_archive_updates() -> None:
    prob = ToyProblem(n_min=1, n_max=1)  # a single count: the archive is a whole front
    s = start(prob, mp.MOPSOOptions(pop_size=20, generations=10, seed=2, p_m=0.1), "mopso")
    kept = 0
    for _ in range(8):
        before = s.archive_X.copy()
        old = s.leaders.copy()
        s.step()
        ok = s.leaders >= 0
        np.testing.assert_array_equal(s.archive_counts[s.leaders[ok]], s.counts[ok])
        # a held leader still points to the same member of the re-indexed archive
        held = (old >= 0) & ok
        np.testing.assert_array_equal(s.archive_X[s.leaders[held]], before[old[held]])
        kept += int(held.sum())
    assert kept > 0


def test_leaders_in_a_run_always_share_the_count() -> None:
    prob = ToyProblem()
    s = start(prob, mp.MOPSOOptions(pop_size=20, generations=10, seed=2, p_m=0.3), "mopso")
    for _ in range(8):
        leaders = sw.select_leaders(s.counts, s.archive_counts, s.archive_crowding, s.rng)
        ok = leaders >= 0
        np.testing.assert_array_equal(s.archive_counts[leaders[ok]], s.counts[ok])
        missing = ~np.isin(s.counts, s.archive_counts)
        np.testing.assert_array_equal(~ok, missing)
        s.step()


# --------------------------------------------------------------------------- flight


def _two_haps_solver(x, pbest, leader, V=None, pbest_n=2, p_m=0.0) -> mp.MOPSO:
    """A 4-particle swarm of identical particles with a given pbest and one-member archive."""
    prob = ToyProblem(n_min=1, n_max=2)
    opts = mp.MOPSOOptions(pop_size=4, generations=5, seed=1, p_m=p_m)
    s = mp.MOPSO(prob, opts)
    X = np.repeat(np.asarray(x, float)[None], 4, axis=0)
    n = X.shape[1]
    X = np.concatenate([X, np.full((4, 2 - n, 2), np.nan)], axis=1)
    s.initialize(X, np.full(4, n))
    state = s.get_state()
    state["pbest_X"] = np.repeat(_blocks([pbest], 2), 4, axis=0)
    state["pbest_counts"] = np.full(4, pbest_n)
    state["archive_X"] = _blocks([leader], 2)
    state["archive_counts"] = np.array([len(leader)])
    state["archive_F"] = np.array([[0.0, len(leader)]])
    state["archive_CV"] = np.zeros(1)
    state["archive_crowding"] = np.array([np.inf])
    if V is not None:
        state["V"] = np.repeat(np.asarray(V, float)[None], 4, axis=0)
    s.set_state(state)
    return s


def test_each_block_flies_toward_its_annd_counterpart() -> None:
    x = [[0.4, 0.4], [0.6, 0.6]]
    pbest = [[0.7, 0.7], [0.3, 0.3]]  # listed in the opposite order
    leader = [[0.35, 0.3], [0.65, 0.7]]
    s = _two_haps_solver(x, pbest, leader)
    rng = np.random.default_rng()
    rng.bit_generator.state = s.rng.bit_generator.state
    s.step()
    # ANND: block 0 (0.4, 0.4) pairs with pbest block 1 (0.3, 0.3), block 1 with block 0
    pb = np.array([[0.3, 0.3], [0.7, 0.7]])
    ld = np.array(leader)
    r1, r2 = rng.random((4, 2, 2)), rng.random((4, 2, 2))  # single leader: no tournament draw
    o = s.options
    expected_v = np.clip(o.c1 * r1 * (pb - x) + o.c2 * r2 * (ld - x), -0.5, 0.5)
    np.testing.assert_allclose(s.V, expected_v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.X, np.asarray(x) + expected_v, rtol=0, atol=1e-15)
    # block 0 moved down toward (0.3, 0.3), block 1 up toward (0.7, 0.7)
    assert np.all(s.V[:, 0] <= 0) and np.all(s.V[:, 1] >= 0)
    np.testing.assert_array_equal(
        sw.matched_targets(
            np.array([x]), np.array([2]), np.array([pbest]), np.array([2]), np.array([True])
        )[0],
        pb,
    )


def test_cognitive_and_social_terms_are_skipped_across_counts() -> None:
    # a 1-HAPS particle whose pbest has 2 HAPS and whose count the archive lacks: only inertia
    s = _two_haps_solver(
        [[0.5, 0.5]],
        [[0.1, 0.1], [0.9, 0.9]],
        [[0.2, 0.2], [0.8, 0.8]],
        V=[[0.2, -0.1], [np.nan, np.nan]],
    )
    s.step()
    np.testing.assert_allclose(s.V[:, 0], [[0.1, -0.05]] * 4, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.X[:, 0], [[0.6, 0.45]] * 4, rtol=0, atol=1e-15)
    assert np.isnan(s.V[:, 1]).all() and np.isnan(s.X[:, 1]).all()


def test_velocity_is_clamped_and_corrected_by_the_repair() -> None:
    # pulled far to the right: v is clamped to half the box, then cut by the wall at 1
    s = _two_haps_solver(
        [[0.9, 0.5]], [[1.0, 0.5]], [[1.0, 0.5]], V=[[0.5, 0.0], [np.nan, np.nan]], pbest_n=1
    )
    s.step()
    np.testing.assert_allclose(s.X[:, 0, 0], 1.0)
    np.testing.assert_allclose(s.V[:, 0, 0], 0.1, rtol=0, atol=1e-15)  # the step actually made


def test_carry_velocity_follows_surviving_blocks() -> None:
    old = np.array([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])
    v = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    got, survived = sw.carry_velocity(old, v, old[[0, 2]])
    np.testing.assert_array_equal(got, v[[0, 2]])
    assert survived.all()
    new = np.vstack([old, [[0.9, 0.4]]])
    got, survived = sw.carry_velocity(old, v, new)
    np.testing.assert_array_equal(got, np.vstack([v, [[0.0, 0.0]]]))
    np.testing.assert_array_equal(survived, [True, True, True, False])


def test_counts_stay_in_bounds_with_consistent_padding() -> None:
    prob = ToyProblem(n_min=2, n_max=5)
    s = start(prob, mp.MOPSOOptions(pop_size=30, generations=30, seed=4, p_m=0.5), "mopso")
    seen = set()
    for _ in range(25):
        s.step()
        seen |= set(s.counts.tolist())
        for X, counts in ((s.X, s.counts), (s.pbest_X, s.pbest_counts), (s.V, s.counts)):
            assert np.all((counts >= 2) & (counts <= 5))
            active = np.arange(5)[None, :] < counts[:, None]
            assert np.isfinite(X[active]).all() and np.isnan(X[~active]).all()
        assert np.all((s.X[np.isfinite(s.X)] >= 0) & (s.X[np.isfinite(s.X)] <= 1))
    assert seen == {2, 3, 4, 5}  # count mutation does change counts


# --------------------------------------------------------------------------- HAPS demo


@pytest.fixture(scope="module")
def demo_problem():
    from hapsmodel.model.problem import PlacementProblem
    from hapsmodel.scenario.scenario import Scenario

    return PlacementProblem(Scenario.load(DEMO_H5))


def _all_feasible(prob, search: HapsSearchProblem, X: np.ndarray, counts: np.ndarray) -> bool:
    pos = search.positions(X, counts)
    return all(prob.is_feasible(pos[i, :n]) for i, n in enumerate(counts))


def test_every_particle_is_feasible_on_the_demo(demo_problem) -> None:
    search = HapsSearchProblem(demo_problem)
    s = start(search, mp.MOPSOOptions(pop_size=20, generations=6, seed=5, p_m=0.3), "mopso")
    assert _all_feasible(demo_problem, search, s.X, s.counts)
    for _ in range(6):
        s.step()
        assert _all_feasible(demo_problem, search, s.X, s.counts)
        X, counts, F, CV = s.front()
        assert len(np.unique(counts)) == len(counts)  # one archive member per count
        assert unique_mask(F, X, counts).all() and np.all(CV <= 0)
        np.testing.assert_array_equal(F[:, 1], counts)
        assert _all_feasible(demo_problem, search, X, counts)
    assert set(s.timings) == {"evaluation_s", "selection_s", "variation_s"}
    assert all(v > 0 for v in s.timings.values())


def test_feasible_after_ipopt_repair_with_a_separation_constraint(demo_problem) -> None:
    from hapsmodel.model.constraints.constraint_set import min_separation_m
    from hapsmodel.model.problem import PlacementProblem

    prob = PlacementProblem(demo_problem.scenario, n_min=2, n_max=4)
    prob.subject_to_pairs(min_separation_m(30e3))
    search = HapsSearchProblem(prob)
    s = start(search, mp.MOPSOOptions(pop_size=6, generations=2, seed=6, p_m=0.5), "mopso")
    for _ in range(2):
        s.step()
        assert _all_feasible(prob, search, s.X, s.counts)


# --------------------------------------------------------------------------- reproducibility


def _toy_run(seed: int, generations: int = 15):
    return solve(ToyProblem(), "mopso", pop_size=16, generations=generations, seed=seed, p_m=0.3)


def test_same_seed_gives_identical_results() -> None:
    a, b, c = _toy_run(7), _toy_run(7), _toy_run(8)
    for name in ("X", "counts", "F", "CV"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert [h["best_by_count"] for h in a.history] == [h["best_by_count"] for h in b.history]
    assert not (a.F.shape == c.F.shape and np.array_equal(a.F, c.F))


def test_state_round_trip_continues_identically() -> None:
    prob = ToyProblem()
    opts = mp.MOPSOOptions(pop_size=16, generations=14, seed=9, p_m=0.3)
    ref = start(prob, opts, "mopso")
    for _ in range(6):
        ref.step()
    state = ref.get_state()
    X0 = state["X"].copy()
    for _ in range(8):
        ref.step()
    np.testing.assert_array_equal(state["X"], X0)  # the state is a copy

    resumed = mp.MOPSO(prob, opts)
    resumed.set_state(state)
    assert resumed.generation == 6 and resumed.n_evaluations == 16 * 7
    for _ in range(8):
        resumed.step()
    a, b = ref.get_state(), resumed.get_state()
    for k in mp.MOPSO.STATE:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert a["rng_state"] == b["rng_state"] and a["n_evaluations"] == b["n_evaluations"]


def _assert_same_run(res, full) -> None:
    for name in ("X", "counts", "F", "CV"):
        np.testing.assert_array_equal(getattr(res, name), getattr(full, name))
    assert res.status == full.status == "completed"
    assert res.generation == full.generation == 10
    assert res.n_evaluations == full.n_evaluations == 16 * 11
    assert [h["n_evals"] for h in res.history] == [h["n_evals"] for h in full.history]
    assert [h["generation"] for h in res.history] == list(range(1, 11))
    assert [h["best_by_count"] for h in res.history] == [h["best_by_count"] for h in full.history]


def test_run_continued_with_more_generations_matches_an_uninterrupted_run() -> None:
    prob = ToyProblem()
    full = run(prob, ["mopso"], mp.MOPSOOptions(pop_size=16, generations=10, seed=3))["mopso"]
    saved: list[Checkpoint] = []
    part = run(
        prob,
        ["mopso"],
        mp.MOPSOOptions(pop_size=16, generations=4, seed=3),
        on_checkpoint=saved.append,
    )["mopso"]
    assert part.generation == 4 and [c.status for c in saved] == ["completed"]
    res = run(
        prob, ["mopso"], mp.MOPSOOptions(pop_size=16, generations=10, seed=3), resume=saved[-1]
    )["mopso"]
    _assert_same_run(res, full)


def test_interrupted_run_resumes_to_the_uninterrupted_result() -> None:
    prob = ToyProblem()
    opts = mp.MOPSOOptions(pop_size=16, generations=10, seed=3)
    full = run(prob, ["mopso"], opts)["mopso"]
    rounds: list[int] = []
    saved: list[Checkpoint] = []

    def should_stop() -> bool:
        rounds.append(1)
        return len(rounds) == 4

    part = run(prob, ["mopso"], opts, should_stop=should_stop, on_checkpoint=saved.append)
    assert part["mopso"].status == "interrupted" and part["mopso"].generation == 4
    assert [c.status for c in saved] == ["interrupted"]
    assert saved[-1].states["mopso"]["generation"] == 4
    _assert_same_run(run(prob, ["mopso"], opts, resume=saved[-1])["mopso"], full)


# --------------------------------------------------------------------------- benchmarks

# Minimum ratio of MOPSO's median hypervolume to NSGA-II's (measured 1.03, 1.09, 1.02 and
# 0.99; DTLZ2 needs the leaders kept across generations, see the solver notes).
BENCHMARKS = {"zdt1": 0.97, "zdt2": 0.97, "zdt3": 0.97, "dtlz2": 0.97}


def _pymoo_problem(name: str):
    from pymoo.problems import get_problem

    return get_problem(name, n_var=11, n_obj=2) if name == "dtlz2" else get_problem(name)


@pytest.mark.slow  # ~1.5 minutes on 2 cores: CI runs it with the slow tests
@pytest.mark.parametrize("name", list(BENCHMARKS))
def test_hypervolume_against_pymoo_nsga2(name: str) -> None:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.indicators.hv import HV
    from pymoo.optimize import minimize

    pymoo_problem = _pymoo_problem(name)
    hv = HV(ref_point=np.array([1.1, 1.1]))
    problem = ContinuousProblem(pymoo_problem.evaluate, pymoo_problem.xl, pymoo_problem.xu)
    ours, theirs = [], []
    for seed in range(5):
        # 100 initial + 99 x 100 = 10,000 evaluations, as NSGA-II's budget below
        res = solve(problem, "mopso", generations=99, seed=seed)
        assert res.n_evaluations == 10_000
        ours.append(hv(res.F))
        ref = minimize(pymoo_problem, NSGA2(pop_size=100), ("n_eval", 10_000), seed=seed)
        theirs.append(hv(ref.F))
    ratio = np.median(ours) / np.median(theirs)
    assert ratio >= BENCHMARKS[name], (name, ours, theirs, ratio)
