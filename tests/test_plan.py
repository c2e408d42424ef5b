"""The recommended plan: one member of every solver's Pareto set by the decision rule, stated
with latitude/longitude (N/S, E/W), altitude, distance and bearing from the centre, against the
satellites alone - the same plan in ``info``, ``export`` and ``report``.

Independent references: the pooled rule re-computed by hand, pyproj's ECEF -> geodetic
transform and its WGS-84 geodesic for the positions, the problem's own average PEB for the
satellites alone.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pyproj
import pytest

import hapsmodel as hm
from hapsmodel.cli import main
from hapsmodel.display import latitude_text, longitude_text
from hapsmodel.results.plan import recommended_plan

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
SOLVE = ["--generations", "6", "--pop-size", "16", "--seed", "2", "--n-max", "6"]


def _cli(capsys: pytest.CaptureFixture[str], *args: Any) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(done.value.code), out.out, out.err


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "run.h5"
    with pytest.raises(SystemExit) as done:
        main(["solve", str(DEMO_H5), *SOLVE, "--threshold-m", "30", "-o", str(out)])
    assert done.value.code == 0
    return out


def test_the_hemisphere_letters() -> None:
    assert latitude_text(40.7063) == "40.706300 N" and latitude_text(-33.8688) == "33.868800 S"
    assert longitude_text(-74.009383) == "74.009383 W" and longitude_text(139.7) == "139.700000 E"
    assert longitude_text(190.0) == "170.000000 W" and latitude_text(0.0) == "0.000000 N"


def test_the_plan_is_the_decision_rule_over_every_solvers_members(run_file: Path) -> None:
    run = hm.read_results(run_file)
    members = [
        (name, i, float(r.F[i, 0]), int(r.counts[i]))
        for name in run.solvers
        for r in [run.results[name]]
        for i in range(len(r.counts))
        if r.feasible[i]
    ]
    meets = [m for m in members if m[2] <= 30.0]
    fewest = min(m[3] for m in meets)
    expected = min((m for m in meets if m[3] == fewest), key=lambda m: m[2])  # first on ties
    plan = recommended_plan(run)
    assert plan is not None and (plan.solver, plan.index) == expected[:2]
    assert (plan.count, plan.objective_m, plan.meets_threshold) == (fewest, expected[2], True)
    # it is the elite of its solver, the member `export` writes by default
    assert run.results[plan.solver].elite.index == plan.index


def test_positions_distances_and_the_satellites_alone(run_file: Path) -> None:
    run = hm.read_results(run_file)
    plan = recommended_plan(run)
    scenario = hm.Scenario.load(DEMO_H5)
    problem = run.make_problem(scenario)
    assert run.center_lla == pytest.approx(scenario.center_lla, abs=0.0)
    assert plan.satellites_alone_m == problem.avg_peb([np.zeros((0, 3))])[0]
    assert plan.reduction_percent == pytest.approx(
        100.0 * (1.0 - plan.objective_m / plan.satellites_alone_m), rel=1e-12
    )
    ecef = run.results[plan.solver].configuration(plan.index).ecef_m
    to_lla = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    geod = pyproj.Geod(ellps="WGS84")
    lat0, lon0, _ = scenario.center_lla
    for h, (x, y, z) in zip(plan.haps, ecef, strict=True):
        lon, lat, alt = to_lla.transform(x, y, z)
        assert (h.lat_deg, h.lon_deg) == pytest.approx((lat, lon), abs=1e-9)
        assert h.alt_m == pytest.approx(alt, abs=1e-4)
        bearing, _, distance_m = geod.inv(lon0, lat0, lon, lat)
        assert h.distance_m == pytest.approx(distance_m, abs=1e-3)
        assert h.bearing_deg == pytest.approx(bearing % 360.0, abs=1e-6)
        assert 18e3 <= h.alt_m <= 22e3 and h.el_deg >= 10.0 - 1e-6


def test_solve_info_export_and_report_state_the_same_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_file = tmp_path / "run.h5"
    code, out, err = _cli(capsys, "solve", DEMO_H5, *SOLVE, "-o", run_file, "--json")
    assert code == 0, err
    solved = json.loads(out)  # stdout is one JSON object; the plan comes first
    plan = solved["plan"]
    assert list(solved)[:2] == ["kind", "plan"] and f"wrote {run_file}" in err
    code, text, _ = _cli(capsys, "info", run_file)
    assert code == 0 and text.startswith("PLAN ")  # the answer first
    code, out, _ = _cli(capsys, "info", run_file, "--json")
    assert json.loads(out)["plan"] == plan
    assert plan["haps"] and text.splitlines()[0].endswith("meets tau 18 m")
    for h in plan["haps"]:
        assert h["lat"] in text and h["lon"] in text
        assert h["lon"].endswith(" W") and h["lat"].endswith(" N")  # Manhattan
    csv_path = tmp_path / "plan.csv"
    code, _, err = _cli(capsys, "export", run_file, "-o", csv_path)
    assert code == 0, err
    with open(csv_path, newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["kind"] == "haps"]
    assert {r["solver"] for r in rows} == {plan["solver"]}
    got = sorted((float(r["lat_deg"]), float(r["lon_deg"])) for r in rows)
    want = sorted((h["lat_deg"], h["lon_deg"]) for h in plan["haps"])
    assert np.allclose(got, want, rtol=0.0, atol=1e-9)
    folder = tmp_path / "report"
    code, _, err = _cli(capsys, "report", run_file, "-o", folder)
    assert code == 0, err
    report = (folder / "report.md").read_text()
    head = report.split("## Figures")[0]
    assert "## Recommended plan" in head and f"**{plan['count']} HAPS ({plan['solver']})" in head
    for h in plan["haps"]:
        assert f"| {h['lat']} | {h['lon']} |" in head


def test_a_file_without_the_centre_still_states_the_plan(
    run_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import h5py

    from hapsmodel.files import statecodec

    old = tmp_path / "old.h5"
    old.write_bytes(run_file.read_bytes())
    with h5py.File(old, "r+") as f:
        record = statecodec.loads(f.attrs["problem"], "problem")
        del record["center_lla"], record["satellites_alone"]
        f.attrs["problem"] = statecodec.dumps(record, "problem")
    plan = recommended_plan(hm.read_results(old))
    assert plan.satellites_alone_m is None and plan.reduction_percent is None
    assert all(h.distance_m is None and h.bearing_deg is None for h in plan.haps)
    code, text, _ = _cli(capsys, "info", old)
    assert code == 0 and "satellites alone: not recorded in this file" in text.splitlines()[0]
