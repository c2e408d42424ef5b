"""GNSS system tags: the systems hapsmodel knows, recognising them from satellite names, and
the reference system whose time scale the HAPS share.

A satellite belongs to one of :data:`SYSTEMS`; every system has its own receiver clock
unknown (see ``docs/physics.md``, "Several GNSS systems"). The HAPS share the time scale of
the *reference* system (:func:`reference_system`): GPS when it is in use.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

from hapsmodel.exceptions import InvalidInputError

__all__ = [
    "DEFAULT_SYSTEMS",
    "SYSTEMS",
    "check_systems",
    "reference_system",
    "system_of_name",
]

SYSTEMS = ("gps", "galileo", "beidou", "glonass")
"""The GNSS systems, in the order of their clock unknowns."""

DEFAULT_SYSTEMS = ("gps",)
"""The systems of a scenario that names none (GPS alone, the method's)."""

# CelesTrak names: "GPS BIIR-2 (PRN 13)", "NAVSTAR 43 (USA 132)", "GSAT0101 (PRN E11)",
# "GALILEO 5 (261)", "BEIDOU-3 M1 (C19)", "COSMOS 2425 (GLONASS)", "GLONASS-M 730".
_PATTERNS = (
    ("gps", re.compile(r"^(GPS\b|NAVSTAR\b)|\(PRN \d{1,2}\)")),
    ("galileo", re.compile(r"^(GSAT\d{4}|GALILEO\b)|\(PRN E\d{1,2}\)")),
    ("beidou", re.compile(r"^(BEIDOU|COMPASS)\b|\(C\d{1,2}\)")),
    ("glonass", re.compile(r"\bGLONASS\b|^COSMOS \d+ \(GLONASS")),
)


def system_of_name(name: str) -> str | None:
    """The system of a satellite from its CelesTrak name, or None if it is not recognised.

    ``"GPS ..."``/``"NAVSTAR ..."``/``"(PRN 13)"`` -> gps; ``"GSAT0101 ..."``/``"GALILEO
    ..."``/``"(PRN E11)"`` -> galileo; ``"BEIDOU..."``/``"(C19)"`` -> beidou; ``"... (GLONASS)"``
    / ``"GLONASS..."`` -> glonass. BeiDou names do not tell MEO from IGSO/GEO satellites
    (CelesTrak's "BEIDOU-3 IGSO-1", "BEIDOU-3 G2" do): all are tagged beidou, so a BeiDou TLE
    file keeps its IGSO and GEO satellites; remove them from the file to model the MEO part.
    """
    text = " ".join(str(name).upper().split())
    for system, pattern in _PATTERNS:
        if pattern.search(text):
            return system
    return None


def check_systems(systems: Iterable[object], what: str, example: str) -> tuple[str, ...]:
    """``systems`` as a tuple of known system names (lower case), else one clear error.

    Parameters
    ----------
    systems : iterable
        The given names.
    what : str
        Where they come from, e.g. ``"[orbits] systems"`` (starts the message).
    example : str
        How to write a valid value there, e.g. ``'systems = ["gps", "galileo"]'``.

    Raises
    ------
    InvalidInputError
        If a name is not one of :data:`SYSTEMS`, a name repeats, or none is given.
    """
    if isinstance(systems, str):
        systems = [systems]
    names = []
    for value in systems:
        name = value.strip().lower() if isinstance(value, str) else None
        if name not in SYSTEMS:
            raise InvalidInputError(
                f"{what}: unknown GNSS system {value!r}; choose among {', '.join(SYSTEMS)}, e.g. "
                f"{example}"
            )
        names.append(name)
    if not names or len(set(names)) != len(names):
        problem = "names no system" if not names else "repeats a system"
        raise InvalidInputError(f"{what} {problem}; list each system once, e.g. {example}")
    return tuple(names)


def reference_system(systems: Sequence[str]) -> str:
    """The system whose clock the HAPS share: GPS if present, else the first of
    :data:`SYSTEMS` order among ``systems`` (GPS when there is none)."""
    present = set(systems)
    return next((s for s in SYSTEMS if s in present), "gps")
