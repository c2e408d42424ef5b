"""The tables of a solver comparison: ``summary.csv`` (one figure per row) and ``summary.md``.

Both are made from :func:`hapsmodel.results.comparison.comparison_summary` and written atomically
(:func:`write_summary`). The CSV has the columns :data:`CSV_COLUMNS`: for every scenario and
preset, rows of solver ``satellites`` (HAPS count 0: the satellites alone), ``reference``
(the hypervolume's reference point: its count and average PEB) and then every solver and
threshold - a row per HAPS count and figure of :data:`~hapsmodel.results.comparison.COUNT_METRICS`
and a row (empty count) per figure of :data:`~hapsmodel.results.comparison.SOLVER_METRICS` - each
with its median, smallest and largest value over the seeds and the number of seeds behind
it; ``failed`` counts the solver's failed cells. The Markdown file holds the same figures as
tables (median, with min..max in brackets) and lists the failed cells.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from hapsmodel.files.atomic import atomic_write_text
from hapsmodel.results.comparison import COUNT_METRICS, SOLVER_METRICS

__all__ = [
    "CSV_COLUMNS",
    "csv_columns",
    "format_summary_csv",
    "format_summary_markdown",
    "setting_columns",
    "write_summary",
]

CSV_COLUMNS: tuple[str, ...] = (
    "scenario",
    "errors",
    "solver",
    "dth",
    "n_haps",
    "metric",
    "median",
    "min",
    "max",
    "seeds",
    "failed",
)

_SAT_METRICS = ("avg_peb_m", "objective_m", "day_mean_m", "day_std_m", "day_rms_m", "day_cv")
_DAY_HEADERS = (
    "avg PEB (m)",
    "objective (m)",
    "day mean (m)",
    "day STD (m)",
    "day RMS (m)",
    "day CV",
    "mean red. (%)",
    "STD red. (%)",
    "RMS red. (%)",
    "CV red. (%)",
)


def _dth(value: float | None) -> str:
    """A threshold as in the cell's file name (the shortest text that reads back the same)."""
    return "" if value is None else repr(float(value))


def setting_columns(summary: dict[str, Any]) -> list[str]:
    """The swept settings of a comparison other than the preset (columns after ``errors``),
    in the order the cells name them."""
    names: dict[str, None] = {}
    for s in summary["scenarios"]:
        names.update(dict.fromkeys(s["settings"]))
    return list(names)


def csv_columns(summary: dict[str, Any]) -> list[str]:
    """The columns of ``summary.csv``: :data:`CSV_COLUMNS` with a column per swept setting
    after ``errors``."""
    return [*CSV_COLUMNS[:2], *setting_columns(summary), *CSV_COLUMNS[2:]]


def _csv_rows(summary: dict[str, Any]) -> list[list[Any]]:
    """Every figure of a summary as a CSV row (:func:`csv_columns`)."""
    rows: list[list[Any]] = []
    swept = setting_columns(summary)
    for s in summary["scenarios"]:
        key = [s["scenario"], s["errors"], *(s["settings"].get(name, "") for name in swept)]
        for metric in _SAT_METRICS:
            rows.append([*key, "satellites", "", 0, metric, *_exact(s["sat_only"][metric])])
        ref = s["hv_reference"]
        rows.append(
            [*key, "reference", "", ref["n_haps"], "objective_m", *_exact(ref["objective_m"])]
        )
        for g in s["solvers"]:
            head = [*key, g["solver"], _dth(g["dth"])]
            for n, figures in g["counts"].items():
                for metric in COUNT_METRICS:
                    rows.append([*head, n, metric, *_values(figures[metric]), g["failed"]])
            for metric in SOLVER_METRICS:
                rows.append([*head, "", metric, *_values(g[metric]), g["failed"]])
    return rows


def _exact(value: float) -> list[Any]:
    """A figure without spread (no seeds behind it): median, min and max all ``value``."""
    return [value, value, value, "", ""]


def _values(figure: dict[str, Any] | None) -> list[Any]:
    """Median, min, max and seeds of a figure (empty values and 0 seeds for none)."""
    if figure is None:
        return ["", "", "", 0]
    return [figure["median"], figure["min"], figure["max"], figure["seeds"]]


def format_summary_csv(summary: dict[str, Any]) -> str:
    """The text of ``summary.csv`` (see the module notes); floats at full precision."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(csv_columns(summary))
    writer.writerows(_csv_rows(summary))
    return out.getvalue()


def _cell(figure: dict[str, Any] | None, digits: int = 3) -> str:
    """``median (min..max)``, or ``-`` for no value."""
    if figure is None:
        return "-"
    median, lo, hi = (f"{figure[k]:.{digits}f}" for k in ("median", "min", "max"))
    return median if lo == hi else f"{median} ({lo}..{hi})"


def _table(headers: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table's lines."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _scenario_lines(s: dict[str, Any]) -> list[str]:
    """The Markdown section of one scenario and preset."""
    sat, ref = s["sat_only"], s["hv_reference"]
    counts = list(range(s["n_min"], s["n_max"] + 1))
    swept = "".join(f", {name} {value}" for name, value in s["settings"].items())
    lines = [
        f"## {s['scenario']}, {s['errors']} errors{swept}",
        "",
        f"Problem: {s['problem']}; values over {s['snapshots']} snapshots "
        f"({s['snapshots_rule']}); day statistics over {s['epochs']} epochs.",
        "",
        f"Satellites alone: average PEB {sat['avg_peb_m']:.3f} m, objective "
        f"{sat['objective_m']:.3f} m; over the day mean "
        f"{sat['day_mean_m']:.3f} m, STD {sat['day_std_m']:.3f} m, RMS {sat['day_rms_m']:.3f} m, "
        f"CV {sat['day_cv']:.3f}.",
        "",
        f"Hypervolume of the (HAPS count, objective) front: reference point "
        f"({ref['n_haps']} HAPS, {ref['objective_m']:.3f} m: {ref['source']}), divided by the "
        f"area of [{s['n_min']}, {ref['n_haps']}] HAPS x [0, {ref['objective_m']:.3f}] m.",
        "",
        "### Average PEB of the best configuration per HAPS count (m)",
        "",
    ]
    rows = [
        [g["solver"], _dth(g["dth"]) or "-"]
        + [_cell(g["counts"][n]["avg_peb_m"] if n in g["counts"] else None) for n in counts]
        for g in s["solvers"]
    ]
    lines += _table(["solver", "dth", *map(str, counts)], rows)
    lines += ["", "### Day statistics of the best configuration per HAPS count", ""]
    rows = []
    for g in s["solvers"]:
        for n, figures in g["counts"].items():
            seeds = figures["avg_peb_m"]["seeds"]
            values = [_cell(figures[m], 1 if m.endswith("_pct") else 3) for m in COUNT_METRICS]
            rows.append([g["solver"], _dth(g["dth"]) or "-", str(n), str(seeds), *values])
    lines += _table(["solver", "dth", "HAPS", "seeds", *_DAY_HEADERS], rows)
    lines += ["", "### Per solver", ""]
    rows = [
        [
            g["solver"],
            _dth(g["dth"]) or "-",
            str(g["seeds"]),
            str(g["failed"]),
            _cell(g["hypervolume"], 4),
            _cell(g["n_evaluations"], 0),
            _cell(g["wall_time_s"], 2),
        ]
        for g in s["solvers"]
    ]
    lines += _table(
        ["solver", "dth", "seeds", "failed", "hypervolume", "evaluations", "wall time (s)"], rows
    )
    return lines


def _overview_lines(summary: dict[str, Any], swept: list[str]) -> list[str]:
    """A table of every section's solvers with a column per swept setting: the objective's
    best value at each count and the hypervolume (medians over seeds)."""
    counts = sorted({n for s in summary["scenarios"] for g in s["solvers"] for n in g["counts"]})
    rows = []
    for s in summary["scenarios"]:
        for g in s["solvers"]:
            values = [_cell(g["counts"][n]["objective_m"]) if n in g["counts"] else "-"
                      for n in counts]  # fmt: skip
            rows.append([s["scenario"], s["errors"], *(s["settings"].get(n, "") for n in swept),
                         g["solver"], _dth(g["dth"]) or "-", *values,
                         _cell(g["hypervolume"], 4)])  # fmt: skip
    headers = ["scenario", "errors", *swept, "solver", "dth", *map(str, counts), "hypervolume"]
    return [
        "## Overview",
        "",
        "The objective's value of the best configuration per HAPS count (m) and the "
        "hypervolume, for every swept setting.",
        "",
        *_table(headers, rows),
    ]


def format_summary_markdown(summary: dict[str, Any]) -> str:
    """The text of ``summary.md`` (see the module notes)."""
    cells = summary["cells"]
    lines = [
        "# Solver comparison",
        "",
        f"{cells['total']} cells: {cells['completed']} completed, {cells['failed']} failed. "
        f"Each figure is the median over seeds, with its spread ({summary['spread']}) in "
        "brackets when the seeds differ. dth is the crossover-assignment threshold the cells "
        "set (-: the solver's default, or a solver without one).",
    ]
    swept = setting_columns(summary)
    if swept:
        lines += ["", *_overview_lines(summary, swept)]
    for s in summary["scenarios"]:
        lines += ["", *_scenario_lines(s)]
    if summary["failures"]:
        lines += ["", "## Failed cells", ""]
        rows = [
            [f["scenario"], f["errors"], *(f["settings"].get(n, "") for n in swept), f["solver"],
             _dth(f["dth"]) or "-", str(f["seed"]), " ".join(f["error"].replace("|", "/").split())]
            for f in summary["failures"]
        ]  # fmt: skip
        lines += _table(["scenario", "errors", *swept, "solver", "dth", "seed", "error"], rows)
    return "\n".join(lines) + "\n"


def write_summary(folder: Path, summary: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``summary.md`` into ``folder``, each atomically.

    Raises
    ------
    DataFileError
        If the folder refuses the write.
    """
    paths = folder / "summary.csv", folder / "summary.md"
    atomic_write_text(paths[0], format_summary_csv(summary))
    atomic_write_text(paths[1], format_summary_markdown(summary))
    return paths
