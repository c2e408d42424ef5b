"""The scenario a result file was made for: finding it, and checking it is that file.

A result file records its scenario's file name, its path relative to the result file's folder
and its SHA-256 (:class:`~hapsmodel.results.result.ResultFile`). Commands that need the scenario
again (``report``, ``export``) take it from ``--scenario``, else look for the recorded name beside
the results, then at the recorded relative path, then in the working directory, and refuse a file
with another SHA-256 unless forced - then the caller warns.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.hdf5 import file_sha256

__all__ = ["check_scenario_sha", "find_scenario"]


def find_scenario(
    name: str,
    near: Iterable[str | Path],
    given: str | Path | None,
    relpaths: Iterable[str] = (),
) -> Path:
    """The scenario file: ``given``; else ``name`` beside one of ``near`` (result files) or in
    the folder above one of them (a comparison folder's cells); else where ``relpaths``
    (recorded by each result file, relative to its folder; ``""`` when not recorded) point;
    else ``name`` in the working directory.

    Raises
    ------
    DataFileError
        If ``given`` does not exist, or no place holds ``name``.
    """
    if given is not None:
        path = Path(given)
        if not path.is_file():
            raise DataFileError(f"scenario file {path} does not exist; check the --scenario path")
        return path
    near = list(near)
    folders = []
    for result in near:
        here = Path(result).resolve().parent
        folders += [here, here.parent]
    recorded = [
        Path(result).resolve().parent / rel
        for result, rel in zip(near, relpaths, strict=False)
        if rel
    ]
    candidates = [*(f / name for f in dict.fromkeys(folders)), *recorded, Path.cwd() / name]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise DataFileError(
        f"the scenario {name} the results were made for is neither beside them nor in the "
        "working directory; pass it with --scenario PATH"
    )


def check_scenario_sha(path: str | Path, recorded_sha256: str, force: bool, action: str) -> str:
    """Refuse a scenario whose SHA-256 is not the recorded one, unless ``force``.

    Parameters
    ----------
    action : str
        What the caller does with it, for the messages (e.g. ``"export"``).

    Returns
    -------
    str
        ``""`` when the file is the recorded one; with ``force``, the warning to print.

    Raises
    ------
    InvalidInputError
        When the SHA-256 differs and ``force`` is not set.
    """
    actual = file_sha256(path)
    if actual == recorded_sha256:
        return ""
    message = (
        f"scenario {path} (SHA-256 {actual[:16]}...) is not the file the results were made for "
        f"(SHA-256 {recorded_sha256[:16]}...)"
    )
    if not force:
        raise InvalidInputError(
            f"{message}; pass the right scenario with --scenario, or --force to {action} with "
            "this one anyway"
        )
    return f"{message}; {action} with it anyway (--force): its values are this scenario's"
