"""Checks of option values shared by the library and the solvers: each returns the value in
its plain Python type, or raises an :class:`~hapsmodel.exceptions.InvalidInputError` that
names the option."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hapsmodel.exceptions import InvalidInputError

__all__ = ["one_of", "real_number", "whole_number"]


def whole_number(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum``, or an InvalidInputError naming the option."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInputError(f"{name} must be a whole number >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise InvalidInputError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def real_number(name: str, value: Any) -> float:
    """``value`` as a float, or an InvalidInputError naming the option."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    return float(value)


def one_of(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is among ``choices``, or an InvalidInputError naming the option and
    listing them."""
    if value not in choices:
        raise InvalidInputError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value
