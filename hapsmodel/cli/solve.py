"""``hapsmodel solve``: run solvers side by side with progress, checkpoints, Ctrl-C and resume.

This module declares the command and its options only; the work is in
:mod:`hapsmodel.cli.solve_run`, imported when the command runs (``--help`` and option errors
start without the numerical stack).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from hapsmodel.cli.common import executor_options, grid_options, verbosity_options
from hapsmodel.cli.problem_options import setting_options
from hapsmodel.files.paths import RESULT_INPUT, SCENARIO_INPUT, check_present

__all__ = ["DEFAULT_SOLVERS_TEXT", "solve"]

DEFAULT_SOLVERS_TEXT = "asdnsga2, nsga3, mopso"
"""The default solvers as ``--help`` names them (:data:`hapsmodel.solvers.run.DEFAULT_SOLVERS`,
kept equal by a test)."""


@click.command()
@click.argument("scenario_file", type=click.Path(dir_okay=False))
@click.option(
    "--solver",
    "solvers",
    multiple=True,
    metavar="NAME",
    help=f"Solver to run (repeat for several; default {DEFAULT_SOLVERS_TEXT}); an unknown "
    "name lists the installed ones.",
)
@click.option("--generations", type=int, help="Generations of every solver that has them (200).")
@click.option("--pop-size", type=int, help="Population size, even and >= 4 (default 100).")
@click.option("--seed", type=int, help="Seed of the run, shared by every solver (default 0).")
@grid_options
@click.option(
    "--warm-start",
    type=click.Choice(["sdp"]),
    help="Seed the first population with the SDP relaxation's configurations (new runs).",
)
@click.option(
    "--shard-receivers",
    type=int,
    metavar="N",
    help="Evaluate the objective in shards of N ROI receivers on the workers (city-scale ROIs).",
)
@setting_options()
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="Result file (default <scenario stem>_result.h5 in the current folder).",
)
@click.option(
    "--checkpoint-every",
    type=int,
    metavar="N",
    help="Save the run every N steps (default 10; 0: only at the end and on Ctrl-C).",
)
@click.option(
    "--checkpoint-every-s",
    type=float,
    metavar="S",
    default=60.0,
    show_default=True,
    help="Within a long step (greedy), save the run at most every S seconds.",
)
@click.option(
    "--resume",
    type=click.Path(dir_okay=False),
    metavar="RESULT.h5",
    help="Continue the run saved in this result file (same scenario).",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing result file.")
@click.option(
    "--dry-run",
    is_flag=True,
    help="Check the inputs and options and print the plan; run nothing, write nothing.",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print the summary (the recommended plan first) as one JSON object on stdout.",
)
@executor_options
@verbosity_options
def solve(
    scenario_file: str,
    output: str | None,
    resume: str | None,
    overwrite: bool,
    as_json: bool,
    **given: Any,
) -> None:
    """Search how many HAPS to fly and where: run the solvers side by side.

    Every population-based solver starts from the same population and seed (a fair
    comparison). Progress is shown per solver; at the end the Pareto table (best average PEB
    per HAPS count) and each solver's elite are printed. Ctrl-C saves the run; --resume
    continues it.
    """
    check_present(Path(scenario_file), *SCENARIO_INPUT)  # before the numerical stack loads
    if resume is not None:
        check_present(Path(resume), *RESULT_INPUT)
    from hapsmodel.cli.solve_run import run_solve

    run_solve(scenario_file, output, resume, overwrite, as_json, given)
