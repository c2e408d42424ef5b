"""Atomic writes of whole text or binary files: a temporary file beside the target, flushed to
disk, then renamed over it, so a reader (or a killed writer) never sees a partial file.

HDF5 files have their own writer (:func:`hapsmodel.files.hdf5.atomic_write`); this module is
for the exports, reports, tables and images hapsmodel writes as plain bytes.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from hapsmodel.exceptions import DataFileError
from hapsmodel.files.hdf5 import remove_stale_temp_files

__all__ = ["atomic_write_bytes", "atomic_write_text"]


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (an existing file is replaced only when complete).

    The temporary file ``.NAME.PID-RANDOM.tmp`` is named as
    :func:`~hapsmodel.files.hdf5.remove_stale_temp_files` recognises, which clears those a
    killed writer left; it gets the umask's permissions, as any new file.

    Raises
    ------
    DataFileError
        If the folder is missing, ``path`` is a directory, or the file system refuses the
        write (permissions, free space); ``path`` is then left as it was, with nothing beside it.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise DataFileError(
            f"cannot write {path}: the folder {path.parent} does not exist; create it first"
        )
    if path.is_dir():
        raise DataFileError(f"cannot write {path}: it is a directory; pass a file name")
    remove_stale_temp_files(path)
    tmp: Path | None = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}.tmp")
    try:
        # os.open with 0o666 honours the umask (mkstemp would give 0o600)
        fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as err:
        raise DataFileError(
            f"cannot write {path}: {err.strerror or err}; check the free space and the write "
            f"permission of {path.parent}"
        ) from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    _sync_folder(path.parent)


def _sync_folder(folder: Path) -> None:
    """Flush the folder entry of the rename to disk (POSIX)."""
    if os.name == "posix":
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))
