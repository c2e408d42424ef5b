"""PlacementProblem: the HAPS placement modeling object (variables, constraints, objectives).

Decision variables: the HAPS count N in [n_min, n_max] and each HAPS position (ECEF metres;
also reported as azimuth/elevation/altitude from the region center). Built-in constraints:
elevation >= the mask (10 deg) seen from the region center and geodetic altitude in
[alt_min_m, alt_max_m]; users add their own, named, as CasADi expressions of the positions.
Objectives: the average 3D PEB (metres) over the ROI receivers and the chosen snapshots, and
the count. The elite rule picks the fewest HAPS whose average PEB is at most the threshold tau.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel import geodesy
from hapsmodel.chart import Chart
from hapsmodel.constraints import ConstraintSet
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import Executor
from hapsmodel.objective import (
    ReceiverSet,
    population_objective,
    population_objective_reference,
)
from hapsmodel.peb import SatelliteFim
from hapsmodel.population import Elite, Evaluation, Population, as_configurations
from hapsmodel.projection import project_configuration
from hapsmodel.ranging import ErrorPreset, preset
from hapsmodel.receiver_shards import DEFAULT_SHARD_RECEIVERS, ReceiverShards
from hapsmodel.region import Region
from hapsmodel.robust_objective import ObjectiveSpec, objective_values
from hapsmodel.scenario import Scenario
from hapsmodel.snapshots import (
    HAPS_CLOCKS,
    satellite_fim,
    satellite_only_peb_per_epoch,
    select_worst_epochs,
)
from hapsmodel.validation import one_of

__all__ = ["HAPS_AVAILABILITY", "Elite", "Evaluation", "PlacementProblem", "Population"]

HAPS_AVAILABILITY = ("center", "receiver")


@dataclass
class PlacementProblem:
    """HAPS placement over a scenario.

    Parameters
    ----------
    scenario : Scenario
    n_haps : (int or None, int or None), optional
        Bounds ``(n_min, n_max)`` of the HAPS count; None (or a None bound) takes the
        scenario's (``settings.n_min`` raised to at least 1, or 2 under an outage objective,
        ``settings.n_max``; 1..8 by default).
    errors : str or ErrorPreset, optional
        Error model; default the scenario's.
    snapshots : "worst", "all" or sequence of int
        Epochs the objective averages over (default the worst snapshots: the scenario's, or,
        with an error preset other than the scenario's, as many worst snapshots re-selected
        by the satellite-only PEB under that preset, as the method selects them;
        :attr:`snapshots_reselected` says which).
    threshold_m : float, optional
        PEB threshold tau of the elite rule (default the scenario's, 18 m); a positive
        number of metres.
    objective : ObjectiveSpec, optional
        What the solvers minimize (:mod:`hapsmodel.robust_objective`): by default the
        method's average 3D PEB over the ROI and the snapshots; otherwise a horizontal or
        vertical bound, a percentile over the snapshots, an N-1 outage rule and/or a drift
        model. :meth:`avg_peb` stays the method's average PEB whatever it is.
    haps_availability : "center" or "receiver"
        When a HAPS counts at a receiver. ``"center"`` (the default, the method's): a HAPS
        that meets the elevation mask seen from the region center - the built-in constraint
        every feasible configuration meets - is available to every ROI receiver (LOS or NLOS
        still per receiver from its skyline). ``"receiver"``: only where it is above the mask
        seen from that receiver (a HAPS near the cone's boundary drops out for part of the
        ROI). Satellites always use the per-receiver mask.
    haps_clock : "gps" or "own"
        The HAPS' time scale: ``"gps"`` (the default) shares the clock of the scenario's
        reference system (GPS when present); ``"own"`` gives them a clock unknown of their
        own, so their ranges fix position only relative to each other (docs/physics.md).
    """

    scenario: Scenario
    n_haps: tuple[int | None, int | None] | None = None
    errors: str | ErrorPreset | None = None
    snapshots: str | Sequence[int] = "worst"
    threshold_m: float | None = None
    haps_availability: str = "center"
    objective: ObjectiveSpec = field(default_factory=ObjectiveSpec)
    haps_clock: str = "gps"
    constraints: ConstraintSet = field(init=False)
    _shards: ReceiverShards | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, Scenario):
            raise InvalidInputError(
                "PlacementProblem needs a hapsmodel.Scenario (e.g. hm.Scenario.load(\"x.h5\")), "
                f"got {type(self.scenario).__name__}"
            )
        s = self.scenario.settings
        if not isinstance(self.objective, ObjectiveSpec):
            raise InvalidInputError(
                f"objective must be a hapsmodel.ObjectiveSpec, got {self.objective!r}"
            )
        # under an outage rule one HAPS is no plan: with it down only the satellites are left
        fewest = 2 if self.objective.outage != "none" else 1
        self.n_haps = _count_bounds(self.n_haps, (max(fewest, int(s.n_min)), int(s.n_max)))
        if isinstance(self.errors, str) or self.errors is None:
            self.errors = preset(self.errors) if self.errors else self.scenario.errors
        self.threshold_m = _threshold(
            s.peb_threshold_m if self.threshold_m is None else self.threshold_m
        )
        one_of("haps_availability", self.haps_availability, HAPS_AVAILABILITY)
        one_of("haps_clock", self.haps_clock, HAPS_CLOCKS)
        self.constraints = ConstraintSet(self.region)

    # ------------------------------------------------------------------ data views

    @cached_property
    def region(self) -> Region:
        """Where a HAPS may fly: the scenario's center, elevation mask and altitude band."""
        s = self.scenario.settings
        return Region(self.scenario.center_lla, s.elevation_mask_deg, s.alt_min_m, s.alt_max_m)

    @property
    def elevation_mask_deg(self) -> float:
        """Elevation mask for satellites and HAPS, and the cone's half-opening complement."""
        return self.region.elevation_mask_deg

    @property
    def haps_mask_deg(self) -> float:
        """The elevation below which a HAPS is unavailable to a receiver, as the kernels take
        it: the mask under ``haps_availability="receiver"``, -90 deg (never) under
        ``"center"``."""
        return self.elevation_mask_deg if self.haps_availability == "receiver" else -90.0

    @cached_property
    def chart(self) -> Chart:
        """Search chart of one HAPS (see :mod:`hapsmodel.chart`)."""
        return Chart(self.region)

    @cached_property
    def snapshot_indices(self) -> NDArray[np.int64]:
        """Epoch indices the objective averages over."""
        if isinstance(self.snapshots, str):
            if self.snapshots == "worst" and self.snapshots_reselected:
                sat_only = satellite_only_peb_per_epoch(self.day_terms)
                return select_worst_epochs(sat_only, len(self.scenario.worst_epochs))
            if self.snapshots == "worst":
                return np.asarray(self.scenario.worst_epochs, np.int64)
            if self.snapshots == "all":
                return np.arange(self.scenario.epochs_unix_s.size)
            raise InvalidInputError(
                f"snapshots must be 'worst', 'all' or a list of epoch "
                f"indices, got {self.snapshots!r}"
            )
        idx = np.asarray(self.snapshots, np.int64)
        if (
            idx.ndim != 1
            or idx.size == 0
            or idx.min() < 0
            or (idx.max() >= self.scenario.epochs_unix_s.size)
        ):
            raise InvalidInputError(
                f"snapshot indices must lie in 0..{self.scenario.epochs_unix_s.size - 1}"
            )
        return idx

    @property
    def snapshots_reselected(self) -> bool:
        """Whether the worst snapshots are re-selected under the problem's error preset (it
        differs from the one the scenario selected them with)."""
        assert isinstance(self.errors, ErrorPreset)
        different = self.errors.to_dict() != self.scenario.errors.to_dict()
        return isinstance(self.snapshots, str) and self.snapshots == "worst" and different

    @cached_property
    def receivers(self) -> ReceiverSet:
        """The ROI receivers as the objective kernel needs them."""
        roi = self.scenario.roi
        return ReceiverSet.from_arrays(
            self.scenario.receivers_ecef_m[roi], self.scenario.skyline_el_deg[roi]
        )

    def satellite_terms(
        self, epochs: NDArray[np.int64], unit_weights: bool = False
    ) -> SatelliteFim:
        """Satellite FIM terms of the ROI receivers at the given epochs, with one clock per
        GNSS system of the scenario reduced to the 10 terms (see
        :func:`hapsmodel.snapshots.reduced_terms`)."""
        rx = self.receivers
        return satellite_fim(
            rx.ecef_m.T,
            rx.skyline_el_deg,
            self.scenario.sat_ecef_m[epochs],
            self.errors.information_weights(),
            self.elevation_mask_deg,
            unit_weights=unit_weights,
            systems=self.scenario.sat_systems,
            system_psi=self.errors.system_information_weights(),
            haps_clock=self.haps_clock,
        )

    @cached_property
    def _sat(self) -> SatelliteFim:
        return self.satellite_terms(self.snapshot_indices)

    @cached_property
    def _sat_unit(self) -> SatelliteFim:
        return self.satellite_terms(self.snapshot_indices, unit_weights=True)

    @cached_property
    def day_terms(self) -> SatelliteFim:
        """Satellite FIM terms at every epoch of the scenario (for day statistics)."""
        return self.satellite_terms(np.arange(self.scenario.epochs_unix_s.size))

    # ------------------------------------------------------------------ constraints

    def _add(self, constraint: Callable[..., Any], kind: str, name: str | None, units: str) -> None:
        if name is None:
            name = getattr(constraint, "__name__", "<lambda>")
            if name == "<lambda>":
                raise InvalidInputError(
                    "a lambda constraint needs a name: prob.subject_to(lambda p: ..., "
                    "name='my_constraint')"
                )
        counts = range(self.n_haps[0], self.n_haps[1] + 1) if kind == "configuration" else None
        self.constraints.add(constraint, kind, name, units=units, counts=counts)

    def subject_to(
        self, constraint: Callable[[Any], Any], name: str | None = None, units: str = ""
    ) -> None:
        """Add a named per-HAPS constraint ``lambda p: expr`` (p: 3-vector ECEF metres).

        ``expr`` is a CasADi comparison (``<=``, ``>=``, ``==``). The shipped factories in
        :mod:`hapsmodel.constraints` carry their own name.
        """
        self._add(constraint, "haps", name, units)

    def subject_to_pairs(
        self, constraint: Callable[[Any, Any], Any], name: str | None = None, units: str = ""
    ) -> None:
        """Add a named constraint on every pair of HAPS, ``lambda p, q: expr``."""
        self._add(constraint, "pair", name, units)

    def subject_to_configuration(
        self, constraint: Callable[[Any], Any], name: str | None = None, units: str = ""
    ) -> None:
        """Add a named constraint on the whole configuration, ``lambda P: expr`` (P: 3 x n)."""
        self._add(constraint, "configuration", name, units)

    # ------------------------------------------------------------------ populations

    def as_population(
        self, population: Population | Sequence[ArrayLike] | ArrayLike, allow_empty: bool = False
    ) -> Population:
        """Coerce configurations to a :class:`Population` and check the counts.

        Accepts a :class:`Population`, one configuration as an (n, 3) ndarray, or a sequence
        of configurations (a list is always read as a list of configurations).
        """
        if not isinstance(population, Population):
            population = as_configurations(population)
        lo = 0 if allow_empty else self.n_haps[0]
        bad = (population.counts < lo) | (population.counts > self.n_haps[1])
        if bad.any():
            raise InvalidInputError(
                f"a configuration has {int(population.counts[bad][0])} HAPS; this problem allows "
                f"{self.n_haps[0]}..{self.n_haps[1]} (set n_haps=(n_min, n_max) to change that)"
            )
        if not np.all(
            np.isfinite(
                population.positions_ecef_m[
                    np.arange(population.positions_ecef_m.shape[1]) < population.counts[:, None]
                ]
            )
        ):
            raise InvalidInputError("HAPS positions must be finite ECEF metres")
        return population

    def haps_at(
        self, az_deg: ArrayLike, el_deg: ArrayLike, alt_m: ArrayLike
    ) -> NDArray[np.float64]:
        """ECEF positions of HAPS given by azimuth/elevation/altitude from the region center."""
        return geodesy.point_at_azimuth_elevation(self.region.center_lla, az_deg, el_deg, alt_m)

    def describe(self, configuration: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Azimuth, elevation (from the region center) and geodetic altitude of each HAPS."""
        pos = np.asarray(configuration, float).reshape(-1, 3)
        az_deg, el_deg = geodesy.azimuth_elevation(self.region.center_ecef_m, pos)
        return {
            "az_deg": az_deg,
            "el_deg": el_deg,
            "alt_m": geodesy.ecef_to_lla(pos)[2],
            "ecef_m": pos,
        }

    # ------------------------------------------------------------------ objectives

    def avg_peb(
        self, population: Population | Sequence[ArrayLike] | ArrayLike, per_receiver: bool = False
    ) -> Any:
        """Average 3D PEB (metres) of each configuration over ROI receivers and snapshots."""
        return self._avg_peb(self.as_population(population, allow_empty=True), per_receiver)

    def objective_value(
        self, population: Population | Sequence[ArrayLike] | ArrayLike
    ) -> NDArray[np.float64]:
        """The problem's objective (metres) of each configuration: :meth:`avg_peb` for the
        method's, else as :attr:`objective` composes it."""
        return self._objective(self.as_population(population, allow_empty=True))

    def _objective(self, pop: Population) -> NDArray[np.float64]:
        if self.objective.is_method:
            return self._avg_peb(pop)
        return objective_values(self, pop.positions_ecef_m, pop.counts)

    def outage_peb(self, configuration: ArrayLike) -> dict[str, float]:
        """The method's average PEB with one HAPS removed: its worst and mean over the HAPS."""
        pop = self.as_population([configuration], allow_empty=True)
        pos, counts = pop.positions_ecef_m, pop.counts
        return {
            rule.removeprefix("n-1-"): float(
                objective_values(self, pos, counts, ObjectiveSpec(outage=rule))[0]
            )
            for rule in ("n-1-worst", "n-1-mean")
        }

    def distribute(
        self, executor: Executor | None, shard_receivers: int = DEFAULT_SHARD_RECEIVERS
    ) -> None:
        """Evaluate the average PEB with the ROI receivers in shards of ``shard_receivers``
        on ``executor`` (see :mod:`hapsmodel.receiver_shards`); None: in one kernel call
        again. Per-receiver values and GDOP stay in one call."""
        if executor is None:
            self._shards = None
            return
        psi = self.errors.information_weights()
        mask = self.haps_mask_deg
        self._shards = ReceiverShards(
            self._sat, self.receivers, psi.haps_los, psi.haps_nlos, mask, executor, shard_receivers
        )

    def _avg_peb(self, pop: Population, per_receiver: bool = False) -> Any:
        """:meth:`avg_peb` of a population :meth:`as_population` has checked."""
        if self._shards is not None and not per_receiver:
            return self._shards.avg_peb(pop.positions_ecef_m, pop.counts)
        psi = self.errors.information_weights()
        return population_objective(
            self._sat,
            self.receivers,
            pop.positions_ecef_m,
            pop.counts,
            psi.haps_los,
            psi.haps_nlos,
            self.haps_mask_deg,
            per_receiver=per_receiver,
        )

    def avg_peb_reference(self, configurations: Sequence[ArrayLike]) -> NDArray[np.float64]:
        """The slow per-receiver reference of :meth:`avg_peb` (``np.linalg.inv`` per receiver
        and snapshot), for tests and benchmarks."""
        scn = self.scenario
        psi = self.errors.information_weights()
        return population_objective_reference(
            scn.receivers_ecef_m[scn.roi],
            scn.skyline_el_deg[scn.roi],
            scn.sat_ecef_m[self.snapshot_indices],
            (psi.sat_los, psi.sat_nlos),
            (psi.haps_los, psi.haps_nlos),
            [np.asarray(c, float) for c in configurations],
            self.elevation_mask_deg,
            self.haps_mask_deg,
            scn.sat_systems,
            self.errors.system_information_weights(),
            self.haps_clock,
        )

    def gdop(self, population: Population | Sequence[ArrayLike] | ArrayLike) -> Any:
        """Average GDOP (unit weights, available sources) over ROI receivers and snapshots."""
        pop = self.as_population(population, allow_empty=True)
        return population_objective(
            self._sat_unit,
            self.receivers,
            pop.positions_ecef_m,
            pop.counts,
            1.0,
            1.0,
            self.haps_mask_deg,
            gdop=True,
        )

    def evaluate(self, population: Population | Sequence[ArrayLike] | ArrayLike) -> Evaluation:
        """Objectives and constraint amounts of a whole population in one batched call."""
        pop = self.as_population(population, allow_empty=True)
        violations = self.constraints.violations(pop.positions_ecef_m, pop.counts)
        # the built-ins are always present; amounts within tolerance are already 0, so this
        # is ConstraintSet.total_violation / is_feasible without evaluating everything again
        total = np.sum(list(violations.values()), axis=0)
        return Evaluation(
            avg_peb_m=self._objective(pop),
            n_haps=pop.counts.copy(),
            violations=violations,
            total_violation=total,
            feasible=total == 0.0,
        )

    def violations(self, configuration: ArrayLike) -> dict[str, float]:
        """Violation amount of every named constraint for one configuration (0 = satisfied)."""
        pop = self.as_population([configuration], allow_empty=True)
        return {
            k: float(v[0])
            for k, v in self.constraints.violations(pop.positions_ecef_m, pop.counts).items()
        }

    def is_feasible(self, configuration: ArrayLike) -> bool:
        """Whether one configuration satisfies every constraint (within the tolerance)."""
        pop = self.as_population([configuration], allow_empty=True)
        return bool(self.constraints.is_feasible(pop.positions_ecef_m, pop.counts)[0])

    def project(self, configuration: ArrayLike) -> NDArray[np.float64]:
        """Nearest feasible configuration (Euclidean in ECEF); see :mod:`hapsmodel.projection`."""
        pos = np.asarray(configuration, float).reshape(-1, 3)
        return project_configuration(pos, self.constraints)

    def elite(
        self, avg_peb_m: ArrayLike, n_haps: ArrayLike, feasible: ArrayLike | None = None
    ) -> Elite:
        """The decision rule: fewest HAPS with average PEB <= tau, then the lowest PEB.

        If no (feasible) candidate meets tau, the lowest-PEB one is returned, flagged.
        """
        peb_m = np.asarray(avg_peb_m, float)
        counts = np.asarray(n_haps, np.int64)
        ok = np.ones(peb_m.size, bool) if feasible is None else np.asarray(feasible, bool)
        if peb_m.size == 0:
            raise InvalidInputError("the elite rule needs at least one candidate")
        meets = ok & (peb_m <= self.threshold_m)
        pool = np.flatnonzero(meets if meets.any() else ok if ok.any() else np.ones_like(ok))
        key = (
            np.lexsort((peb_m[pool], counts[pool]))
            if meets.any()
            else np.argsort(peb_m[pool], kind="stable")
        )
        i = int(pool[key[0]])
        return Elite(i, int(counts[i]), float(peb_m[i]), bool(meets.any()), bool(ok[i]))


def _count_bounds(
    given: tuple[int | None, int | None] | None, default: tuple[int, int]
) -> tuple[int, int]:
    """``(n_min, n_max)`` from the given bounds, None bounds taking the default ones."""
    try:
        lo, hi = (None, None) if given is None else given
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"n_haps must be a pair (n_min, n_max) of HAPS counts, got {given!r}"
        ) from None
    bounds = []
    for value, fallback in zip((lo, hi), default, strict=True):
        if value is None:
            value = fallback
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise InvalidInputError(
                f"n_haps must hold whole HAPS counts (n_min, n_max), got {given!r}"
            )
        bounds.append(int(value))
    if not 1 <= bounds[0] <= bounds[1]:
        raise InvalidInputError(
            f"the HAPS count bounds must satisfy 1 <= n_min <= n_max, got n_min={bounds[0]}, "
            f"n_max={bounds[1]}; give n_min <= n_max"
        )
    return bounds[0], bounds[1]


def _threshold(value: Any) -> float:
    """The PEB threshold tau as a positive, finite number of metres."""
    try:
        tau = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"threshold_m must be a positive number of metres, got {value!r}"
        ) from None
    if not (np.isfinite(tau) and tau > 0):
        raise InvalidInputError(f"threshold_m must be a positive number of metres, got {value}")
    return tau
