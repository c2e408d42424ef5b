"""``--json`` on build, solve, compare, export and report: stdout holds one JSON object (the
messages go to stderr), with the figures the text shows."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

import hapsmodel as hm
from hapsmodel.cli import main

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
TINY = ["--generations", "2", "--pop-size", "8", "--n-max", "3"]
SYNTH = ["--synthetic", "calgary_like", "--center", "51.047,-114.066", "--city-extent-m", "300",
         "--grid-spacing-m", "20", "--nominal-gps", "--skyline-threshold-deg", "30"]  # fmt: skip


def _json(capsys: pytest.CaptureFixture[str], *args: Any) -> tuple[dict[str, Any], str]:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in [*args, "--json"]])
    out = capsys.readouterr()
    assert done.value.code == 0, out.err
    return json.loads(out.out), out.err


def test_every_summary_command_prints_one_json_object(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario_file = tmp_path / "calgary.h5"
    built, err = _json(capsys, "build", *SYNTH, "-o", scenario_file)
    assert f"wrote {scenario_file}" in err
    scenario = hm.Scenario.load(scenario_file)
    assert built["kind"] == "scenario" and built["receivers"] == scenario.n_receivers

    run_file = tmp_path / "run.h5"
    solved, _ = _json(capsys, "solve", DEMO_H5, *TINY, "--solver", "asdnsga2", "-o", run_file)
    plan = solved["plan"]
    assert solved["kind"] == "result" and plan["solver"] == "asdnsga2"

    export_file = tmp_path / "plan.geojson"
    exported, _ = _json(capsys, "export", run_file, "-o", export_file)
    (member,) = exported["members"]
    assert exported["file"] == str(export_file) and member["count"] == plan["count"]
    assert [(h["lat"], h["lon"]) for h in member["haps"]] == [
        (h["lat"], h["lon"]) for h in plan["haps"]
    ]

    reported, _ = _json(capsys, "report", run_file, "-o", tmp_path / "report")
    assert reported["kind"] == "report" and str(tmp_path / "report" / "report.md") in (
        reported["files"]
    )

    compared, err = _json(capsys, "compare", DEMO_H5, "--solver", "asdnsga2", "--seeds", "1",
                          *TINY, "-o", tmp_path / "compare")  # fmt: skip
    assert compared["kind"] == "comparison" and compared["cells"]["completed"] == 1
    assert "1 cells:" in err
