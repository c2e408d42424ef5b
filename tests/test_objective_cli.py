"""Objectives through the command line, result files and reports."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.cli import main
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.results.result import read_results

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
TINY = ["--solver", "asdnsga2", "--generations", "2", "--pop-size", "12", "--n-max", "3"]


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", hm.ObjectiveSpec()),
        ("peb", hm.ObjectiveSpec()),
        ("HPEB, p95", hm.ObjectiveSpec(metric="horizontal", epochs="p95")),
        ("n-1-worst,vpeb", hm.ObjectiveSpec(metric="vertical", outage="n-1-worst")),
        ("drift=2000", hm.ObjectiveSpec(drift=hm.Drift(2000.0))),
        ("drift=1000:300:worst,p50",
         hm.ObjectiveSpec(epochs="p50", drift=hm.Drift(1000.0, 300.0, "worst"))),
    ],
)  # fmt: skip
def test_objective_words_parse(text: str, expected: hm.ObjectiveSpec) -> None:
    assert hm.ObjectiveSpec.parse(text) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hpeb,vpeb", "gives the metric twice"),
        ("gdop", "unknown objective word 'gdop'"),
        ("drift=far", "is not drift=RADIUS_M"),
        ("drift=1:2:3:4", "is not drift=RADIUS_M"),
        ("drift=100:0:often", "drift statistic"),
        ("p150", "'mean' or 'pNN'"),
    ],
)
def test_bad_objective_words_name_the_fix(text: str, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        hm.ObjectiveSpec.parse(text)


def test_problem_settings_round_trip_the_objective(demo: hm.Scenario) -> None:
    spec = hm.ObjectiveSpec("vertical", "p90", "n-1-mean", hm.Drift(500.0, 100.0, rule="samples"))
    problem = hm.PlacementProblem(demo, objective=spec)
    settings = json.loads(json.dumps(problem.record()))
    assert hm.ProblemSettings.from_dict(settings).objective == spec
    del settings["objective"]  # a file written before objectives existed
    assert hm.ProblemSettings.from_dict(settings).objective.is_method


def test_solve_records_the_objective_and_resume_keeps_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.h5"
    code, stdout, stderr = _run(
        capsys, "solve", str(DEMO), *TINY, "--objective", "hpeb,n-1-worst", "-o", str(out)
    )
    assert code == 0, stderr
    assert "objective     HPEB, mean over snapshots, n-1-worst" in stdout
    assert "elite asdnsga2, beyond the method:" in stdout
    run = read_results(out)
    assert run.settings.objective.outage == "n-1-worst"
    problem = run.make_problem(hm.Scenario.load(DEMO))
    result = run.results["asdnsga2"]
    best = result.configuration(result.elite.index)
    # the stored values are the objective's, not the average PEB
    assert best.avg_peb_m == pytest.approx(problem.objective_value([best.ecef_m])[0], rel=1e-12)
    assert best.avg_peb_m != pytest.approx(problem.avg_peb([best.ecef_m])[0], rel=1e-3)
    again = ["--resume", str(out), "--objective", "vpeb", "--generations", "3"]
    code, _, stderr = _run(capsys, "solve", str(DEMO), *again)
    assert code == 2 and "--objective vpeb differs from the run being resumed" in stderr
    code, _, stderr = _run(capsys, "info", str(out))
    assert code == 0


def test_evaluate_reports_hpeb_vpeb_outage_and_drift(
    demo: hm.Scenario, capsys: pytest.CaptureFixture[str]
) -> None:
    haps = ["--haps", "0,50,20000", "--haps", "120,50,20000", "--haps", "240,50,20000"]
    code, stdout, stderr = _run(
        capsys, "evaluate", str(DEMO), *haps, "--drift-m", "1500", "--drift-vertical-m", "200",
        "--objective", "p95", "--json",
    )  # fmt: skip
    assert code == 0, stderr
    beyond = json.loads(stdout)["beyond"]
    problem = hm.PlacementProblem(demo)
    config = problem.haps_at([0, 120, 240], [50, 50, 50], [20e3] * 3)
    expected = problem.robustness(config, hm.Drift(1500.0, 200.0))
    for key in ("hpeb_m", "vpeb_m"):
        assert beyond[key] == pytest.approx(expected[key], rel=1e-12)
    assert beyond["n_minus_1"]["worst_m"] == pytest.approx(expected["n_minus_1"]["worst_m"])
    assert beyond["drift"]["expected_m"] == pytest.approx(expected["drift"]["expected_m"])
    assert beyond["drift"]["worst_m"] >= beyond["drift"]["expected_m"]
    assert beyond["objective"]["epochs"] == "p95"
    code, stdout, _ = _run(capsys, "evaluate", str(DEMO))  # the satellites alone
    assert code == 0 and "one HAPS down" not in stdout and "HPEB / VPEB" in stdout
    code, _, stderr = _run(capsys, "evaluate", str(DEMO), "--drift-m", "-1")
    assert code == 2 and "radius_m must be >= 0" in stderr
    assert np.isfinite(expected["hpeb_m"])
