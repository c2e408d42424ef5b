"""``hapsmodel info``: summarize a scenario or a result file."""

from __future__ import annotations

from pathlib import Path

import click

from hapsmodel.cli.common import echo_summary, verbosity_options
from hapsmodel.exceptions import DataFileError

__all__ = ["info"]


@click.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@verbosity_options
def info(file: str, as_json: bool) -> None:
    """Summarize a scenario (or result) file."""
    # imported here, so `hapsmodel info --help` starts without the numerical stack
    from hapsmodel.files.hdf5 import read_kind
    from hapsmodel.files.result_file import RESULT_KIND
    from hapsmodel.files.scenario_file import SCENARIO_KIND
    from hapsmodel.results.result import read_results
    from hapsmodel.results.summaries import (
        format_result_summary,
        format_scenario_summary,
        result_summary,
        scenario_summary,
    )
    from hapsmodel.scenario.scenario import Scenario

    path = Path(file)
    kind = read_kind(path)
    if kind == RESULT_KIND:
        echo_summary(result_summary(read_results(path)), as_json, format_result_summary)
    elif kind == SCENARIO_KIND:
        echo_summary(scenario_summary(Scenario.load(path)), as_json, format_scenario_summary)
    else:
        raise DataFileError(f"{path} holds {kind!r}, which this hapsmodel cannot summarize yet")
