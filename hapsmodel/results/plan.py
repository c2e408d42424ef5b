"""The plan a planner reads: how many HAPS, where, and what they buy against the satellites alone.

A run may hold several solvers' Pareto sets; :func:`recommended_plan` picks one member of all of
them by the method's decision rule (:func:`~hapsmodel.model.population.pick_elite`): the fewest
HAPS whose objective value meets tau, then the lowest value; ties go to the solver listed first
in the run (``ResultFile.solvers`` order), then to the first member. If no member meets tau,
the lowest-value feasible member is recommended, flagged. Every command and report states this
same plan (``solve``, ``info RESULT``, ``report``'s headline, ``export``'s default).

Each HAPS is stated as a planner reads it (:class:`HapsPlacement`): latitude and longitude with
N/S and E/W, altitude, the distance along the ground from the region centre to the point below
it and the bearing of that point (clockwise from north), and azimuth/elevation from the centre.
The distance and bearing are the WGS-84 geodesic's from the centre to the point below the HAPS
(Karney's algorithm, GeographicLib; tested against pyproj's Geod).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geographiclib.geodesic import Geodesic

from hapsmodel.display import latitude_text, longitude_text
from hapsmodel.gnss import geodesy
from hapsmodel.model.population import pick_elite
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.results.result import Configuration, Result, ResultFile

__all__ = [
    "HapsPlacement",
    "Plan",
    "plan_of",
    "recommended_plan",
    "stated_plan",
]


@dataclass(frozen=True)
class HapsPlacement:
    """Where one HAPS of a plan flies.

    Attributes
    ----------
    lat_deg, lon_deg, alt_m : float
        Geodetic position (WGS-84).
    az_deg, el_deg : float
        Seen from the region centre.
    distance_m, bearing_deg : float or None
        The point below the HAPS from the region centre: distance along the ground and bearing
        clockwise from north (None when the result file did not record the centre).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    az_deg: float
    el_deg: float
    distance_m: float | None
    bearing_deg: float | None

    def to_dict(self) -> dict[str, float | str | None]:
        """Plain values, with the latitude and longitude also as N/S and E/W text."""
        return {
            "lat_deg": self.lat_deg,
            "lon_deg": self.lon_deg,
            "lat": latitude_text(self.lat_deg),
            "lon": longitude_text(self.lon_deg),
            "alt_m": self.alt_m,
            "distance_m": self.distance_m,
            "bearing_deg": self.bearing_deg,
            "az_deg": self.az_deg,
            "el_deg": self.el_deg,
        }


@dataclass(frozen=True)
class Plan:
    """One Pareto member of a run, stated as a planner reads it.

    Attributes
    ----------
    solver : str
        The solver whose Pareto set holds it.
    index : int or None
        Its index in that Pareto set (None for the best of several runs, e.g. a report's).
    count : int
        How many HAPS.
    objective_m : float
        The problem's objective (the average 3D PEB under the method's), metres.
    objective : str
        What that objective is, in words.
    threshold_m : float
        Tau.
    meets_threshold, feasible : bool
    satellites_alone_m : float or None
        The same objective for the satellites alone (None when the file did not record it).
    haps : tuple of HapsPlacement
    """

    solver: str
    index: int | None
    count: int
    objective_m: float
    objective: str
    threshold_m: float
    meets_threshold: bool
    feasible: bool
    satellites_alone_m: float | None
    haps: tuple[HapsPlacement, ...]

    @property
    def reduction_percent(self) -> float | None:
        """How much lower the objective is than the satellites alone's, percent."""
        alone = self.satellites_alone_m
        if alone is None or not np.isfinite(alone):
            return None
        return 100.0 * (1.0 - self.objective_m / alone)

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able values."""
        return {
            "solver": self.solver,
            "index": self.index,
            "count": self.count,
            "objective_m": self.objective_m,
            "objective": self.objective,
            "threshold_m": self.threshold_m,
            "meets_threshold": self.meets_threshold,
            "feasible": self.feasible,
            "satellites_alone_m": self.satellites_alone_m,
            "reduction_percent": self.reduction_percent,
            "haps": [h.to_dict() for h in self.haps],
        }


def recommended_plan(run: ResultFile) -> Plan | None:
    """The run's recommended plan (see the module notes); None when no solver has a member."""
    members = [
        (name, i) for name in run.solvers for i in range(len(run.results[name].counts))
    ]
    if not members:
        return None
    values = [float(run.results[name].F[i, 0]) for name, i in members]
    counts = [int(run.results[name].counts[i]) for name, i in members]
    feasible = [bool(run.results[name].feasible[i]) for name, i in members]
    threshold_m = float(run.settings.threshold_m)  # type: ignore[arg-type]
    chosen = pick_elite(values, counts, threshold_m, feasible)
    name, index = members[chosen.index]
    return plan_of(run, name, index)


def plan_of(run: ResultFile, solver: str, index: int) -> Plan:
    """Member ``index`` of ``solver``'s Pareto set as a :class:`Plan`."""
    result: Result = run.results[solver]
    return stated_plan(
        result.configuration(index), solver, index, run.settings, run.center_lla,
        run.satellites_alone_m,
    )  # fmt: skip


def stated_plan(
    member: Configuration,
    solver: str,
    index: int | None,
    settings: ProblemSettings,
    center_lla: tuple[float, float, float] | None,
    satellites_alone_m: float | None,
) -> Plan:
    """A configuration as a :class:`Plan`: its HAPS stated from ``center_lla``, its value
    against the satellites alone's under ``settings`` (resolved: tau known)."""
    threshold_m = float(settings.threshold_m)  # type: ignore[arg-type]
    lat, lon, alt = geodesy.ecef_to_lla(member.ecef_m)
    distance, bearing = _from_center(center_lla, lat, lon)
    haps = tuple(
        HapsPlacement(
            float(lat[k]), float(lon[k]), float(alt[k]), float(member.az_deg[k]),
            float(member.el_deg[k]),
            None if distance is None else float(distance[k]),
            None if bearing is None else float(bearing[k]),
        )
        for k in range(member.count)
    )  # fmt: skip
    return Plan(
        solver=solver,
        index=None if index is None else int(index),
        count=member.count,
        objective_m=member.avg_peb_m,
        objective=settings.objective.describe(),
        threshold_m=threshold_m,
        meets_threshold=bool(member.feasible and member.avg_peb_m <= threshold_m),
        feasible=member.feasible,
        satellites_alone_m=satellites_alone_m,
        haps=haps,
    )


def _from_center(
    center_lla: tuple[float, float, float] | None, lat_deg: np.ndarray, lon_deg: np.ndarray
) -> tuple[list[float] | None, list[float] | None]:
    """Geodesic distance and initial bearing from the centre to the points below the HAPS."""
    if center_lla is None:
        return None, None
    lines = [
        Geodesic.WGS84.Inverse(center_lla[0], center_lla[1], float(lat), float(lon))
        for lat, lon in zip(lat_deg, lon_deg, strict=True)
    ]
    return [line["s12"] for line in lines], [line["azi1"] % 360.0 for line in lines]
