"""The executor: in this process, in two local processes and on a two-worker Dask
LocalCluster the same bit-identical results come back in item order; a scattered value is
unpickled at most once per worker process; a task's InvalidInputError stays one; bad options,
an unreachable scheduler and a missing dask are one clear InvalidInputError; and
``hapsmodel build --workers 2`` writes the masks of the in-process build.

The executors are started once per module (a LocalCluster takes seconds) and warmed up until
every worker process has run a task, so the order test sees the workers race.
"""

from __future__ import annotations

import itertools
import os
import socket
import subprocess
import sys
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from contextlib import closing
from pathlib import Path
from typing import Any

import h5py
import numba
import numpy as np
import pytest
from numpy.typing import NDArray

from hapsmodel import executor
from hapsmodel.cli import main
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import Executor, make_executor
from hapsmodel.gnss import geodesy
from hapsmodel.scenario import build
from hapsmodel.scenario.scenario import Scenario

BACKENDS = {
    "inprocess": {},
    "processes": {"workers": 2, "backend": "processes"},
    "dask": {"workers": 2},
}
N_ITEMS = 20
SLEEP_S = {0: 1.0, 1: 0.5}
"""The first items finish last: item 0 holds one worker while the other runs the rest."""
BIG = np.random.default_rng(7).random(1_250_000)  # 10 MB
SYNTH = (
    "--synthetic calgary_like --center 51.047,-114.066 --city-extent-m 300 "
    "--grid-spacing-m 20 --nominal-gps"
).split()

UNPICKLED: Counter[str] = Counter()
"""How often this process unpickled each Counted value (by tag: each test scatters a new one)."""


class Counted:
    """A scattered value that counts its unpickling in the process that unpickles it."""

    def __init__(self, array: NDArray[np.float64]) -> None:
        self.tag = uuid.uuid4().hex
        self.array = array

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        UNPICKLED[self.tag] += 1


@numba.njit(cache=False)
def _running_sum(x: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    out = np.empty_like(x)
    total = 0.0
    for i in range(x.size):
        total += np.sin(scale * x[i])
        out[i] = total
    return out


def _task(item: int, counted: Counted) -> tuple[Any, ...]:
    """A numba and numpy result of the item's slice of the array, and where and when it ran."""
    time.sleep(SLEEP_S.get(item, 0.0))
    part = counted.array[item::N_ITEMS]
    result = (_running_sum(part, item + 1.0), part.sum(), part @ part)
    return result, os.getpid(), UNPICKLED[counted.tag], time.monotonic()


def _warm(item: int) -> int:
    _running_sum(np.ones(3), 1.0)
    time.sleep(0.2)
    return os.getpid()


def _length(item: int, value: list[int]) -> int:
    return item + len(value)


def _square(item: int) -> int:
    return item * item


def _refuse_three(item: int) -> int:
    if item == 3:
        raise InvalidInputError("item 3 is refused; pick another")
    return item


def _warmed_up(ex: Executor) -> Executor:
    """``ex``, once every one of its worker processes has compiled the kernel."""
    seen: set[int] = set()
    for _ in range(20):
        seen |= set(ex.map(_warm, range(4 * ex.workers)))
        if len(seen) >= ex.workers:
            return ex
    raise AssertionError(f"only {len(seen)} of {ex.workers} workers ever ran a task")


@pytest.fixture(scope="module", params=list(BACKENDS))
def ex(request: pytest.FixtureRequest) -> Iterator[Executor]:
    with make_executor(**BACKENDS[request.param]) as started:
        yield _warmed_up(started)


def _equal(a: Any, b: Any) -> bool:
    """Bit-for-bit equality of nested tuples of arrays and floats."""
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and np.array_equal(a, b)


def test_results_are_bit_identical_and_in_item_order(ex: Executor) -> None:
    counted = Counted(BIG)
    expected = [_task(i, counted)[0] for i in range(N_ITEMS)]
    runs = list(ex.map(_task, range(N_ITEMS), ex.scatter(counted)))
    assert all(_equal(run[0], want) for run, want in zip(runs, expected, strict=True))
    finished = [run[3] for run in runs]
    if ex.workers > 1:  # item 1 (and more) finished before item 0, yet came back after it
        assert finished[1] < finished[0], finished[:4]


def test_a_scattered_value_is_unpickled_once_per_worker_process(ex: Executor) -> None:
    runs = list(ex.map(_task, range(N_ITEMS), ex.scatter(Counted(BIG))))
    unpickled = {pid: count for _, pid, count, _ in runs}
    if ex.workers == 1:
        assert unpickled == {os.getpid(): 0}
    else:
        assert os.getpid() not in unpickled and len(unpickled) <= ex.workers
        assert set(unpickled.values()) == {1}  # 20 tasks, one unpickling per process


def test_a_list_is_scattered_as_one_value(ex: Executor) -> None:
    assert list(ex.map(_length, range(3), ex.scatter([7, 8, 9, 10]))) == [4, 5, 6]


def test_a_map_streams_an_endless_list_of_items(ex: Executor) -> None:
    with closing(ex.map(_square, itertools.count())) as squares:
        assert list(itertools.islice(squares, 2 * ex.workers + 3)) == [
            i * i for i in range(2 * ex.workers + 3)
        ]


def test_an_invalid_input_error_in_a_task_reaches_the_caller(ex: Executor) -> None:
    with pytest.raises(InvalidInputError, match="item 3 is refused; pick another"):
        list(ex.map(_refuse_three, range(8)))
    assert list(ex.map(_refuse_three, range(3))) == [0, 1, 2]  # the executor still works


def test_a_value_scattered_by_another_executor_is_refused(ex: Executor) -> None:
    other = make_executor().scatter(1)
    with pytest.raises(InvalidInputError, match="this executor did not scatter"):
        ex.map(_length, range(2), other)


def test_interrupted_tracing_on_the_executor_resumes_from_its_checkpoint(
    ex: Executor, demo: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rx_enu = geodesy.ecef_to_enu(demo.receivers_ecef_m[:60], demo.city.origin_lla)
    monkeypatch.setattr(build, "_MASK_CHUNK", 10)
    checkpoint = tmp_path / "masks.npz"
    advances: list[int] = []

    def interrupt(_stage: str, advance: int, _total: int) -> None:
        advances.append(advance)
        if len(advances) == 3:  # the start, then two chunks of 10 receivers
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build.trace_masks(demo.city, rx_enu, interrupt, checkpoint, ex)
    assert advances == [0, 10, 10] and checkpoint.exists()
    resumed_advances: list[int] = []
    resumed = build.trace_masks(
        demo.city, rx_enu, lambda _s, a, _t: resumed_advances.append(a), checkpoint, ex
    )
    assert resumed_advances == [20, 10, 10, 10, 10] and not checkpoint.exists()
    np.testing.assert_array_equal(resumed, build.trace_masks(demo.city, rx_enu))


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.mark.parametrize("port", [1, _free_port()], ids=["port-1", "free-port"])
def test_an_unreachable_scheduler_is_one_clear_error_within_10_s(port: int) -> None:
    address = f"tcp://127.0.0.1:{port}"
    start = time.monotonic()
    with pytest.raises(InvalidInputError) as err:
        make_executor(scheduler=address)
    assert time.monotonic() - start < 10.0
    message = str(err.value)
    assert f"cannot reach the Dask scheduler at {address} within" in message
    assert "check that the scheduler is running" in message and "\n" not in message


@pytest.mark.parametrize(
    ("options", "pattern"),
    [
        ({"workers": 0}, r"workers \(--workers\) must be a whole number >= 1, got 0; give"),
        ({"workers": -1}, "must be a whole number >= 1, got -1"),
        ({"workers": 2.5}, "must be a whole number >= 1, got 2.5"),
        ({"workers": "2"}, "must be a whole number >= 1, got '2'"),
        ({"workers": True}, "must be a whole number >= 1, got True"),
        ({"workers": 0, "backend": "processes"}, "must be a whole number >= 1, got 0"),
        ({"scheduler": "127.0.0.1:8786"}, r"'127\.0\.0\.1:8786' is not tcp://HOST:PORT"),
        ({"scheduler": "tcp://"}, "is not tcp://HOST:PORT"),
        ({"scheduler": "tcp://host"}, "is not tcp://HOST:PORT"),
        ({"scheduler": "tcp://host:port"}, "is not tcp://HOST:PORT"),
        ({"scheduler": "tcp://host:99999"}, "is not tcp://HOST:PORT"),
        ({"scheduler": "tcp://host:0"}, "is not tcp://HOST:PORT"),
        ({"scheduler": "http://host:8786"}, "is not tcp://HOST:PORT"),
        ({"scheduler": "tcp://host:8786/path"}, "is not tcp://HOST:PORT"),
        ({"scheduler": 8786}, "8786 is not tcp://HOST:PORT"),
        ({"workers": 2, "scheduler": "tcp://127.0.0.1:8786"}, "give either workers .* not both"),
        ({"backend": "threads"}, "unknown executor backend 'threads'; choose one of inprocess"),
        ({"scheduler": "tcp://h:1", "backend": "processes"}, "scheduler address needs the dask"),
        ({"workers": 2, "backend": "inprocess"}, "runs one task at a time, not 2"),
    ],
)
def test_bad_executor_options_are_one_clear_error(options: dict, pattern: str) -> None:
    with pytest.raises(InvalidInputError, match=pattern):
        make_executor(**options)


@pytest.mark.parametrize("options", [{"workers": 2}, {"scheduler": "tcp://127.0.0.1:8786"}])
def test_without_dask_the_error_says_how_to_install_it(
    options: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    install = r'pip install "hapsmodel\[dask\]" \(or pip install "dask\[distributed\]"\)'
    pattern = "the Dask backend needs dask.distributed, which is not installed; install it with "
    with pytest.raises(InvalidInputError, match=pattern + install):
        make_executor(**options)


def test_importing_hapsmodel_does_not_import_dask() -> None:
    code = (
        "import sys, hapsmodel, hapsmodel.executor, hapsmodel.cli; "
        "print(sorted(m for m in ('dask', 'distributed') if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert done.stdout.strip() == "[]"


def test_the_default_executor_runs_in_this_process_lazily() -> None:
    calls: list[int] = []
    with make_executor() as ex:
        results = ex.map(lambda item: calls.append(item) or item, range(5))
        assert calls == [] and next(results) == 0 and calls == [0]
        assert isinstance(ex, executor.InProcess) and ex.workers == 1


def _datasets(path: Path) -> dict[str, NDArray]:
    """Every dataset of an HDF5 file, by path."""
    out: dict[str, NDArray] = {}

    def keep(name: str, node: h5py.Dataset | h5py.Group) -> None:
        if isinstance(node, h5py.Dataset):
            out[name] = node[()]

    with h5py.File(path) as f:
        f.visititems(keep)
    return out


def test_build_on_two_dask_workers_writes_the_in_process_masks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(SystemExit) as done:
        main(["build", *SYNTH, "-o", str(tmp_path / "one.h5")])
    assert done.value.code == 0
    monkeypatch.setattr(build, "_MASK_CHUNK", 7)  # several chunks per worker
    with pytest.raises(SystemExit) as done:
        main(["build", *SYNTH, "--workers", "2", "-o", str(tmp_path / "two.h5")])
    assert done.value.code == 0, capsys.readouterr().err
    one, two = _datasets(tmp_path / "one.h5"), _datasets(tmp_path / "two.h5")
    assert one.keys() == two.keys() and "receivers/skyline_el_deg" in one
    assert len(one["receivers/skyline_el_deg"]) > 4 * 7
    for name in one:
        assert np.array_equal(one[name], two[name]), name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.h5", "two.h5"]
