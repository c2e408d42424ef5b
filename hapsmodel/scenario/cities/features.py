"""Per-feature bookkeeping shared by the loaders: numeric attributes and reason tallies.

GeoJSON properties and OSM tags carry numbers as numbers or as text (:func:`parse_number`);
every loader tallies why features were skipped and which rule gave a value, and stores the
tallies in :attr:`City.skipped <hapsmodel.scenario.cities.core.City.skipped>` and
:attr:`City.notes <hapsmodel.scenario.cities.core.City.notes>` ordered by :func:`sorted_counts`.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

__all__ = ["parse_number", "sorted_counts"]


def parse_number(value: Any) -> float | None:
    """A finite float from a number or numeric string, else None (booleans are not numbers)."""
    if isinstance(value, bool) or value is None:
        return None
    try:
        number = float(value.strip() if isinstance(value, str) else value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def sorted_counts(counter: Counter[str]) -> dict[str, int]:
    """The tally as a plain dict, most frequent reason first (ties in alphabetical order)."""
    return dict(sorted(counter.items(), key=lambda item: (-item[1], item[0])))
