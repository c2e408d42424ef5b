"""``hapsmodel report``: figures, ``report.md`` and a self-contained ``report.html`` of result
files and comparison folders (:func:`hapsmodel.reporting.make_report`)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from hapsmodel.cli.common import verbosity_options, warn
from hapsmodel.exceptions import InvalidInputError

__all__ = ["report"]


def _counts(_ctx: click.Context, _param: click.Parameter, value: str | None) -> list[int] | None:
    """``--counts 2,4`` as a list of ints."""
    if value is None:
        return None
    try:
        counts = [int(part) for part in value.split(",") if part.strip()]
    except ValueError:
        raise InvalidInputError(
            f"--counts takes HAPS counts separated by commas, such as --counts 2,4; got {value!r}"
        ) from None
    if not counts:
        raise InvalidInputError("--counts needs at least one HAPS count, such as --counts 2,4")
    return counts


@click.command()
@click.argument("inputs", nargs=-1, required=True, metavar="RESULT.h5|COMPARE_DIR...")
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path), metavar="DIR",
              help="Folder for the PNGs, report.md and report.html (created if missing).")
@click.option("--scenario", type=click.Path(path_type=Path), metavar="SCENARIO.h5",
              help="The scenario the runs were made for (default: the recorded file name, "
              "beside the inputs or in the working directory).")
@click.option("--force", is_flag=True,
              help="Report with a scenario whose SHA-256 is not the recorded one (warns).")
@click.option("--counts", callback=_counts, metavar="N,N",
              help="HAPS counts of the convergence and day figures (default: the fewest, the "
              "elite's and the most on the fronts).")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
@verbosity_options
def report(
    inputs: tuple[str, ...],
    output: Path,
    scenario: Path | None,
    force: bool,
    counts: list[int] | None,
    as_json: bool,
) -> None:
    """Write the figures, report.md and a self-contained report.html of result files
    (hapsmodel solve) and comparison folders (hapsmodel compare) into DIR."""
    from hapsmodel.reporting import make_report  # the numerical stack: only when it runs

    outcome = make_report(list(inputs), output, scenario, force, counts)
    for warning in outcome.warnings:
        warn(warning)
    pngs = [p for p in outcome.files if p.suffix == ".png"]
    if as_json:
        click.echo(json.dumps({
            "kind": "report",
            "folder": str(outcome.folder),
            "files": [str(p) for p in outcome.files],
            "skipped": [{"file": s.file, "reason": s.reason} for s in outcome.skipped],
            "warnings": list(outcome.warnings),
        }, indent=2))  # fmt: skip
        return
    for skipped in outcome.skipped:
        click.echo(f"skipped {skipped.file}: {skipped.reason}")
    click.echo(f"wrote {len(pngs)} figures, {outcome.folder / 'report.md'} and "
               f"{outcome.folder / 'report.html'}")  # fmt: skip
