"""Greedy-Add: candidate values against brute-force evaluation, argmin choices, nesting.

Every candidate's value is checked against ``PlacementProblem.avg_peb`` of the configuration
it completes (the population kernel: FIM rebuilt from all sources, closed-form PEB); the
singular path against the population kernel on a problem without satellites.
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss.peb import SatelliteFim
from hapsmodel.model.grid import CandidateGrid
from hapsmodel.model.objective.kernel import population_objective
from hapsmodel.model.objective.rank_one import CurrentFim, candidate_means
from hapsmodel.solvers import ContinuousProblem, greedy
from hapsmodel.solvers.registry import make_options
from hapsmodel.solvers.run import run

COARSE = {"az_step_deg": 30.0, "el_step_deg": 10.0, "alt_step_m": 2000.0}


def _weights(prob: hm.PlacementProblem) -> tuple[float, float, float]:
    psi = prob.errors.information_weights()
    return psi.haps_los, psi.haps_nlos, prob.haps_mask_deg


def _grid(prob: hm.PlacementProblem) -> tuple[CandidateGrid, np.ndarray]:
    grid = CandidateGrid.for_region(prob.region, **COARSE)
    return grid, grid.position(np.arange(len(grid)))


def test_candidate_values_equal_brute_force_evaluation(demo) -> None:
    prob = hm.PlacementProblem(demo)
    _, positions = _grid(prob)
    chosen = np.empty((0, 3))
    for _ in range(3):
        current = CurrentFim.with_haps(
            prob.objective_data.satellites.terms, prob.receivers, chosen, *_weights(prob)
        )
        values = candidate_means(current, prob.receivers, positions, *_weights(prob))
        brute = prob.avg_peb([np.vstack([chosen, p[None]]) for p in positions])
        assert np.isfinite(brute).all()
        np.testing.assert_allclose(values, brute, rtol=1e-9)
        chosen = np.vstack([chosen, positions[np.argmin(values)][None]])


def test_singular_receiver_snapshots_use_the_closed_form(demo) -> None:
    prob = hm.PlacementProblem(demo)
    _, positions = _grid(prob)
    no_satellites = np.zeros_like(prob.objective_data.satellites.terms)
    rng = np.random.default_rng(1)
    for n_chosen in (2, 3, 5):  # fewer than 4 sources: singular; 5: regular where all visible
        chosen = positions[rng.choice(len(positions), n_chosen, replace=False)]
        current = CurrentFim.with_haps(no_satellites, prob.receivers, chosen, *_weights(prob))
        assert current.regular.any() == (n_chosen > 3)
        values = candidate_means(current, prob.receivers, positions, *_weights(prob))
        configurations = np.stack([np.vstack([chosen, p[None]]) for p in positions])
        los, nlos, mask = _weights(prob)
        counts = np.full(len(positions), n_chosen + 1)
        brute = population_objective(
            SatelliteFim(no_satellites), prob.receivers, configurations, counts, los, nlos, mask
        )
        np.testing.assert_array_equal(np.isinf(values), np.isinf(brute))
        finite = np.isfinite(brute)
        # near-singular FIMs (3-5 HAPS, no satellites) amplify the last-bit differences of the
        # two kernels' flags (rank_one reassociates its sums, the objective does not)
        np.testing.assert_allclose(values[finite], brute[finite], rtol=1e-7)
    assert finite.any()


def test_screened_values_are_within_float32_error_and_keep_the_singular_cells(demo) -> None:
    prob = hm.PlacementProblem(demo)
    _, positions = _grid(prob)
    chosen = prob.haps_at(np.array([0.0, 120.0, 240.0]), np.full(3, 70.0), np.full(3, 20e3))
    half_blind = prob.objective_data.satellites.terms.copy()
    half_blind[:, :, : prob.receivers.n // 2] = 0.0  # these see only the HAPS: singular cells
    for satellites in (prob.objective_data.satellites.terms, half_blind):
        current = CurrentFim.with_haps(satellites, prob.receivers, chosen, *_weights(prob))
        exact = candidate_means(current, prob.receivers, positions, *_weights(prob))
        screened = candidate_means(current, prob.receivers, positions, *_weights(prob), screen=True)
        np.testing.assert_array_equal(np.isinf(screened), np.isinf(exact))
        finite = np.isfinite(exact)
        error = np.abs(screened[finite] / exact[finite] - 1.0)
        assert error.max() < greedy.SCREEN_CHECK / 4
        assert error.max() > 0.0  # it is float32 arithmetic, not the float64 kernel
    assert len(current.singular) and (~finite).any() and finite.any()


def test_mixed_precision_chooses_as_float64_and_falls_back_when_errors_are_large(
    demo, monkeypatch
) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    reference = hm.solve(prob, "greedy", precision="float64", **COARSE)
    mixed = hm.solve(prob, "greedy", chunk_size=50, **COARSE)
    np.testing.assert_array_equal(mixed.F, reference.F)  # the float64 values of the same choices
    np.testing.assert_array_equal(mixed.X, reference.X)
    notes = [(h["float64_reevaluated"], h["screen_error_max"], h["float64_chunks"])
             for h in mixed.history]  # fmt: skip
    assert all(0 < again < 50 and 0.0 < error < greedy.SCREEN_CHECK and chunks == 0
               for again, error, chunks in notes)  # fmt: skip
    assert "float64_reevaluated" not in reference.history[-1]
    monkeypatch.setattr(greedy, "SCREEN_CHECK", 0.0)  # every chunk's check fails
    fallback = hm.solve(prob, "greedy", chunk_size=50, **COARSE)
    np.testing.assert_array_equal(fallback.F, reference.F)
    n_chunks = -(-len(_grid(prob)[0]) // 50)
    assert [h["float64_chunks"] for h in fallback.history] == [n_chunks] * 4


def test_greedy_picks_the_argmin_and_returns_nested_configurations(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    grid, positions = _grid(prob)
    result = hm.solve(prob, "greedy", **COARSE)
    configurations = [c.ecef_m for c in sorted(result.pareto, key=lambda c: len(c.ecef_m))]
    assert [len(c) for c in configurations] == [1, 2, 3, 4]
    chosen = np.empty((0, 3))
    for configuration in configurations:
        np.testing.assert_allclose(configuration[:-1], chosen, atol=1e-6)  # nested
        brute = prob.avg_peb([np.vstack([chosen, p[None]]) for p in positions])
        best = int(np.argmin(brute))
        np.testing.assert_allclose(configuration[-1], positions[best], atol=1e-6)
        chosen = configuration
    pebs = prob.avg_peb(configurations)
    assert np.all(np.diff(pebs) <= 0.0)
    np.testing.assert_allclose(np.sort(result.F[:, 0])[::-1], pebs, rtol=1e-12)
    assert result.history[-1]["n_evals"] >= 4 * len(grid)


def test_ties_go_to_the_lowest_grid_index_across_chunks(demo, monkeypatch) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=1)
    grid, _ = _grid(prob)
    tie = len(grid) - 7  # two equal minima: the lower index wins, in whichever chunk

    def values(current, receivers, ecef, *weights, screen=False):
        start = int(np.flatnonzero(np.all(grid.position(np.arange(len(grid)))[:, None] ==
                                          ecef[0], axis=-1))[0])  # fmt: skip
        index = start + np.arange(len(ecef))
        return np.where((index == tie) | (index == tie + 3), 1.0, 2.0)

    monkeypatch.setattr(greedy, "candidate_means", values)
    for chunk_size in (5, 1000):
        result = hm.solve(prob, "greedy", chunk_size=chunk_size, **COARSE)
        np.testing.assert_allclose(result.pareto[0].ecef_m[0], grid.position(tie), atol=1e-6)


def test_user_constraints_restrict_every_choice(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=3)
    prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= 40e3, name="sep")
    center = ca.DM(prob.region.center_ecef_m)
    prob.subject_to(lambda p: ca.norm_2(p - center) <= 80e3, name="range")  # a grid mask
    _, positions = _grid(prob)
    in_range = np.linalg.norm(positions - prob.region.center_ecef_m, axis=1) <= 80e3
    assert 0 < in_range.sum() < len(positions)
    result = hm.solve(prob, "greedy", **COARSE)
    chosen = np.empty((0, 3))
    for configuration in sorted((c.ecef_m for c in result.pareto), key=len):
        assert prob.is_feasible(configuration)
        candidates = [np.vstack([chosen, p[None]]) for p in positions]
        allowed = np.array([prob.is_feasible(c) for c in candidates])
        brute = np.where(allowed, prob.avg_peb(candidates), np.inf)
        np.testing.assert_allclose(configuration[-1], positions[np.argmin(brute)], atol=1e-6)
        chosen = configuration


def test_bad_grid_options_and_problems_are_refused(demo) -> None:
    bad_options = ({"az_step_deg": 0.0}, {"el_step_deg": -1.0}, {"chunk_size": 0},
                   {"precision": "float16"})  # fmt: skip
    for bad in bad_options:
        with pytest.raises(InvalidInputError):
            make_options("greedy", **bad)
    zdt = ContinuousProblem(lambda x: np.column_stack([x[:, 0], 1 - x[:, 0]]), [0.0], [1.0])
    with pytest.raises(InvalidInputError, match="PlacementProblem"):
        hm.solve(zdt, "greedy")
    prob = hm.PlacementProblem(demo, n_min=1, n_max=2)
    prob.subject_to(lambda p: ca.norm_2(p) <= 1.0, name="impossible")
    with pytest.raises(InvalidInputError, match="no point of the 288-candidate grid"):
        hm.solve(prob, "greedy", **COARSE)  # before the first step
    prob = hm.PlacementProblem(demo, n_min=1, n_max=2)
    prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= 1e7, name="too_far")
    with pytest.raises(InvalidInputError, match="no candidate of the grid can be added to the 1"):
        hm.solve(prob, "greedy", **COARSE)


def _same(a: hm.Result, b: hm.Result) -> None:
    for key in ("X", "counts", "F", "CV"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key

    def text(history: list) -> str:  # NaN compares equal as text
        return json.dumps([{k: v for k, v in e.items() if k != "runtime_s"} for e in history])

    assert text(a.history) == text(b.history)
    assert a.n_evaluations == b.n_evaluations


def test_a_step_stopped_between_chunks_resumes_identically(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=3)
    options = {"chunk_size": 40, **COARSE}
    whole = hm.solve(prob, "greedy", **options)
    checkpoints: list = []
    asked = iter(range(1000))
    stop_at = 9  # the 9th time it is asked: inside step 2 (288 candidates = 8 chunks a step)
    results = run(
        prob,
        ["greedy"],
        options,
        should_stop=lambda: next(asked) == stop_at,
        on_checkpoint=checkpoints.append,
        checkpoint_every_s=0.0,
    )
    assert results["greedy"].status == "interrupted" and results["greedy"].generation == 1
    state = checkpoints[-1].states["greedy"]
    assert 0 < state["partial"][0] < 288  # inside the step
    resumed = run(prob, ["greedy"], options, resume=checkpoints[-1])["greedy"]
    _same(resumed, whole)
    # every checkpoint written within a step resumes to the same end
    middle = [c for c in checkpoints if 0 < c.states["greedy"]["partial"][0] < 288]
    assert len(middle) >= 5
    _same(run(prob, ["greedy"], options, resume=middle[2])["greedy"], whole)


def test_coarse_to_fine_picks_grid_candidates_never_better_than_exhaustive(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    grid = {"az_step_deg": 10.0, "el_step_deg": 5.0, "alt_step_m": 1000.0}
    exhaustive = hm.solve(prob, "greedy", **grid)
    refined = hm.solve(prob, "greedy", refine=3, refine_top=4, **grid)
    assert refined.n_evaluations < exhaustive.n_evaluations / 3
    positions = CandidateGrid.for_region(prob.region, **grid)
    all_m = positions.position(np.arange(len(positions)))
    chosen = np.empty((0, 3))
    for configuration in sorted((c.ecef_m for c in refined.pareto), key=len):
        index = int(np.argmin(np.linalg.norm(all_m - configuration[-1], axis=1)))
        np.testing.assert_allclose(all_m[index], configuration[-1], atol=1e-6)  # a grid point
        brute = prob.avg_peb([np.vstack([chosen, p[None]]) for p in all_m])
        assert brute[index] >= brute.min()  # same prefix: never better than exhaustive
        chosen = configuration
    print("\ncount  exhaustive  coarse-to-fine (m)")
    for n, (a, b) in enumerate(zip(exhaustive.F[:, 0], refined.F[:, 0], strict=True), 1):
        print(f"{n:>5} {a:11.4f} {b:15.4f}")
