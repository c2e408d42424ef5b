"""``hapsmodel solve`` under faults: SIGKILL at random moments, two writers, dead writers'
temporary files.

The fault test starts a checkpointed run (the toy solvers of ``_toy_solver.py``, slowed down
per evaluation through a ``sitecustomize`` module), waits until the run is under way - its
first checkpoint is on disk - and kills it with SIGKILL after a further random delay drawn
from a seeded generator. The same command is then run again: with ``--resume`` when a
result file exists, else afresh. The end result must equal an uninterrupted run (Pareto
sets, positions, evaluations and histories; wall times aside) and no temporary or lock
file may remain.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _toy_solver import TOY_NAME, TOY_WIDE_NAME, subprocess_env

from hapsmodel.exceptions import DataFileError
from hapsmodel.files.hdf5 import atomic_write, remove_stale_temp_files
from hapsmodel.files.lock import exclusive_lock, lock_path
from hapsmodel.results.result import ResultFile, read_results

TESTS = Path(__file__).resolve().parent
DEMO_H5 = TESTS.parent / "scenarios" / "demo.h5"
RUN = ["--solver", TOY_NAME, "--solver", TOY_WIDE_NAME, "--generations", "8", "--pop-size", "8"]


def _solve(args: list[str], env: dict[str, str] | None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hapsmodel", "solve", str(DEMO_H5), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def _same_run(a: ResultFile, b: ResultFile) -> None:
    assert a.solvers == b.solvers and a.generation == b.generation and a.status == b.status
    for name in a.solvers:
        ra, rb = a.results[name], b.results[name]
        for key in ("X", "counts", "F", "CV"):
            assert np.array_equal(getattr(ra, key), getattr(rb, key), equal_nan=True), key
        for key in ra.positions:
            assert np.array_equal(ra.positions[key], rb.positions[key], equal_nan=True), key
        assert (ra.elite, ra.n_evaluations) == (rb.elite, rb.n_evaluations)
        assert _without_runtime(ra.history) == _without_runtime(rb.history)


def _without_runtime(history: list[dict]) -> str:
    """A history as text without wall times (NaN compares equal as text)."""
    return json.dumps([{k: v for k, v in e.items() if k != "runtime_s"} for e in history])


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def _kill_at(out: Path, env: dict[str, str] | None, delay_s: float, run: list[str] = RUN) -> int:
    """Start the run (``run``: its solve options), wait for its first checkpoint, wait
    ``delay_s`` more, SIGKILL it."""
    args = [sys.executable, "-m", "hapsmodel", "solve", str(DEMO_H5), *run]
    args += ["--checkpoint-every", "1", "-o", str(out)]
    process = subprocess.Popen(
        args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while not out.exists():
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no checkpoint appeared"
            time.sleep(0.01)
        time.sleep(delay_s)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    return process.returncode


@pytest.mark.parametrize(
    "moments",
    [pytest.param(2, id="2-kills"), pytest.param(20, id="20-kills", marks=pytest.mark.slow)],
)
def test_sigkill_at_random_moments_then_resume_ends_identical(
    tmp_path: Path, moments: int
) -> None:
    env = subprocess_env(tmp_path, 0.01)
    straight = tmp_path / "straight.h5"
    assert _solve([*RUN, "-o", str(straight)], subprocess_env(tmp_path, 0.0)).returncode == 0
    expected = read_results(straight)
    delays = np.random.default_rng(20261216).uniform(0.0, 0.4, moments)
    for k, delay_s in enumerate(delays):
        folder = tmp_path / f"kill{k}"
        folder.mkdir()
        out = folder / "run.h5"
        code = _kill_at(out, env, float(delay_s))
        try:
            read_results(out)  # whatever the moment, the file on disk is a complete one
        except DataFileError as err:  # pragma: no cover - would be the defect under test
            pytest.fail(f"kill {k} after {delay_s:.3f} s left a damaged file: {err}")
        if code == 0:  # the run finished before the kill
            again = _solve([*RUN, "-o", str(out), "--overwrite"], env)
        else:
            again = _solve(["--resume", str(out)], env)
        assert again.returncode == 0, again.stderr
        _same_run(read_results(out), expected)
        assert _leftovers(folder) == [], (k, delay_s)


def test_a_second_writer_is_refused_and_named(tmp_path: Path) -> None:
    out = tmp_path / "run.h5"
    args = [sys.executable, "-m", "hapsmodel", "solve", str(DEMO_H5), *RUN, "-o", str(out)]
    first = subprocess.Popen(
        [*args, "--generations", "100000"], env=subprocess_env(tmp_path, 0.05),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (out.exists() and lock_path(out).exists()):
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        second = _solve([*RUN, "-o", str(out), "--overwrite"], subprocess_env(tmp_path, 0.0))
        assert second.returncode == 2
        assert f"is being written by another hapsmodel process (pid {first.pid})" in second.stderr
        resume = _solve(["--resume", str(out)], subprocess_env(tmp_path, 0.0))
        assert resume.returncode == 2 and f"pid {first.pid}" in resume.stderr
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=30)
    assert read_results(out).status == "running"  # the first writer's last checkpoint, intact
    again = _solve([*RUN, "-o", str(out), "--overwrite"], subprocess_env(tmp_path, 0.0))
    assert again.returncode == 0, again.stderr  # a killed holder's lock is gone
    assert _leftovers(tmp_path) == []


def test_lock_is_exclusive_and_released(tmp_path: Path) -> None:
    target = tmp_path / "x.h5"
    with exclusive_lock(target):
        assert lock_path(target).read_text().strip() == str(os.getpid())
        probe = subprocess.run(
            [sys.executable, "-c", (
                "import sys; from hapsmodel.files.lock import exclusive_lock\n"
                "from hapsmodel.exceptions import InvalidInputError\n"
                "try:\n    with exclusive_lock(sys.argv[1]): print('got it')\n"
                "except InvalidInputError as e: print(e)\n"
            ), str(target)],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        assert f"pid {os.getpid()}" in probe.stdout
    assert not lock_path(target).exists()


def test_dead_writers_temp_files_are_removed_live_ones_kept(tmp_path: Path) -> None:
    target = tmp_path / "x.h5"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = tmp_path / f".x.h5.{int(dead.stdout)}-0123456789ab.tmp"
    live = tmp_path / f".x.h5.{os.getppid()}-0123456789ab.tmp"
    other = tmp_path / f".y.h5.{int(dead.stdout)}-0123456789ab.tmp"
    for path in (stale, live, other):
        path.write_bytes(b"partial")
    assert remove_stale_temp_files(target) == [stale]
    atomic_write(target, lambda h5: h5.attrs.create("kind", "hapsmodel-test"))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, other.name, "x.h5"])
