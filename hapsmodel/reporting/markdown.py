"""The text of ``report.md``: what was reported, the figures (as image links) with their
captions, the skipped figures and why, and the comparison's tables."""

from __future__ import annotations

from typing import Any

from hapsmodel.reporting.figure_set import ReportFigure, Skipped
from hapsmodel.reporting.inputs import ReportInputs
from hapsmodel.results.comparison_report import format_summary_markdown
from hapsmodel.results.plan import Plan
from hapsmodel.results.summaries import plan_headline

__all__ = ["report_markdown"]


def _tables(summary: dict[str, Any]) -> list[str]:
    """The comparison's Markdown tables, their headings one level down."""
    lines = []
    for line in format_summary_markdown(summary).splitlines():
        if line.startswith("# "):
            line = "## Tables"
        elif line.startswith("#"):
            line = "#" + line
        lines.append(line)
    return lines


def _beyond(data: ReportInputs) -> list[str]:
    """Each run's elite beyond the method: HPEB, VPEB and the average PEB with one HAPS down."""
    rows = []
    for cell in data.cells:
        if cell.result is None or cell.result.elite is None:
            continue
        best = cell.result.configuration(cell.result.elite.index)
        b = data.problem.robustness(best.ecef_m)
        n1 = b["n_minus_1"] or {"worst_m": float("nan"), "mean_m": float("nan")}
        rows.append(
            f"| {cell.solver} | {cell.seed} | {best.count} | {best.avg_peb_m:.3f} | "
            f"{b['hpeb_m']:.3f} | {b['vpeb_m']:.3f} | {n1['worst_m']:.3f} | {n1['mean_m']:.3f} |"
        )
    if not rows:
        return []
    return [
        "## Beyond the method",
        "",
        "Each run's elite: its objective value, average horizontal and vertical bounds, and the "
        "average 3D PEB with one HAPS down (worst and mean over the HAPS), in metres over the "
        f"problem's {data.problem.snapshot_indices.size} snapshots. Objective: "
        f"{data.problem.objective.describe()}.",
        "",
        "| solver | seed | HAPS | objective | HPEB | VPEB | one down, worst | one down, mean |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def _plan_lines(plan: Plan | None) -> list[str]:
    """The recommended plan: one sentence and a table of where its HAPS fly."""
    if plan is None:
        return ["", "## Recommended plan", "", "No run holds a configuration: there is no plan."]
    rows = []
    for k, h in enumerate(plan.haps):
        d = h.to_dict()
        far = "-" if h.distance_m is None else f"{h.distance_m / 1e3:.2f}"
        bearing = "-" if h.bearing_deg is None else f"{h.bearing_deg:.1f}"
        rows.append(
            f"| {k + 1} | {d['lat']} | {d['lon']} | {h.alt_m:.1f} | {far} | {bearing} | "
            f"{h.az_deg:.2f} | {h.el_deg:.2f} |"
        )
    return [
        "",
        "## Recommended plan",
        "",
        f"**{plan_headline(plan.to_dict())}.**",
        "",
        "| HAPS | latitude | longitude | altitude (m) | from centre (km) | bearing (deg) | "
        "az (deg) | el (deg) |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]


def _head(data: ReportInputs) -> list[str]:
    p = data.problem
    solvers = sorted({c.solver for c in data.cells})
    sources = ", ".join(f"`{path}`" for path in data.sources[:6])
    more = f" and {len(data.sources) - 6} more" if len(data.sources) > 6 else ""
    lines = [
        "# hapsmodel report",
        "",
        f"Runs: {len(data.cells)} ({', '.join(solvers)}) from {sources}{more}.",
        "",
        f"Scenario: `{data.scenario_path}` ({data.scenario.n_receivers} receivers, "
        f"{int(data.scenario.roi.sum())} in the ROI, {data.scenario.epochs_unix_s.size} epochs). "
        f"Problem: {p.settings.describe()}; {p.snapshot_indices.size} snapshots.",
    ]
    for warning in data.warnings:
        lines += ["", f"**Warning:** {warning}"]
    return lines


def report_markdown(
    data: ReportInputs,
    made: list[ReportFigure],
    skipped: list[Skipped],
    summary: dict[str, Any],
    plan: Plan | None = None,
) -> str:
    """The text of ``report.md``; images are linked by file name (beside the report). The
    recommended ``plan`` (the decision rule over every run's best configurations) comes
    first, as ``hapsmodel info`` states it."""
    lines = [*_head(data), *_plan_lines(plan), "", "## Figures"]
    for fig in made:
        lines += ["", f"### {fig.title}", "", f"![{fig.title}]({fig.file})", "", fig.caption]
    if skipped:
        lines += ["", "## Skipped figures", ""]
        lines += [f"* {s.title} (`{s.file}`): {s.reason}." for s in skipped]
    lines += ["", *_beyond(data), *_tables(summary)]
    return "\n".join(lines) + "\n"
