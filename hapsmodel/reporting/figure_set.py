"""The report's figures: each made when its data is there, else listed as skipped with the
reason (e.g. no generation history for greedy or the SDP relaxation)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from hapsmodel import figures
from hapsmodel.reporting.inputs import ReportInputs
from hapsmodel.reporting.selection import Selection

__all__ = ["FIGURE_FILES", "ReportFigure", "Skipped", "make_figures"]


@dataclass(frozen=True)
class ReportFigure:
    """One figure of a report: its file name, title, caption and the Figure."""

    file: str
    title: str
    caption: str
    figure: Figure


@dataclass(frozen=True)
class Skipped:
    """A figure the report could not make, and why."""

    file: str
    title: str
    reason: str


FIGURE_FILES = (
    "city_map.png", "peb_map.png", "satellite_tracks.png", "skyplots.png", "pareto_fronts.png",
    "convergence.png", "elite_history.png", "runtime.png", "day_curves.png", "reductions.png",
    "peb_cdf.png",
)  # fmt: skip
"""Every figure a report can hold, in report order."""

_NO_FRONT = "no solver's Pareto set holds a feasible configuration"


def _history_note(chosen: Selection) -> str:
    if not chosen.without_history:
        return ""
    return f" Not shown (no generation history): {', '.join(chosen.without_history)}."


def _specs(data: ReportInputs, chosen: Selection, summary: dict[str, Any]) -> list[tuple]:
    """(file, title, caption, reason it cannot be made or "", maker) of every figure."""
    p, s = data.problem, data.scenario
    tau = float(p.threshold_m)
    elite = chosen.elite
    elite_label = "" if elite is None else f"(elite, {elite[0]})"
    no_history = ("no solver of the inputs has a generation history (" +
                  ", ".join(chosen.without_history) + " run steps of another kind)")  # fmt: skip
    hist = "" if chosen.histories else no_history
    front = "" if chosen.front_counts else _NO_FRONT
    sky = {
        label: {n: (c.az_deg, c.el_deg) for n, c in by_count.items()}
        for label, by_count in chosen.best.items()
    }
    day = {f"{n} HAPS ({label})": c.ecef_m for n, (label, c) in _best_at(chosen).items()}
    return [
        ("city_map.png", "City model", "Building footprints shaded by height, the street "
         "receivers (ROI in orange) and the region centre.", "", lambda: figures.city_map(s)),
        ("peb_map.png", "PEB per receiver with the elite", "Left: each ROI receiver's PEB "
         f"(mean over the {p.snapshot_indices.size} snapshots) with the elite configuration "
         f"{elite_label}; right: its reduction against the satellites alone. Arrows point to "
         "the HAPS (azimuth), labelled with their elevation.", "" if elite else _NO_FRONT,
         lambda: figures.peb_maps(s, p, elite[1].ecef_m, elite_label)),
        ("satellite_tracks.png", "Satellite sky tracks", "The GPS satellites' tracks over the "
         "day seen from the region centre; dashed: the elevation mask.", "",
         lambda: figures.satellite_tracks(s)),
        ("skyplots.png", "HAPS configurations per count", "Each solver's best configuration "
         "per HAPS count in azimuth/elevation from the centre; red rings: HAPS within "
         f"{figures.sky.OVERLAP_DEG:g} deg of another.", front,
         lambda: figures.configuration_skyplots(sky, chosen.front_counts,
                                                p.elevation_mask_deg)),
        ("pareto_fronts.png", "Pareto fronts", "Average PEB of the best configuration per "
         "count, median over seeds (bars: min..max), with the satellites alone and tau.", front,
         lambda: figures.pareto_fronts(summary)),
        ("convergence.png", "Convergence", "Lowest average PEB on the front per generation at "
         f"{_counts(chosen)} HAPS (lowest seed of each solver)." + _history_note(chosen), hist,
         lambda: figures.convergence(chosen.histories, chosen.counts, tau)),
        ("elite_history.png", "Elite per generation", "The elite's count, average PEB and "
         "GDOP per generation." + _history_note(chosen), hist,
         lambda: figures.elite_history(chosen.histories, tau)),
        ("runtime.png", "Run time", "Each solver's cumulative run time per generation."
         + _history_note(chosen), hist, lambda: figures.runtime_history(chosen.histories)),
        ("day_curves.png", "Average PEB over the day", "Average PEB over the ROI at every "
         f"epoch for the best configuration at {_counts(chosen)} HAPS; triangles: the "
         "objective's snapshots.", front, lambda: figures.day_curves(p, day)),
        ("reductions.png", "Day reductions vs satellites alone", "Reductions of the day's mean, "
         "STD, RMS and CV of the average PEB per count (median over seeds).", front,
         lambda: figures.reduction_bars(summary)),
        ("peb_cdf.png", "CDF of the per-receiver PEB", "Share of ROI receivers whose PEB (mean "
         "over the snapshots) is at most x, satellites alone and with the elite "
         f"{elite_label}.", "" if elite else _NO_FRONT, lambda: _cdf(data, chosen)),
    ]


def _counts(chosen: Selection) -> str:
    return ", ".join(map(str, chosen.counts)) or "no"


def _best_at(chosen: Selection) -> dict[int, tuple[str, Any]]:
    """Per chosen count, the lowest-PEB configuration of any solver and its label."""
    out: dict[int, tuple[str, Any]] = {}
    for label, by_count in chosen.best.items():
        for n in chosen.counts:
            c = by_count.get(n)
            if c is not None and (n not in out or c.avg_peb_m < out[n][1].avg_peb_m):
                out[n] = (label, c)
    return dict(sorted(out.items()))


def _cdf(data: ReportInputs, chosen: Selection) -> Figure:
    label, elite = chosen.elite
    sat_m, haps_m = figures.receiver_peb_m(data.problem, [np.zeros((0, 3)), elite.ecef_m])
    curves = {"satellites alone": sat_m, f"elite: {elite.count} HAPS ({label})": haps_m}
    return figures.peb_cdf(curves, float(data.problem.threshold_m))


def make_figures(
    data: ReportInputs, chosen: Selection, summary: dict[str, Any]
) -> tuple[list[ReportFigure], list[Skipped]]:
    """Every figure the data allows, and the skipped ones with their reasons.

    ``summary`` is the report's scenario entry of
    :func:`~hapsmodel.results.comparison.comparison_summary`.
    """
    made, skipped = [], []
    for file, title, caption, reason, maker in _specs(data, chosen, summary):
        if reason:
            skipped.append(Skipped(file, title, reason))
        else:
            made.append(ReportFigure(file, title, caption, maker()))
    return made, skipped
