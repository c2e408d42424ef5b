"""The first check of an input file - it exists, is a file and can be read - with pathlib only,
so a command refuses a wrong path before it imports anything numerical; the HDF5 checks
follow when the file is opened (:func:`hapsmodel.files.hdf5.open_file`)."""

from __future__ import annotations

from pathlib import Path

from hapsmodel.exceptions import DataFileError

__all__ = ["RESULT_INPUT", "SCENARIO_INPUT", "check_present"]

SCENARIO_INPUT = ("scenario file", "rebuild it with `hapsmodel build`")
"""How messages name a scenario file and how to make one (the scenario file type's)."""

RESULT_INPUT = ("result file", "run `hapsmodel solve` again")
"""How messages name a result file and how to make one (the result file type's)."""


def check_present(path: Path, label: str, remake: str) -> None:
    """Refuse a path that does not exist, is a folder or cannot be read.

    Raises
    ------
    DataFileError
        Naming the file (as ``label``) and the fix (``remake``).
    """
    if not path.exists():
        raise DataFileError(f"{label} {path} does not exist; check the path, or {remake}")
    if path.is_dir():
        raise DataFileError(f"{label} {path} is a directory; pass the path of the .h5 file")
    try:
        with path.open("rb"):
            pass
    except OSError as err:
        raise DataFileError(
            f"{label} {path} cannot be read ({err.strerror}); check its permissions"
        ) from None
