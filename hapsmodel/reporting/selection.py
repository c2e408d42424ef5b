"""What a report draws from its cells: the solvers (solver and threshold) with their best
configuration per count, one history each, the elite over every solver and the counts to
show."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.figures.fronts import solver_label
from hapsmodel.figures.history import History
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.comparison import CellOutcome
from hapsmodel.results.result import Configuration, Result

__all__ = ["Selection", "select"]


@dataclass(frozen=True)
class Selection:
    """The report's choices (see the module notes).

    Attributes
    ----------
    best : dict of str -> dict of int -> Configuration
        Per solver label, its lowest-PEB feasible configuration per count over the seeds.
    histories : dict of str -> History
        Per solver label with generations, the history of its lowest seed.
    without_history : list of str
        Solver labels whose runs have no generations (greedy, sdp).
    elite : (str, Configuration) or None
        The decision rule over every solver's elite: the label and configuration.
    counts : list of int
        The counts of the convergence and day figures.
    front_counts : list of int
        Every count some solver's front holds.
    """

    best: dict[str, dict[int, Configuration]]
    histories: dict[str, History]
    without_history: list[str]
    elite: tuple[str, Configuration] | None
    counts: list[int]
    front_counts: list[int]


def _label(cell: CellOutcome) -> str:
    return solver_label({"solver": cell.solver, "dth": cell.dth})


def _best(results: list[Result]) -> dict[int, Configuration]:
    """The lowest-PEB feasible configuration per count over several runs."""
    out: dict[int, Configuration] = {}
    for result in results:
        for n, peb_m in result.best_by_count().items():
            if n not in out or peb_m < out[n].avg_peb_m:
                out[n] = result.configuration(result.best_index(n))
    return out


def _elite(problem: PlacementProblem, best: dict[str, dict[int, Configuration]]
           ) -> tuple[str, Configuration] | None:  # fmt: skip
    """The decision rule over every solver's best configurations."""
    candidates = [(label, c) for label, by_count in best.items() for c in by_count.values()]
    if not candidates:
        return None
    peb_m = [c.avg_peb_m for _, c in candidates]
    counts = [c.count for _, c in candidates]
    return candidates[problem.elite(peb_m, counts).index]


def _counts(given: Sequence[int] | None, present: list[int], elite_count: int | None) -> list[int]:
    """The chosen counts: the ones given (each must lie on some front), else the fewest, the
    elite's and the most HAPS on the fronts."""
    if given:
        missing = sorted(set(given) - set(present))
        if missing:
            raise InvalidInputError(
                f"--counts {', '.join(map(str, missing))}: no front holds a feasible "
                f"configuration with that many HAPS; the fronts hold {present or 'none'}"
            )
        return sorted(set(given))
    if not present:
        return []
    chosen = {present[0], present[-1]} | ({elite_count} if elite_count else set())
    return sorted(chosen)


def select(cells: list[CellOutcome], problem: PlacementProblem,
           counts: Sequence[int] | None = None) -> Selection:  # fmt: skip
    """The report's choices from its (completed) cells; ``counts`` overrides the chosen
    counts.

    Raises
    ------
    InvalidInputError
        If a chosen count is on no front.
    """
    by_label: dict[str, list[CellOutcome]] = {}
    for cell in sorted(cells, key=lambda c: c.seed):
        by_label.setdefault(_label(cell), []).append(cell)
    best = {label: _best([c.result for c in group]) for label, group in by_label.items()}
    generational = {
        label: group[0].result.history
        for label, group in by_label.items()
        if "generations" in group[0].result.options and group[0].result.history
    }
    elite = _elite(problem, best)
    present = sorted({n for by_count in best.values() for n in by_count})
    return Selection(
        best=best,
        histories=generational,
        without_history=[label for label in by_label if label not in generational],
        elite=elite,
        counts=_counts(counts, present, None if elite is None else elite[1].count),
        front_counts=present,
    )
