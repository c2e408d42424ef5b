"""``hapsmodel report``: the figures, ``report.md`` and a self-contained ``report.html`` of
result files and comparison folders, written into one output folder.

:func:`make_report` reads the inputs (:mod:`hapsmodel.reporting.inputs`), summarizes them as
a comparison (:func:`hapsmodel.results.comparison.comparison_summary`: best PEB per count, day
statistics, hypervolume, run time), makes every figure the data allows
(:mod:`hapsmodel.reporting.figure_set`) and writes each file atomically.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from hapsmodel.exceptions import DataFileError
from hapsmodel.figures.common import png_bytes
from hapsmodel.files.atomic import atomic_write_bytes, atomic_write_text
from hapsmodel.reporting.figure_set import Skipped, make_figures
from hapsmodel.reporting.html import report_html
from hapsmodel.reporting.inputs import load_inputs
from hapsmodel.reporting.markdown import report_markdown
from hapsmodel.reporting.selection import select
from hapsmodel.results.comparison import comparison_summary
from hapsmodel.results.plan import stated_plan

__all__ = ["ReportOutcome", "make_report", "prepare_folder"]


@dataclass(frozen=True)
class ReportOutcome:
    """What :func:`make_report` wrote.

    Attributes
    ----------
    folder : Path
    files : list of Path
        The PNGs, ``report.md`` and ``report.html``, in that order.
    skipped : list of Skipped
        Figures not made, with the reason.
    warnings : list of str
    """

    folder: Path
    files: list[Path]
    skipped: list[Skipped]
    warnings: list[str]


def prepare_folder(folder: str | Path) -> Path:
    """Create the output folder if needed and check that files can be created in it.

    Raises
    ------
    DataFileError
        If it is a file, cannot be created, or refuses new files.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise DataFileError(f"output {folder} is a file; pass a folder for the report (-o DIR)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".report.", suffix=".probe")
    except OSError as err:
        raise DataFileError(
            f"cannot write the report into {folder} ({err.strerror or err}); pass with -o a "
            "folder you can write to"
        ) from None
    os.close(fd)
    os.unlink(probe)
    return folder


def make_report(
    inputs: Sequence[str | Path],
    output: str | Path,
    scenario: str | Path | None = None,
    force: bool = False,
    counts: Sequence[int] | None = None,
) -> ReportOutcome:
    """Write the report of result files and comparison folders into ``output``.

    Parameters
    ----------
    inputs : sequence of str or Path
        Result files (``hapsmodel solve``) and comparison folders (``hapsmodel compare``) of
        one scenario and problem.
    output : str or Path
        The folder for the PNGs, ``report.md`` and ``report.html`` (created if missing;
        files of an earlier report are replaced).
    scenario : str or Path, optional
        The scenario file (default: the recorded one, beside the inputs or in the working
        directory).
    force : bool
        Report with a scenario whose SHA-256 is not the recorded one (with a warning).
    counts : sequence of int, optional
        HAPS counts of the convergence and day figures (default: the fewest, the elite's and
        the most on the fronts).

    Raises
    ------
    DataFileError
        For unreadable inputs, a missing or different scenario, or an unwritable folder.
    InvalidInputError
        For inputs of several scenarios or problems, or a count on no front.
    """
    data = load_inputs(list(inputs), scenario, force)
    chosen = select(data.cells, data.problem, counts)
    folder = prepare_folder(output)
    summary = comparison_summary(data.cells)
    made, skipped = make_figures(data, chosen, summary["scenarios"][0])
    images = {fig.file: png_bytes(fig.figure) for fig in made}
    files = []
    for name, data_bytes in images.items():
        atomic_write_bytes(folder / name, data_bytes)
        files.append(folder / name)
    plan = None
    if chosen.elite is not None:
        label, member = chosen.elite
        p = data.problem
        plan = stated_plan(member, label, None, p.settings, p.region.center_lla,
                           p.satellites_alone_m)  # fmt: skip
    text = report_markdown(data, made, skipped, summary, plan)
    atomic_write_text(folder / "report.md", text)
    atomic_write_text(folder / "report.html", report_html(text, images))
    files += [folder / "report.md", folder / "report.html"]
    return ReportOutcome(folder, files, skipped, data.warnings)
