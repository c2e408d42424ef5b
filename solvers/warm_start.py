"""Warm starts: the SDP relaxation's configurations seeding a solver's first population.

One path for every caller (``hapsmodel solve --warm-start sdp``, the ``NAME+sdp`` solvers of a
comparison, :func:`~hapsmodel.solvers.batch.run_batch` jobs and :func:`hapsmodel.solvers.run`
given configurations): :func:`check_warm_start` refuses an unknown warm start, a solver that
takes none and bad options of the warm-start solver before anything runs, and
:func:`warm_start_options` gives the options its run takes: the given ones and the seed of
the run it warm-starts (the SDP run's k-means representatives and roundings depend on it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.registry import make_options, solver_info

__all__ = ["WARM_STARTS", "check_warm_start", "warm_start_options"]

WARM_STARTS: tuple[str, ...] = ("sdp",)
"""The solvers whose configurations can warm-start another's first population."""


def check_warm_start(
    solvers: Sequence[str], warm_start: str | None, options: Mapping[str, Any] | None = None
) -> None:
    """Refuse, before any run, a warm start the solvers cannot take.

    Parameters
    ----------
    solvers : sequence of str
        The solvers whose first population it seeds.
    warm_start : str or None
        ``"sdp"``, or None for no warm start (nothing to check), or ``"configurations"`` for
        configurations given directly (only the solvers are checked).
    options : mapping, optional
        Options of the warm-start solver.

    Raises
    ------
    InvalidInputError
        For an unknown warm start, a solver that takes none, or bad options.
    """
    if warm_start is None:
        return
    if warm_start not in (*WARM_STARTS, "configurations"):
        raise InvalidInputError(
            f"unknown warm start {warm_start!r}; the one offered is {', '.join(WARM_STARTS)}"
        )
    refusing = [name for name in solvers if not solver_info(name).accepts_warm_start]
    if refusing:
        raise InvalidInputError(
            f"solver(s) {', '.join(refusing)} take no warm start; drop the warm start or run "
            "those solvers without it"
        )
    if warm_start in WARM_STARTS:
        make_options(warm_start, **dict(options or {}))


def warm_start_options(options: Mapping[str, Any], seed: int | None) -> dict[str, Any]:
    """The options of the warm-start run: ``options`` and the warm-started run's seed."""
    return {**options, **({} if seed is None else {"seed": int(seed)})}
