"""What the commands share: output-path checks, the stderr console and JSON-or-text printing."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import click
from rich.console import Console

from hapsmodel.exceptions import InvalidInputError

__all__ = ["check_output", "echo_summary", "stderr_console"]


def stderr_console() -> Console:
    """The console progress bars draw on (stderr, so stdout stays the command's output)."""
    return Console(stderr=True)


def check_output(
    output: Path, inputs: Iterable[Path | str | None], overwrite: bool, hint: str = ""
) -> None:
    """Refuse an output that is one of the inputs, exists without ``--overwrite``, is a
    directory, or lies in a folder that does not exist.

    Raises
    ------
    InvalidInputError
        Naming the problem and the fix.
    """
    resolved = output.resolve()
    for given in inputs:
        if given is not None and Path(given).resolve() == resolved:
            raise InvalidInputError(
                f"output {output} is one of the command's inputs ({given}); write somewhere else"
            )
    if output.is_dir():
        raise InvalidInputError(f"output {output} is a directory; pass a file name such as x.h5")
    if not output.parent.resolve().is_dir():
        raise InvalidInputError(f"folder {output.parent} does not exist; create it first")
    if output.exists() and not overwrite:
        raise InvalidInputError(f"{output} exists; pass --overwrite to replace it{hint}")


def echo_summary(summary: dict[str, Any], as_json: bool, text: Callable[[dict], str]) -> None:
    """Print a summary as one JSON object or as its text."""
    click.echo(json.dumps(summary, indent=2) if as_json else text(summary))
