"""Result files remember where their scenario is, relative to themselves."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import pytest

from hapsmodel.cli import main
from hapsmodel.results.result import read_results

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
TINY = ["--solver", "asdnsga2", "--generations", "2", "--pop-size", "8", "--n-max", "2"]


def _code(*args: str) -> int:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in args])
    return int(done.value.code)


def test_export_and_report_find_the_scenario_by_its_recorded_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "runs").mkdir()
    scenario = tmp_path / "scenarios" / "demo.h5"
    shutil.copyfile(DEMO, scenario)
    monkeypatch.chdir(tmp_path)  # as from a repository root: solve scenarios/demo.h5
    assert _code("solve", "scenarios/demo.h5", *TINY, "-o", "runs/run.h5") == 0
    run = read_results(tmp_path / "runs" / "run.h5")
    assert run.scenario_relpath == "../scenarios/demo.h5"
    assert run.scenario_file == "demo.h5"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # neither beside the result nor in the working directory
    assert _code("export", tmp_path / "runs" / "run.h5", "-o", "plan.geojson") == 0
    assert (elsewhere / "plan.geojson").is_file()
    assert _code("report", tmp_path / "runs" / "run.h5", "-o", "rep") == 0
    assert (elsewhere / "rep" / "report.md").is_file()
    # a file written before the path was recorded falls back to the name, and says so
    with h5py.File(tmp_path / "runs" / "run.h5", "r+") as h5:
        del h5.attrs["scenario_relpath"]
    capsys.readouterr()
    assert read_results(tmp_path / "runs" / "run.h5").scenario_relpath == ""
    assert _code("export", tmp_path / "runs" / "run.h5", "-o", "again.geojson") == 2
    assert "pass it with --scenario PATH" in capsys.readouterr().err
