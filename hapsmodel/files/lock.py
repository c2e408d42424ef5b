"""Advisory locks on output files, so that two runs never write the same file.

:func:`exclusive_lock` takes an exclusive ``flock`` on ``.NAME.lock`` beside the file and
records the holder's process id in it; a second process asking for the same file is refused
at once with a message naming the holder. The lock goes with the process (a run killed with
SIGKILL releases it), and the lock file is removed when the holder releases it. On systems
without ``fcntl`` (Windows) no lock is taken.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

from hapsmodel.exceptions import InvalidInputError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["exclusive_lock", "exclusive_locks", "lock_path"]


def lock_path(path: str | Path) -> Path:
    """The lock file of ``path``: ``.NAME.lock`` in the same folder."""
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


@contextmanager
def exclusive_lock(path: str | Path) -> Iterator[None]:
    """Hold the advisory lock of ``path`` inside the block.

    Raises
    ------
    InvalidInputError
        If another process holds it (naming that process), or the lock file cannot be made.
    """
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    lock = lock_path(path)
    fd = _acquire(lock, Path(path))
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)


@contextmanager
def exclusive_locks(paths: list[Path]) -> Iterator[None]:
    """Hold the locks of several files (each once, in a fixed order)."""
    unique = sorted({Path(p).resolve() for p in paths})
    with ExitStack() as stack:
        for path in unique:
            stack.enter_context(exclusive_lock(path))
        yield


def _acquire(lock: Path, path: Path) -> int:
    """Lock ``lock`` (a file that still has that name once locked) and write our pid in it."""
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise InvalidInputError(
                f"cannot create the lock file {lock} for {path} ({err.strerror}); check the "
                f"write permission of {lock.parent}"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise InvalidInputError(
                f"{path} is being written by another hapsmodel process (pid {holder}); wait for "
                "it to finish, or write to another file"
            ) from None
        if _same_file(fd, lock):  # else the holder removed it between our open and lock
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
            return fd
        os.close(fd)


def _same_file(fd: int, path: Path) -> bool:
    try:
        on_disk = os.stat(path)
    except FileNotFoundError:
        return False
    opened = os.fstat(fd)
    return (on_disk.st_dev, on_disk.st_ino) == (opened.st_dev, opened.st_ino)
