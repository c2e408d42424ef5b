"""``--dry-run`` of ``solve`` and ``compare``: the checked plan, printed, with nothing run.

Both commands build their whole plan (scenario files read, every option checked, output paths
checked) before they run anything; with ``--dry-run`` they print it with these functions and
stop, so a run of hours can be checked first in seconds.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import fields
from typing import Any

from hapsmodel.model.problem import PlacementProblem
from hapsmodel.solvers.base import SolverOptions

__all__ = ["NOTHING_RUN", "budget_text", "cells_text", "problem_text"]

NOTHING_RUN = "dry run: the inputs and options are valid; nothing was run or written"


def _values(options: SolverOptions) -> dict[str, Any]:
    return {f.name: getattr(options, f.name) for f in fields(options)}


def _spend(values: dict[str, Any]) -> str:
    """Evaluations of a population-based run, a budget, or the solver's own rule."""
    if "pop_size" in values and "generations" in values:
        pop, generations = int(values["pop_size"]), int(values["generations"])
        return f"{pop} x ({generations} + 1) = {pop * (generations + 1):,} evaluations"
    if values.get("max_evaluations") is not None:
        return f"at most {int(values['max_evaluations']):,} evaluations"
    return "its own stopping rule"


def _settings(runs: Sequence[SolverOptions]) -> str:
    """The options that differ from the defaults: one value, or the set the runs sweep."""
    default = _values(type(runs[0])())
    swept = []
    for name in default:
        seen = sorted({_values(run)[name] for run in runs}, key=repr)
        listed = ", ".join(map(str, seen))
        if name == "seed":
            swept.append(f"seed {listed}" if len(seen) == 1 else f"seeds {listed}")
        elif len(seen) > 1:
            swept.append(f"{name} in {listed}")
        elif seen[0] != default[name]:
            swept.append(f"{name}={seen[0]}")
    return "; ".join(swept)


def budget_text(options: SolverOptions) -> str:
    """What one solver run will spend, and its options other than the defaults."""
    return f"{_spend(_values(options))}; {_settings([options])}"


def problem_text(problem: PlacementProblem) -> str:
    """The problem a run optimizes, in one line."""
    name = problem.scenario.metadata.get("name", "scenario")
    sizes = f"{int(problem.scenario.roi.sum())} ROI receivers x {len(problem.snapshot_indices)}"
    return f"{name}: {sizes} snapshots, {problem.settings.describe()}"


def cells_text(
    pending: Iterable[tuple[str, SolverOptions]], total: int, finished: int
) -> list[str]:
    """The cells a comparison would run: per solver, how many, each one's spend, the sweep."""
    by_solver: dict[str, list[SolverOptions]] = {}
    for name, options in pending:
        by_solver.setdefault(name, []).append(options)
    to_run = sum(map(len, by_solver.values()))
    lines = [f"cells         {total}: {finished} finished (skipped), {to_run} to run"]
    for name, runs in by_solver.items():
        spend = _spend(_values(runs[0]))
        lines.append(f"  {name:<16}{len(runs)} cells, each {spend}; {_settings(runs)}")
    return lines
