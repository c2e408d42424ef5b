"""Atomic writes of whole text or binary files: a temporary file beside the target, flushed to
disk, then renamed over it, so a reader (or a killed writer) never sees a partial file.

HDF5 files have their own writer (:func:`hapsmodel.files.hdf5.atomic_write`); this module is
for the reports, tables and images hapsmodel writes as plain bytes.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from hapsmodel.exceptions import DataFileError

__all__ = ["atomic_write_bytes", "atomic_write_text"]


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (an existing file is replaced only when complete).

    Raises
    ------
    DataFileError
        If the folder is missing or refuses the write (permissions, free space); nothing is
        left behind then.
    """
    path = Path(path)
    tmp = None
    try:
        tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}.tmp")
        # os.open with 0o666 honours the umask, as any new file (mkstemp would give 0o600)
        fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as err:
        raise DataFileError(
            f"cannot write {path} ({err.strerror or err}); check that the folder {path.parent} "
            "exists, that you may write to it and that the disk has free space"
        ) from None
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))
