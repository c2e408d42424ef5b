"""``hapsmodel evaluate``: average PEB, day statistics, GDOP and constraints of a configuration."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from hapsmodel.cli.common import echo_summary, verbosity_options
from hapsmodel.cli.problem_options import setting_options, settings_given
from hapsmodel.files.paths import SCENARIO_INPUT, check_present

__all__ = ["evaluate"]


def _parse_haps(
    _ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]
) -> list[tuple[float, float, float]]:
    out = []
    for value in values:
        try:
            az_deg, el_deg, alt_m = (float(part) for part in value.split(","))
        except ValueError:
            raise click.BadParameter(
                f"{value!r} is not AZ_DEG,EL_DEG,ALT_M (three numbers), e.g. 120,45,20000"
            ) from None
        out.append((az_deg, el_deg, alt_m))
    return out


@click.command()
@click.argument("scenario_file", type=click.Path(dir_okay=False))
@click.option(
    "--haps",
    multiple=True,
    callback=_parse_haps,
    metavar="AZ_DEG,EL_DEG,ALT_M",
    help="A HAPS seen from the region center, altitude in metres (repeat for several).",
)
@setting_options(("errors", "haps_availability", "haps_clock", "snapshots", "objective"))
@click.option(
    "--drift-m",
    type=float,
    metavar="RADIUS_M",
    help="Also report the expected and worst average PEB when every HAPS drifts within a "
    "horizontal disk of this radius (docs/beyond.md).",
)
@click.option(
    "--drift-vertical-m",
    type=float,
    default=0.0,
    show_default=True,
    metavar="M",
    help="Half-width of the vertical band of the drift.",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@verbosity_options
def evaluate(
    scenario_file: str,
    haps: list[tuple[float, float, float]],
    drift_m: float | None,
    drift_vertical_m: float,
    as_json: bool,
    **given: Any,
) -> None:
    """Average PEB, day statistics, GDOP and constraint check of a HAPS configuration, with
    its horizontal/vertical bounds and the average PEB with one HAPS down.

    Without --haps it reports the satellites alone.
    """
    # imported here, so `hapsmodel evaluate --help` starts without the numerical stack

    check_present(Path(scenario_file), *SCENARIO_INPUT)  # before the numerical stack loads
    # imported here, so `hapsmodel evaluate --help` starts without the numerical stack
    from hapsmodel.model.objective.robust import Drift
    from hapsmodel.model.problem_settings import ProblemSettings
    from hapsmodel.results.summaries import evaluation_report, format_evaluation
    from hapsmodel.scenario.scenario import Scenario

    settings = ProblemSettings(**settings_given(given))
    drift = None if drift_m is None else Drift(drift_m, drift_vertical_m)
    scenario = Scenario.load(Path(scenario_file))
    report = evaluation_report(scenario, haps, settings, drift)
    echo_summary(report, as_json, format_evaluation)
