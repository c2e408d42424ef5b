"""Exports of a solve's plan for the tools planners use: GeoJSON (QGIS, geojson.io), KML
(Google Earth), CZML (Cesium) and CSV.

:func:`build_plan` gathers the chosen configurations of one solver with the per-receiver PEB
(:mod:`hapsmodel.exports.plan`); one module per format turns it into text
(:mod:`~hapsmodel.exports.geojson`, :mod:`~hapsmodel.exports.kml`,
:mod:`~hapsmodel.exports.czml`, :mod:`~hapsmodel.exports.table`), all from the same records
(:mod:`~hapsmodel.exports.records`) and colours (:mod:`~hapsmodel.exports.colors`);
:func:`write_export` writes one atomically. See ``docs/export.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.exports.czml import czml_text
from hapsmodel.exports.geojson import geojson_text
from hapsmodel.exports.kml import kml_text
from hapsmodel.exports.plan import (
    ExportedConfiguration,
    ExportPlan,
    build_plan,
    chosen_members,
)
from hapsmodel.exports.table import csv_text
from hapsmodel.files.atomic import atomic_write_text

__all__ = [
    "FORMATS",
    "ExportPlan",
    "ExportedConfiguration",
    "build_plan",
    "chosen_members",
    "format_for",
    "render",
    "write_export",
]

FORMATS: dict[str, tuple[str, Callable[[ExportPlan], str]]] = {
    "geojson": (".geojson", geojson_text),
    "kml": (".kml", kml_text),
    "czml": (".czml", czml_text),
    "csv": (".csv", csv_text),
}
"""Format name -> (file suffix, writer of the text)."""


def format_for(fmt: str | None, output: str | Path | None) -> str:
    """The format asked for, else the one of ``output``'s suffix.

    Raises
    ------
    InvalidInputError
        For an unknown format, or neither a format nor an output with a known suffix.
    """
    if fmt is None and output is not None:
        suffix = Path(output).suffix.lower()
        fmt = next((name for name, (ext, _) in FORMATS.items() if ext == suffix), None)
    if fmt not in FORMATS:
        given = "no format" if fmt is None else f"format {fmt!r}"
        raise InvalidInputError(
            f"{given}: pass --format with one of {', '.join(FORMATS)} (or an output ending "
            f"in {', '.join(ext for ext, _ in FORMATS.values())})"
        )
    return fmt


def render(plan: ExportPlan, fmt: str) -> str:
    """The plan as the text of format ``fmt`` (a key of :data:`FORMATS`)."""
    return FORMATS[format_for(fmt, None)][1](plan)


def write_export(plan: ExportPlan, path: str | Path, fmt: str) -> None:
    """Write the plan in format ``fmt`` to ``path`` atomically (an existing file is replaced
    only by a complete one)."""
    atomic_write_text(path, render(plan, fmt))
