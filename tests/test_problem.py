"""PlacementProblem: evaluate vs the slow reference, elite rule, constraints through the
problem, day statistics, the scripting guide, and `hapsmodel evaluate`."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.cli import main
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.region import Region
from hapsmodel.model.repair.projection import project_builtin

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"


@pytest.fixture(scope="module")
def demo() -> hm.Scenario:
    return hm.Scenario.load(DEMO_H5)


def _random_configs(prob: hm.PlacementProblem, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    counts = rng.integers(1, 9, n)
    counts[:8] = np.arange(1, 9)
    return [
        prob.chart.decode(np.column_stack([rng.uniform(-1, 1, (c, 2)), rng.uniform(0, 1, c)]))
        for c in counts
    ]


def test_evaluate_equals_the_slow_reference_on_the_demo(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo, snapshots=list(demo.worst_epochs[:2]))
    configs = _random_configs(prob, 10, seed=4)
    ev = prob.evaluate(configs)
    np.testing.assert_allclose(ev.objective_m, prob.avg_peb_reference(configs), rtol=1e-9)
    np.testing.assert_array_equal(ev.counts, [len(c) for c in configs])
    assert ev.feasible.all() and np.all(ev.total_violation == 0)
    np.testing.assert_array_equal(ev.objectives[:, 1], ev.counts)


def test_evaluate_equals_the_slow_reference_on_wall_street(shared_data: Path) -> None:
    from hapsmodel.scenario.build import build_scenario
    from hapsmodel.scenario.spec import load_spec

    scn = build_scenario(load_spec(REPO / "scenarios" / "wallstreet.toml"))
    prob = hm.PlacementProblem(scn, snapshots=[int(scn.worst_epochs[0])])
    configs = _random_configs(prob, 8, seed=5)
    np.testing.assert_allclose(prob.avg_peb(configs), prob.avg_peb_reference(configs), rtol=1e-9)


def test_sat_only_day_equals_the_scenario_and_haps_help(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo)
    sat_only = hm.day_statistics(prob, np.zeros((0, 3)))
    np.testing.assert_allclose(sat_only.per_epoch_m, demo.sat_only_peb_m, rtol=1e-12)
    values = demo.sat_only_peb_m
    assert sat_only.mean_m == pytest.approx(values.mean())
    n = values.size
    sample_std = np.sqrt(np.sum((values - values.mean()) ** 2) / (n - 1))  # the method's STD
    assert sat_only.std_m == pytest.approx(sample_std, rel=1e-12)
    assert sat_only.rms_m == pytest.approx(np.sqrt(np.mean(values**2)))
    assert sat_only.cv == pytest.approx(sample_std / values.mean(), rel=1e-12)
    population = hm.day_statistics(prob, np.zeros((0, 3)), ddof=0)
    assert population.std_m == pytest.approx(sample_std * np.sqrt((n - 1) / n), rel=1e-12)
    config = prob.haps_at([0, 90, 180, 270], [70, 70, 70, 70], [20e3] * 4)
    comparison = hm.day_comparison(prob, config)
    assert np.all(comparison.haps.per_epoch_m < comparison.sat_only.per_epoch_m)
    assert comparison.reduction_percent["mean_m"] == pytest.approx(
        100 * (1 - comparison.haps.mean_m / sat_only.mean_m)
    )
    assert comparison.reduction_percent["cv"] == pytest.approx(
        100 * (1 - comparison.haps.cv / sat_only.cv)
    )
    # the worst-snapshot average equals the mean of those epochs of the day
    assert prob.avg_peb([config])[0] == pytest.approx(
        comparison.haps.per_epoch_m[demo.worst_epochs].mean(), rel=1e-12
    )


def test_the_methods_satellite_only_row_fits_the_sample_std_only() -> None:
    # mean 32.2059, STD 6.0677, RMS 32.7667 over 97 epochs: RMS^2 = mean^2 + (n-1)/n STD^2
    n, mean, std, rms = 97, 32.2059, 6.0677, 32.7667
    assert np.sqrt(mean**2 + (n - 1) / n * std**2) == pytest.approx(rms, abs=2e-4)
    assert abs(np.sqrt(mean**2 + std**2) - rms) > 5e-3  # the population reading does not fit
    stats = hm.DayStatistics.from_per_epoch(np.array([1.0, 2.0, 3.0, 4.0]))
    assert stats.std_m == pytest.approx(np.sqrt(5.0 / 3.0), rel=1e-15)
    assert hm.DayStatistics.from_per_epoch([1.0, 2.0, 3.0, 4.0], ddof=0).std_m == pytest.approx(
        np.sqrt(1.25), rel=1e-15
    )


def test_elite_rule(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo, threshold_m=18.0)
    peb_m = np.array([17.0, 12.0, 17.5, 30.0, 16.0])
    counts = np.array([3, 5, 3, 1, 4])
    assert prob.elite(peb_m, counts) == hm.Elite(0, 3, 17.0, True)  # fewest, then lowest PEB
    assert prob.elite(peb_m, counts, feasible=[False, True, True, True, True]).index == 2
    none = prob.elite(np.array([25.0, 19.0, 40.0]), np.array([1, 2, 3]))
    assert none == hm.Elite(1, 2, 19.0, False)  # flagged: no candidate meets tau


def test_one_region_for_the_chart_the_constraints_and_the_projection(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo)
    s = demo.settings
    assert prob.region == Region(demo.center_lla, s.elevation_mask_deg, s.alt_min_m, s.alt_max_m)
    assert prob.chart.region is prob.region and prob.constraints.region is prob.region
    assert prob.elevation_mask_deg == s.elevation_mask_deg
    above = prob.haps_at([30.0], [45.0], [30e3])
    fixed = prob.project(above)
    np.testing.assert_allclose(prob.describe(fixed)["alt_m"], s.alt_max_m, atol=1e-6)
    np.testing.assert_array_equal(fixed, project_builtin(above, prob.region))


def test_user_constraints_through_the_problem(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo)
    prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= 30e3, name="min_separation_m")
    prob.subject_to(hm.constraints.max_slant_range_m(80e3, prob.region.center_lla))
    clustered = prob.haps_at([0, 5, 10, 15], [50, 50, 50, 50], [20e3] * 4)
    amounts = prob.violations(clustered)
    assert amounts["min_separation_m"] > 25e3 and amounts["max_slant_range_m"] == 0
    fixed = prob.project(clustered)
    assert prob.is_feasible(fixed) and not prob.is_feasible(clustered)
    d = np.linalg.norm(fixed[:, None] - fixed[None], axis=-1)[np.triu_indices(4, 1)]
    assert d.min() >= 30e3 - 1e-3
    with pytest.raises(InvalidInputError, match="already exists"):
        prob.subject_to_pairs(lambda p, q: ca.norm_2(p - q) >= 1.0, name="min_separation_m")
    with pytest.raises(InvalidInputError, match="CasADi comparison"):
        prob.subject_to(lambda p: True, name="not_casadi")
    with pytest.raises(InvalidInputError, match="needs a name"):
        prob.subject_to(lambda p: p[2] >= 0)
    with pytest.raises(InvalidInputError, match=r"allows 1\.\.8"):
        prob.evaluate([prob.haps_at(np.arange(9.0) * 40, [45] * 9, [20e3] * 9)])


def test_the_scripting_guide_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    text = (REPO / "docs" / "scripting.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(REPO)
    namespace: dict[str, object] = {}
    exec(compile(code, "docs/scripting.md", "exec"), namespace)
    assert namespace["elite"].count == 1 and namespace["prob"].is_feasible(namespace["fixed"])


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def test_evaluate_json_without_haps_reproduces_info(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, "evaluate", str(DEMO_H5), "--json")
    report = json.loads(out)
    info = json.loads(_run(capsys, "info", str(DEMO_H5), "--json")[1])
    assert code == 0 and set(report) >= {"avg_peb_m", "day", "sat_only", "gdop", "violations"}
    assert set(report["day"]) == {"mean_m", "std_m", "rms_m", "cv", "per_epoch_m"}
    assert report["avg_peb_m"] == pytest.approx(
        info["sat_only_peb_m"]["worst"]["mean_m"], rel=1e-12
    )
    assert report["day"]["mean_m"] == pytest.approx(
        info["sat_only_peb_m"]["day"]["mean_m"], rel=1e-12
    )
    np.testing.assert_allclose(
        report["sat_only"]["per_epoch_m"], info["sat_only_peb_m"]["per_epoch_m"], rtol=1e-12
    )
    assert report["gdop"] > 1.0


def test_evaluate_reports_violations_and_bad_haps(capsys: pytest.CaptureFixture[str]) -> None:
    two_haps = ("--haps", "10,60,20000", "--haps", "200,6.5,25000")
    code, out, _ = _run(capsys, "evaluate", str(DEMO_H5), *two_haps, "--json")
    report = json.loads(out)
    assert code == 0 and report["avg_peb_m"] < report["sat_only_avg_peb_m"]
    assert report["violations"]["elevation_mask"] == pytest.approx(3.5, abs=1e-6)
    assert report["violations"]["altitude_band"] == pytest.approx(3000.0, abs=1e-3)
    assert report["feasible"] is False
    code, out, _ = _run(capsys, "evaluate", str(DEMO_H5), "--haps", "200,6.5,25000")
    assert code == 0 and "elevation_mask by 3.5 deg" in out and "avg PEB" in out
    for bad in ("10,60", "a,b,c", "10;60;20"):
        code, _, err = _run(capsys, "evaluate", str(DEMO_H5), "--haps", bad)
        assert code == 2 and "AZ_DEG,EL_DEG,ALT_M" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(capsys, "evaluate", str(DEMO_H5), "--haps", "10,-5,20000")
    assert code == 2 and "elevation" in err


def test_configuration_constraints_apply_to_the_whole_configuration(demo: hm.Scenario) -> None:
    """A constraint on all HAPS at once (every HAPS within 60 km of the first), checked against
    the same rule computed directly with numpy, for configurations of 1 to 4 HAPS (for one
    HAPS CasADi folds the rule to the constant True: always satisfied)."""
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    limit_m = 60e3

    def spread_m(P: ca.SX) -> ca.SX:
        return ca.mmax(ca.sqrt(ca.sum1((P - ca.repmat(P[:, 0], 1, P.shape[1])) ** 2)))

    prob.subject_to_configuration(lambda P: spread_m(P) <= limit_m, name="spread", units="m")
    rng = np.random.default_rng(5)
    configurations = [
        prob.haps_at(rng.uniform(0, 360, n), rng.uniform(15, 89, n), rng.uniform(18e3, 22e3, n))
        for n in (1, 2, 3, 4, 4, 3)
    ]
    ev = prob.evaluate(configurations)
    for c, amount in zip(configurations, ev.violations["spread"], strict=True):
        expected = max(0.0, np.linalg.norm(c - c[0], axis=1).max() - limit_m)
        assert amount == pytest.approx(expected, abs=1e-6)
        assert prob.violations(c)["spread"] == pytest.approx(expected, abs=1e-6)
    assert ev.violations["spread"][0] == 0.0 and (ev.violations["spread"] > 0).any()
    assert np.array_equal(ev.feasible, ev.total_violation == 0)
    never = hm.PlacementProblem(demo, n_min=1, n_max=4)
    with pytest.raises(InvalidInputError, match=r"can never hold with 1 HAPS.*n_min"):
        never.subject_to_configuration(lambda P: spread_m(P) >= 1.0, name="apart")


def test_evaluate_normalizes_azimuth_and_hints_at_kilometres(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = _run(capsys, "evaluate", str(DEMO_H5), "--haps", "400,60,20000", "--json")
    report = json.loads(out)
    assert code == 0 and report["haps"][0]["az_deg"] == pytest.approx(40.0, abs=1e-12)
    same = json.loads(_run(capsys, "evaluate", str(DEMO_H5), "--haps", "40,60,20000", "--json")[1])
    assert report["avg_peb_m"] == pytest.approx(same["avg_peb_m"], rel=1e-12)
    assert report["hint"] == ""
    code, out, _ = _run(capsys, "evaluate", str(DEMO_H5), "--haps", "40,60,20")
    assert code == 0 and "altitude_band by" in out
    assert "hint           altitudes are in metres: 20 m looks like kilometres" in out


def test_a_problem_is_immutable_and_replace_makes_a_new_one(demo: hm.Scenario) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    prob.subject_to(lambda p: p[2] <= ca.DM(1e9), name="anything")
    with pytest.raises(AttributeError, match=r"immutable.*replace"):
        prob.threshold_m = 20.0  # type: ignore[misc]
    with pytest.raises(AttributeError, match="immutable"):
        prob.settings = hm.ProblemSettings()  # type: ignore[misc]
    other = prob.replace(threshold_m=20.0, haps_clock="own")
    assert (prob.threshold_m, prob.haps_clock) == (18.0, "gps")  # unchanged
    assert (other.threshold_m, other.haps_clock, other.count_bounds) == (20.0, "own", (1, 4))
    assert "anything" in other.constraints and other.constraints is not prob.constraints
    assert other.settings == prob.settings.replace(threshold_m=20.0, haps_clock="own")
    # settings given as one value equal those given field by field
    same = hm.PlacementProblem(demo, hm.ProblemSettings(n_min=1, n_max=4))
    assert same.settings == prob.settings and same.settings.is_resolved
    with pytest.raises(InvalidInputError, match="unknown problem setting"):
        prob.replace(tau=3.0)


def test_problem_settings_round_trip_through_a_result_file(demo: hm.Scenario, tmp_path) -> None:
    spec = hm.ObjectiveSpec("horizontal", "p90", "n-1-worst", hm.Drift(800.0, 50.0))
    settings = hm.ProblemSettings(n_min=2, n_max=3, errors="extreme-nlos", snapshots="all",
                                  threshold_m=21.5, haps_availability="receiver",
                                  objective=spec, haps_clock="own")  # fmt: skip
    prob = hm.PlacementProblem(demo, settings)
    result = hm.solve(prob, "asdnsga2", generations=1, pop_size=8, seed=1)
    path = tmp_path / "r.h5"
    result.save(path, prob, "scenarios/demo.h5")
    run = hm.read_results(path)
    assert run.settings == prob.settings and run.settings == settings.resolve(demo)
    assert run.snapshot_indices == tuple(range(demo.epochs_unix_s.size))
    again = run.make_problem(demo)
    assert again.settings == prob.settings
    assert np.array_equal(again.snapshot_indices, prob.snapshot_indices)
    assert hm.ProblemSettings.from_dict(settings.to_dict()) == settings  # unresolved too
