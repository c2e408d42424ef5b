"""What an export shows: chosen configurations of one solver's result with their HAPS in
geodetic coordinates, and the PEB of every ROI receiver with and without them.

:func:`build_plan` gathers it from a :class:`~hapsmodel.results.result.ResultFile` and the scenario
the run was made for (:mod:`hapsmodel.results.scenario_match` finds it and compares its SHA-256 with
the recorded one). The per-receiver PEB is the problem's own
(:meth:`~hapsmodel.model.problem.PlacementProblem.avg_peb` with ``per_receiver=True``) over the
recorded snapshots, averaged over the snapshots for each ROI receiver; the satellite-only PEB
is the same with no HAPS.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss.geodesy import ecef_to_lla
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.plan import recommended_plan
from hapsmodel.results.result import Configuration, Result, ResultFile
from hapsmodel.scenario.scenario import Scenario

__all__ = [
    "ExportPlan",
    "ExportedConfiguration",
    "build_plan",
    "chosen_members",
]


@dataclass(frozen=True)
class ExportedConfiguration:
    """One exported Pareto member: its configuration and what an export adds to it.

    Attributes
    ----------
    member_index : int
        Index into the solver's Pareto set.
    configuration : Configuration
        The member as the result holds it (count, value as recorded, az/el from the region
        center, altitudes, ECEF positions, feasibility).
    elite : bool
        Whether it is the solver's elite.
    lat_deg, lon_deg : ndarray (count,)
        Geodetic (WGS 84) position of each HAPS (its height is ``configuration.alt_m``).
    receiver_peb_m : ndarray (R,)
        PEB of each ROI receiver with these HAPS, averaged over the problem's snapshots.
    """

    member_index: int
    configuration: Configuration
    elite: bool
    lat_deg: NDArray[np.float64]
    lon_deg: NDArray[np.float64]
    receiver_peb_m: NDArray[np.float64]


@dataclass(frozen=True)
class ExportPlan:
    """Everything the format writers need (see the module notes).

    Attributes
    ----------
    result_file, solver, scenario_file, scenario_sha256 : str
    threshold_m : float
        The problem's PEB threshold tau.
    center_lla : ndarray (3,)
        lat_deg, lon_deg, h_m of the region center.
    receiver_ids : tuple of str (R,)
        Ids of the ROI receivers (``Scenario.receiver_ids`` of the ROI rows, in row order).
    receivers_lla : ndarray (R, 3)
    sat_only_peb_m : ndarray (R,)
        PEB of each ROI receiver with the satellites alone, averaged over the snapshots.
    configurations : tuple of ExportedConfiguration
    """

    result_file: str
    solver: str
    scenario_file: str
    scenario_sha256: str
    threshold_m: float
    center_lla: NDArray[np.float64]
    receiver_ids: tuple[str, ...]
    receivers_lla: NDArray[np.float64]
    sat_only_peb_m: NDArray[np.float64]
    configurations: tuple[ExportedConfiguration, ...]

    def reduction_pct(self, configuration: ExportedConfiguration) -> NDArray[np.float64]:
        """Per-receiver PEB reduction by the configuration's HAPS, percent of satellites alone
        (positive = better)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 100.0 * (1.0 - configuration.receiver_peb_m / self.sat_only_peb_m)

    def peb_range_m(self) -> tuple[float, float]:
        """Lowest and highest finite per-receiver PEB, with and without HAPS (the colour
        scale); (0, 1) when there is none."""
        values = np.concatenate(
            [self.sat_only_peb_m, *(c.receiver_peb_m for c in self.configurations)]
        )
        finite = values[np.isfinite(values)]
        return (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)


def chosen_members(
    result: Result, counts: Sequence[int] = (), all_counts: bool = False
) -> list[int]:
    """Pareto indices to export: the elite (default), the best member of each count given
    (in that order, without repeats), or every member by count (``all_counts``).

    The member of a count is its lowest-PEB feasible one, else its lowest-PEB one.

    Raises
    ------
    InvalidInputError
        For counts and ``all_counts`` together, a count without a Pareto member, or an empty
        Pareto set.
    """
    if counts and all_counts:
        raise InvalidInputError("give --count N (repeatable) or --all-counts, not both")
    present = sorted({int(n) for n in result.counts})
    if not present or result.elite is None:
        raise InvalidInputError(
            f"solver {result.solver!r} has an empty Pareto set: there is nothing to export"
        )
    if all_counts:
        return sorted(range(len(result.counts)), key=lambda i: (result.counts[i], result.F[i, 0]))
    if not counts:
        return [int(result.elite.index)]
    chosen: list[int] = []
    for n in counts:
        if n not in present:
            raise InvalidInputError(
                f"count {n} has no member in the Pareto set of solver {result.solver!r} (counts "
                f"{', '.join(map(str, present))}); pass one of them or --all-counts"
            )
        index = result.best_index(n, feasible_only=False)
        if index not in chosen:
            chosen.append(index)
    return chosen


def build_plan(
    run: ResultFile,
    scenario: Scenario,
    solver: str | None = None,
    counts: Sequence[int] = (),
    all_counts: bool = False,
) -> ExportPlan:
    """Gather what an export shows (see the module notes).

    Parameters
    ----------
    run : ResultFile
    scenario : Scenario
        The scenario the run was made for (check it with
        :func:`hapsmodel.results.scenario_match.check_scenario_sha`).
    solver : str, optional
        Default the solver of the run's recommended plan
        (:func:`hapsmodel.results.plan.recommended_plan`), whose elite that plan is.
    counts, all_counts
        The members to export (see :func:`chosen_members`).

    Raises
    ------
    InvalidInputError
        For a solver the file does not hold or members that cannot be chosen.
    DataFileError
        If the recorded problem settings do not fit the scenario.
    """
    recommended = recommended_plan(run) if solver is None else None
    name = recommended.solver if recommended is not None else solver or run.solvers[0]
    if name not in run.results:
        raise InvalidInputError(
            f"result file {run.path} holds no solver {name!r}; pass --solver with one of "
            f"{', '.join(run.solvers)}"
        )
    result = run.results[name]
    members = chosen_members(result, counts, all_counts)
    problem = run.make_problem(scenario)
    ecef = [result.positions["ecef_m"][i, : result.counts[i]] for i in members]
    peb_m = _receiver_peb_m(problem, [np.zeros((0, 3)), *ecef])
    roi = scenario.roi_indices
    return ExportPlan(
        result_file=Path(run.path).name,
        solver=name,
        scenario_file=run.scenario_file,
        scenario_sha256=run.scenario_sha256,
        threshold_m=float(problem.threshold_m),
        center_lla=np.asarray(scenario.center_lla, float),
        receiver_ids=tuple(scenario.receiver_ids[i] for i in roi),
        receivers_lla=np.asarray(scenario.receivers_lla, float)[roi],
        sat_only_peb_m=peb_m[0],
        configurations=tuple(
            _configuration(result, i, peb) for i, peb in zip(members, peb_m[1:], strict=True)
        ),
    )


def _receiver_peb_m(
    problem: PlacementProblem, configurations: list[NDArray[np.float64]]
) -> NDArray[np.float64]:
    """(P, R): each configuration's PEB per ROI receiver, averaged over the snapshots."""
    _, each = problem.avg_peb(configurations, per_receiver=True)
    return np.asarray(each).mean(axis=1)


def _configuration(
    result: Result, index: int, receiver_peb_m: NDArray[np.float64]
) -> ExportedConfiguration:
    configuration = result.configuration(index)
    lat_deg, lon_deg, _ = ecef_to_lla(configuration.ecef_m)
    assert result.elite is not None  # chosen_members refuses a result without one
    return ExportedConfiguration(
        member_index=index,
        configuration=configuration,
        elite=index == int(result.elite.index),
        lat_deg=lat_deg,
        lon_deg=lon_deg,
        receiver_peb_m=receiver_peb_m,
    )
