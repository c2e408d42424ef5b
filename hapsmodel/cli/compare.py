"""``hapsmodel compare``: the solver-comparison matrix and its summary tables.

Every cell (scenario x problem settings x solver x crossover threshold x seed; every setting
flag may be repeated, and the matrix runs the product of the values) is one solver run. This
module declares the command and its options only; the work is in
:mod:`hapsmodel.cli.compare_run`, imported when the command runs.
"""

from __future__ import annotations

from typing import Any

import click

from hapsmodel.cli.common import executor_options, grid_options, verbosity_options
from hapsmodel.cli.compare_options import DTH_SYNTAX, option_values, split_values, thresholds
from hapsmodel.cli.problem_options import SETTING_FLAGS, setting_options
from hapsmodel.cli.solve import DEFAULT_SOLVERS_TEXT

__all__ = ["compare"]


@click.command()
@click.argument("scenario_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "--solver",
    "solvers",
    multiple=True,
    callback=split_values,
    metavar="NAME",
    help=(
        f"Solver to compare (repeat, or a comma list; default {DEFAULT_SOLVERS_TEXT}); an "
        "unknown name lists the installed ones."
    ),
)
@click.option("--seeds", type=int, default=5, show_default=True, help="Seeds 0..K-1 per cell.")
@click.option(
    "--errors",
    multiple=True,
    callback=split_values,
    metavar="PRESET",
    help="Error-model preset (repeat, or a comma list; default each scenario's).",
)
@click.option(
    "--dth",
    multiple=True,
    callback=thresholds,
    metavar="D",
    help="Crossover-assignment thresholds d_th in [0, 1] to sweep (asdnsga2's d_dec_th and "
    f"d_obj_th, nsga3's d_dec_th), e.g. {DTH_SYNTAX}; default the solvers' 0.5.",
)
@click.option("--generations", type=int, help="Generations of every solver that has them.")
@click.option("--pop-size", type=int, help="Population size of every solver that has one.")
@grid_options
@click.option(
    "--option",
    multiple=True,
    callback=option_values,
    metavar="KEY=VALUE",
    help="Any other solver option, for every solver that takes it (repeat), e.g. "
    "coarse_az_step_deg=30 or max_evaluations=5000.",
)
@setting_options(tuple(n for n in SETTING_FLAGS if n != "errors"), sweep=True)
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(file_okay=False),
    metavar="DIR",
    help="Folder of the comparison: cells/*.h5, summary.csv, summary.md (created if absent).",
)
@click.option(
    "--dry-run",
    is_flag=True,
    help="Check the inputs and options and print the cells; run nothing, write nothing.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@executor_options
@verbosity_options
def compare(scenario_files: tuple[str, ...], output: str, as_json: bool, **given: Any) -> None:
    """Compare solvers over scenarios, problem settings, thresholds and seeds.

    Every cell - scenario x settings x solver x dth x seed - is one run, where the settings
    are the product of the values of every repeated setting flag (--errors, --objective,
    --haps-clock, --haps-availability, --snapshots, --threshold-m, --n-min, --n-max); its
    result file is
    saved in DIR/cells as it finishes, and DIR/summary.csv and DIR/summary.md hold, per solver
    and HAPS count, the best configuration's average PEB and day statistics, and per solver
    the hypervolume, evaluations and wall time: medians and min..max over seeds (see
    docs/compare.md). Solver options go to every solver that takes them.

    Running the command again skips the finished cells. A failed cell is reported and the
    others go on; the exit code is then 2 (also for bad input, before anything runs).
    """
    from hapsmodel.cli.compare_run import run_compare

    run_compare(scenario_files, output, as_json, given)
