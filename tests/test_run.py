"""The run loop (:mod:`hapsmodel.solvers.run`): fair comparison, callbacks, checkpoints and
bit-identical resume, warm starts, budgets, the elite and status rules, and a solver that is
neither population-based nor generational running through the same contract.

Most tests use the test-only toy solvers of ``_toy_solver.py`` on the demo scenario.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _toy_solver import TOY_NAME, TOY_SCAN_NAME, TOY_WIDE_NAME, registered
from test_result_file import assert_same_result

import hapsmodel as hm
from hapsmodel import PlacementProblem, Scenario, run, solve
from hapsmodel.cli import main
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.results.result import Checkpoint, read_checkpoint, read_results, write_results
from hapsmodel.solvers import available_solvers
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.run import solver_options
from hapsmodel.solvers.search import ContinuousProblem, HapsSearchProblem

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"
TOYS = [TOY_NAME, TOY_WIDE_NAME]
SMALL = {"generations": 3, "pop_size": 8, "seed": 4}


@pytest.fixture(autouse=True)
def toys() -> Iterator[None]:
    """The toy solvers are registered during each test only."""
    with registered():
        yield


@pytest.fixture(scope="module")
def problem() -> PlacementProblem:
    return PlacementProblem(Scenario.load(DEMO_H5))


def _saver(path: Path, problem: PlacementProblem, seen: list[str]) -> Any:
    def save(checkpoint: Checkpoint) -> None:
        seen.append(checkpoint.status)
        write_results(
            path, checkpoint.results, DEMO_H5, problem, checkpoint.states, status=checkpoint.status
        )

    return save


# --------------------------------------------------------------------------- fair runs


def test_fair_mode_shares_the_first_population_and_interleaves(problem: PlacementProblem) -> None:
    seen: list[tuple[str, int]] = []
    initial: dict[str, Any] = {}

    def on_step(solver: Any, entry: dict[str, Any]) -> None:
        seen.append((solver.name, entry["generation"]))
        initial[solver.name] = solver.initial
        assert solver.total_steps == 3

    results = run(problem, TOYS, SMALL, on_step=on_step)
    assert seen == [(n, g) for g in (1, 2, 3) for n in TOYS]
    for a, b in zip(initial[TOY_NAME], initial[TOY_WIDE_NAME], strict=True):
        np.testing.assert_array_equal(a, b)
    expected = initial_population(HapsSearchProblem(problem), 8, 4)
    np.testing.assert_array_equal(initial[TOY_NAME][0], expected[0])
    assert not np.array_equal(results[TOY_NAME].F, results[TOY_WIDE_NAME].F)


def test_side_by_side_equals_a_single_run(problem: PlacementProblem) -> None:
    together = run(problem, TOYS, SMALL)
    alone = solve(problem, TOY_WIDE_NAME, **SMALL)
    assert_same_result(together[TOY_WIDE_NAME], alone)


def test_options_must_be_fair_and_valid() -> None:
    with pytest.raises(InvalidInputError, match="one seed for every solver"):
        solver_options(TOYS, {TOY_NAME: {"seed": 1}, TOY_WIDE_NAME: {"seed": 2}})
    with pytest.raises(InvalidInputError, match="unknown solver 'nope'; choose one of"):
        solver_options(["nope"])
    with pytest.raises(InvalidInputError, match="named twice"):
        solver_options([TOY_NAME, TOY_NAME])
    with pytest.raises(InvalidInputError, match="unknown option"):
        solver_options([TOY_NAME], {"speed": 3})
    with pytest.raises(InvalidInputError, match="pop_size must be an even number"):
        solver_options([TOY_NAME], {"pop_size": 5})
    with pytest.raises(InvalidInputError, match="pop_size must be a whole number"):
        solver_options([TOY_NAME], {"pop_size": "8"})
    with pytest.raises(InvalidInputError, match="seed must lie in"):
        solver_options([TOY_NAME], {"seed": -1})
    opts = solver_options(TOYS, {"generations": 2, "pop_size": 6})
    assert {o.generations for o in opts.values()} == {2} and opts[TOY_NAME].pop_size == 6
    # common options reach only the solvers that take them
    mixed = solver_options([TOY_NAME, TOY_SCAN_NAME], {"generations": 2, "points_per_step": 5})
    assert mixed[TOY_NAME].generations == 2 and mixed[TOY_SCAN_NAME].points_per_step == 5
    assert not hasattr(mixed[TOY_SCAN_NAME], "generations")


def test_every_registered_solver_declares_its_capabilities() -> None:
    infos = {info.name: info for info in available_solvers()}
    assert {"asdnsga2", "nsga3", "mopso", TOY_SCAN_NAME} <= set(infos)
    for info in infos.values():
        assert info.is_installed() and info.cls.name == info.name
        assert "seed" in info.option_names and "max_evaluations" in info.option_names
        assert info.population_based == ("pop_size" in info.option_names)
        if info.accepts_warm_start:
            assert info.population_based
    assert not infos[TOY_SCAN_NAME].population_based


# --------------------------------------------------------------------------- checkpoints


class _CrashError(Exception):
    pass


def test_checkpoint_then_resume_is_bit_identical(tmp_path: Path, problem: PlacementProblem) -> None:
    options = {**SMALL, "generations": 6}
    straight = run(problem, TOYS, options)
    path = tmp_path / "run.h5"
    statuses: list[str] = []

    def crash(solver: Any, entry: dict[str, Any]) -> None:
        if entry["generation"] == 5:
            raise _CrashError

    with pytest.raises(_CrashError):
        run(problem, TOYS, options, on_step=crash, on_checkpoint=_saver(path, problem, statuses),
            checkpoint_every=2)  # fmt: skip
    assert statuses == ["running"] * 3  # after the start, at 2 and at 4
    on_disk = read_results(path)
    assert on_disk.status == "running" and on_disk.generation == 4
    assert all(on_disk.has_state.values())
    checkpoint = read_checkpoint(path)
    resumed = run(problem, TOYS, options, on_checkpoint=_saver(path, problem, statuses),
                  checkpoint_every=2, resume=checkpoint)  # fmt: skip
    final = read_results(path)
    assert final.status == "completed" and final.generation == 6 and statuses[-1] == "completed"
    for name in TOYS:
        assert_same_result(resumed[name], straight[name])
        assert_same_result(final.results[name], straight[name])
        # the resumed history keeps the recorded entries, wall times included
        recorded = on_disk.results[name].history[3]["runtime_s"]
        assert resumed[name].history[3]["runtime_s"] == recorded


def test_should_stop_ends_with_interrupted_results(
    tmp_path: Path, problem: PlacementProblem
) -> None:
    options = {**SMALL, "generations": 5}
    path = tmp_path / "run.h5"
    steps: list[int] = []
    statuses: list[str] = []
    results = run(
        problem, TOYS, options,
        on_step=lambda solver, entry: steps.append(entry["generation"]),
        should_stop=lambda: len(steps) >= 6,
        on_checkpoint=_saver(path, problem, statuses),
    )  # fmt: skip
    assert {r.status for r in results.values()} == {"interrupted"}
    assert {r.generation for r in results.values()} == {3} and statuses == ["interrupted"]
    saved = read_results(path)
    assert saved.status == "interrupted" and saved.generation == 3
    resumed = run(problem, TOYS, options, resume=read_checkpoint(path))
    straight = run(problem, TOYS, options)
    for name in TOYS:
        assert_same_result(resumed[name], straight[name])


def test_resume_refuses_changed_options(tmp_path: Path, problem: PlacementProblem) -> None:
    path = tmp_path / "run.h5"
    run(problem, TOYS, SMALL, on_checkpoint=_saver(path, problem, []), checkpoint_every=1)
    checkpoint = read_checkpoint(path)
    with pytest.raises(InvalidInputError, match="differ from the checkpoint's in seed"):
        run(problem, TOYS, {**SMALL, "seed": 5}, resume=checkpoint)
    with pytest.raises(InvalidInputError, match="beyond the 2 generations"):
        run(problem, TOYS, {**SMALL, "generations": 2}, resume=checkpoint)
    with pytest.raises(InvalidInputError, match="the checkpoint holds solvers"):
        run(problem, [TOY_NAME], SMALL, resume=checkpoint)
    longer = run(problem, TOYS, {**SMALL, "generations": 5}, resume=checkpoint)
    straight = run(problem, TOYS, {**SMALL, "generations": 5})
    assert_same_result(longer[TOY_NAME], straight[TOY_NAME])


def test_corrupt_state_is_refused(tmp_path: Path, problem: PlacementProblem) -> None:
    path = tmp_path / "run.h5"
    run(problem, [TOY_NAME], SMALL, on_checkpoint=_saver(path, problem, []))
    checkpoint = read_checkpoint(path)
    broken = dict(checkpoint.states[TOY_NAME])
    del broken["X"]
    with pytest.raises(InvalidInputError, match="lacks X"):
        run(problem, [TOY_NAME], SMALL,
            resume=Checkpoint(checkpoint.results, {TOY_NAME: broken}, "running"))  # fmt: skip


# --------------------------------------------------------------------------- budgets, warm starts


def test_evaluation_budget_stops_after_the_step_that_reaches_it(problem: PlacementProblem) -> None:
    result = solve(problem, TOY_NAME, **SMALL, max_evaluations=20)
    assert result.n_evaluations == 24 and result.generation == 2  # 8 + 8 + 8 >= 20
    assert result.status == "completed"
    scan = solve(problem, TOY_SCAN_NAME, points_per_step=5, max_evaluations=11)
    assert scan.n_evaluations == 15 and scan.generation == 3


def test_warm_start_seeds_the_shared_population(problem: PlacementProblem) -> None:
    warm = solve(problem, TOY_SCAN_NAME, points_per_step=6)
    search = HapsSearchProblem(problem)
    X, counts = initial_population(search, 8, 4, warm)
    k = len(warm.counts)
    np.testing.assert_array_equal(counts[:k], warm.counts)
    ecef = search.positions(X[:k], counts[:k])
    np.testing.assert_allclose(ecef, warm.positions["ecef_m"], rtol=0, atol=1e-6, equal_nan=True)
    cold = initial_population(search, 8, 4)
    np.testing.assert_array_equal(X[k:], cold[0][k:])
    seeded = solve(problem, TOY_NAME, **SMALL, warm_start=warm)
    assert seeded.F[:, 0].min() <= warm.F[:, 0].min()  # elitist: never worse than the warm start
    with pytest.raises(InvalidInputError, match="take no warm start"):
        solve(problem, TOY_SCAN_NAME, warm_start=warm)
    with pytest.raises(InvalidInputError, match="has 9 HAPS"):
        solve(problem, TOY_NAME, **SMALL, warm_start=[np.tile(warm.pareto[0].ecef_m, (9, 1))])


# --------------------------------------------------------------------------- elite and status


def test_no_feasible_run_never_meets_the_threshold(
    tmp_path: Path, problem: PlacementProblem, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every configuration violates a configuration constraint by the same 0.5: the elite is
    flagged infeasible, never meeting tau, and the status and the CLI summary say so."""
    import casadi as ca

    prob = PlacementProblem(problem.scenario)
    prob.subject_to_configuration(
        lambda P: ca.sum2(ca.sqrt(ca.sum1(P**2))) / ca.sum2(ca.sqrt(ca.sum1(P**2))) <= 0.5,
        name="impossible",
    )
    result = solve(prob, "asdnsga2", seed=0, generations=3, pop_size=12)
    assert result.status == "no_feasible"
    assert result.elite is not None and not result.elite.feasible
    assert not result.elite.meets_threshold
    assert np.allclose(result.violations["impossible"], 0.5)
    assert all(not e["elite_meets_threshold"] for e in result.history)
    path = tmp_path / "none.h5"
    result.save(path, prob, DEMO_H5)
    with pytest.raises(SystemExit) as exit_info:
        main(["info", str(path)])
    text = capsys.readouterr().out
    assert exit_info.value.code == 0
    assert "no_feasible" in text
    assert "NO FEASIBLE configuration found (violates impossible by 0.5" in text
    assert "meets tau" not in text


def test_elite_rule_on_hand_made_candidates(problem: PlacementProblem) -> None:
    peb_m = np.array([17.0, 16.0, 30.0])
    counts = np.array([3, 4, 1])
    assert problem.elite(peb_m, counts) == hm.Elite(0, 3, 17.0, True, True)
    none = problem.elite(peb_m, counts, feasible=[False, False, False])
    assert (none.index, none.meets_threshold, none.feasible) == (1, False, False)
    some = problem.elite(peb_m, counts, feasible=[False, False, True])
    assert (some.index, some.meets_threshold, some.feasible) == (2, False, True)


# --------------------------------------------------------------------------- the contract


def test_a_non_generational_solver_runs_through_the_contract(
    tmp_path: Path, problem: PlacementProblem
) -> None:
    result = solve(problem, TOY_SCAN_NAME, points_per_step=6)
    assert result.generation == 8 and result.n_evaluations == 48
    assert result.status == "completed" and [e["generation"] for e in result.history] == list(
        range(1, 9)
    )
    assert set(result.positions) == {"az_deg", "el_deg", "alt_m", "ecef_m"}
    path = tmp_path / "scan.h5"
    result.save(path, problem, DEMO_H5)
    assert_same_result(hm.Result.load(path), result)


def test_continuous_problems_get_results_without_positions() -> None:
    zdt = ContinuousProblem(lambda x: np.column_stack([x[:, 0], 1 - x[:, 0]]), [0, 0], [1, 1])
    result = solve(zdt, TOY_NAME, **SMALL)
    assert result.positions == {} and result.violations == {} and result.elite is None
    with pytest.raises(InvalidInputError, match="holds no HAPS positions"):
        result.configuration(0)
    with pytest.raises(InvalidInputError, match="PlacementProblem"):
        solve("not a problem", TOY_NAME)


def test_a_stop_asked_on_the_last_round_ends_completed(problem: PlacementProblem) -> None:
    statuses: list[str] = []
    results = run(
        problem, [TOY_NAME], {**SMALL, "generations": 1}, should_stop=lambda: True,
        on_checkpoint=lambda checkpoint: statuses.append(checkpoint.status),
    )  # fmt: skip
    assert statuses == ["completed"] and results[TOY_NAME].status == "completed"


def test_solvers_accept_plain_base_options(problem: PlacementProblem) -> None:
    """Every registered solver builds from a plain SolverOptions (its own defaults filled in)."""
    from hapsmodel.solvers.base import SolverOptions

    search = HapsSearchProblem(problem)
    for info in available_solvers():
        solver = info.cls(search, SolverOptions(seed=3))
        assert isinstance(solver.options, info.cls.Options) and solver.options.seed == 3


def test_a_seed_may_be_a_generator_a_seed_sequence_or_none_and_is_recorded() -> None:
    """Each is drawn once into the int the run records; that int repeats the run, and every
    solver of a run shares it."""
    problem = ContinuousProblem(lambda x: np.column_stack([x[:, 0], 1 - x[:, 0]]), [0, 0], [1, 1])
    seq_seed = int(np.random.SeedSequence(7).generate_state(1, np.uint64)[0]) & (2**63 - 1)
    for given, expected in ((np.random.SeedSequence(7), seq_seed),
                            (np.random.default_rng(5), None), (None, None)):  # fmt: skip
        results = run(problem, ["asdnsga2", "nsga3"], {**SMALL, "seed": given})
        seeds = {r.options["seed"] for r in results.values()}
        assert len(seeds) == 1  # drawn once, shared by the solvers
        (seed,) = seeds
        assert isinstance(seed, int) and 0 <= seed < 2**63
        assert expected is None or seed == expected
        again = run(problem, ["asdnsga2", "nsga3"], {**SMALL, "seed": seed})
        for name in results:
            assert np.array_equal(results[name].F, again[name].F)
    from hapsmodel.solvers.base import check_seed

    assert check_seed(np.random.default_rng(5)) == check_seed(np.random.default_rng(5))
