"""The ``hapsmodel`` command line: one module per command, this one the group and the entry.

Commands are thin: they parse options, call the library and print its summaries
(:mod:`hapsmodel.results.summaries`); the library never imports this package.

Every :class:`~hapsmodel.exceptions.HapsmodelError` raised by a command becomes one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys

import click

from hapsmodel._version import __version__
from hapsmodel.cli.build import build
from hapsmodel.cli.compare import compare
from hapsmodel.cli.evaluate import evaluate
from hapsmodel.cli.export import export
from hapsmodel.cli.info import info
from hapsmodel.cli.report import report
from hapsmodel.cli.solve import solve
from hapsmodel.exceptions import HapsmodelError

__all__ = ["cli", "main"]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hapsmodel")
def cli() -> None:
    """Plan High-Altitude Platform Stations (HAPS) that cut the GNSS position error bound
    over a real city.

    Build a scenario once (city, receivers, skyline masks, GPS orbits, error models), then
    solve for how many HAPS to fly and where, evaluate configurations over a day, and compare
    solvers over scenarios, error presets and seeds; report runs as figures and pages.
    """


for _command in (build, info, evaluate, solve, compare, report, export):
    cli.add_command(_command)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script: run the CLI, turning user errors into exit code 2."""
    try:
        code = cli.main(args=argv, prog_name="hapsmodel", standalone_mode=False)
    except HapsmodelError as err:
        click.echo(f"error: {err}", err=True)
        sys.exit(2)
    except (KeyboardInterrupt, click.exceptions.Abort):
        click.echo("interrupted", err=True)
        sys.exit(130)
    except click.UsageError as err:
        command = err.ctx.command_path if err.ctx is not None else "hapsmodel"
        click.echo(f"error: {err.format_message()} (see '{command} --help')", err=True)
        sys.exit(2)
    except click.ClickException as err:
        click.echo(f"error: {err.format_message()}", err=True)
        sys.exit(err.exit_code)
    sys.exit(code if isinstance(code, int) else 0)
