"""One interface for independent work: in this process, in local processes, or on Dask.

An :class:`Executor` runs ``fn(item, *shared_values)`` for every item of a list and yields the
results in item order, whatever order they finish in, with a bounded number of tasks in flight
(``IN_FLIGHT_PER_WORKER`` per worker) so that long item lists stream. Large read-only inputs
go to the workers once through :meth:`Executor.scatter`, never once per task. The executor
only distributes: it never combines results, so they are bit-identical whatever the backend
and the worker count.

Backends (:func:`make_executor`):

* :class:`InProcess` - the default: ``fn`` runs in the calling process, lazily, in order.
* :class:`LocalProcesses` - a ``concurrent.futures`` pool of spawned processes (never forked:
  numba and Embree start threads). A scattered value is pickled once to a temporary file
  that each worker loads on first use and keeps while its :class:`Shared` handle lives.
* :class:`DaskExecutor` - a local Dask cluster (``LocalCluster``, one thread per worker
  process) or the cluster of a running scheduler (``tcp://HOST:PORT``). Dask is optional
  (``pip install "hapsmodel[dask]"``) and imported only when a Dask backend is asked for.
  Values and results travel as pickles, not by Dask's own serialization, which can leave
  arrays unaligned - and numpy sums an unaligned array in another order (other last bits).

With the two process backends ``fn`` and the items must pickle (``fn`` a module-level
function); an exception raised in a task reaches the caller as the same type.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import pickle
import shutil
import signal
import tempfile
import threading
import uuid
import weakref
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from functools import partial
from numbers import Integral
from pathlib import Path
from types import TracebackType
from typing import Any
from urllib.parse import urlsplit

from hapsmodel.exceptions import InvalidInputError

__all__ = [
    "BACKENDS",
    "DaskExecutor",
    "Executor",
    "InProcess",
    "LocalProcesses",
    "Shared",
    "make_executor",
]

BACKENDS = ("inprocess", "processes", "dask")
IN_FLIGHT_PER_WORKER = 2
"""Tasks submitted ahead per worker: enough to keep every worker busy, few enough to stream."""
CONNECT_TIMEOUT_S = 5
"""How long connecting to a Dask scheduler may take before it is reported unreachable."""
DASK_INSTALL = 'pip install "hapsmodel[dask]" (or pip install "dask[distributed]")'
_SCHEMES = ("tcp", "tls")
_PINNED = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class Shared:
    """A read-only value scattered to an executor's workers; pass it to :meth:`Executor.map`.

    Attributes
    ----------
    token : str
        Identifies the value on the workers.
    """

    __slots__ = ("__weakref__", "_owner", "_payload", "token")

    def __init__(self, owner: str, token: str, payload: Any) -> None:
        self._owner = owner
        self.token = token
        self._payload = payload  # the value, its file, or its Dask future


class Executor(ABC):
    """Runs independent tasks; a context manager that closes itself.

    Attributes
    ----------
    workers : int
        How many tasks run at once.
    """

    workers: int

    def __init__(self) -> None:
        self._id = uuid.uuid4().hex

    @abstractmethod
    def scatter(self, value: Any) -> Shared:
        """Send a large read-only ``value`` to the workers once; a handle for :meth:`map`."""

    @abstractmethod
    def map(self, fn: Callable[..., Any], items: Iterable[Any], *shared: Shared) -> Iterator[Any]:
        """``fn(item, *values of shared)`` for each item, yielded in item order.

        Tasks are submitted as the results are consumed, at most ``IN_FLIGHT_PER_WORKER *
        workers`` ahead; closing the iterator early cancels those not yet run.
        """

    @abstractmethod
    def close(self) -> None:
        """Release the workers and the scattered values."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(
        self, _type: type | None, _value: BaseException | None, _tb: TracebackType | None
    ) -> None:
        self.close()

    def _payloads(self, shared: tuple[Shared, ...]) -> list[Any]:
        """What each handle stands for here, refusing handles of another executor."""
        for handle in shared:
            if not isinstance(handle, Shared) or handle._owner != self._id:
                raise InvalidInputError(
                    f"map got {handle!r} as a shared value, which this executor did not "
                    "scatter; pass the handles its own scatter() returned"
                )
        return [handle._payload for handle in shared]


def _ordered(
    submit: Callable[[Any], Any],
    items: Iterable[Any],
    window: int,
    unwrap: Callable[[Any], Any] = lambda result: result,
) -> Iterator[Any]:
    """``unwrap(submit(item).result())`` in item order, ``window`` futures in flight."""
    pending: deque[Any] = deque()
    try:
        for item in items:
            pending.append(submit(item))
            if len(pending) >= window:
                yield unwrap(pending.popleft().result())
        while pending:
            yield unwrap(pending.popleft().result())
    finally:
        for future in pending:  # after an error or an early close
            future.cancel()


class InProcess(Executor):
    """Runs each task in the calling process, lazily and in order; scatter keeps the value."""

    workers = 1

    def scatter(self, value: Any) -> Shared:
        return Shared(self._id, uuid.uuid4().hex, value)

    def map(self, fn: Callable[..., Any], items: Iterable[Any], *shared: Shared) -> Iterator[Any]:
        values = self._payloads(shared)
        return (fn(item, *values) for item in items)

    def close(self) -> None:
        """Nothing to release."""


_WORKER_VALUES: dict[str, Any] = {}
"""A worker process's scattered values, by token, unpickled on first use."""
_WORKER_LOCK = threading.Lock()  # a Dask worker may run several tasks at once


def _ignore_sigint() -> None:
    """In a worker process: leave Ctrl-C to the parent, which cancels and closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored here while worker processes start, so they ignore it too: a Ctrl-C at a
    terminal reaches the whole process group, and only this process should handle it."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may change signal handlers
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _pickled(value: Any) -> bytes:
    return pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)


def _unpickled(payload: bytes | str) -> Any:
    """A value from its pickle: bytes (Dask), or the file they are in (local processes)."""
    if isinstance(payload, str):
        with open(payload, "rb") as fh:
            return pickle.load(fh)
    return pickle.loads(payload)


def _run_in_worker(
    fn: Callable[..., Any],
    item: Any,
    refs: tuple[tuple[str, bytes | str], ...],
    live: frozenset[str],
) -> Any:
    """A task in a worker process: forget values no longer scattered, load new ones once."""
    with _WORKER_LOCK:
        for token in [t for t in _WORKER_VALUES if t not in live]:
            del _WORKER_VALUES[token]
        for token, payload in refs:
            if token not in _WORKER_VALUES:
                _WORKER_VALUES[token] = _unpickled(payload)
        values = [_WORKER_VALUES[token] for token, _ in refs]
    return fn(item, *values)


def _run_pickled(fn: Callable[..., Any], item: Any, refs: tuple, live: frozenset[str]) -> bytes:
    """:func:`_run_in_worker`, its result pickled (Dask does not keep arrays aligned)."""
    return _pickled(_run_in_worker(fn, item, refs, live))


class _WorkerProcesses(Executor):
    """What the two process backends share: values scattered as pickles (never Dask's own
    serialization, which can leave arrays unaligned, and unaligned numpy reductions round
    differently), unpickled once per worker process and kept there while their handles live.
    """

    def __init__(self) -> None:
        super().__init__()
        self._live: weakref.WeakValueDictionary[str, Shared] = weakref.WeakValueDictionary()

    def _handle(self, token: str, payload: Any) -> Shared:
        handle = Shared(self._id, token, payload)
        self._live[token] = handle
        return handle

    def _submitter(
        self, submit: Callable[..., Any], fn: Callable[..., Any], shared: tuple[Shared, ...]
    ) -> Callable[[Any], Any]:
        """``item -> submit(task, fn, item, refs, live)``: one task of a map."""
        self._payloads(shared)  # refuses handles of another executor

        def one(item: Any) -> Any:
            # referenced here, the handles (and their values on the workers) live while the
            # map runs
            refs = tuple((handle.token, handle._payload) for handle in shared)
            return submit(fn, item, refs, frozenset(self._live.keys()))

        return one


class LocalProcesses(_WorkerProcesses):
    """A pool of ``workers`` spawned processes on this machine.

    Parameters
    ----------
    workers : int
        Number of worker processes (>= 1).
    """

    def __init__(self, workers: int) -> None:
        super().__init__()
        self.workers = _check_workers(workers)
        context = multiprocessing.get_context("spawn")
        self._pool = ProcessPoolExecutor(
            self.workers, mp_context=context, initializer=_ignore_sigint
        )
        self._folder = Path(tempfile.mkdtemp(prefix="hapsmodel-shared-"))

    def scatter(self, value: Any) -> Shared:
        """Pickle ``value`` once into a temporary file, which each worker reads once."""
        token = uuid.uuid4().hex
        path = self._folder / token
        path.write_bytes(_pickled(value))
        handle = self._handle(token, str(path))
        weakref.finalize(handle, path.unlink, missing_ok=True)
        return handle

    def map(self, fn: Callable[..., Any], items: Iterable[Any], *shared: Shared) -> Iterator[Any]:
        submit = partial(self._pool.submit, _run_in_worker)
        window = IN_FLIGHT_PER_WORKER * self.workers
        return _ordered(self._submitter(submit, fn, shared), items, window)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        shutil.rmtree(self._folder, ignore_errors=True)


def _distributed() -> Any:
    """The ``distributed`` package, imported on first use.

    Raises
    ------
    InvalidInputError
        If it is not installed, saying how to install it.
    """
    try:
        import distributed
    except ImportError:
        raise InvalidInputError(
            f"the Dask backend needs dask.distributed, which is not installed; install it "
            f"with {DASK_INSTALL}, or leave out --workers/--scheduler to run in this process"
        ) from None
    return distributed


class DaskExecutor(_WorkerProcesses):
    """Tasks on a Dask cluster through a ``distributed.Client``.

    Build it with :meth:`local` or :meth:`connect`; it closes the client (and the cluster it
    started, if any) on :meth:`close`.
    """

    def __init__(self, client: Any, cluster: Any = None) -> None:
        super().__init__()
        self._client = client
        self._cluster = cluster

    @classmethod
    def local(cls, workers: int) -> DaskExecutor:
        """A ``LocalCluster`` of ``workers`` single-threaded processes on 127.0.0.1."""
        count = _check_workers(workers)
        distributed = _distributed()
        import dask.config

        # Dask's nannies would pin BLAS and OpenMP to one thread in the workers (and in this
        # process's environment); a BLAS sum splits by thread count, so the workers keep this
        # process's settings and their results stay bit-identical to those computed here
        unpinned = {f"distributed.nanny.pre-spawn-environ.{name}": None for name in _PINNED}
        with dask.config.set(unpinned), _sigint_ignored():
            cluster = distributed.LocalCluster(
                n_workers=count,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                # the scheduler's HTTP server (health checks) on a free local port, not 8787
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                silence_logs=logging.CRITICAL,  # a failed task's error reaches the caller
            )
        return cls(distributed.Client(cluster, set_as_default=False), cluster)

    @classmethod
    def connect(cls, address: str) -> DaskExecutor:
        """The cluster of the scheduler at ``tcp://HOST:PORT``.

        Raises
        ------
        InvalidInputError
            If the address is malformed or no scheduler answers there within
            ``CONNECT_TIMEOUT_S`` seconds.
        """
        address = _check_address(address)
        distributed = _distributed()
        try:
            client = distributed.Client(
                address, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False
            )
        except OSError as err:
            reason = " ".join(str(err).split())
            raise InvalidInputError(
                f"cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT_S} s "
                f"({reason}); check that the scheduler is running (dask scheduler), that the "
                "host and port are those it printed, and that no firewall blocks the port"
            ) from None
        return cls(client)

    @property
    def workers(self) -> int:  # type: ignore[override]
        """Threads of the cluster's workers now (at least 1)."""
        return max(1, sum(self._client.nthreads().values()))

    def scatter(self, value: Any) -> Shared:
        """Send the pickle of ``value`` to every worker (``client.scatter(broadcast=True)``)."""
        (future,) = self._client.scatter([_pickled(value)], broadcast=True, hash=False)
        return self._handle(future.key, future)

    def map(self, fn: Callable[..., Any], items: Iterable[Any], *shared: Shared) -> Iterator[Any]:
        submit = partial(self._client.submit, _run_pickled, pure=False)
        window = IN_FLIGHT_PER_WORKER * self.workers
        return _ordered(self._submitter(submit, fn, shared), items, window, pickle.loads)

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _check_workers(workers: object) -> int:
    if isinstance(workers, bool) or not isinstance(workers, Integral) or workers < 1:
        raise InvalidInputError(
            f"workers (--workers) must be a whole number >= 1, got {workers!r}; give the "
            "number of worker processes, e.g. 2, or leave it out to run in this process"
        )
    return int(workers)


def _is_address(address: str) -> bool:
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError:  # a malformed IPv6 host, or a port that is not a number to 65535
        return False
    return (
        parts.scheme in _SCHEMES
        and bool(parts.hostname)
        and port is not None
        and port >= 1
        and not (parts.path or parts.query or parts.fragment)
    )


def _check_address(address: object) -> str:
    if isinstance(address, str) and _is_address(address):
        return address
    raise InvalidInputError(
        f"scheduler address (--scheduler) {address!r} is not tcp://HOST:PORT; give the "
        "address the Dask scheduler prints when it starts, e.g. tcp://10.0.0.5:8786"
    )


def _backend_of(workers: object, scheduler: object, backend: str | None) -> str:
    if backend is None:
        return "inprocess" if workers is None and scheduler is None else "dask"
    if backend not in BACKENDS:
        raise InvalidInputError(
            f"unknown executor backend {backend!r}; choose one of {', '.join(BACKENDS)}"
        )
    if scheduler is not None and backend != "dask":
        raise InvalidInputError(
            f"a scheduler address needs the dask backend, not {backend!r}; leave the "
            "backend out or pass backend='dask'"
        )
    return backend


def make_executor(
    workers: int | None = None, scheduler: str | None = None, backend: str | None = None
) -> Executor:
    """The executor of the given options.

    Parameters
    ----------
    workers : int, optional
        Worker processes on this machine (>= 1). Without a scheduler it means a local Dask
        cluster of that many processes (``--workers N``); with ``backend="processes"`` a
        process pool. None (and no scheduler): run in this process.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler, whose cluster runs the tasks.
    backend : {"inprocess", "processes", "dask"}, optional
        Default: "dask" when workers or a scheduler is given, else "inprocess". "processes"
        and "dask" without workers use one worker per CPU; "inprocess" takes workers=1 at
        most.

    Raises
    ------
    InvalidInputError
        For a worker count that is not a whole number >= 1, a malformed or unreachable
        scheduler address, both workers and a scheduler, an unknown backend, or a Dask
        backend without dask installed.
    """
    count = None if workers is None else _check_workers(workers)
    if scheduler is not None:
        _check_address(scheduler)
    if count is not None and scheduler is not None:
        raise InvalidInputError(
            "give either workers (a local cluster of that many processes) or a scheduler "
            "(an existing Dask cluster, which has its own workers), not both"
        )
    kind = _backend_of(workers, scheduler, backend)
    if kind == "inprocess":
        if count not in (None, 1):
            raise InvalidInputError(
                f"the inprocess backend runs one task at a time, not {count}; leave workers "
                "out, or pick the processes or dask backend"
            )
        return InProcess()
    if scheduler is not None:
        return DaskExecutor.connect(scheduler)
    count = count or os.cpu_count() or 1
    return LocalProcesses(count) if kind == "processes" else DaskExecutor.local(count)
