"""PlacementProblem: the HAPS placement modeling object (variables, constraints, objectives).

Decision variables: the HAPS count N in [n_min, n_max] and each HAPS position (ECEF metres;
also reported as azimuth/elevation/altitude from the region center). Built-in constraints:
elevation >= the mask (10 deg) seen from the region center and geodetic altitude in
[alt_min_m, alt_max_m]; users add their own, named, as CasADi expressions of the positions.
Objectives: the average 3D PEB (metres) over the ROI receivers and the chosen snapshots, and
the count. The elite rule picks the fewest HAPS whose average PEB is at most the threshold tau.

A problem is immutable: its scenario and :class:`~hapsmodel.model.problem_settings.ProblemSettings`
are fixed when it is made, :meth:`PlacementProblem.replace` and
:meth:`PlacementProblem.with_executor` return new problems, and what the kernels need of it is
one public frozen value, :attr:`PlacementProblem.objective_data`, computed on first use. The
one declaration it takes after construction is a user constraint (``subject_to*``, the
modeling idiom of Drake and CasADi): it adds to the constraint set and changes no setting and
no objective value.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.display import html_table
from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.executor import Executor
from hapsmodel.gnss import geodesy
from hapsmodel.gnss.peb import SatelliteFim
from hapsmodel.gnss.ranging import ErrorPreset
from hapsmodel.model.chart import Chart
from hapsmodel.model.constraints.constraint_set import ConstraintSet
from hapsmodel.model.objective.data import ObjectiveData
from hapsmodel.model.objective.kernel import ReceiverSet, population_objective_reference
from hapsmodel.model.objective.receiver_shards import DEFAULT_SHARD_RECEIVERS, ReceiverShards
from hapsmodel.model.objective.robust import Drift, ObjectiveSpec, objective_values, with_statistic
from hapsmodel.model.population import (
    Elite,
    Evaluation,
    Population,
    as_configurations,
    pick_elite,
)
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.model.region import Region
from hapsmodel.model.repair.projection import project_configuration
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.snapshots import (
    satellite_fim,
    satellite_only_peb_per_epoch,
    select_worst_epochs,
)

__all__ = ["PlacementProblem"]

Configurations = Population | Sequence[ArrayLike] | ArrayLike
"""What the evaluation methods take: a Population, one (n, 3) array or a list of them."""


@dataclass(frozen=True)
class _Declaration:
    """A user constraint as it was declared (re-declared on the problems :meth:`replace`
    makes)."""

    constraint: Callable[..., Any]
    kind: str
    name: str
    units: str


class PlacementProblem:
    """HAPS placement over a scenario.

    Parameters
    ----------
    scenario : Scenario
    settings : ProblemSettings, optional
        Every setting of the problem (default: the method's, with the scenario's count
        bounds, threshold and error model).
    **fields
        Settings given one by one instead of, or on top of, ``settings``:
        ``n_min``, ``n_max``, ``errors``, ``snapshots``, ``threshold_m``,
        ``haps_availability``, ``objective``, ``haps_clock`` (see :class:`ProblemSettings`).

    Attributes
    ----------
    scenario : Scenario
    settings : ProblemSettings
        The settings, resolved against the scenario (no field left at None).
    constraints : ConstraintSet
        The built-in constraints of the region, then the user constraints in declaration
        order.
    """

    scenario: Scenario
    settings: ProblemSettings
    constraints: ConstraintSet

    def __init__(
        self, scenario: Scenario, settings: ProblemSettings | None = None, **fields: Any
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise InvalidInputError(
                "PlacementProblem needs a hapsmodel.Scenario (e.g. hm.Scenario.load(\"x.h5\")), "
                f"got {type(scenario).__name__}"
            )
        if settings is not None and not isinstance(settings, ProblemSettings):
            raise InvalidInputError(
                f"settings must be a hapsmodel.ProblemSettings, got {type(settings).__name__}"
            )
        given = (settings or ProblemSettings()).replace(**fields)
        self._set("scenario", scenario)
        self._set("settings", given.resolve(scenario))
        self._set("_given", given)
        self._set("_declarations", ())
        self._set("_shards", None)
        self._set("constraints", ConstraintSet(self.region))

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def __setattr__(self, name: str, _value: Any) -> None:
        raise AttributeError(
            f"PlacementProblem is immutable: {name!r} cannot be set; make a new problem with "
            f"problem.replace({name}=...)"
        )

    def _facts(self) -> list[tuple[str, str]]:
        rx = f"{self.receivers.n} ROI receivers x {len(self.snapshot_indices)} snapshots"
        return [("settings", self.settings.describe()), ("size", rx),
                ("constraints", ", ".join(self.constraints.names))]  # fmt: skip

    def __repr__(self) -> str:
        name = str(self.scenario.metadata.get("name", "scenario"))
        return f"PlacementProblem({name!r}, {self.settings.describe()})"

    def _repr_html_(self) -> str:
        name = str(self.scenario.metadata.get("name", "scenario"))
        return html_table("PlacementProblem", name, self._facts())

    @classmethod
    def from_settings(
        cls,
        scenario: Scenario,
        settings: ProblemSettings,
        snapshot_indices: Sequence[int] | None = None,
    ) -> PlacementProblem:
        """The problem of recorded settings (a result file's), checked against the snapshot
        indices it recorded.

        Raises
        ------
        DataFileError
            If the settings do not make a problem of this scenario, or it would run over
            other snapshots than the recorded ones.
        """
        try:
            problem = cls(scenario, settings)
            indices = problem.snapshot_indices
        except InvalidInputError as err:
            raise DataFileError(f"the recorded problem settings are unusable ({err})") from None
        if snapshot_indices is not None and not np.array_equal(indices, snapshot_indices):
            raise DataFileError(
                f"the recorded snapshots {list(snapshot_indices)} are not the ones the scenario "
                f"gives for snapshots={settings.snapshots!r} ({indices.tolist()}); the result "
                "file does not belong to this scenario, or it is damaged"
            )
        return problem

    # ------------------------------------------------------------------ new problems

    def replace(self, **changes: Any) -> PlacementProblem:
        """A new problem with some settings changed (fields of :class:`ProblemSettings`),
        the same scenario and the same user constraints (declared again)."""
        problem = PlacementProblem(self.scenario, self._given.replace(**changes))
        for d in self._declarations:
            problem._declare(d)
        return problem

    def with_executor(
        self, executor: Executor | None, shard_receivers: int = DEFAULT_SHARD_RECEIVERS
    ) -> PlacementProblem:
        """The same problem with the average PEB evaluated in receiver shards of
        ``shard_receivers`` on ``executor`` (:mod:`hapsmodel.model.objective.receiver_shards`);
        None: in one kernel call. Values differ only in the order of the additions (last bits); the
        problems share the constraint set and the objective data. Per-receiver values and
        GDOP stay in one call."""
        problem = copy.copy(self)
        shards = None if executor is None else ReceiverShards(
            self.objective_data, executor, shard_receivers)  # fmt: skip
        problem._set("_shards", shards)
        return problem

    @property
    def shards(self) -> ReceiverShards | None:
        """The receiver shards the average PEB is evaluated in (None: one kernel call)."""
        return self._shards

    # ------------------------------------------------------------------ settings

    @property
    def count_bounds(self) -> tuple[int, int]:
        """``(n_min, n_max)``: the fewest and most HAPS of a configuration."""
        return int(self.settings.n_min), int(self.settings.n_max)  # type: ignore[arg-type]

    @property
    def errors(self) -> ErrorPreset:
        """The error model (:attr:`ProblemSettings.errors`, resolved)."""
        assert isinstance(self.settings.errors, ErrorPreset)
        return self.settings.errors

    @property
    def threshold_m(self) -> float:
        """The PEB threshold tau of the elite rule, metres."""
        return float(self.settings.threshold_m)  # type: ignore[arg-type]

    @property
    def objective(self) -> ObjectiveSpec:
        """What the solvers minimize."""
        return self.settings.objective

    @property
    def haps_availability(self) -> str:
        """When a HAPS counts at a receiver: ``"center"`` or ``"receiver"``."""
        return self.settings.haps_availability

    @property
    def haps_clock(self) -> str:
        """The HAPS' time scale: ``"gps"`` or ``"own"``."""
        return self.settings.haps_clock

    def record(self) -> dict[str, Any]:
        """What a result file records of the problem: the settings (:meth:`ProblemSettings.
        to_dict`), the snapshot indices they give, whether the worst snapshots were
        re-selected, the region centre and the satellites alone's values (the reference a
        plan is stated against). User constraints (CasADi functions) are not recorded."""
        return {
            **self.settings.to_dict(),
            "snapshot_indices": [int(i) for i in self.snapshot_indices],
            "snapshots_reselected": bool(self.snapshots_reselected),
            "center_lla": [float(v) for v in self.region.center_lla],
            "satellites_alone": {
                "avg_peb_m": self.satellites_alone_peb_m,
                "objective_m": self.satellites_alone_m,
            },
        }

    @cached_property
    def satellites_alone_peb_m(self) -> float:
        """The method's average PEB of the satellites alone (no HAPS), metres."""
        return float(self.avg_peb([np.zeros((0, 3))])[0])

    @cached_property
    def satellites_alone_m(self) -> float:
        """The problem's objective of the satellites alone (no HAPS), metres."""
        return float(self.objective_value([np.zeros((0, 3))])[0])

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
        """Search chart of one HAPS (see :mod:`hapsmodel.model.chart`)."""
        return Chart(self.region)

    @cached_property
    def snapshot_indices(self) -> NDArray[np.int64]:
        """Epoch indices the objective averages over."""
        rule = self.settings.snapshots
        n_epochs = self.scenario.epochs_unix_s.size
        if rule == "worst" and self.snapshots_reselected:
            sat_only = satellite_only_peb_per_epoch(self.day_data.satellites)
            return select_worst_epochs(sat_only, len(self.scenario.worst_epochs))
        if rule == "worst":
            return np.asarray(self.scenario.worst_epochs, np.int64)
        if rule == "all":
            return np.arange(n_epochs)
        indices = np.asarray(rule, np.int64)
        if indices.max() >= n_epochs:
            raise InvalidInputError(f"snapshot indices must lie in 0..{n_epochs - 1}")
        return indices

    @property
    def snapshots_reselected(self) -> bool:
        """Whether the worst snapshots are re-selected under the problem's error preset (it
        differs from the one the scenario selected them with)."""
        different = self.errors.to_dict() != self.scenario.errors.to_dict()
        return self.settings.snapshots == "worst" and different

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
        :func:`hapsmodel.scenario.snapshots.reduced_terms`)."""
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

    def _data(self, satellites: SatelliteFim, unit_weights: bool = False) -> ObjectiveData:
        psi = self.errors.information_weights()
        return ObjectiveData(
            satellites=satellites,
            receivers=self.receivers,
            haps_psi_los=1.0 if unit_weights else float(psi.haps_los),
            haps_psi_nlos=1.0 if unit_weights else float(psi.haps_nlos),
            haps_mask_deg=float(self.haps_mask_deg),
            center_ecef_m=self.region.center_ecef_m,
        )

    @cached_property
    def objective_data(self) -> ObjectiveData:
        """What the PEB kernels need at the problem's snapshots (computed on first use)."""
        return self._data(self.satellite_terms(self.snapshot_indices))

    @cached_property
    def gdop_data(self) -> ObjectiveData:
        """The same with unit weights everywhere, for GDOP."""
        return self._data(self.satellite_terms(self.snapshot_indices, True), unit_weights=True)

    @cached_property
    def day_data(self) -> ObjectiveData:
        """The same at every epoch of the scenario (day statistics)."""
        return self._data(self.satellite_terms(np.arange(self.scenario.epochs_unix_s.size)))

    # ------------------------------------------------------------------ constraints

    def _declare(self, declaration: _Declaration) -> None:
        lo, hi = self.count_bounds
        counts = range(lo, hi + 1) if declaration.kind == "configuration" else None
        d = declaration
        self.constraints.add(d.constraint, d.kind, d.name, units=d.units, counts=counts)
        self._set("_declarations", (*self._declarations, declaration))

    def _add(self, constraint: Callable[..., Any], kind: str, name: str | None, units: str) -> None:
        if name is None:
            name = getattr(constraint, "__name__", "<lambda>")
            if name == "<lambda>":
                raise InvalidInputError(
                    "a lambda constraint needs a name: prob.subject_to(lambda p: ..., "
                    "name='my_constraint')"
                )
        self._declare(_Declaration(constraint, kind, name, units))

    def subject_to(
        self, constraint: Callable[[Any], Any], name: str | None = None, units: str = ""
    ) -> None:
        """Add a named per-HAPS constraint ``lambda p: expr`` (p: 3-vector ECEF metres).

        ``expr`` is a CasADi comparison (``<=``, ``>=``, ``==``). The shipped factories in
        :mod:`hapsmodel.model.constraints.constraint_set` carry their own name.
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

    def as_population(self, population: Configurations, allow_empty: bool = False) -> Population:
        """Coerce configurations to a :class:`Population` and check the counts.

        Accepts a :class:`Population`, one configuration as an (n, 3) ndarray, or a sequence
        of configurations (a list is always read as a list of configurations).
        """
        if not isinstance(population, Population):
            population = as_configurations(population)
        n_min, n_max = self.count_bounds
        lo = 0 if allow_empty else n_min
        bad = (population.counts < lo) | (population.counts > n_max)
        if bad.any():
            raise InvalidInputError(
                f"a configuration has {int(population.counts[bad][0])} HAPS; this problem allows "
                f"{n_min}..{n_max} (set n_min=..., n_max=... to change that)"
            )
        active = np.arange(population.positions_ecef_m.shape[1]) < population.counts[:, None]
        if not np.all(np.isfinite(population.positions_ecef_m[active])):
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

    def avg_peb(self, population: Configurations, per_receiver: bool = False) -> Any:
        """Average 3D PEB (metres) of each configuration over ROI receivers and snapshots."""
        return self._avg_peb(self.as_population(population, allow_empty=True), per_receiver)

    def objective_value(self, population: Configurations) -> NDArray[np.float64]:
        """The problem's objective (metres) of each configuration: :meth:`avg_peb` for the
        method's, else as :attr:`objective` composes it."""
        return self._objective(self.as_population(population, allow_empty=True))

    def _objective(self, pop: Population) -> NDArray[np.float64]:
        if self.objective.is_method:
            return self._avg_peb(pop)
        return self.value_of(self.objective, pop)

    def value_of(self, spec: ObjectiveSpec, population: Configurations) -> NDArray[np.float64]:
        """The value of any objective ``spec`` (metres) of each configuration, on this
        problem's snapshots, receivers and HAPS rule."""
        pop = self.as_population(population, allow_empty=True)
        return objective_values(self.objective_data, spec, pop.positions_ecef_m, pop.counts)

    def outage_peb(self, configuration: ArrayLike) -> dict[str, float]:
        """The method's average PEB with one HAPS removed: its worst and mean over the HAPS."""
        pop = self.as_population([configuration], allow_empty=True)
        return {
            rule.removeprefix("n-1-"): float(self.value_of(ObjectiveSpec(outage=rule), pop)[0])
            for rule in ("n-1-worst", "n-1-mean")
        }

    def robustness(self, configuration: ArrayLike, drift: Drift | None = None) -> dict[str, Any]:
        """What a planner asks of one configuration beyond its average 3D PEB.

        The average horizontal and vertical bounds, the N-1 average PEB (worst and mean over
        the HAPS removed; none for the satellites alone), the value of the problem's own
        objective, and with ``drift`` the expected and worst average PEB under it, all in
        metres over the problem's snapshots.
        """
        pop = self.as_population([configuration], allow_empty=True)

        def value(spec: ObjectiveSpec) -> float:
            return float(self.value_of(spec, pop)[0])

        report: dict[str, Any] = {
            "hpeb_m": value(ObjectiveSpec(metric="horizontal")),
            "vpeb_m": value(ObjectiveSpec(metric="vertical")),
            "objective": self.objective.to_dict(),
            "objective_m": value(self.objective),
            "n_minus_1": None,
            "drift": None,
        }
        if pop.counts[0] > 0:
            report["n_minus_1"] = {
                "worst_m": value(ObjectiveSpec(outage="n-1-worst")),
                "mean_m": value(ObjectiveSpec(outage="n-1-mean")),
            }
        if drift is not None:
            report["drift"] = dict(drift.__dict__) | {
                "expected_m": value(ObjectiveSpec(drift=with_statistic(drift, "expected"))),
                "worst_m": value(ObjectiveSpec(drift=with_statistic(drift, "worst"))),
            }
        return report

    def _avg_peb(self, pop: Population, per_receiver: bool = False) -> Any:
        """:meth:`avg_peb` of a population :meth:`as_population` has checked."""
        if self._shards is not None and not per_receiver:
            return self._shards.avg_peb(pop.positions_ecef_m, pop.counts)
        return self.objective_data.average_peb(
            pop.positions_ecef_m, pop.counts, per_receiver=per_receiver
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

    def gdop(self, population: Configurations) -> Any:
        """Average GDOP (unit weights, available sources) over ROI receivers and snapshots."""
        pop = self.as_population(population, allow_empty=True)
        return self.gdop_data.average_peb(pop.positions_ecef_m, pop.counts, gdop=True)

    def evaluate(self, population: Configurations) -> Evaluation:
        """Objectives and constraint amounts of a whole population in one batched call."""
        pop = self.as_population(population, allow_empty=True)
        violations = self.constraints.violations(pop.positions_ecef_m, pop.counts)
        # the built-ins are always present; amounts within tolerance are already 0, so this
        # is ConstraintSet.total_violation / is_feasible without evaluating everything again
        total = np.sum(list(violations.values()), axis=0)
        return Evaluation(
            objective_m=self._objective(pop),
            counts=pop.counts.copy(),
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
        """Nearest feasible configuration (Euclidean in ECEF); see
        :mod:`hapsmodel.model.repair.projection`."""
        pos = np.asarray(configuration, float).reshape(-1, 3)
        return project_configuration(pos, self.constraints)

    def elite(
        self, objective_m: ArrayLike, counts: ArrayLike, feasible: ArrayLike | None = None
    ) -> Elite:
        """The decision rule (:func:`~hapsmodel.model.population.pick_elite`) under this
        problem's tau: fewest HAPS with an objective value <= tau, then the lowest; if none
        meets tau, the lowest one, flagged."""
        return pick_elite(objective_m, counts, self.threshold_m, feasible)
