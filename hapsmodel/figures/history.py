"""Figures of the solvers' step histories (one entry per generation, as result files store
them): the convergence of the best average PEB per count, the elite per generation and the
cumulative run time.

Each takes a mapping of solver label -> history (the list of dicts of
:attr:`hapsmodel.results.result.Result.history`); pass only solvers with generations (greedy and the
SDP relaxation have steps of another kind).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from hapsmodel.figures.common import colour, new_figure, no_data

__all__ = ["History", "convergence", "elite_history", "runtime_history"]

History = list[dict[str, Any]]
"""One solver's history: a dict per generation."""


def _column(history: History, key: str) -> np.ndarray:
    return np.array([np.nan if e.get(key) is None else float(e[key]) for e in history], float)


def _generations(history: History) -> np.ndarray:
    return np.array([int(e.get("generation", i + 1)) for i, e in enumerate(history)], int)


def convergence(histories: Mapping[str, History], counts: Sequence[int],
                threshold_m: float | None = None) -> Figure:  # fmt: skip
    """The lowest feasible average PEB on the front per generation, one panel per chosen HAPS
    count, one line per solver (gaps where the front has no such count)."""
    columns = min(3, max(1, len(counts)))
    rows = -(-max(1, len(counts)) // columns)
    fig = new_figure(4.0 * columns + 1.0, 3.3 * rows + 0.5)
    axes = fig.subplots(rows, columns, squeeze=False, sharex=True).ravel()
    for ax, n in zip(axes, counts, strict=False):
        for i, (label, history) in enumerate(histories.items()):
            best = [(e.get("best_by_count") or {}).get(n, np.nan) for e in history]
            ax.plot(_generations(history), np.asarray(best, float), color=colour(i), label=label)
        if threshold_m is not None:
            ax.axhline(threshold_m, color="k", ls="--", lw=0.8)
        ax.set_title(f"{n} HAPS", fontsize=10)
        ax.set_ylabel("best average PEB (m)")
        ax.set_xlabel("generation")
        ax.grid(alpha=0.3)
    for ax in axes[len(counts):]:
        ax.set_axis_off()
    if not counts:
        no_data(axes[0], "no counts chosen")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(6, len(labels) or 1),
               fontsize=8)  # fmt: skip
    fig.suptitle("Convergence: lowest average PEB per generation")
    return fig


def elite_history(histories: Mapping[str, History], threshold_m: float | None = None) -> Figure:
    """The elite's HAPS count, average PEB (with tau dashed) and average GDOP per generation."""
    fig = new_figure(9.0, 7.5)
    axes = fig.subplots(3, 1, sharex=True)
    panels = (("elite_count", "elite count"), ("elite_peb_m", "elite PEB (m)"),
              ("elite_gdop", "elite GDOP"))  # fmt: skip
    for ax, (key, name) in zip(axes, panels, strict=True):
        for i, (label, history) in enumerate(histories.items()):
            drawstyle = "steps-post" if key == "elite_count" else "default"
            ax.plot(_generations(history), _column(history, key), color=colour(i), label=label,
                    drawstyle=drawstyle, marker=".", ms=3)  # fmt: skip
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    if threshold_m is not None:
        axes[1].axhline(threshold_m, color="k", ls="--", lw=0.8, label="tau")
    axes[-1].set_xlabel("generation")
    axes[0].legend(fontsize=8)
    fig.suptitle("Elite per generation")
    return fig


def runtime_history(histories: Mapping[str, History]) -> Figure:
    """Each solver's cumulative run time (its own clock) after every generation."""
    fig = new_figure(8.0, 4.5)
    ax = fig.add_subplot()
    for i, (label, history) in enumerate(histories.items()):
        ax.plot(_generations(history), _column(history, "runtime_s"), color=colour(i),
                label=label, marker=".", ms=3)  # fmt: skip
    ax.set_xlabel("generation")
    ax.set_ylabel("cumulative run time (s)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Run time per generation")
    return fig
