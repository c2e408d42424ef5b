"""The ``hapsmodel`` command line: one module per command, this one the group and the entry.

Commands are thin: they parse options, call the library and print its summaries
(:mod:`hapsmodel.results.summaries`); the library never imports this package.

Every :class:`~hapsmodel.exceptions.HapsmodelError` raised by a command becomes one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from hapsmodel._version import __version__
from hapsmodel.exceptions import HapsmodelError

__all__ = ["COMMANDS", "cli", "main"]

COMMANDS: dict[str, str] = {
    "build": "Build a scenario file from a TOML spec and/or options.",
    "info": "Summarize a scenario or a result file (the plan first).",
    "evaluate": "Average PEB, day statistics and constraints of a configuration.",
    "solve": "Search how many HAPS to fly and where.",
    "compare": "Compare solvers over scenarios, problem settings and seeds.",
    "report": "Figures, report.md and report.html of runs.",
    "export": "Export a plan for GIS tools (GeoJSON, KML, CZML, CSV).",
}
"""Every command (module ``hapsmodel.cli.NAME``, function ``NAME``) and its line in
``hapsmodel --help``. A command's module is imported only when the command runs (or shows its
own help), so ``hapsmodel --version`` and ``--help`` start without the numerical stack."""


class _Commands(click.Group):
    """A group whose commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        module = importlib.import_module(f"hapsmodel.cli.{cmd_name}")
        return getattr(module, cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Commands"):
            formatter.write_dl(list(COMMANDS.items()))


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hapsmodel")
def cli() -> None:
    """Plan High-Altitude Platform Stations (HAPS) that cut the GNSS position error bound
    over a real city.

    Build a scenario once (city, receivers, skyline masks, GPS orbits, error models), then
    solve for how many HAPS to fly and where, evaluate configurations over a day, and compare
    solvers over scenarios, error presets and seeds; report runs as figures and pages.
    """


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
