"""TLE files: reading and strictly validating CelesTrak-style 2- and 3-line element sets.

Every line is checked before any propagation (:func:`hapsmodel.gnss.orbits.tle_positions` feeds the
records to SGP4): the line-number prefix, the 69-character length, the modulo-10 checksum, the
catalogue number (plain or Alpha-5) shared by lines 1 and 2, and every numeric field. An error
names the file and the 1-based line number.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from hapsmodel.exceptions import DataFileError

__all__ = ["TleRecord", "load_tle_file"]

TleRecord = tuple[str, str, str]
"""One element set: ``(name, line1, line2)``."""

_TLE_LINE_LEN = 69
_SATNUM = re.compile(r"^(?:\d{1,5}|[A-HJ-NP-Z]\d{4})$")  # plain or Alpha-5 catalogue number
_EXP_FIELD = re.compile(r"^[ +-]\d{5}[+-]\d$")  # e.g. " 00000+0", "-11606-4"
_LINE1_FLOATS = {"epoch": (18, 32), "first derivative of mean motion": (33, 43)}
_LINE1_EXPONENTS = {"second derivative of mean motion": (44, 52), "B* drag term": (53, 61)}
_LINE2_FLOATS = {
    "inclination": (8, 16),
    "right ascension of the node": (17, 25),
    "argument of perigee": (34, 42),
    "mean anomaly": (43, 51),
    "mean motion": (52, 63),
}


def _tle_checksum(line: str) -> int:
    """Modulo-10 checksum of the first 68 characters (digits count, '-' counts 1)."""
    return sum(int(c) if c.isdigit() else c == "-" for c in line[:68]) % 10


def _field_problem(line: str, number: int) -> str | None:
    """The first unparsable field of TLE line ``number`` (1 or 2), or None."""
    floats = _LINE1_FLOATS if number == 1 else _LINE2_FLOATS
    for field, (lo, hi) in floats.items():
        try:
            float(line[lo:hi])
        except ValueError:
            return f"unparsable {field} {line[lo:hi]!r} in columns {lo + 1}-{hi}"
    exponents = _LINE1_EXPONENTS if number == 1 else {}
    for field, (lo, hi) in exponents.items():
        if not _EXP_FIELD.match(line[lo:hi]):
            return f"unparsable {field} {line[lo:hi]!r} in columns {lo + 1}-{hi}"
    if number == 2 and not line[26:33].isdigit():
        return f"unparsable eccentricity {line[26:33]!r} in columns 27-33"
    return None


def _line_problem(line: str, number: int) -> str | None:
    """What is wrong with TLE line ``number`` (1 or 2), or None if it is well formed."""
    if not line.startswith(f"{number} "):
        return f"TLE line {number} must start with '{number} ', found {line[:2]!r}"
    if len(line) != _TLE_LINE_LEN:
        return f"TLE line {number} has {len(line)} characters instead of {_TLE_LINE_LEN}"
    if not line[68].isdigit() or int(line[68]) != _tle_checksum(line):
        return (
            f"bad checksum: the last character is {line[68]!r} but the modulo-10 checksum "
            f"of the line is {_tle_checksum(line)}"
        )
    if not _SATNUM.match(line[2:7].strip()):
        return f"unparsable satellite catalogue number {line[2:7]!r} in columns 3-7"
    return _field_problem(line, number)


def _tle_error(path: Path, line_no: int, problem: str) -> DataFileError:
    return DataFileError(
        f"TLE file {path}, line {line_no}: {problem}; fix or remove this element set "
        "(CelesTrak 2- or 3-line format, 69-character lines)"
    )


def _check_line(path: Path, line_no: int, line: str, number: int) -> None:
    problem = _line_problem(line, number)
    if problem is not None:
        raise _tle_error(path, line_no, problem)


def _looks_like_tle_line(text: str) -> bool:
    return len(text) == _TLE_LINE_LEN and re.match(r"^\d ", text) is not None


def _read_record(path: Path, lines: Sequence[tuple[int, str]], pos: int) -> tuple[TleRecord, int]:
    """Parse the element set starting at ``lines[pos]``; return it and the next position."""
    line_no, text = lines[pos]
    name = None
    if not text.startswith("1 "):
        if text.startswith("2 ") or _looks_like_tle_line(text):
            raise _tle_error(path, line_no, f"expected a name or TLE line 1, found {text[:2]!r}")
        name, pos = text.strip(), pos + 1
    if pos + 1 >= len(lines):
        raise _tle_error(
            path,
            lines[-1][0],
            f"the file ends before the element set that starts on line {line_no} is complete",
        )
    (no1, line1), (no2, line2) = lines[pos], lines[pos + 1]
    _check_line(path, no1, line1, 1)
    _check_line(path, no2, line2, 2)
    if line1[2:7] != line2[2:7]:
        raise _tle_error(
            path,
            no2,
            f"satellite number {line2[2:7].strip()!r} differs from "
            f"{line1[2:7].strip()!r} on line {no1}",
        )
    return (name or f"NORAD {line1[2:7].strip()}", line1, line2), pos + 2


def load_tle_file(path: str | Path) -> list[TleRecord]:
    """Read and strictly validate a CelesTrak-style TLE file.

    Both the 3-line format (a name line, then lines 1 and 2) and the bare 2-line format
    are read; a set without a name line is named after its catalogue number
    (``"NORAD 24876"``). Blank lines are ignored.

    Parameters
    ----------
    path : str or Path
        The TLE file.

    Returns
    -------
    list of (name, line1, line2)

    Raises
    ------
    DataFileError
        If the file is missing, unreadable, empty, or any line is malformed: wrong line
        number prefix, length other than 69, bad modulo-10 checksum, different satellite
        numbers on lines 1 and 2, or an unparsable field. The message names the file and
        the 1-based line number.
    """
    path = Path(path)
    lines = _read_lines(path)
    records: list[TleRecord] = []
    pos = 0
    while pos < len(lines):
        record, pos = _read_record(path, lines, pos)
        records.append(record)
    return records


def _read_lines(path: Path) -> list[tuple[int, str]]:
    """The non-blank lines of ``path`` as (1-based line number, text without line end)."""
    if not path.is_file():
        raise DataFileError(
            f"TLE file {path} not found; pass the path of a CelesTrak-style 2- or 3-line "
            "element file"
        )
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(
            f"TLE file {path} cannot be read as ASCII text ({exc}); pass a CelesTrak-style "
            "2- or 3-line element file"
        ) from None
    lines = [(k + 1, line.rstrip()) for k, line in enumerate(text.splitlines()) if line.strip()]
    if not lines:
        raise DataFileError(f"TLE file {path} is empty; it must hold at least one element set")
    return lines
