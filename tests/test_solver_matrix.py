"""The solver-comparison test matrix: every registered solver x two tiny scenarios x two seeds,
checking the invariants every solver must keep.

The solvers come from the registry (whatever is registered when the tests are collected; a
solver whose optional packages are missing is skipped with the reason). The scenarios are the
embedded demo (1..8 HAPS) and a tiny synthetic Calgary-like district built here from a small
spec (2..4 HAPS, so a count below the range is as wrong as one above it). Budgets are tiny:
2 generations of 8 individuals, greedy on a 45 x 20 deg grid, the SDP relaxation on a 90 x 30
deg grid with 6 representative receivers and 2 snapshots.

Invariants, for every cell: the run completes; every Pareto member is feasible (zero total
violation, zero per named constraint, and feasible again when the problem re-checks its
decoded positions); counts lie in the problem's range and equal the second objective; no
member dominates another and none is repeated; the reported average PEB equals the problem's
own re-evaluation of the decoded positions (``prob.avg_peb``); the elite is the one the
decision rule picks (computed here independently: fewest HAPS at or under tau, then the
lowest PEB; else the lowest PEB) and agrees with ``PlacementProblem.elite``; and the same seed
gives the same result again.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.result import Result
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.settings import Settings
from hapsmodel.scenario.spec import BuildSpec
from hapsmodel.solvers import available_solvers
from hapsmodel.solvers.run import run

TINY_OPTIONS = {
    "generations": 2,
    "pop_size": 8,
    "az_step_deg": 45.0,
    "el_step_deg": 20.0,
    "coarse_az_step_deg": 90.0,
    "coarse_el_step_deg": 30.0,
    "receivers": 6,
    "snapshots": 2,
}
"""Tiny budgets; each solver takes the keys it has."""

TINY_SPEC = BuildSpec(
    name="tiny",
    synthetic="calgary_like",
    center=(51.047, -114.066),
    seed=3,
    city_extent_m=300.0,
    grid_spacing_m=20.0,
    receiver_extent_m=300.0,
    nominal_gps=True,
    step_s=3600.0,
    epoch_count=25,
    settings=Settings(skyline_threshold_deg=25.0, n_min=2, n_max=4, n_worst=4),
)
"""A synthetic district of 300 m with 212 receivers (23 in the ROI), 25 hourly epochs, 4 worst
snapshots and 2..4 HAPS; it builds in a few seconds."""

SCENARIOS = ("demo", "tiny")
SEEDS = (0, 1)
SOLVERS = [
    pytest.param(
        info.name,
        marks=()
        if info.is_installed()
        else pytest.mark.skip(reason=f"{info.name} needs {', '.join(info.requires)}"),
    )
    for info in available_solvers(include_missing=True)
]

Runner = Callable[[str, str, int], tuple[PlacementProblem, Result, Result]]


@pytest.fixture(scope="session")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    """The tiny synthetic scenario, built once per session and read back from its file."""
    path = Path(tmp_path_factory.mktemp("matrix")) / "tiny.h5"
    build_scenario(TINY_SPEC).save(path)
    return Scenario.load(path)


@pytest.fixture(scope="module")
def cell(demo: Scenario, tiny: Scenario) -> Runner:
    """``cell(solver, scenario, seed)``: the problem, the run's Result and a second run's with
    the same seed (each computed once)."""
    problems = {"demo": PlacementProblem(demo), "tiny": PlacementProblem(tiny)}
    done: dict[tuple[str, str, int], tuple[PlacementProblem, Result, Result]] = {}

    def get(solver: str, scenario: str, seed: int) -> tuple[PlacementProblem, Result, Result]:
        key = (solver, scenario, seed)
        if key not in done:
            names = next(i for i in available_solvers() if i.name == solver).option_names
            options = {k: v for k, v in TINY_OPTIONS.items() if k in names} | {"seed": seed}
            prob = problems[scenario]
            first, again = (run(prob, [solver], {solver: options})[solver] for _ in range(2))
            done[key] = (prob, first, again)
        return done[key]

    return get


def _configurations(result: Result) -> list[np.ndarray]:
    return [result.positions["ecef_m"][i, :n] for i, n in enumerate(result.counts)]


def _rule(peb_m: np.ndarray, counts: np.ndarray, feasible: np.ndarray, tau_m: float) -> tuple:
    """The decision rule, written out: (count, PEB, meets tau, feasible) of its pick."""
    meets = [i for i in range(len(counts)) if feasible[i] and peb_m[i] <= tau_m]
    if meets:
        best = min(meets, key=lambda i: (counts[i], peb_m[i]))
    else:
        pool = [i for i in range(len(counts)) if feasible[i]] or list(range(len(counts)))
        best = min(pool, key=lambda i: peb_m[i])
    return int(counts[best]), float(peb_m[best]), bool(meets), bool(feasible[best])


def test_the_matrix_covers_the_registered_solvers() -> None:
    names = {info.name for info in available_solvers(include_missing=True)}
    assert {"asdnsga2", "nsga3", "mopso", "greedy", "sdp"} <= names
    assert len(SOLVERS) == len(names)


def test_the_tiny_scenario_is_what_its_spec_says(tiny: Scenario) -> None:
    assert tiny.n_receivers == 212 and int(tiny.roi.sum()) == 23
    assert tiny.epochs_unix_s.size == 25 and tiny.worst_epochs.size == 4
    assert (tiny.settings.n_min, tiny.settings.n_max) == (2, 4)
    worst = tiny.sat_only_peb_m[tiny.worst_epochs]
    assert np.all(np.diff(worst) <= 0) and worst[-1] >= np.max(
        np.delete(tiny.sat_only_peb_m, tiny.worst_epochs)
    )


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_pareto_set_is_feasible_non_dominated_and_in_range(
    cell: Runner, solver: str, scenario: str, seed: int
) -> None:
    prob, result, _ = cell(solver, scenario, seed)
    n_min, n_max = prob.count_bounds
    assert result.status == "completed" and result.solver == solver
    assert len(result.counts) >= 1
    assert np.all((result.counts >= n_min) & (result.counts <= n_max)), result.counts
    assert np.array_equal(result.F[:, 1], result.counts.astype(float))
    assert np.all(result.CV == 0.0)
    for name, amounts in result.violations.items():
        assert np.all(amounts == 0.0), name
    for configuration in _configurations(result):
        assert prob.is_feasible(configuration)
    F = result.F
    for i in range(len(F)):
        others = np.delete(F, i, axis=0)
        dominated = np.all(others <= F[i], axis=1) & np.any(others < F[i], axis=1)
        assert not dominated.any(), f"member {i} {F[i]} is dominated"
        assert not np.any(np.all(others == F[i], axis=1)), f"member {i} {F[i]} is repeated"


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_reported_peb_is_the_problems_own_and_the_elite_follows_the_rule(
    cell: Runner, solver: str, scenario: str, seed: int
) -> None:
    prob, result, _ = cell(solver, scenario, seed)
    again = prob.avg_peb(_configurations(result))
    np.testing.assert_allclose(result.F[:, 0], again, rtol=1e-12, atol=0.0)
    assert np.all(np.isfinite(again)) and np.all(again > 0.0)
    count, peb_m, meets, feasible = _rule(
        result.F[:, 0], result.counts, result.CV <= 0, float(prob.threshold_m)
    )
    elite = result.elite
    assert elite is not None
    assert (elite.count, elite.objective_m, elite.meets_threshold, elite.feasible) == (
        count,
        peb_m,
        meets,
        feasible,
    )
    assert (int(result.counts[elite.index]), float(result.F[elite.index, 0])) == (count, peb_m)
    assert elite == prob.elite(result.F[:, 0], result.counts, result.CV <= 0)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_same_seed_gives_the_same_result(
    cell: Runner, solver: str, scenario: str, seed: int
) -> None:
    _, first, again = cell(solver, scenario, seed)
    for key in ("X", "counts", "F", "CV"):
        assert np.array_equal(getattr(first, key), getattr(again, key), equal_nan=True), key
    for key, value in first.positions.items():
        assert np.array_equal(value, again.positions[key], equal_nan=True), key
    assert (first.elite, first.n_evaluations, first.generation) == (
        again.elite,
        again.n_evaluations,
        again.generation,
    )
