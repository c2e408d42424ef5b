"""Kill -9 a checkpointed ``hapsmodel build`` at random moments, then rerun the same command:
the scenario file is the one an uninterrupted build writes, and nothing else is left behind.

The builds run in processes forked from a ``multiprocessing`` forkserver that has imported
hapsmodel once, so each run starts in milliseconds instead of seconds of imports; every run is
a real process, killed with SIGKILL. Masks are checkpointed every ``CHUNK`` receivers (instead
of 500) so that a two-second trace leaves several checkpoints to be killed between. A kill
waits for something observable - the process running, the checkpoint file appearing, the
scenario's temporary file appearing (the atomic write under way) - plus a random delay.
"""

from __future__ import annotations

import multiprocessing
import os
import random
import re
import time
from collections.abc import Callable
from multiprocessing.context import ForkServerContext
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from test_build import assert_close

from hapsmodel.cli import main
from hapsmodel.scenario import build

CHUNK = 50
ARGS = (
    "build --synthetic calgary_like --center 51.047,-114.066 --city-extent-m 300 "
    "--grid-spacing-m 5 --nominal-gps --overwrite -o"
).split()
OUTPUT = "x.h5"
CHECKPOINT = OUTPUT + ".masks-partial.npz"
SCENARIO_TEMP = re.compile(r"\.x\.h5\.\d+-[0-9a-f]+\.tmp")  # files.hdf5.atomic_write's
SYNC_POINTS = ("running", "checkpoint", "saving")


def _child(argv: list[str], log: str) -> None:
    """The build, in a forked process: output to ``log``, masks checkpointed every CHUNK."""
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    build._MASK_CHUNK = CHUNK
    # numba guards its thread start-up with a multiprocessing lock under a fork start method;
    # this process forks nothing, and a killed one would leak the lock's semaphore
    multiprocessing.set_start_method("spawn", force=True)
    main(argv)


@pytest.fixture(scope="module")
def forkserver() -> ForkServerContext:
    context = multiprocessing.get_context("forkserver")
    # the command's modules are imported on first use: preload them, so a child starts
    # building at once and the kill moments fall in the build, not in its imports
    context.set_forkserver_preload(["hapsmodel.cli", "hapsmodel.cli.build"])
    return context


def _start(context: ForkServerContext, folder: Path) -> BaseProcess:
    process = context.Process(
        target=_child, args=([*ARGS, str(folder / OUTPUT)], str(folder.parent / "log.txt"))
    )
    process.start()
    return process


def _finish(process: BaseProcess, folder: Path) -> None:
    process.join(timeout=300)
    log = (folder.parent / "log.txt").read_text()
    assert process.exitcode == 0, log


def _contents(path: Path) -> dict[str, Any]:
    """Every dataset and attribute of an HDF5 file, by path (``/a/b`` and ``/a/b@name``)."""
    items: dict[str, Any] = {}

    def visit(name: str, node: Any) -> None:
        if isinstance(node, h5py.Dataset):
            items["/" + name] = node[()]
        for key, value in node.attrs.items():
            items[f"/{name}@{key}"] = value

    with h5py.File(path, "r") as h5:
        visit("", h5)
        h5.visititems(visit)
    return items


def assert_same_file(a: Path, b: Path) -> None:
    """Same datasets and attributes: within the tolerances of test_build, and exactly."""
    got, want = _contents(a), _contents(b)
    assert sorted(got) == sorted(want)
    for name in want:
        assert_close(name, got[name], want[name])
        assert_close(name, got[name], want[name], exact=True)


def _wait_for(process: BaseProcess, ready: Callable[[], bool]) -> None:
    """Poll (every millisecond) until ``ready()`` or the process ends."""
    deadline = time.monotonic() + 120
    while not ready() and process.is_alive():
        assert time.monotonic() < deadline, "the build neither got there nor ended"
        time.sleep(0.001)


def _scenario_temp(folder: Path) -> bool:
    """Whether the scenario's atomic write has a temporary file in ``folder``."""
    return any(SCENARIO_TEMP.fullmatch(path.name) for path in folder.iterdir())


def _kill(process: BaseProcess, folder: Path, sync: str, rng: random.Random) -> str:
    """SIGKILL the build at a random moment after ``sync``; what the kill found."""
    if sync == "checkpoint":
        _wait_for(process, (folder / CHECKPOINT).exists)
        delay = rng.uniform(0.0, 1.0)
    elif sync == "saving":
        _wait_for(process, lambda: _scenario_temp(folder))
        delay = rng.uniform(0.0, 0.005)
    else:
        delay = rng.uniform(0.0, 1.5)
    time.sleep(delay)
    process.kill()
    process.join(timeout=60)
    if process.exitcode == 0:
        return "finished"
    assert process.exitcode == -9
    if _scenario_temp(folder):
        return "saving"
    return "checkpointed" if (folder / CHECKPOINT).exists() else "killed"


def _check_checkpoint(folder: Path) -> None:
    """A checkpoint a kill left behind is complete: whole chunks of finished masks."""
    if (folder / CHECKPOINT).exists():
        with np.load(folder / CHECKPOINT, allow_pickle=False) as data:
            done = int(data["done"])
            assert done % CHUNK == 0 and data["masks"].shape == (done, 360)


@pytest.mark.parametrize("moments", [4, pytest.param(20, marks=pytest.mark.slow)])
def test_a_killed_build_rerun_gives_the_uninterrupted_file(
    moments: int, forkserver: ForkServerContext, tmp_path: Path
) -> None:
    reference, folder = tmp_path / "reference", tmp_path / "killed"
    reference.mkdir()
    folder.mkdir()
    _finish(_start(forkserver, reference), reference)
    seed = random.randrange(2**32)
    rng = random.Random(seed)
    found = []
    for moment in range(moments):
        sync = SYNC_POINTS[moment % len(SYNC_POINTS)]
        found.append(_kill(_start(forkserver, folder), folder, sync, rng))
        _check_checkpoint(folder)
        _finish(_start(forkserver, folder), folder)
        assert [p.name for p in folder.iterdir()] == [OUTPUT], (seed, moment, sync)
        assert_same_file(folder / OUTPUT, reference / OUTPUT)
    assert found.count("checkpointed") >= 1, (seed, found)  # some reruns resumed
