"""``hapsmodel compare`` end to end: every registered solver on the demo scenario, the tables'
figures against an independent reading of the cells' result files, a re-run that skips the
finished cells, a failing cell that is reported while the others finish, several scenarios
and presets in one matrix, and bad input (one line on stderr, exit code 2, nothing written,
earlier results untouched)."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _toy_solver import subprocess_env

from hapsmodel.cli import main
from hapsmodel.model.day import day_comparison
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.comparison import CellOutcome, comparison_summary
from hapsmodel.results.result import Result, read_results
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers import available_solvers, solver_info
from hapsmodel.solvers.matrix import plan_matrix
from hapsmodel.solvers.run import run

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
SOLVERS = [info.name for info in available_solvers()]
TAKEN = {name for info in available_solvers() for name in info.option_names}
BUDGET = ["--generations", "2", "--pop-size", "8", "--grid-az-deg", "45", "--grid-el-deg", "20"]
BUDGET += [
    f"--option={key}={value}"
    for key, value in {
        "coarse_az_step_deg": 90,
        "coarse_el_step_deg": 30,
        "receivers": 6,
        "snapshots": 2,
    }.items()
    if key in TAKEN
]
DTH_SOLVERS = {"asdnsga2", "nsga3"}
# 2 azimuths x 1 elevation x 2 altitudes = 4 candidates for up to 8 HAPS: the SDP cells fail
# once they run, with options that are themselves valid
TOO_COARSE = ["--option", "coarse_az_step_deg=180", "--option", "coarse_el_step_deg=80"]


def _run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", *(str(a) for a in args)])
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def _rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "summary.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _digests(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _staircase_hv(points: list[tuple[int, float]], ref: tuple[float, float], n_min: int) -> float:
    """The dominated area of (count, PEB) points below a reference point, summed strip by
    strip (both minimized), over the area of [n_min, ref count] x [0, ref PEB]."""
    area, level = 0.0, ref[1]
    for n, peb_m in sorted(points):
        if peb_m < level:
            area += (ref[0] - n) * (level - peb_m)
            level = peb_m
    return area / ((ref[0] - n_min) * ref[1])


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """Every registered solver on the demo scenario, 2 seeds, dth 0.3 and 0.7, tiny budgets:
    the folder and the exit code."""
    folder = tmp_path_factory.mktemp("compare") / "all"
    args = [DEMO_H5, *(f"--solver={s}" for s in SOLVERS), "--seeds", "2", "--dth", "0.3,0.7"]
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", *(str(a) for a in args), *BUDGET, "-o", str(folder)])
    return folder, int(exit_info.value.code)


def _cells(folder: Path) -> dict[tuple[str, str, int], Result]:
    """Every cell file's Result by (solver, dth text, seed), read directly."""
    out = {}
    for path in sorted((folder / "cells").glob("*.h5")):
        parts = path.stem.split("__")
        dth = parts[3][3:] if len(parts) == 5 else ""
        out[(parts[2], dth, int(parts[-1][4:]))] = read_results(path).results[parts[2]]
    return out


def test_every_registered_solver_runs_and_the_tables_have_every_solver_and_count(
    compared: tuple[Path, int],
) -> None:
    folder, code = compared
    assert code == 0
    cells = _cells(folder)
    expected = {
        (s, d, seed)
        for s in SOLVERS
        for d in (["0.3", "0.7"] if s in DTH_SOLVERS else [""])
        for seed in ((0, 1) if solver_info(s).seed_matters else (0,))  # greedy: once
    }
    assert set(cells) == expected
    for (_, dth, seed), result in cells.items():
        assert result.options["seed"] == seed and result.status == "completed"
        if dth:
            assert result.options["d_dec_th"] == float(dth)
    rows = _rows(folder)
    groups = {(r["solver"], r["dth"]) for r in rows} - {("satellites", ""), ("reference", "")}
    assert groups == {(s, d) for s, d, _ in expected}
    for solver, dth in groups:
        counts = {r["n_haps"] for r in rows if (r["solver"], r["dth"]) == (solver, dth)}
        seeds = [seed for (s, d, seed) in cells if (s, d) == (solver, dth)]
        fronts = {str(n) for seed in seeds for n in cells[(solver, dth, seed)].best_by_count()}
        assert counts == fronts | {""}  # "": the per-solver figures
    table = (folder / "summary.md").read_text()
    assert "| solver | dth | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 |" in table
    for solver, dth in groups:
        assert f"| {solver} | {dth or '-'} | " in table


def test_the_figures_are_those_of_the_cell_files(
    compared: tuple[Path, int], demo: Scenario
) -> None:
    folder, _ = compared
    cells, rows = _cells(folder), _rows(folder)
    prob = PlacementProblem(demo)
    sat_peb_m = float(prob.avg_peb([np.zeros((0, 3))])[0])
    assert sat_peb_m == pytest.approx(68.889, abs=5e-4)

    def value(solver: str, dth: str, n: str, metric: str, column: str = "median") -> float:
        (row,) = [
            r
            for r in rows
            if (r["solver"], r["dth"], r["n_haps"], r["metric"]) == (solver, dth, n, metric)
        ]
        return float(row[column])

    assert value("satellites", "", "0", "avg_peb_m") == sat_peb_m
    assert value("satellites", "", "0", "objective_m") == sat_peb_m  # the method's objective
    assert value("reference", "", "9", "objective_m") == sat_peb_m
    for solver, dth in {(s, d) for s, d, _ in cells}:
        results = [cells[key] for key in sorted(cells) if key[:2] == (solver, dth)]
        volumes = [
            _staircase_hv(list(r.best_by_count().items()), (9, sat_peb_m), 1) for r in results
        ]
        for metric, values in (
            ("n_evaluations", [r.n_evaluations for r in results]),
            ("wall_time_s", [r.wall_time_s for r in results]),
            ("hypervolume", volumes),
        ):
            assert value(solver, dth, "", metric) == pytest.approx(np.median(values), rel=1e-12)
            assert value(solver, dth, "", metric, "min") == pytest.approx(min(values), rel=1e-12)
            assert value(solver, dth, "", metric, "max") == pytest.approx(max(values), rel=1e-12)
        for n in {n for r in results for n in r.best_by_count()}:
            pebs = [r.best_by_count()[n] for r in results if n in r.best_by_count()]
            assert value(solver, dth, str(n), "avg_peb_m") == np.median(pebs)
            assert value(solver, dth, str(n), "avg_peb_m", "seeds") == len(pebs)
    # greedy has no seed effect: its best 3-HAPS configuration, evaluated over the day here
    greedy = cells[("greedy", "", 0)]
    i = int(np.flatnonzero(greedy.counts == 3)[0])
    day = day_comparison(prob, greedy.positions["ecef_m"][i, :3])
    assert value("greedy", "", "3", "day_mean_m") == pytest.approx(day.haps.mean_m, rel=1e-12)
    assert value("greedy", "", "3", "day_cv") == pytest.approx(day.haps.cv, rel=1e-12)
    reduction = 100.0 * (1.0 - day.haps.rms_m / day.sat_only.rms_m)
    assert value("greedy", "", "3", "day_rms_reduction_pct") == pytest.approx(reduction, rel=1e-9)
    assert value("satellites", "", "0", "day_std_m") == pytest.approx(day.sat_only.std_m)


def test_a_rerun_skips_the_finished_cells(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "cmp"
    args = [DEMO_H5, "--solver", "greedy,asdnsga2", "--seeds", "1", *BUDGET[:8], "-o", folder]
    code, out, err = _run(capsys, *args)
    assert code == 0, err
    assert "2 cells: 0 already finished (skipped), 2 run now, 0 failed" in out
    first = _digests(folder)
    code, out, err = _run(capsys, *args)
    assert code == 0, err
    assert "2 cells: 2 already finished (skipped), 0 run now, 0 failed" in out
    assert _digests(folder) == first  # nothing rewritten, the same summary
    code, out, err = _run(capsys, *[a if a != "1" else "2" for a in args])
    assert code == 0, err
    assert "3 cells: 2 already finished (skipped), 1 run now, 0 failed" in out  # greedy: once
    now = _digests(folder)
    assert {k: now[k] for k in first if k.startswith("cells/")} == {
        k: v for k, v in first.items() if k.startswith("cells/")
    }
    assert sorted(k for k in now if k not in first) == ["cells/demo__baseline__asdnsga2__seed1.h5"]
    damaged = folder / "cells" / "demo__baseline__greedy__seed0.h5"
    damaged.write_bytes(damaged.read_bytes()[:1000])  # a cell file that is not complete
    code, out, err = _run(capsys, *[a if a != "1" else "2" for a in args])
    assert code == 0, err
    assert "3 cells: 2 already finished (skipped), 1 run now, 0 failed" in out
    assert (
        _digests(folder)["cells/demo__baseline__asdnsga2__seed1.h5"]
        == now["cells/demo__baseline__asdnsga2__seed1.h5"]
    )
    assert read_results(damaged).results["greedy"].F.shape == (8, 2)


def test_a_failing_cell_is_reported_and_the_others_finish(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "cmp"
    args = [DEMO_H5, "--solver", "greedy,sdp", "--seeds", "2", *BUDGET[4:8], *TOO_COARSE]
    code, out, err = _run(capsys, *args, "-o", folder)
    assert code == 2
    lines = err.strip().splitlines()
    failed = [line for line in lines if line.startswith("cell ")]
    assert [line.split(" failed: ")[0] for line in failed] == [
        "cell demo__baseline__sdp__seed0",
        "cell demo__baseline__sdp__seed1",
    ]
    assert all("fewer than the 8 HAPS to place" in line for line in failed)
    assert lines[-1].startswith("error: 2 of 3 cells failed")
    assert sorted(p.name for p in (folder / "cells").iterdir()) == [
        "demo__baseline__greedy__seed0.h5"  # greedy: once, whatever the seeds
    ]
    rows = _rows(folder)
    sdp = [r for r in rows if r["solver"] == "sdp"]
    assert sdp and all(r["failed"] == "2" and r["seeds"] == "0" for r in sdp)
    assert all(r["failed"] == "0" for r in rows if r["solver"] == "greedy")
    table = (folder / "summary.md").read_text()
    assert "## Failed cells" in table and table.count("| demo | baseline | sdp | - |") == 2
    assert "3 cells: 1 completed, 2 failed" in table
    code, out, err = _run(capsys, *args, "-o", folder)  # the failed cells are tried again
    assert code == 2 and "3 cells: 1 already finished (skipped), 0 run now, 2 failed" in out


def test_several_scenarios_and_presets_make_one_matrix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], demo: Scenario
) -> None:
    second = tmp_path / "demo_small.h5"
    settings = dataclasses.replace(demo.settings, n_min=2, n_max=3)
    dataclasses.replace(demo, settings=settings).save(second)
    folder = tmp_path / "cmp"
    code, _, err = _run(
        capsys, DEMO_H5, second, "--solver", "greedy", "--seeds", "1", "--errors",
        "baseline,extreme-nlos", *BUDGET[4:8], "-o", folder,
    )  # fmt: skip
    assert code == 0, err
    names = sorted(p.stem for p in (folder / "cells").iterdir())
    assert names == [
        f"{s}__{e}__greedy__seed0"
        for s in ("demo", "demo_small")
        for e in ("baseline", "extreme_nlos")
    ]
    rows = _rows(folder)
    for scenario, n_max in (("demo", 8), ("demo_small", 3)):
        for errors in ("baseline", "extreme_nlos"):
            mine = [r for r in rows if (r["scenario"], r["errors"]) == (scenario, errors)]
            counts = {r["n_haps"] for r in mine if r["solver"] == "greedy"} - {""}
            assert counts == {str(n) for n in range(1 if n_max == 8 else 2, n_max + 1)}
            (ref,) = [r for r in mine if r["solver"] == "reference"]
            assert ref["n_haps"] == str(n_max + 1)
            result = read_results(folder / "cells" / f"{scenario}__{errors}__greedy__seed0.h5")
            assert result.settings.errors_name == errors
    baseline = [r for r in rows if r["solver"] == "satellites" and r["metric"] == "avg_peb_m"]
    assert len({r["median"] for r in baseline if r["errors"] == "baseline"}) == 1
    assert len({r["median"] for r in baseline}) == 2  # the presets differ, the scenarios' not
    assert "## demo_small, extreme_nlos errors" in (folder / "summary.md").read_text()


def test_the_plan_gives_each_solver_the_options_it_takes(demo: Scenario) -> None:
    options = {"generations": 7, "az_step_deg": 30.0, "w": 0.4}
    plan = plan_matrix(
        {"demo": demo}, ["asdnsga2", "nsga3", "mopso", "greedy"], 2,
        {"errors": ["baseline", "extreme-nlos"]}, [0.25, 0.75], options,
    )  # fmt: skip
    # 2 presets x (2 dth x 2 seeds for asdnsga2 and nsga3, 2 seeds for mopso, 1 for greedy)
    assert len(plan) == 2 * (4 + 4 + 2 + 1)
    for cell, job in plan:
        assert job.options["seed"] == cell.seed and job.settings.errors_name == cell.errors
        taken = {
            "asdnsga2": {"generations": 7, "d_dec_th": cell.dth, "d_obj_th": cell.dth},
            "nsga3": {"generations": 7, "d_dec_th": cell.dth},
            "mopso": {"generations": 7, "w": 0.4},
            "greedy": {"az_step_deg": 30.0},
        }[cell.solver]
        assert job.options == {**taken, "seed": cell.seed}
    assert {c.stem for c, _ in plan} >= {
        "demo__extreme_nlos__nsga3__dth0.25__seed1",
        "demo__baseline__greedy__seed0",
    }
    assert len({c.stem for c, _ in plan}) == len(plan)


def test_without_a_satellite_only_peb_the_reference_comes_from_the_fronts(demo: Scenario) -> None:
    # 6 satellites leave receiver-snapshots with fewer than 4 above the mask: the satellites
    # alone have an infinite average PEB, and so has a 1-HAPS configuration
    few = dataclasses.replace(
        demo,
        sat_ecef_m=demo.sat_ecef_m[:, :6],
        sat_names=demo.sat_names[:6],
        sat_systems=demo.sat_systems[:6],
    )
    prob = PlacementProblem(few, n_min=1, n_max=4)
    outcomes = [
        CellOutcome("few", "baseline", "asdnsga2", None, seed, prob,
                    run(prob, ["asdnsga2"], {"asdnsga2": {"generations": 2, "pop_size": 8,
                                                          "seed": seed}})["asdnsga2"])
        for seed in (0, 1)
    ]  # fmt: skip
    fronts = [o.result.best_by_count() for o in outcomes]
    finite = [v for front in fronts for v in front.values() if np.isfinite(v)]
    assert finite and not all(np.isfinite(v) for front in fronts for v in front.values())
    (group,) = comparison_summary(outcomes)["scenarios"]
    assert group["sat_only"]["avg_peb_m"] == np.inf
    ref = group["hv_reference"]
    assert (ref["n_haps"], ref["objective_m"]) == (5, 1.1 * max(finite))
    assert "largest best value of the fronts" in ref["source"]
    volumes = [_staircase_hv(list(f.items()), (5, 1.1 * max(finite)), 1) for f in fronts]
    assert group["solvers"][0]["hypervolume"]["median"] == pytest.approx(np.median(volumes))
    assert group["solvers"][0]["hypervolume"]["max"] > 0.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.h5"], "scenario file missing.h5 does not exist"),
        ([DEMO_H5, "--solver", "nosuch"], "unknown solver 'nosuch'"),
        ([DEMO_H5, "--errors", "nosuch"], "unknown error preset 'nosuch'"),
        ([DEMO_H5, "--dth", "0.3", "0.5"], "several thresholds are written --dth 0.3,0.5,0.7"),
        ([DEMO_H5, "--dth", "1.5"], "dth must lie in [0, 1]"),
        ([DEMO_H5, "--solver", "greedy", "--dth", "0.3"], "none of greedy takes"),
        ([DEMO_H5, "--option", "nosuch=1"], "unknown option(s) nosuch"),
        ([DEMO_H5, "--seeds", "0"], "seeds must be >= 1"),
        ([DEMO_H5, DEMO_H5], "give each scenario once"),
        ([DEMO_H5, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list, message: str
) -> None:
    folder = tmp_path / "cmp"
    code, out, err = _run(capsys, *args, "-o", folder)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err
    assert "Traceback" not in err
    assert not folder.exists() and list(tmp_path.iterdir()) == []


def test_bad_input_and_foreign_cells_leave_earlier_results_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "cmp"
    args = [DEMO_H5, "--solver", "greedy", "--seeds", "1", *BUDGET[4:8], "-o", folder]
    assert _run(capsys, *args)[0] == 0
    before = _digests(folder)
    for bad in (["--errors", "nosuch"], ["--solver", "nosuch"], ["--option", "az_step_deg=30"]):
        code, _, err = _run(capsys, *[a for a in args if a not in ("--solver", "greedy")], *bad)
        assert code == 2 and err.count("\n") == 1 and err.startswith("error: "), err
        assert _digests(folder) == before
    # the greedy cell of another grid: its file holds a run of other options
    code, _, err = _run(capsys, *args[:-2], "--grid-alt-km", "2", "-o", folder)
    assert code == 2 and "differs from this comparison's cell in its options" in err
    assert err.count("\n") == 1 and _digests(folder) == before


def _wait_for_cells(process: subprocess.Popen[str], cells: Path, count: int) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        if cells.is_dir() and len(list(cells.glob("*.h5"))) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"{count} cell files did not appear")


def test_ctrl_c_keeps_the_finished_cells_and_a_rerun_continues(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each asdnsga2 cell evaluates 3 times; the subprocess's 7th evaluation (the third cell's
    first) never returns, so Ctrl-C lands after exactly two cells whatever the machine's speed."""
    folder = tmp_path / "cmp"
    args = [DEMO_H5, "--solver", "asdnsga2", "--seeds", "4", *BUDGET[:4], "-o", folder]
    process = subprocess.Popen(
        [sys.executable, "-m", "hapsmodel", "compare", *(str(a) for a in args)],
        env=subprocess_env(tmp_path, 0.0, block_after=6),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _wait_for_cells(process, folder / "cells", 2)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130
    assert "interrupted: 2 of 4 cells are saved; run the same command again" in stderr
    assert "Traceback" not in stderr and not (folder / "summary.csv").exists()
    saved = sorted(p.name for p in (folder / "cells").iterdir())
    assert saved == ["demo__baseline__asdnsga2__seed0.h5", "demo__baseline__asdnsga2__seed1.h5"]
    for name in saved:
        assert read_results(folder / "cells" / name).status == "completed"
    code, out, err = _run(capsys, *args)
    assert code == 0, err
    assert "4 cells: 2 already finished (skipped), 2 run now, 0 failed" in out


def test_the_help_says_a_failed_cell_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, "--help")
    assert code == 0
    assert "exit code is then 2" in " ".join(out.split())
    assert "--dth" in out and "--seeds" in out and "--workers" in out


def test_compare_sweeps_objectives_and_the_availability_rule(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two objectives x one availability rule: two cells, each named by its objective and
    recording all its settings; summary.csv has a column for the swept objective naming both;
    the best value per count is the objective's, avg_peb_m the method's PEB of that member."""
    folder = tmp_path / "sweep"
    args = [DEMO_H5, "--solver", "asdnsga2", "--objective", "peb", "--objective", "vpeb",
            "--haps-availability", "receiver", "--seeds", "1", "--generations", "2",
            "--pop-size", "8", "--n-max", "3", "-o", folder]  # fmt: skip
    code, stdout, stderr = _run(capsys, *args)
    assert code == 0, stderr
    stems = sorted(p.stem for p in (folder / "cells").glob("*.h5"))
    assert stems == [
        "demo__baseline__objective-peb__asdnsga2__seed0",
        "demo__baseline__objective-vpeb__asdnsga2__seed0",
    ]
    scenario = Scenario.load(DEMO_H5)
    for stem, metric in zip(stems, ("3d", "vertical"), strict=True):
        run = read_results(folder / "cells" / f"{stem}.h5")
        assert run.settings.objective.metric == metric
        assert (run.settings.haps_availability, run.settings.n_max) == ("receiver", 3)
        problem = run.make_problem(scenario)
        result = run.results["asdnsga2"]
        best = {int(n): v for n, v in result.best_by_count().items()}
        rows = [r for r in _rows(folder) if r["objective"] == ("peb" if metric == "3d" else
                "vpeb") and r["solver"] == "asdnsga2"]  # fmt: skip
        for n, value in best.items():
            row = {r["metric"]: float(r["median"]) for r in rows if r["n_haps"] == str(n)}
            assert row["objective_m"] == value
            member = np.flatnonzero((result.counts == n) & (result.F[:, 0] == value))[0]
            config = result.positions["ecef_m"][member, :n]
            assert row["avg_peb_m"] == float(problem.avg_peb([config])[0])
            if metric == "vertical":
                assert row["objective_m"] < row["avg_peb_m"]  # VPEB below the 3D bound
    header = (folder / "summary.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["scenario", "errors", "objective", "solver"]  # one value: no column
    assert {r["objective"] for r in _rows(folder)} == {"peb", "vpeb"}
    md = (folder / "summary.md").read_text()
    assert "## Overview" in md and "| scenario | errors | objective | solver |" in md
    assert "HAPS availability receiver" in md  # a setting of every cell, in each section
    code, stdout, _ = _run(capsys, *args)  # again: both cells finished, skipped
    assert code == 0 and "2 already finished (skipped), 0 run now" in stdout
