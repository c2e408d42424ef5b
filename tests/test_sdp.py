"""The SDP relaxation: its design data against the objective kernel, the lower-bound property
against brute force over every N-subset of its grid, rounding, warm starts, bad input."""

from __future__ import annotations

from itertools import combinations

import casadi as ca
import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.relaxation import DesignData, RelaxedDesign, mean_squared_peb, representatives
from hapsmodel.solvers import sdp
from hapsmodel.solvers.run import run

SMALL = {"coarse_az_step_deg": 90.0, "coarse_el_step_deg": 30.0, "coarse_alt_step_m": 4000.0,
         "receivers": 6, "snapshots": 2, "draws": 8}  # fmt: skip


def _solver(prob: hm.PlacementProblem, **options) -> sdp.Sdp:
    from hapsmodel.solvers.search import HapsSearchProblem

    solver = sdp.Sdp(HapsSearchProblem(prob), sdp.SdpOptions(**{**SMALL, **options}))
    solver.initialize()
    return solver


def test_representatives_cover_every_receiver(demo) -> None:
    prob = hm.PlacementProblem(demo)
    picks, sizes = representatives(prob.receivers.sin_skyline, 12, seed=0)
    assert len(picks) == len(sizes) <= 12 and sizes.sum() == prob.receivers.n
    assert np.all(np.diff(picks) > 0)
    every, ones = representatives(prob.receivers.sin_skyline, 10**6, seed=0)
    assert len(every) == prob.receivers.n and np.all(ones == 1)


def test_design_objective_equals_the_kernel_peb_squared(demo) -> None:
    prob = hm.PlacementProblem(demo)
    solver = _solver(prob)
    data, _ = solver.design
    picks, sizes = representatives(prob.receivers.sin_skyline, SMALL["receivers"], seed=0)
    rng = np.random.default_rng(0)
    for n in (1, 2, 4):
        chosen = np.sort(rng.choice(data.n_candidates, n, replace=False))
        w = np.zeros(data.n_candidates)
        w[chosen] = 1.0
        _, each = prob.avg_peb([solver.candidates_m[chosen]], per_receiver=True)
        rows = np.unique(np.linspace(0, each.shape[1] - 1, SMALL["snapshots"]).round().astype(int))
        sq = each[0][rows][:, picks] ** 2  # (S, M) from the objective kernel
        expected = float(np.sum(sq * sizes) / (len(rows) * sizes.sum()))
        np.testing.assert_allclose(mean_squared_peb(data, w), expected, rtol=1e-6)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_relaxed_value_bounds_every_subset_from_below(demo, n: int) -> None:
    prob = hm.PlacementProblem(demo)
    data, program = _solver(prob).design
    w, relaxed, _ = program.solve(n)
    assert np.isclose(w.sum(), n, rtol=1e-5) and np.all((w >= 0) & (w <= 1))
    subsets = list(combinations(range(data.n_candidates), n))
    values = []
    for subset in subsets:
        indicator = np.zeros(data.n_candidates)
        indicator[list(subset)] = 1.0
        values.append(mean_squared_peb(data, indicator))
    assert relaxed <= min(values) * (1 + 1e-6)
    np.testing.assert_allclose(relaxed, mean_squared_peb(data, w), rtol=1e-4)  # solver's optimum
    assert relaxed > 0.0


def test_rounding_gives_n_feasible_positions_with_their_true_peb(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    center = ca.DM(prob.region.center_ecef_m)
    prob.subject_to(lambda p: ca.norm_2(p - center) <= 60e3, name="range")
    result = run(prob, ["sdp"], {"sdp": SMALL})["sdp"]
    assert sorted(c.count for c in result.pareto) == [1, 2, 3, 4]
    for configuration in result.pareto:
        assert len(configuration.ecef_m) == configuration.count
        assert prob.is_feasible(configuration.ecef_m)
    configurations = [c.ecef_m for c in result.pareto]
    np.testing.assert_allclose([c.avg_peb_m for c in result.pareto], prob.avg_peb(configurations))
    for entry in result.history:
        assert 0 < entry["relaxed_mean_sq_peb_m2"] <= entry["rounded_mean_sq_peb_m2"] * (1 + 1e-6)


def test_a_warm_started_first_generation_is_never_worse_than_the_warm_start(demo) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    warm = run(prob, ["sdp"], {"sdp": SMALL})["sdp"]
    started = run(prob, ["asdnsga2"], {"generations": 1, "pop_size": 12, "seed": 3},
                  warm_start=warm)["asdnsga2"]  # fmt: skip
    first = started.history[0]["best_by_count"]
    for configuration in warm.pareto:  # (up to the chart encoding's round trip, ~1e-15)
        assert first[configuration.count] <= configuration.avg_peb_m * (1 + 1e-12)


def test_the_conic_solver_missing_or_failing_is_named(demo, monkeypatch) -> None:
    import cvxpy as cp

    prob = hm.PlacementProblem(demo)
    data, _ = _solver(prob).design
    monkeypatch.setattr(cp, "installed_solvers", lambda: ["SCS"])
    with pytest.raises(InvalidInputError, match=r"CLARABEL is not installed.*'SCS'"):
        RelaxedDesign(data, "CLARABEL")
    monkeypatch.undo()
    program = RelaxedDesign(data, "CLARABEL")

    def failing(*_, **__):
        raise cp.error.SolverError("numerical trouble")

    monkeypatch.setattr(program.problem, "solve", failing)
    with pytest.raises(InvalidInputError, match=r"CLARABEL failed.*numerical trouble.*'SCS'"):
        program.solve(2)
    with pytest.raises(InvalidInputError, match="conic solver must be one of"):
        RelaxedDesign(data, "MOSEK")


def test_bad_sdp_options_are_refused() -> None:
    for bad in ({"receivers": 0}, {"coarse_az_step_deg": 0.0}, {"conic_solver": "ECOS"},
                {"draws": -1}):  # fmt: skip
        with pytest.raises(InvalidInputError):
            sdp.SdpOptions(**bad)


def test_design_data_shapes(demo) -> None:
    prob = hm.PlacementProblem(demo)
    data, _ = _solver(prob).design
    assert isinstance(data, DesignData)
    k = len(data.cell_weight)
    assert data.base.shape == (k, 4, 4) and data.information.shape == (k, 16, data.n_candidates)
    np.testing.assert_allclose(data.cell_weight.sum(), 1.0)
    np.testing.assert_allclose(data.information, data.information[:, [0, 4, 8, 12, 1, 5, 9, 13,
                               2, 6, 10, 14, 3, 7, 11, 15]])  # fmt: skip
