"""How hapsmodel's values show in a terminal and a notebook: one short line, and a small table.

Scenarios, problems and results hold large arrays; their ``repr`` is one line of what a
planner asks first (``Scenario('demo', 2397 receivers, 414 in the ROI, ...)``) and their
``_repr_html_`` (Jupyter) a two-column table of the same facts, never the arrays. Latitudes
and longitudes show with N/S and E/W (:func:`latitude_text`, :func:`longitude_text`).
"""

from __future__ import annotations

import html
from collections.abc import Sequence

__all__ = ["html_table", "latitude_text", "longitude_text", "short_repr"]


def short_repr(kind: str, name: str, facts: Sequence[tuple[str, str]]) -> str:
    """``Kind('name', fact, fact, ...)`` from ``(label, text)`` facts (the labels left out)."""
    return f"{kind}({name!r}, {', '.join(text for _, text in facts)})"


def html_table(kind: str, name: str, facts: Sequence[tuple[str, str]]) -> str:
    """The facts as a small HTML table headed by the kind and name."""
    rows = "".join(
        f"<tr><th style='text-align:left'>{html.escape(label)}</th>"
        f"<td style='text-align:left'>{html.escape(text)}</td></tr>"
        for label, text in facts
    )
    return f"<table><caption>{html.escape(kind)} <b>{html.escape(name)}</b></caption>{rows}</table>"


def latitude_text(lat_deg: float) -> str:
    """``40.712345 N`` / ``33.868820 S``."""
    return f"{abs(lat_deg):.6f} {'N' if lat_deg >= 0 else 'S'}"


def longitude_text(lon_deg: float) -> str:
    """``74.009383 W`` / ``139.700500 E``."""
    lon = (lon_deg + 180.0) % 360.0 - 180.0
    return f"{abs(lon):.6f} {'E' if lon >= 0 else 'W'}"
