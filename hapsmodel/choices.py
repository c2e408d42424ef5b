"""The named choices of a problem's settings, as plain tuples any layer (and the command line,
before it imports anything numerical) can read."""

from __future__ import annotations

__all__ = ["HAPS_AVAILABILITY", "HAPS_CLOCKS", "SNAPSHOT_RULES"]

HAPS_AVAILABILITY = ("center", "receiver")
"""When a HAPS counts at a receiver: once it meets the mask at the centre, or at the receiver."""

HAPS_CLOCKS = ("gps", "own")
"""Time scales of the HAPS: the reference system's (GPS), or a clock of their own."""

SNAPSHOT_RULES = ("worst", "all")
"""Named snapshot choices: the scenario's worst snapshots, or every epoch of the day."""
