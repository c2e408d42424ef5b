"""Figures of a comparison's tables: the Pareto fronts (average PEB per HAPS count for every
solver, with the satellites alone and tau) and the day reductions against the satellites
alone per count.

Both take one scenario-and-preset entry of :func:`hapsmodel.results.comparison.comparison_summary`
(``summary["scenarios"][i]``): medians over seeds, min..max as error bars.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from hapsmodel.figures.common import colour, new_figure

__all__ = ["REDUCTION_METRICS", "pareto_fronts", "reduction_bars", "solver_label"]

REDUCTION_METRICS = (
    ("day_mean_reduction_pct", "mean"),
    ("day_std_reduction_pct", "STD"),
    ("day_rms_reduction_pct", "RMS"),
    ("day_cv_reduction_pct", "CV"),
)
"""The day reductions (summary metric, label) the bars show."""


def solver_label(group: dict[str, Any]) -> str:
    """A solver entry's name, with its crossover threshold when it has one."""
    return group["solver"] if group["dth"] is None else f"{group['solver']} dth {group['dth']:g}"


def _series(group: dict[str, Any], metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Counts, medians and (below, above) error bars of one metric of a solver entry."""
    counts = sorted(n for n, f in group["counts"].items() if f[metric] is not None)
    figures = [group["counts"][n][metric] for n in counts]
    median = np.array([f["median"] for f in figures], float)
    errors = np.array([[f["median"] - f["min"] for f in figures],
                       [f["max"] - f["median"] for f in figures]], float)  # fmt: skip
    return np.array(counts, int), median, errors.reshape(2, -1)


def pareto_fronts(scenario_summary: dict[str, Any]) -> Figure:
    """Average PEB (on the problem's snapshots) of the best configuration per HAPS count, one
    line per solver (median over seeds, min..max bars), with the satellite-only average PEB
    and the elite threshold tau as horizontal lines."""
    s = scenario_summary
    fig = new_figure(9.0, 5.2)
    ax = fig.add_subplot()
    width = 0.5 / max(1, len(s["solvers"]))
    for i, group in enumerate(s["solvers"]):
        counts, median, errors = _series(group, "avg_peb_m")
        shift = (i - (len(s["solvers"]) - 1) / 2) * width * 0.5
        ax.errorbar(counts + shift, median, yerr=errors, marker="o", ms=4, capsize=2,
                    color=colour(i), label=solver_label(group))  # fmt: skip
    sat = s["sat_only"]["avg_peb_m"]
    if np.isfinite(sat):
        ax.axhline(sat, color="0.3", ls=":", label=f"satellites alone ({sat:.1f} m)")
    ax.axhline(s["threshold_m"], color="k", ls="--", lw=1, label=f"tau ({s['threshold_m']:g} m)")
    ax.set_xticks(range(s["n_min"], s["n_max"] + 1))
    ax.set_xlabel("HAPS count")
    ax.set_ylabel("average PEB (m)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.set_title(f"Pareto fronts: {s['scenario']}, {s['errors']} errors "
                 f"({s['snapshots']} snapshots)")  # fmt: skip
    ax.legend(fontsize=8)
    return fig


def reduction_bars(scenario_summary: dict[str, Any]) -> Figure:
    """Bars of the day's mean, STD, RMS and CV reductions (percent, positive = better) of the
    best configuration per count against the satellites alone, one bar per solver."""
    s = scenario_summary
    fig = new_figure(11.0, 6.5)
    axes = fig.subplots(2, 2, sharex=True).ravel()
    solvers = s["solvers"]
    width = 0.8 / max(1, len(solvers))
    for ax, (metric, name) in zip(axes, REDUCTION_METRICS, strict=True):
        for i, group in enumerate(solvers):
            counts, median, errors = _series(group, metric)
            offset = (i - (len(solvers) - 1) / 2) * width
            ax.bar(counts + offset, median, width, yerr=errors, capsize=1.5, color=colour(i),
                   label=solver_label(group))  # fmt: skip
        ax.axhline(0, color="k", lw=0.8)
        ax.set_title(f"{name} reduction")
        ax.set_ylabel("%")
        ax.grid(axis="y", alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel("HAPS count")
        ax.set_xticks(range(s["n_min"], s["n_max"] + 1))
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(6, len(labels) or 1),
               fontsize=8)  # fmt: skip
    fig.suptitle(f"Day statistics vs satellites alone ({s['epochs']} epochs)")
    return fig
