"""What every hapsmodel HDF5 file shares: atomic writes, checked opening, identity, fingerprints.

Every hapsmodel file carries two root attributes, ``kind`` (``"hapsmodel-scenario"``,
``"hapsmodel-result"``, ...) and an integer ``schema_version``. :func:`open_file` opens a file
for reading only after checking that it exists, is readable, is HDF5, is of the expected
:class:`FileType` and of a schema version this hapsmodel reads, and turns every failure -
including a :class:`FormatError` raised by the format's own reader while the file is open -
into one :class:`~hapsmodel.exceptions.DataFileError` naming the file, the problem and the
fix. :func:`atomic_write` creates a file so that readers (and a run killed mid-write) only
ever see a complete one.
"""

from __future__ import annotations

import functools
import glob
import hashlib
import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from hapsmodel._version import __version__
from hapsmodel.exceptions import DataFileError
from hapsmodel.files.paths import check_present

__all__ = [
    "KIND_PREFIX",
    "FileType",
    "FormatError",
    "atomic_write",
    "attr",
    "decoded",
    "file_sha256",
    "group",
    "open_file",
    "read_kind",
    "remove_stale_temp_files",
    "text",
]

KIND_PREFIX = "hapsmodel-"
"""Every hapsmodel file's root ``kind`` starts with this."""

_ANY_FILE_HINT = "pass a file written by hapsmodel (`hapsmodel build` or `hapsmodel solve`)"


class FormatError(Exception):
    """Content that breaks a file format; :func:`open_file` adds the file name and the fix."""


@dataclass(frozen=True)
class FileType:
    """One hapsmodel file format, as :func:`open_file` checks it.

    Attributes
    ----------
    kind : str
        Root ``kind`` attribute, e.g. ``"hapsmodel-scenario"``.
    label : str
        How messages name it, e.g. ``"scenario file"``.
    readable_versions : tuple of int
        Schema versions this hapsmodel reads.
    remake : str
        How to make a good one, e.g. ``"rebuild it with `hapsmodel build`"``.
    """

    kind: str
    label: str
    readable_versions: tuple[int, ...]
    remake: str

    @property
    def read_fix(self) -> str:
        """The fix for a damaged or foreign file of this type."""
        return f"the file is damaged or was not written by hapsmodel; {self.remake}"


# --------------------------------------------------------------------------- write


def atomic_write(path: str | Path, writer: Callable[[h5py.File], None]) -> None:
    """Create the HDF5 file ``path`` atomically.

    ``writer`` fills an :class:`h5py.File` opened on a new temporary file in the same
    directory. Only when it returns is the temporary file closed, flushed to disk and renamed
    over ``path`` (:func:`os.replace`). If anything fails, the temporary file is removed and an
    existing file at ``path`` is left untouched.

    Parameters
    ----------
    path : str or Path
        Target file; its directory must exist.
    writer : callable
        ``writer(h5file)``; its exceptions propagate (file-system errors as DataFileError).

    Raises
    ------
    DataFileError
        If the directory is missing, ``path`` is a directory, or the file system refuses the
        write (permissions, free space).
    """
    path = Path(path)
    _check_write_target(path)
    remove_stale_temp_files(path)
    try:
        tmp = _create_temp_file(path)
    except OSError as err:
        raise _write_error(path, err) from None
    try:
        with h5py.File(tmp, "w") as h5:
            writer(h5)
        _fsync(tmp, os.O_RDWR)
        os.replace(tmp, path)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise _write_error(path, err) from None
        raise
    if os.name == "posix":
        _fsync(path.parent, os.O_RDONLY)


def _check_write_target(path: Path) -> None:
    if not path.parent.is_dir():
        raise DataFileError(
            f"cannot write {path}: the directory {path.parent} does not exist; create it first"
        )
    if path.is_dir():
        raise DataFileError(
            f"cannot write {path}: it is a directory; pass a file name such as {path / 'x.h5'}"
        )


def _create_temp_file(path: Path) -> Path:
    """An empty, new file beside ``path`` (created with the umask's permissions), named
    ``.NAME.PID-RANDOM.tmp`` so that a later writer can tell a dead writer's leftovers."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}.tmp")
    os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    return tmp


def remove_stale_temp_files(path: str | Path) -> list[Path]:
    """Remove the temporary files a killed writer of ``path`` left behind.

    Only files named as :func:`atomic_write` names them for ``path`` whose writing process no
    longer runs are removed; a live writer's file is left alone. Returns the removed files.
    """
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*-*.tmp"):
        pid = tmp.name[len(path.name) + 2 :].split("-", 1)[0]
        if pid.isdigit() and not _process_alive(int(pid)):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _fsync(path: Path, flags: int) -> None:
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_error(path: Path, err: OSError) -> DataFileError:
    return DataFileError(
        f"cannot write {path}: {err}; check the free space and the write permission of "
        f"{path.parent}"
    )


# --------------------------------------------------------------------------- read


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (identifies the scenario a result was made for)."""
    digest = hashlib.sha256()
    try:
        with Path(path).open("rb") as handle:
            for block in iter(functools.partial(handle.read, 1 << 20), b""):
                digest.update(block)
    except OSError as err:
        raise DataFileError(f"cannot read {path} to fingerprint it: {err.strerror}") from None
    return digest.hexdigest()


def read_kind(path: str | Path) -> str:
    """The root ``kind`` attribute of a hapsmodel HDF5 file, e.g. ``"hapsmodel-scenario"``.

    Raises
    ------
    DataFileError
        If the file is missing, not HDF5, truncated, or not a hapsmodel file.
    """
    path = Path(path)
    with _opened(path, "hapsmodel file", _ANY_FILE_HINT) as h5:
        kind = _kind(h5)
    if kind is None:
        raise DataFileError(
            f"hapsmodel file {path} is an HDF5 file but not a hapsmodel file (no root `kind` "
            f"attribute starting with {KIND_PREFIX!r}); {_ANY_FILE_HINT}"
        )
    return kind


@contextmanager
def open_file(path: str | Path, file_type: FileType) -> Iterator[h5py.File]:
    """Open a hapsmodel file of ``file_type`` for reading, checked (see the module notes).

    Raises
    ------
    DataFileError
        If the file is missing, unreadable, not HDF5, truncated, of another kind or of an
        unreadable schema version, or if the body of the ``with`` block raises
        :class:`FormatError` or an HDF5 read error.
    """
    path = Path(path)
    with _opened(path, file_type.label, file_type.remake) as h5:
        _check_identity(h5, path, file_type)
        try:
            yield h5
        except FormatError as problem:
            raise DataFileError(
                f"{file_type.label} {path}: {problem}; {file_type.read_fix}"
            ) from None


@contextmanager
def _opened(path: Path, label: str, remake: str) -> Iterator[h5py.File]:
    """An HDF5 file open for reading; file-level failures become one DataFileError."""
    _check_readable(path, label, remake)
    try:
        h5 = h5py.File(path, "r")
    except OSError as err:
        raise DataFileError(
            f"{label} {path} is truncated or corrupted: HDF5 cannot open it ({err}); copy it "
            f"again, or {remake}"
        ) from None
    try:
        yield h5
    except OSError as err:
        raise DataFileError(
            f"{label} {path} is damaged: HDF5 failed while reading it ({err}); copy it again, "
            f"or {remake}"
        ) from None
    finally:
        h5.close()


def _check_readable(path: Path, label: str, remake: str) -> None:
    check_present(path, label, remake)
    if not h5py.is_hdf5(path):
        raise DataFileError(
            f"{label} {path} is not an HDF5 file (no HDF5 signature; "
            f"{path.stat().st_size} bytes); pass a file written by hapsmodel, or {remake}"
        )


def _kind(h5: h5py.File) -> str | None:
    """Root ``kind`` if it names a hapsmodel file type, else None."""
    kind = decoded(h5.attrs.get("kind"))
    if isinstance(kind, str) and kind.startswith(KIND_PREFIX):
        return kind
    return None


def _check_identity(h5: h5py.File, path: Path, file_type: FileType) -> None:
    kind = _kind(h5)
    if kind is None:
        raise DataFileError(
            f"{path} is not a hapsmodel {file_type.label} (an HDF5 file without the root "
            f"`kind`={file_type.kind!r} and `schema_version` attributes); {file_type.remake}"
        )
    if kind != file_type.kind:
        raise DataFileError(
            f"{path} is a {kind!r} file, not a {file_type.label} ({file_type.kind!r}); pass "
            f"a {file_type.label}"
        )
    version = h5.attrs.get("schema_version")
    if version is None:
        raise DataFileError(
            f"{file_type.label} {path} has no root attribute `schema_version`; "
            f"{file_type.read_fix}"
        )
    if not isinstance(version, int | np.integer) or isinstance(version, bool | np.bool_):
        raise DataFileError(
            f"{file_type.label} {path} has a non-integer schema_version {version!r}; "
            f"{file_type.read_fix}"
        )
    if int(version) not in file_type.readable_versions:
        raise DataFileError(_version_message(path, int(version), file_type))


def _version_message(path: Path, version: int, file_type: FileType) -> str:
    readable = ", ".join(str(v) for v in file_type.readable_versions)
    if version > max(file_type.readable_versions):
        fix = f"upgrade hapsmodel to read it, or {file_type.remake} with this version"
    else:
        fix = f"{file_type.remake} with this version of hapsmodel"
    return (
        f"{file_type.label} {path} has schema version {version}, but hapsmodel {__version__} "
        f"reads {file_type.label.split()[0]} schema version(s) {readable} only; {fix}"
    )


# --------------------------------------------------------------------------- content helpers


def decoded(value: Any) -> Any:
    """Bytes decoded as UTF-8 (HDF5 may return either); anything else unchanged."""
    return value.decode("utf-8", "replace") if isinstance(value, bytes | np.bytes_) else value


def attr(node: h5py.Group, name: str) -> Any:
    """Attribute ``name`` of a group or file, or a FormatError naming it."""
    if name not in node.attrs:
        raise FormatError(f"attribute `{name}` of {node.name} is missing")
    return node.attrs[name]


def text(value: Any, where: str) -> str:
    """``value`` as a str (bytes decoded as UTF-8), or a FormatError naming ``where``."""
    value = decoded(value)
    if not isinstance(value, str):
        raise FormatError(f"{where} must be a string, got {value!r}")
    return value


def group(parent: h5py.Group, path: str) -> h5py.Group:
    """Subgroup ``path`` of ``parent``, or a FormatError naming it."""
    found = parent.get(path)
    if not isinstance(found, h5py.Group):
        where = path if path.startswith("/") else f"{parent.name.rstrip('/')}/{path}"
        raise FormatError(f"group {where} is missing")
    return found
