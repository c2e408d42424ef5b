"""``hapsmodel solve`` and ``hapsmodel info RESULT.h5`` end to end: the report, default
output, checkpoints, resume after SIGKILL (bit-identical to an uninterrupted run), and every
bad input (one line on stderr, exit code 2, nothing written).

The toy solvers of ``_toy_solver.py`` stand in for the metaheuristics; subprocesses get them
through a ``sitecustomize`` module on PYTHONPATH, which can also slow every evaluation down so
that a run can be killed half-way.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from _toy_solver import TOY_NAME, TOY_SCAN_NAME, TOY_WIDE_NAME, registered, subprocess_env

from hapsmodel import PlacementProblem, Scenario
from hapsmodel.cli import main
from hapsmodel.exceptions import DataFileError
from hapsmodel.results.result import ResultFile, read_results, write_results

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
DEMO_H5 = REPO / "scenarios" / "demo.h5"
TINY = ["--generations", "3", "--pop-size", "8"]


@pytest.fixture(autouse=True)
def toys() -> Iterator[None]:
    """The toy solvers are registered during each test only."""
    with registered():
        yield


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def _same_run(a: ResultFile, b: ResultFile) -> None:
    """Two result files hold bit-identical runs (wall times excluded)."""
    assert a.solvers == b.solvers and a.generation == b.generation
    for name in a.solvers:
        ra, rb = a.results[name], b.results[name]
        for key in ("X", "counts", "F", "CV"):
            assert np.array_equal(getattr(ra, key), getattr(rb, key), equal_nan=True), key
        for key in ("az_deg", "el_deg", "alt_m", "ecef_m"):
            assert np.array_equal(ra.positions[key], rb.positions[key], equal_nan=True)
        assert (ra.elite, ra.n_evaluations, ra.generation) == (
            rb.elite,
            rb.n_evaluations,
            rb.generation,
        )
        strip = [
            [{k: v for k, v in e.items() if k != "runtime_s"} for e in r.history] for r in (ra, rb)
        ]
        assert json.dumps(strip[0]) == json.dumps(strip[1])


def test_solve_prints_the_pareto_table_and_elites_then_info(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.h5"
    code, stdout, stderr = _run(
        capsys, "solve", DEMO_H5, "--solver", TOY_NAME, "--solver", TOY_WIDE_NAME, *TINY,
        "--seed", "3", "--threshold-m", "25", "-o", out,
    )  # fmt: skip
    assert code == 0, stderr
    info = read_results(out)
    assert info.status == "completed" and info.solvers == [TOY_NAME, TOY_WIDE_NAME]
    assert info.seed == 3 and info.settings.threshold_m == 25.0
    assert f"wrote {out}" in stdout
    lines = stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("HAPS"))
    assert lines[header].split() == ["HAPS", TOY_NAME, TOY_WIDE_NAME]
    rows = [line.split() for line in lines[header + 1 : header + 9]]
    assert [int(r[0]) for r in rows] == list(range(1, 9))
    for column, name in enumerate([TOY_NAME, TOY_WIDE_NAME], start=1):
        result = info.results[name]
        for n, row in enumerate(rows, start=1):
            sel = (result.counts == n) & result.feasible
            cell = row[column].rstrip("*")
            assert cell == ("-" if not sel.any() else f"{result.F[sel, 0].min():.3f}")
        elite = result.configuration(result.elite.index)
        verdict = "meets tau 25 m" if result.elite.meets_threshold else "FLAGGED"
        title = f"elite {name}: {elite.count} HAPS, avg PEB {elite.avg_peb_m:.3f} m, {verdict}"
        assert title in stdout
        assert f"az {elite.az_deg[0]:7.2f} deg, el {elite.el_deg[0]:6.2f} deg" in stdout
        assert f"alt {elite.alt_m[0]:8.1f} m" in stdout
    assert TOY_NAME in stderr and "3/3" in stderr  # the progress bars
    code, summary, _ = _run(capsys, "info", out)
    assert code == 0 and "completed, step 3 of 3" in summary
    assert lines[header] in summary and "seed 3, population 8" in summary
    code, text, _ = _run(capsys, "info", out, "--json")
    data = json.loads(text)
    assert data["kind"] == "result" and data["solvers"] == [TOY_NAME, TOY_WIDE_NAME]
    assert data["elites"][TOY_NAME]["count"] == info.results[TOY_NAME].elite.count
    assert len(data["pareto_best_peb_m"][TOY_NAME]) == 8


def test_a_non_generational_solver_runs_through_solve_and_info(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "scan.h5"
    code, stdout, stderr = _run(capsys, "solve", DEMO_H5, "--solver", TOY_SCAN_NAME, "-o", out)
    assert code == 0, stderr
    result = read_results(out).results[TOY_SCAN_NAME]
    assert result.generation == 8 and result.n_evaluations == 8 * 24
    assert f"elite {TOY_SCAN_NAME}: {result.elite.count} HAPS" in stdout
    assert "8/8" in stderr  # its progress bar, sized by the solver's own step count
    code, summary, _ = _run(capsys, "info", out)
    assert code == 0 and f"{TOY_SCAN_NAME}      8          192" in summary
    assert "population -" in summary


def test_a_wide_count_range_prints_only_the_counts_on_a_front(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "wide.h5"
    args = ["solve", DEMO_H5, "--solver", TOY_NAME, *TINY, "--n-max", "40", "-o", out]
    code, stdout, stderr = _run(capsys, *args)
    assert code == 0, stderr
    result = read_results(out).results[TOY_NAME]
    lines = stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("HAPS"))
    rows = [int(line.split()[0]) for line in lines[header + 1 :] if line[:4].strip().isdigit()]
    assert rows == sorted(set(result.counts[result.feasible].tolist()))


@pytest.mark.slow
def test_warm_start_sdp_and_receiver_shards_through_solve(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.h5"
    args = ("--solver", "asdnsga2", "--generations", "2", "--pop-size", "8", "--n-max", "3")
    code, _, stderr = _run(capsys, "solve", DEMO_H5, *args, "--warm-start", "sdp",
                                "--shard-receivers", "100", "-o", out)  # fmt: skip
    assert code == 0, stderr
    assert "warm start: sdp configurations (average PEB) 1:" in stderr
    sdp_peb = {int(n): float(v) for n, v in re.findall(r"(\d): ([\d.]+) m", stderr)}
    assert sorted(sdp_peb) == [1, 2, 3]
    best = read_results(out).results["asdnsga2"].best_by_count()
    for n, peb_m in sdp_peb.items():  # the warm start seeded the first population
        assert best[n] <= peb_m + 0.005


def test_greedy_precision_is_recorded_and_kept_on_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "g.h5"
    grid = ("--solver", "greedy", "--grid-az-deg", "30", "--grid-el-deg", "20", "--n-max", "2")
    code, _, stderr = _run(capsys, "solve", DEMO_H5, *grid, "--grid-precision", "float64",
                           "-o", out)  # fmt: skip
    assert code == 0, stderr
    result = read_results(out).results["greedy"]
    assert result.options["precision"] == "float64"
    assert "float64_reevaluated" not in result.history[-1]
    code, _, stderr = _run(capsys, "solve", DEMO_H5, "--resume", out, "--grid-precision", "mixed")
    assert code == 2 and "--grid-precision mixed differs" in stderr


def test_default_output_is_named_after_the_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, stderr = _run(capsys, "solve", DEMO_H5, "--solver", TOY_NAME, *TINY)
    assert code == 0, stderr
    assert read_results(tmp_path / "demo_result.h5").results[TOY_NAME].generation == 3
    before = (tmp_path / "demo_result.h5").read_bytes()
    code, _, stderr = _run(capsys, "solve", DEMO_H5, "--solver", TOY_NAME, *TINY)
    assert code == 2 and "--overwrite" in stderr
    assert (tmp_path / "demo_result.h5").read_bytes() == before
    code, _, stderr = _run(
        capsys, "solve", DEMO_H5, "--solver", TOY_NAME, *TINY, "--overwrite", "--seed", "9"
    )
    assert code == 0 and read_results(tmp_path / "demo_result.h5").seed == 9


def test_resume_extends_a_finished_run_exactly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short, full = tmp_path / "short.h5", tmp_path / "full.h5"
    args = ["--solver", TOY_NAME, "--pop-size", "8"]
    assert _run(capsys, "solve", DEMO_H5, *args, "--generations", "2", "-o", short)[0] == 0
    assert _run(capsys, "solve", DEMO_H5, *args, "--generations", "4", "-o", full)[0] == 0
    code, stdout, _ = _run(capsys, "solve", DEMO_H5, "--resume", short)
    assert code == 0 and "already complete" in stdout
    code, _, stderr = _run(capsys, "solve", DEMO_H5, "--resume", short, "--generations", "4")
    assert code == 0, stderr
    _same_run(read_results(short), read_results(full))


def _another_scenario(tmp_path: Path) -> Path:
    other = tmp_path / "other.h5"
    other.write_bytes(DEMO_H5.read_bytes())
    with h5py.File(other, "r+") as f:
        f["metadata"].attrs["name"] = "other"
    return other


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished toy run of the demo scenario (with its checkpoint)."""
    path = tmp_path_factory.mktemp("finished") / "run.h5"
    with registered(), pytest.raises(SystemExit) as exit_info:
        main(["solve", str(DEMO_H5), "--solver", TOY_NAME, *TINY, "-o", str(path)])
    assert exit_info.value.code == 0
    return path


def _bad_cases(tmp: Path, finished: Path) -> list[tuple[list[Any], str]]:
    no_state = tmp / "nostate.h5"
    info = read_results(finished)
    write_results(no_state, info.results, DEMO_H5, PlacementProblem(Scenario.load(DEMO_H5)))
    return [
        (["--solver", "nope"], f"unknown solver 'nope'; choose one of .*{TOY_NAME}"),
        (["--solver", TOY_NAME, "--generations", "0"], "generations must be >= 1, got 0"),
        (["--solver", TOY_NAME, "--pop-size", "7"], "pop_size must be an even number >= 4, got 7"),
        (["--solver", TOY_NAME, "--pop-size", "2"], "pop_size must be >= 4, got 2"),
        (["--solver", TOY_NAME, "--seed", "-1"], "seed must lie in 0..2"),
        (
            ["--solver", TOY_NAME, "--n-min", "5", "--n-max", "3"],
            r"1 <= n_min <= n_max, got n_min=5, n_max=3",
        ),
        (["--solver", TOY_NAME, "--n-min", "9"], r"1 <= n_min <= n_max, got n_min=9, n_max=8"),
        (["--solver", TOY_NAME, "--n-min", "0"], "got n_min=0"),
        (["--solver", TOY_NAME, "--threshold-m", "-1"], "threshold_m must be a positive"),
        (["--solver", TOY_NAME, "--errors", "foggy"], "unknown error preset 'foggy'"),
        (["--solver", TOY_NAME, "--checkpoint-every", "-1"], "checkpoint_every must be >= 0"),
        (
            ["--solver", TOY_SCAN_NAME, "--pop-size", "8"],
            r"unknown option\(s\) pop_size for solver\(s\) toy-scan",
        ),
        (["--solver", TOY_NAME, "--solver", TOY_NAME], "named twice"),
        (["--solver", TOY_NAME, "-o", tmp / "nodir" / "r.h5"], "does not exist; create it first"),
        (["--resume", tmp / "missing.h5"], "result file .*missing.h5 does not exist"),
        (["--resume", DEMO_H5], "'hapsmodel-scenario' file, not a result file"),
        (["--resume", no_state], "holds no checkpoint of solver 'toy-random'"),
        (
            ["--resume", finished, "--seed", "5"],
            r"--seed 5 differs from the run being resumed \(0\)",
        ),
        (["--resume", finished, "--solver", TOY_WIDE_NAME], "--solver toy-wide differs"),
        (["--resume", finished, "--n-max", "4"], "--n-max 4 differs"),
        (["--resume", finished, "--generations", "2"], "beyond the 2 generations asked for"),
        (["--solver", TOY_NAME, "--shard-receivers", "0"], "--shard-receivers must be >= 1"),
        (["--solver", TOY_SCAN_NAME, "--warm-start", "sdp"], "toy-scan take no warm start"),
        (["--resume", finished, "--warm-start", "sdp"], "seeds the first population of a new"),
        (["--grid-precision", "float16"], "'float16' is not one of 'mixed', 'float64'"),
    ]


def test_every_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path,
    finished: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    finished_bytes = finished.read_bytes()
    for args, message in _bad_cases(tmp_path, finished):
        code, stdout, stderr = _run(capsys, "solve", DEMO_H5, *args)
        assert code == 2, (args, stderr)
        assert stderr.count("\n") == 1 and stderr.startswith("error: "), (args, stderr)
        assert "Traceback" not in stderr and stdout == ""
        assert re.search(message, stderr), (args, stderr)
        assert list(work.iterdir()) == [], args
    assert finished.read_bytes() == finished_bytes


def test_resume_with_a_result_of_another_scenario(
    tmp_path: Path, finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = _another_scenario(tmp_path)
    before = finished.read_bytes()
    code, _, stderr = _run(capsys, "solve", other, "--resume", finished)
    assert code == 2 and stderr.count("\n") == 1
    sha = read_results(finished).scenario_sha256
    assert f"result file {finished} was made for scenario demo.h5 (sha256 {sha[:16]}" in stderr
    assert f"not {other} (sha256" in stderr
    assert finished.read_bytes() == before


def test_info_of_a_damaged_result_file(
    tmp_path: Path, finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.h5"
    broken.write_bytes(finished.read_bytes())
    with h5py.File(broken, "r+") as f:
        del f[f"{TOY_NAME}/history"]
    code, _, stderr = _run(capsys, "info", broken)
    assert code == 2 and "history is missing" in stderr and stderr.count("\n") == 1
    with pytest.raises(DataFileError):
        read_results(broken)


# --------------------------------------------------------------------------- kill and resume


def _wait_for_checkpoint(
    process: subprocess.Popen[str], path: Path, generation: int
) -> ResultFile:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        try:
            info = read_results(path)
        except DataFileError:
            info = None
        if info is not None and info.generation >= generation:
            return info
        time.sleep(0.02)
    raise AssertionError("no checkpoint appeared")


def _kill_then_resume(tmp_path: Path, solvers: list[str]) -> tuple[Path, ResultFile]:
    """Run 6 generations, checkpointing every 2; the evaluations of generation 5 never return
    (the sitecustomize holds them), so the kill lands after the checkpoint of generation 4
    whatever the machine's speed."""
    path = tmp_path / "tmp.h5"
    args = [sys.executable, "-m", "hapsmodel", "solve", str(DEMO_H5)]
    for name in solvers:
        args += ["--solver", name]
    args += ["--generations", "6", "--pop-size", "8", "--checkpoint-every", "2", "-o", str(path)]
    process = subprocess.Popen(
        args,
        env=subprocess_env(tmp_path, 0.0, block_after=len(solvers) * (1 + 4)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        seen = _wait_for_checkpoint(process, path, 4)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == -signal.SIGKILL
    after_kill = read_results(path)  # intact despite the kill
    assert after_kill.status == "running" and after_kill.generation == seen.generation == 4
    resumed = subprocess.run(
        [sys.executable, "-m", "hapsmodel", "solve", str(DEMO_H5), "--resume", str(path)],
        env=subprocess_env(tmp_path, 0.0),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"wrote {path}" in resumed.stdout
    return path, after_kill


def test_killed_run_resumes_bit_identically(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    solvers = [TOY_NAME, TOY_WIDE_NAME]
    path, after_kill = _kill_then_resume(tmp_path, solvers)
    straight = tmp_path / "straight.h5"
    args = [a for name in solvers for a in ("--solver", name)]
    code, _, stderr = _run(
        capsys, "solve", DEMO_H5, *args, "--generations", "6", "--pop-size", "8", "-o", straight
    )
    assert code == 0, stderr
    resumed = read_results(path)
    assert resumed.status == "completed" and resumed.generation == 6
    _same_run(resumed, read_results(straight))
    # the generations before the kill were not recomputed: their wall times are the recorded ones
    k = after_kill.generation
    for name in solvers:
        before = [e["runtime_s"] for e in after_kill.results[name].history]
        assert [e["runtime_s"] for e in resumed.results[name].history[:k]] == before


def test_ctrl_c_in_the_cli_saves_and_says_how_to_resume(tmp_path: Path) -> None:
    path = tmp_path / "tmp.h5"
    process = subprocess.Popen(
        [sys.executable, "-m", "hapsmodel", "solve", str(DEMO_H5), "--solver", TOY_NAME,
         "--generations", "50", "--pop-size", "8", "--checkpoint-every", "1", "-o", str(path)],
        env=subprocess_env(tmp_path, 0.1),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _wait_for_checkpoint(process, path, 1)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130
    info = read_results(path)
    assert info.status == "interrupted" and 1 <= info.generation < 50
    assert f"interrupted after step {info.generation};" in stderr
    assert f"--resume {path}" in stderr and "Traceback" not in stderr


def test_real_solvers_by_default_and_killed_run_resumes_bit_identically(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = ["asdnsga2", "nsga3", "mopso"]
    path, _ = _kill_then_resume(tmp_path, real)
    straight = tmp_path / "straight.h5"
    code, stdout, stderr = _run(
        capsys, "solve", DEMO_H5, "--generations", "6", "--pop-size", "8", "-o", straight
    )
    assert code == 0, stderr
    info = read_results(straight)
    assert info.solvers == real
    _same_run(read_results(path), info)
    assert all(f"elite {name}:" in stdout for name in real)
