"""Every registered solver on the demo and Wall Street scenarios: feasible Pareto sets, one
elite by the decision rule, and the same result for the same seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.solvers import available_solvers
from hapsmodel.solvers.search import HapsSearchProblem

REPO = Path(__file__).resolve().parents[1]


def _population_solvers() -> list[str]:
    names = [info.name for info in available_solvers() if info.population_based]
    assert {"asdnsga2", "nsga3", "mopso"} <= set(names)
    return names


def _check_solvers(prob: hm.PlacementProblem) -> None:
    search = HapsSearchProblem(prob)
    for name in _population_solvers():
        first = hm.solve(prob, name, seed=3, generations=4, pop_size=16)
        again = hm.solve(prob, name, seed=3, generations=4, pop_size=16)
        np.testing.assert_array_equal(first.X, again.X, err_msg=name)
        np.testing.assert_array_equal(first.F, again.F, err_msg=name)
        assert len(first.counts) >= 1 and np.all(first.CV == 0), name
        positions = search.positions(first.X, first.counts)
        for i, n in enumerate(first.counts):
            assert prob.is_feasible(positions[i, :n]), (name, i)
        # the objectives are the problem's own evaluation of the Pareto set
        np.testing.assert_allclose(
            first.F[:, 0],
            prob.avg_peb([positions[i, :n] for i, n in enumerate(first.counts)]),
            rtol=1e-12,
        )
        elite = prob.elite(first.F[:, 0], first.counts, first.CV <= 0)
        assert first.elite == elite and first.elite.feasible, name
        assert first.status == "completed" and first.generation == 4, name
        assert np.all((first.counts >= 1) & (first.counts <= 8))
        # the decoded positions are those of the Pareto set, seen from the region centre
        np.testing.assert_array_equal(first.positions["ecef_m"], positions, err_msg=name)
        for i, n in enumerate(first.counts):
            described = prob.describe(positions[i, :n])
            for key in ("az_deg", "el_deg", "alt_m"):
                np.testing.assert_allclose(
                    first.positions[key][i, :n], described[key], rtol=0, atol=1e-9
                )
                assert np.isnan(first.positions[key][i, n:]).all(), (name, key)
        assert first.violations and all(
            np.array_equal(v, np.zeros(len(first.counts))) for v in first.violations.values()
        ), name


def test_solvers_on_the_demo() -> None:
    _check_solvers(hm.PlacementProblem(hm.Scenario.load(REPO / "scenarios" / "demo.h5")))


def test_solvers_on_wall_street(shared_data: Path) -> None:
    from hapsmodel.scenario.build import build_scenario
    from hapsmodel.scenario.spec import load_spec

    scn = build_scenario(load_spec(REPO / "scenarios" / "wallstreet.toml"))
    _check_solvers(hm.PlacementProblem(scn))


def test_a_different_seed_gives_a_different_run() -> None:
    prob = hm.PlacementProblem(hm.Scenario.load(REPO / "scenarios" / "demo.h5"))
    a = hm.solve(prob, "asdnsga2", seed=1, generations=2, pop_size=8)
    b = hm.solve(prob, "asdnsga2", seed=2, generations=2, pop_size=8)
    assert a.X.shape != b.X.shape or not np.array_equal(a.X, b.X, equal_nan=True)
    with pytest.raises(hm.InvalidInputError, match="asdnsga2"):
        hm.solve(prob, "no_such_solver")


def test_a_result_saves_and_reads_back(tmp_path: Path) -> None:
    from hapsmodel.results.result import Result, read_results

    demo_h5 = REPO / "scenarios" / "demo.h5"
    prob = hm.PlacementProblem(hm.Scenario.load(demo_h5))
    res = hm.solve(prob, "nsga3", seed=5, generations=2, pop_size=8)
    res.save(tmp_path / "r.h5", prob, demo_h5)
    run = read_results(tmp_path / "r.h5")
    assert run.solvers == ["nsga3"] and run.status == "completed" and run.seed == 5
    back = run.results["nsga3"]
    np.testing.assert_array_equal(back.counts, res.counts)
    np.testing.assert_array_equal(back.F, res.F)
    assert back.elite == res.elite and back.generation == 2
    for key, value in res.positions.items():
        np.testing.assert_array_equal(back.positions[key], value, err_msg=key)
    loaded = Result.load(tmp_path / "r.h5")
    np.testing.assert_array_equal(loaded.X, res.X)
    assert loaded.configuration(loaded.elite.index).count == res.elite.count
