"""What the commands share: output-path checks, the stderr console, JSON-or-text printing,
the ``--workers`` / ``--scheduler`` options of the executor and Greedy's ``--grid-*``
options."""

from __future__ import annotations

import json
import logging
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import click
from rich.console import Console

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.executor import Executor, make_executor

__all__ = [
    "GRID_FLAGS",
    "check_not_input",
    "check_output",
    "check_writable_folder",
    "echo_summary",
    "executor_from_options",
    "executor_options",
    "grid_options",
    "grid_values",
    "note",
    "same_file",
    "stderr_console",
    "verbosity_options",
    "warn",
]


def _as_given(value: Any) -> Any:
    return value


def _km_to_m(value: float) -> float:
    return 1000.0 * value


GRID_FLAGS: tuple[tuple[str, str, Callable[[Any], Any]], ...] = (
    ("grid_az_deg", "az_step_deg", _as_given),
    ("grid_el_deg", "el_step_deg", _as_given),
    ("grid_alt_km", "alt_step_m", _km_to_m),
    ("grid_chunk", "chunk_size", _as_given),
    ("grid_refine", "refine", _as_given),
    ("grid_precision", "precision", _as_given),
)
"""Greedy's command-line grid options (:func:`grid_options`): flag, solver option, and the
flag-to-option unit."""


_VERBOSITY = {"quiet": False, "verbose": 0}
"""What ``-q`` / ``-v`` asked for in this process (the command line runs one command)."""


class _StderrHandler(logging.Handler):
    """Log records as lines on the stderr of the moment (``click.echo``)."""

    def emit(self, record: logging.LogRecord) -> None:
        click.echo(self.format(record), err=True)


def _apply_verbosity() -> None:
    """The ``hapsmodel`` loggers' level and stderr handler for the current verbosity."""
    log = logging.getLogger("hapsmodel")
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        log.addHandler(_StderrHandler())
    quiet, verbose = _VERBOSITY["quiet"], _VERBOSITY["verbose"]
    log.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)


def _set_verbosity(ctx: click.Context, param: click.Parameter, value: Any) -> None:
    _VERBOSITY[str(param.name)] = value
    _apply_verbosity()


def verbosity_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``-q/--quiet`` (no progress bars, warnings and errors only) and ``-v/--verbose`` (the
    library's debug messages too) on a command."""
    verbose = click.option(
        "-v", "--verbose", count=True, expose_value=False, callback=_set_verbosity,
        help="Also print the library's debug messages (per step).",
    )  # fmt: skip
    quiet = click.option(
        "-q", "--quiet", is_flag=True, expose_value=False, callback=_set_verbosity,
        help="No progress bars and no notes; warnings and errors only.",
    )  # fmt: skip
    return quiet(verbose(fn))


def stderr_console() -> Console:
    """The console progress bars draw on (stderr, so stdout stays the command's output;
    silent under ``--quiet``)."""
    return Console(stderr=True, quiet=bool(_VERBOSITY["quiet"]))


def note(message: str) -> None:
    """A note on stderr (``hapsmodel`` logger, INFO: hidden by ``--quiet``)."""
    logging.getLogger("hapsmodel.cli").info(message)


def warn(message: str, label: str = "warning: ") -> None:
    """A warning on stderr (``hapsmodel`` logger, WARNING: shown even under ``--quiet``),
    after ``label``."""
    logging.getLogger("hapsmodel.cli").warning(f"{label}{message}")


def same_file(a: Path | str, b: Path | str) -> bool:
    """Whether two paths name one file, however spelled (``./x/../f``, symlinks, hard links)."""
    a, b = Path(a), Path(b)
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def check_not_input(path: Path, inputs: Iterable[Path | str | None], role: str = "output") -> None:
    """Refuse a file the command writes (its ``role``) that is one of its inputs.

    Raises
    ------
    InvalidInputError
        Naming both spellings of the file.
    """
    for given in inputs:
        if given is not None and same_file(given, path):
            raise InvalidInputError(
                f"{role} {path} is one of the command's inputs ({given}); inputs are never "
                "overwritten, so write somewhere else"
            )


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
    check_not_input(output, inputs)
    if output.is_dir():
        raise InvalidInputError(f"output {output} is a directory; pass a file name such as x.h5")
    if not output.parent.resolve().is_dir():
        raise InvalidInputError(f"folder {output.parent} does not exist; create it first")
    if output.exists() and not overwrite:
        raise InvalidInputError(f"{output} exists; pass --overwrite to replace it{hint}")


def check_writable_folder(output: Path) -> None:
    """Refuse an output whose folder does not let us create files (read-only, no permission).

    Creates and deletes an empty hidden file there, so the check is the file system's own.

    Raises
    ------
    DataFileError
        Naming the folder, the reason and the fix.
    """
    folder = output.parent
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{output.name}.", suffix=".probe")
    except OSError as err:
        raise DataFileError(
            f"cannot write {output}: the folder {folder} does not let us create files "
            f"({err.strerror or err}); pass an output in a folder you can write to"
        ) from None
    os.close(fd)
    os.unlink(probe)


def echo_summary(summary: dict[str, Any], as_json: bool, text: Callable[[dict], str]) -> None:
    """Print a summary as one JSON object or as its text."""
    click.echo(json.dumps(summary, indent=2) if as_json else text(summary))


def executor_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Add ``--workers N`` and ``--scheduler tcp://HOST:PORT`` to a command."""
    fn = click.option(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="Run the parallel work on the Dask cluster of this scheduler.",
    )(fn)
    return click.option(
        "--workers",
        type=int,
        metavar="N",
        help="Run the parallel work on a local Dask cluster of N worker processes "
        '(needs pip install "hapsmodel[dask]").',
    )(fn)


def executor_from_options(workers: int | None, scheduler: str | None) -> Executor:
    """The executor of ``--workers`` / ``--scheduler``: this process when neither is given, a
    local Dask cluster of N processes, or the cluster of a running Dask scheduler.

    Raises
    ------
    InvalidInputError
        When both are given, when N is not >= 1 or the address is not tcp://HOST:PORT, when
        no scheduler answers there, or when dask is not installed.
    """
    if workers is not None and scheduler is not None:
        raise InvalidInputError(
            "give --workers N (a local Dask cluster) or --scheduler tcp://HOST:PORT (an "
            "existing one, which has its own workers), not both"
        )
    return make_executor(workers=workers, scheduler=scheduler)


def grid_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Add Greedy's grid options (:data:`GRID_FLAGS`) to a command: ``--grid-az-deg``,
    ``--grid-el-deg``, ``--grid-alt-km``, ``--grid-chunk``, ``--grid-refine F`` and
    ``--grid-precision``."""
    precision = click.Choice(["mixed", "float64"])
    options = [
        ("--grid-az-deg", float, None, "Greedy's grid azimuth step (default 0.1 deg)."),
        ("--grid-el-deg", float, None, "Greedy's grid elevation step (default 0.1 deg)."),
        ("--grid-alt-km", float, None, "Greedy's grid altitude step (default 1 km)."),
        ("--grid-chunk", int, None, "Greedy's candidates per chunk (default 250000)."),
        ("--grid-refine", int, "F",
         "Greedy coarse-to-fine: a grid F times coarser, then the best neighbourhoods (1)."),
        ("--grid-precision", precision, None,
         "Greedy: float32 screening, float64 near the best (mixed, default), or all float64."),
    ]  # fmt: skip
    for flag, kind, metavar, text in reversed(options):  # the first given is listed first
        fn = click.option(flag, type=kind, metavar=metavar, help=text)(fn)
    return fn


def grid_values(given: dict[str, Any]) -> dict[str, Any]:
    """The solver options of the grid flags a command was given (:data:`GRID_FLAGS`)."""
    return {
        option: unit(given[flag]) for flag, option, unit in GRID_FLAGS if given[flag] is not None
    }
