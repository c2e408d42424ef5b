"""Atomic writes of plain files (text or bytes): exports, reports, summaries.

Like :func:`hapsmodel.files.hdf5.atomic_write` for HDF5: the content goes to a new temporary
file beside the target (``.NAME.PID-RANDOM.tmp``, the naming
:func:`~hapsmodel.files.hdf5.remove_stale_temp_files` recognises), is flushed to disk and only
then renamed over the target, so a reader - or a writer killed half-way - never leaves a
partial file, and an existing file is replaced only by a complete one.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from hapsmodel.exceptions import DataFileError
from hapsmodel.files.hdf5 import remove_stale_temp_files

__all__ = ["atomic_write_bytes", "atomic_write_text"]


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    Parameters
    ----------
    path : str or Path
        Target file; its folder must exist. An existing file is replaced only once the new
        content is complete on disk.
    data : bytes

    Raises
    ------
    DataFileError
        If the folder is missing, ``path`` is a directory, or the file system refuses the
        write (permissions, free space); ``path`` is then left as it was.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise DataFileError(
            f"cannot write {path}: the folder {path.parent} does not exist; create it first"
        )
    if path.is_dir():
        raise DataFileError(f"cannot write {path}: it is a directory; pass a file name")
    remove_stale_temp_files(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}.tmp")
    try:
        with tmp.open("xb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise DataFileError(
                f"cannot write {path}: {err.strerror or err}; check the free space and the "
                f"write permission of {path.parent}"
            ) from None
        raise
    if os.name == "posix":
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))
