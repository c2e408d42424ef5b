"""How hapsmodel's values show in a terminal and a notebook: one short line, and a small table.

Scenarios, problems and results hold large arrays; their ``repr`` is one line of what a
planner asks first (``Scenario('demo', 2397 receivers, 414 in the ROI, ...)``) and their
``_repr_html_`` (Jupyter) a two-column table of the same facts, never the arrays.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

__all__ = ["html_table", "short_repr"]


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
