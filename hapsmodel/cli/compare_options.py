"""The parsers of ``hapsmodel compare``'s list options: repeated or comma-separated values,
``--dth`` thresholds and ``--option KEY=VALUE`` pairs."""

from __future__ import annotations

import json
from typing import Any

import click

__all__ = ["DTH_SYNTAX", "option_values", "split_values", "thresholds"]

DTH_SYNTAX = "--dth 0.3,0.5,0.7 (or --dth 0.3 --dth 0.5 --dth 0.7)"
"""How several thresholds are written (shown in messages)."""


def split_values(
    _ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]
) -> list[str]:
    """Repeated options and comma-separated lists as one list."""
    return [part.strip() for value in values for part in value.split(",") if part.strip()]


def thresholds(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]) -> list[float]:
    """The ``--dth`` values as numbers (repeated, or comma-separated)."""
    out = []
    for part in split_values(ctx, param, values):
        try:
            out.append(float(part))
        except ValueError:
            raise click.BadParameter(f"{part!r} is not a number; write {DTH_SYNTAX}") from None
    return out


def option_values(
    _ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]
) -> dict[str, Any]:
    """``KEY=VALUE`` pairs; a value is read as JSON (numbers, true, false, null), else text."""
    out: dict[str, Any] = {}
    for value in values:
        key, sep, text = value.partition("=")
        if not sep or not key.strip().isidentifier():
            raise click.BadParameter(f"{value!r} is not KEY=VALUE, e.g. coarse_az_step_deg=30")
        try:
            out[key.strip()] = json.loads(text)
        except json.JSONDecodeError:
            out[key.strip()] = text
    return out
