"""Figures of PEB statistics: the average PEB over the day for chosen configurations (the
worst snapshots marked) and the distribution (CDF) of the per-receiver PEB."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from hapsmodel.figures.common import colour, new_figure
from hapsmodel.model.day import day_statistics
from hapsmodel.model.problem import PlacementProblem

__all__ = ["day_curves", "peb_cdf"]


def day_curves(problem: PlacementProblem, configurations: Mapping[str, ArrayLike]) -> Figure:
    """The average PEB over the ROI at every epoch of the scenario (97 over a sidereal day by
    default) for each configuration and for the satellites alone; the problem's snapshots
    (the worst ones by default) are marked on the satellite-only curve.

    Parameters
    ----------
    problem : PlacementProblem
    configurations : mapping of str -> array_like (n, 3)
        Label -> ECEF metres of the HAPS.
    """
    epochs_s = problem.scenario.epochs_unix_s
    hours = (epochs_s - epochs_s[0]) / 3600.0
    fig = new_figure(10.0, 5.0)
    ax = fig.add_subplot()
    sat = day_statistics(problem, np.zeros((0, 3)))
    ax.plot(hours, sat.per_epoch_m, color="0.3", lw=1.5,
            label=f"satellites alone (mean {sat.mean_m:.1f} m)")  # fmt: skip
    worst = problem.snapshot_indices
    ax.scatter(hours[worst], sat.per_epoch_m[worst], marker="v", s=45, color="red", zorder=4,
               label=f"snapshots of the objective ({worst.size})")  # fmt: skip
    for i, (label, config) in enumerate(configurations.items()):
        day = day_statistics(problem, config)
        ax.plot(hours, day.per_epoch_m, color=colour(i), lw=1.2,
                label=f"{label} (mean {day.mean_m:.1f} m, CV {day.cv:.3f})")  # fmt: skip
        ax.scatter(hours[worst], day.per_epoch_m[worst], marker="v", s=18, color=colour(i))
    ax.set_xlabel("hours from the first epoch")
    ax.set_ylabel("average PEB over the ROI (m)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"Average PEB over the day ({epochs_s.size} epochs)")
    return fig


def peb_cdf(per_receiver_m: Mapping[str, ArrayLike], threshold_m: float | None = None) -> Figure:
    """Empirical CDF of the per-receiver PEB (each receiver's mean over the snapshots), one
    curve per configuration; receivers with an infinite PEB stay at the top (the curve ends
    below 1).

    Parameters
    ----------
    per_receiver_m : mapping of str -> array_like (R,)
        Label -> PEB of each ROI receiver in metres.
    threshold_m : float, optional
        Tau, drawn dashed.
    """
    fig = new_figure(8.0, 4.8)
    ax = fig.add_subplot()
    for i, (label, values) in enumerate(per_receiver_m.items()):
        peb_m = np.sort(np.asarray(values, float))
        share = np.arange(1, peb_m.size + 1) / peb_m.size
        finite = np.isfinite(peb_m)
        median = float(np.median(peb_m))
        ax.step(peb_m[finite], share[finite], where="post",
                color="0.3" if i == 0 else colour(i - 1),
                label=f"{label} (median {median:.1f} m)")  # fmt: skip
    if threshold_m is not None:
        ax.axvline(threshold_m, color="k", ls="--", lw=0.8, label=f"tau ({threshold_m:g} m)")
    ax.set_xlabel("PEB of a receiver, mean over the snapshots (m)")
    ax.set_ylabel("share of ROI receivers")
    ax.set_ylim(0, 1.02)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("CDF of the per-receiver PEB")
    return fig
