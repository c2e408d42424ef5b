"""``hapsmodel export``: write a solve's plan as GeoJSON, KML, CZML or CSV.

The library (:mod:`hapsmodel.exports`) builds and writes the export; this command finds and
checks the scenario, checks the output before any work, and prints what it wrote.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from hapsmodel.cli.common import check_output, check_writable_folder, verbosity_options, warn
from hapsmodel.files.paths import RESULT_INPUT, check_present

if TYPE_CHECKING:
    from hapsmodel.exports.plan import ExportPlan

__all__ = ["FORMAT_NAMES", "export"]

FORMAT_NAMES = ("geojson", "kml", "czml", "csv")
"""The formats ``--format`` offers (:data:`hapsmodel.exports.FORMATS`, kept equal by a test)."""


@click.command()
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(FORMAT_NAMES),
    help="Output format (default: from the output's suffix).",
)
@click.option(
    "--solver",
    metavar="NAME",
    help="Solver whose plan to export (default: the recommended plan's, the plan `hapsmodel "
    "info` states first).",
)
@click.option(
    "--count",
    "counts",
    type=int,
    multiple=True,
    metavar="N",
    help="Export the best Pareto member with N HAPS (repeat for several; default the elite).",
)
@click.option("--all-counts", is_flag=True, help="Export every member of the Pareto set.")
@click.option(
    "--scenario",
    type=click.Path(dir_okay=False),
    metavar="PATH",
    help="Scenario file of the run (default the recorded name beside RESULT_FILE or here).",
)
@click.option("--force", is_flag=True, help="Export with a scenario whose SHA-256 differs (warns).")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="Output file (default <result stem><suffix of the format> in the current folder).",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
@verbosity_options
def export(
    result_file: str,
    fmt: str | None,
    solver: str | None,
    counts: tuple[int, ...],
    all_counts: bool,
    scenario: str | None,
    force: bool,
    output: str | None,
    overwrite: bool,
    as_json: bool,
) -> None:
    """Export HAPS positions, ROI receivers coloured by PEB and the region center for QGIS
    (geojson), Google Earth (kml), Cesium (czml) or a spreadsheet (csv)."""
    result_path = Path(result_file)
    check_present(Path(result_file), *RESULT_INPUT)  # before the numerical stack loads
    # imported here, so `hapsmodel export --help` starts without the numerical stack
    from hapsmodel.exports import FORMATS, build_plan, format_for, write_export
    from hapsmodel.results.result import read_results
    from hapsmodel.results.scenario_match import check_scenario_sha, find_scenario
    from hapsmodel.scenario.scenario import Scenario

    fmt = format_for(fmt, output)
    out = Path(output) if output else Path.cwd() / f"{result_path.stem}{FORMATS[fmt][0]}"
    run = read_results(result_path)
    scenario_path = find_scenario(
        run.scenario_file, [result_path], scenario, [run.scenario_relpath]
    )
    check_output(out, [result_path, scenario_path], overwrite)
    check_writable_folder(out)
    warning = check_scenario_sha(scenario_path, run.scenario_sha256, force, "export")
    if warning:
        warn(warning)
    plan = build_plan(run, Scenario.load(scenario_path), solver, counts, all_counts)
    write_export(plan, out, fmt)
    if as_json:
        click.echo(json.dumps(_written(plan, out, fmt), indent=2))
        return
    shown = ", ".join(
        f"{c.configuration.count} HAPS{' (elite)' if c.elite else ''} "
        f"{c.configuration.avg_peb_m:.3f} m"
        for c in plan.configurations
    )
    click.echo(
        f"wrote {out} ({fmt}): {plan.solver} {shown}; {len(plan.receiver_ids)} ROI receivers "
        "and the region center"
    )


def _written(plan: ExportPlan, out: Path, fmt: str) -> dict[str, Any]:
    """What ``--json`` prints: the file, and each exported member's HAPS as a planner reads
    them."""
    from hapsmodel.display import latitude_text, longitude_text

    return {
        "kind": "export",
        "file": str(out),
        "format": fmt,
        "solver": plan.solver,
        "receivers": len(plan.receiver_ids),
        "members": [
            {
                "member_index": c.member_index,
                "count": c.configuration.count,
                "elite": c.elite,
                "avg_peb_m": c.configuration.avg_peb_m,
                "haps": [
                    {"lat": latitude_text(lat), "lon": longitude_text(lon), "lat_deg": lat,
                     "lon_deg": lon, "alt_m": alt}
                    for lat, lon, alt in zip(c.lat_deg.tolist(), c.lon_deg.tolist(),
                                             c.configuration.alt_m.tolist(), strict=True)
                ],
            }
            for c in plan.configurations
        ],
    }  # fmt: skip
