"""The Result of a solver run, one type for every solver, and the result file it is stored in.

:func:`hapsmodel.solve` returns a :class:`Result`; :meth:`Result.save` writes it to a result
file and :meth:`Result.load` (or :func:`read_results`, for every solver of a run) reads back
the same type. A Result holds values only:

* the final Pareto set in the solver's coordinates (``X``, NaN-padded blocks; the search
  chart for HAPS), the counts, the objectives ``F`` (average PEB, count) and the total
  constraint violation ``CV`` (0 = feasible);
* for HAPS problems, the positions decoded once - ``positions["ecef_m"]`` (K, n_max, 3) and
  ``az_deg``, ``el_deg`` (seen from the region centre) and geodetic ``alt_m`` (K, n_max),
  NaN-padded - and the violation of every named constraint (``violations``);
* the elite chosen by the decision rule with its feasibility
  (:class:`~hapsmodel.model.problem.Elite`);
* ``status``: ``"completed"``, ``"interrupted"`` (stopped early; a checkpoint can continue
  it) or ``"no_feasible"`` (completed, but no member of the Pareto set satisfies every
  constraint - the elite then never meets the threshold);
* the step history, options, versions, wall time, evaluations and steps completed.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.display import html_table, short_repr
from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.hdf5 import file_sha256
from hapsmodel.files.result_file import (
    POSITION_KEYS,
    read_result_file,
    read_states,
    write_result_file,
)
from hapsmodel.model.population import Elite
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.results.table import result_dataframe
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.validation import one_of

__all__ = [
    "RESULT_STATUSES",
    "Checkpoint",
    "Configuration",
    "FinalPopulation",
    "Result",
    "ResultFile",
    "read_checkpoint",
    "read_results",
    "write_results",
]

RESULT_STATUSES = ("completed", "interrupted", "no_feasible")
"""What a solver's run ended as (see the module notes)."""


@dataclass(frozen=True)
class Configuration:
    """One HAPS configuration of a Pareto set.

    Attributes
    ----------
    count : int
    avg_peb_m : float
        Average 3D PEB over the ROI receivers and the problem's snapshots.
    az_deg, el_deg, alt_m : ndarray (count,)
        Azimuth and elevation seen from the region centre, geodetic altitude.
    ecef_m : ndarray (count, 3)
    violations : dict of str -> float
        Amount by which each named constraint is violated (0 = satisfied).
    feasible : bool
    """

    count: int
    avg_peb_m: float
    az_deg: NDArray[np.float64]
    el_deg: NDArray[np.float64]
    alt_m: NDArray[np.float64]
    ecef_m: NDArray[np.float64]
    violations: dict[str, float]
    feasible: bool


@dataclass(frozen=True)
class FinalPopulation:
    """The whole population a solver ended with (all fronts, duplicates included).

    For the genetic solvers the last generation's survivors, for MOPSO the swarm's current
    positions; a solver without a population gives its Pareto set. Same layout as the Pareto
    set of a :class:`Result`.

    Attributes
    ----------
    X : ndarray (P, n_max, d)
    counts : ndarray (P,) int
    F : ndarray (P, n_obj)
    CV : ndarray (P,)
    """

    X: NDArray[np.float64]
    counts: NDArray[np.int64]
    F: NDArray[np.float64]
    CV: NDArray[np.float64]

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """Which members satisfy every constraint."""
        return np.asarray(self.CV) <= 0


@dataclass
class Result:
    """What a solver returns (values only; see the module notes for the fields).

    Attributes
    ----------
    solver, status : str
    X : ndarray (K, n_max, d)
    counts : ndarray (K,) int
    F : ndarray (K, n_obj)
    CV : ndarray (K,)
    elite : Elite or None
    history : list of dict
        One entry per step (generation).
    options, versions : dict
    wall_time_s : float
    n_evaluations, generation : int
        Evaluations made and steps (generations) completed.
    positions : dict of str -> ndarray
        ``az_deg``, ``el_deg``, ``alt_m`` (K, n_max) and ``ecef_m`` (K, n_max, 3); empty for
        problems other than HAPS placement.
    violations : dict of str -> ndarray (K,)
        Per named constraint; empty for problems without named constraints.
    population : FinalPopulation or None
        The whole final population (the Pareto set is its unique first front); None in
        result files written before it was kept.
    """

    solver: str
    status: str
    X: NDArray[np.float64]
    counts: NDArray[np.int64]
    F: NDArray[np.float64]
    CV: NDArray[np.float64]
    elite: Elite | None = None
    history: list[dict[str, Any]] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0
    n_evaluations: int = 0
    generation: int = 0
    positions: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    violations: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    population: FinalPopulation | None = None

    def __post_init__(self) -> None:
        one_of("status", self.status, RESULT_STATUSES)

    def _facts(self) -> list[tuple[str, str]]:
        counts = np.asarray(self.counts)
        span = f"{counts.min()}..{counts.max()} HAPS" if counts.size else "empty"
        facts = [
            ("status", self.status),
            ("Pareto set", f"{counts.size} members, {span}"),
            ("evaluations", f"{self.n_evaluations} evaluations"),
        ]
        if self.elite is not None:
            verdict = "meets tau" if self.elite.meets_threshold else "above tau"
            facts.insert(2, ("elite", f"elite {self.elite.count} HAPS "
                                      f"{self.elite.objective_m:.3f} m ({verdict})"))  # fmt: skip
        return facts

    def __repr__(self) -> str:
        return short_repr("Result", self.solver, self._facts())

    def _repr_html_(self) -> str:
        return html_table("Result", self.solver, self._facts())

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """Which Pareto members satisfy every constraint."""
        return np.asarray(self.CV) <= 0

    @property
    def avg_peb_m(self) -> NDArray[np.float64]:
        """The first objective of every Pareto member (average PEB for HAPS problems)."""
        return np.asarray(self.F)[:, 0]

    def configuration(self, index: int) -> Configuration:
        """Pareto member ``index`` as a :class:`Configuration` (HAPS results only)."""
        if not self.positions:
            raise InvalidInputError(
                f"the result of {self.solver!r} holds no HAPS positions (it is not a placement "
                "problem's); read X, counts and F instead"
            )
        n = int(self.counts[index])
        return Configuration(
            count=n,
            avg_peb_m=float(self.F[index, 0]),
            **{key: self.positions[key][index, :n].copy() for key in POSITION_KEYS},
            violations={k: float(v[index]) for k, v in self.violations.items()},
            feasible=bool(self.feasible[index]),
        )

    @property
    def pareto(self) -> list[Configuration]:
        """Every Pareto member as a :class:`Configuration`, in stored order."""
        return [self.configuration(i) for i in range(len(self.counts))]

    def best_index(self, n: int, feasible_only: bool = True) -> int | None:
        """The Pareto member with ``n`` HAPS of the lowest first objective (the first of
        equal ones): among the feasible ones; with ``feasible_only=False`` among all of them
        when none is feasible. None when there is no such member."""
        members = np.flatnonzero(self.counts == n)
        feasible = members[self.feasible[members]]
        pool = feasible if feasible.size or feasible_only else members
        return int(pool[np.argmin(self.F[pool, 0])]) if pool.size else None

    def best_by_count(self) -> dict[int, float]:
        """Lowest feasible first objective per count present in the Pareto set."""
        best: dict[int, float] = {}
        for n in np.unique(self.counts[self.feasible]):
            best[int(n)] = float(self.F[self.best_index(int(n)), 0])
        return best

    def to_dataframe(self) -> Any:
        """The Pareto set as a pandas DataFrame, one row per member and HAPS (columns in
        :data:`hapsmodel.results.table.COLUMNS`); needs ``pip install "hapsmodel[dataframe]"``.
        """
        return result_dataframe(self)

    def save(self, path: str | Path, problem: PlacementProblem, scenario_path: str | Path) -> None:
        """Write this result alone to a result file, atomically.

        ``problem`` is the placement problem that was solved and ``scenario_path`` the
        scenario file it was built from (its name and SHA-256 are recorded, as ``hapsmodel
        solve`` does).
        """
        write_results(path, {self.solver: self}, scenario_path, problem)

    @classmethod
    def load(cls, path: str | Path, solver: str | None = None) -> Result:
        """The result of ``solver`` (default: the file's only or first solver) in a file."""
        run = read_results(path)
        name = run.solvers[0] if solver is None else solver
        if name not in run.results:
            raise DataFileError(
                f"result file {path} holds no solver {name!r}; it holds {', '.join(run.solvers)}"
            )
        return run.results[name]


@dataclass(frozen=True)
class ResultFile:
    """Everything a result file holds: the run and one :class:`Result` per solver.

    Attributes
    ----------
    path, status : str
        ``status`` of the run: ``"running"`` (a periodic checkpoint), ``"interrupted"`` or
        ``"completed"``.
    solvers : list of str
        In run order.
    seed, generation, generations, checkpoint_every : int
        The run's seed, steps completed by every solver, steps planned, checkpoint interval.
    scenario_file, scenario_sha256 : str
    settings : ProblemSettings
        The settings of the problem solved (:meth:`ProblemSettings.from_dict` of the recorded
        ones: a file written before a setting existed reads as what it was made with).
    snapshot_indices : tuple of int
        The epochs the problem ran over.
    snapshots_reselected : bool
        Whether the worst snapshots were re-selected under an error model other than the
        scenario's.
    center_lla : (float, float, float) or None
        The region centre (deg, deg, m); None in files written before it was recorded.
    satellites_alone_peb_m, satellites_alone_m : float or None
        The satellites alone's average PEB and objective value on the problem's snapshots (the
        reference a plan is stated against); None in files written before they were recorded.
    versions : dict
    hapsmodel_version, written_utc : str
    results : dict of str -> Result
    has_state : dict of str -> bool
        Whether the file can continue each solver.
    scenario_relpath : str
        The scenario's path relative to the result file's folder when it was written
        (POSIX separators; ``""`` in files written before it was recorded).
    """

    path: str
    status: str
    solvers: list[str]
    seed: int
    generation: int
    generations: int
    checkpoint_every: int
    scenario_file: str
    scenario_sha256: str
    settings: ProblemSettings
    snapshot_indices: tuple[int, ...]
    snapshots_reselected: bool
    versions: dict[str, str]
    hapsmodel_version: str
    written_utc: str
    results: dict[str, Result]
    has_state: dict[str, bool]
    scenario_relpath: str = ""
    center_lla: tuple[float, float, float] | None = None
    satellites_alone_peb_m: float | None = None
    satellites_alone_m: float | None = None

    def _facts(self) -> list[tuple[str, str]]:
        return [
            ("status", f"{self.status}, step {self.generation} of {self.generations}"),
            ("solvers", ", ".join(self.solvers)),
            ("scenario", self.scenario_file),
            ("problem", self.settings.describe()),
        ]

    def __repr__(self) -> str:
        return short_repr("ResultFile", self.path, self._facts())

    def _repr_html_(self) -> str:
        return html_table("ResultFile", self.path, self._facts())

    def checkpoint(self) -> Checkpoint:
        """The run as :func:`hapsmodel.solvers.run` continues it (the solver states read from
        the file).

        Raises
        ------
        DataFileError
            If the file holds no checkpoint state for one of its solvers.
        """
        return Checkpoint(self.results, read_states(self.path), self.status)

    def make_problem(self, scenario: Scenario) -> PlacementProblem:
        """The problem the run solved, over ``scenario`` (the file's scenario: check its
        SHA-256 first), with the built-in constraints (user constraints are not recorded).

        Raises
        ------
        DataFileError
            If the recorded settings do not make a problem of this scenario, or one over other
            snapshots than the recorded ones.
        """
        return PlacementProblem.from_settings(scenario, self.settings, self.snapshot_indices)


@dataclass(frozen=True)
class Checkpoint:
    """A run at one moment: enough to save it, report it and continue it.

    Attributes
    ----------
    results : dict of str -> Result
        Every solver's Result now (with its history, steps, evaluations and wall time).
    states : dict of str -> dict
        ``Solver.get_state()`` of every solver.
    status : str
        ``"running"``, ``"interrupted"`` or ``"completed"``.
    """

    results: dict[str, Result]
    states: dict[str, dict[str, Any]]
    status: str


def read_checkpoint(path: str | Path) -> Checkpoint:
    """The run saved in a result file, as :func:`hapsmodel.solvers.run` continues it.

    Raises
    ------
    DataFileError
        If the file is unreadable or holds no checkpoint state for one of its solvers.
    """
    return read_results(path).checkpoint()


def write_results(
    path: str | Path,
    results: dict[str, Result],
    scenario_path: str | Path,
    problem: PlacementProblem,
    states: dict[str, dict[str, Any]] | None = None,
    *,
    status: str | None = None,
    checkpoint_every: int = 0,
) -> None:
    """Write the results of a run (and the states of a checkpoint) to ``path``, atomically.

    Parameters
    ----------
    path : str or Path
        The result file; an existing file is replaced only once the new one is complete.
    results : dict of str -> Result
        One Result per solver, in run order.
    scenario_path : str or Path
        The scenario file the problem was built from (its name and SHA-256 are recorded).
    problem : PlacementProblem
    states : dict of str -> dict, optional
        ``Solver.get_state()`` of some or all solvers (a checkpoint).
    status : str, optional
        The run's status (``"running"``, ``"interrupted"`` or ``"completed"``); default
        ``"completed"`` unless a result is interrupted.
    checkpoint_every : int
        The run's checkpoint interval in steps (recorded, reused by a resume).

    Raises
    ------
    InvalidInputError
        If a result does not fit the problem, ``path`` is the scenario file, or an argument
        is out of range. Nothing is written then.
    DataFileError
        If the scenario cannot be read or the file cannot be written.
    """
    states = dict(states or {})
    if not isinstance(problem, PlacementProblem):
        raise InvalidInputError(
            "result files hold HAPS placement runs: pass the PlacementProblem that was solved, "
            f"got {type(problem).__name__}"
        )
    if not results:
        raise InvalidInputError("write_results needs at least one solver result")
    if Path(path).resolve() == Path(scenario_path).resolve():
        raise InvalidInputError(
            f"{path} is the scenario file the results were made from; write somewhere else"
        )
    unknown = sorted(set(states) - set(results))
    if unknown:
        raise InvalidInputError(f"state given for solver(s) without a result: {unknown}")
    interrupted = any(r.status == "interrupted" for r in results.values())
    status = status or ("interrupted" if interrupted else "completed")
    if int(checkpoint_every) < 0:
        raise InvalidInputError(f"checkpoint_every must be >= 0, got {checkpoint_every}")
    for name, result in results.items():
        _check_result(name, result, problem)
    runs = list(results.values())
    first = runs[0]
    root = {
        "status": status,
        "seed": int(first.options.get("seed", 0)),
        "generation": min(r.generation for r in runs),
        "generations": max(int(r.options.get("generations", r.generation)) for r in runs),
        "checkpoint_every": int(checkpoint_every),
        "scenario_file": Path(scenario_path).name,
        "scenario_relpath": _relative(scenario_path, path),
        "scenario_sha256": file_sha256(scenario_path),
        "problem": problem.record(),
        "versions": dict(first.versions),
        "written_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    write_result_file(path, root, results, states)


def _relative(scenario_path: str | Path, result_path: str | Path) -> str:
    """The scenario's path from the result file's folder ("" where none exists, e.g. another
    drive)."""
    try:
        rel = os.path.relpath(Path(scenario_path).resolve(), Path(result_path).resolve().parent)
    except ValueError:
        return ""
    return Path(rel).as_posix()


def _check_result(name: str, result: Result, problem: PlacementProblem) -> None:
    n_min, n_max = problem.count_bounds
    X, counts, F = np.asarray(result.X, float), np.asarray(result.counts), np.asarray(result.F)
    k = counts.shape[0] if counts.ndim == 1 else -1
    ok = (
        k >= 0
        and X.shape == (k, n_max, 3)
        and F.shape == (k, 2)
        and np.asarray(result.CV).shape == (k,)
        and np.array_equal(F[:, 1], counts.astype(float))
        and bool(np.all((counts >= n_min) & (counts <= n_max)))
        and set(result.positions) == set(POSITION_KEYS)
    )
    if not ok:
        raise InvalidInputError(
            f"the result of solver {name!r} does not fit the problem: expected X (K, {n_max}, 3), "
            f"counts (K,) in {n_min}..{n_max}, F (K, 2) = (avg PEB, count), CV (K,) and decoded "
            f"positions; got X {X.shape}, counts {counts.shape}, F {F.shape}"
        )
    if result.elite is not None and not 0 <= int(result.elite.index) < k:
        raise InvalidInputError(
            f"the elite index {result.elite.index} of solver {name!r} is not in 0..{k - 1}"
        )


def read_results(path: str | Path) -> ResultFile:
    """Read and check a result file (every solver's :class:`Result` and the run around them).

    Raises
    ------
    DataFileError
        If the file is missing, not HDF5, truncated, not a result file, of an unreadable
        schema version, or malformed.
    """
    info = read_result_file(path)
    results = {}
    for name, fields in info.pop("results").items():
        elite, population = fields.pop("elite"), fields.pop("population")
        try:
            results[name] = Result(
                **fields,
                elite=None if elite is None else Elite(**elite),
                population=None if population is None else FinalPopulation(**population),
            )
        except InvalidInputError as err:
            raise DataFileError(f"result file {path}: solver {name!r}: {err}") from None
    info.pop("options")
    record = info.pop("problem")
    try:
        settings = ProblemSettings.from_dict(record)
    except InvalidInputError as err:
        raise DataFileError(f"result file {path}: {err}") from None
    return ResultFile(
        path=str(path),
        results=results,
        settings=settings,
        snapshot_indices=_recorded_indices(path, record),
        snapshots_reselected=bool(record.get("snapshots_reselected", False)),
        center_lla=_recorded_center(path, record),
        **_recorded_satellites_alone(path, record),
        **info,
    )


def _recorded_indices(path: str | Path, record: dict[str, Any]) -> tuple[int, ...]:
    """The epochs a result file's problem ran over (files written before the settings were
    typed recorded them as ``snapshots``)."""
    indices = record.get("snapshot_indices", record.get("snapshots"))
    ok = isinstance(indices, list) and len(indices) > 0
    ok = ok and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in indices)
    if not ok:
        raise DataFileError(
            f"result file {path}: the recorded problem names no snapshot indices (got "
            f"{indices!r}); the file is damaged: solve again"
        )
    return tuple(indices)


def _recorded_center(path: str | Path, record: dict[str, Any]) -> tuple[float, float, float] | None:
    """The region centre a result file recorded (None in older files)."""
    center = record.get("center_lla")
    if center is None:
        return None
    ok = isinstance(center, list) and len(center) == 3
    ok = ok and all(isinstance(v, int | float) and math.isfinite(v) for v in center)
    if not ok or not (-90.0 <= center[0] <= 90.0):
        raise DataFileError(
            f"result file {path}: the recorded centre {center!r} is not (lat_deg, lon_deg, alt_m); "
            "the file is damaged: solve again"
        )
    return float(center[0]), float(center[1]), float(center[2])


def _recorded_satellites_alone(path: str | Path, record: dict[str, Any]) -> dict[str, float | None]:
    """The satellites alone's average PEB and objective value a result file recorded (None in
    older files)."""
    alone = record.get("satellites_alone")
    if alone is None:
        return {"satellites_alone_peb_m": None, "satellites_alone_m": None}
    values = [
        alone.get(k) if isinstance(alone, dict) else None for k in ("avg_peb_m", "objective_m")
    ]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in values):
        raise DataFileError(
            f"result file {path}: the recorded satellites-alone values {alone!r} are not two "
            "positive numbers of metres; the file is damaged: solve again"
        )
    return {"satellites_alone_peb_m": float(values[0]), "satellites_alone_m": float(values[1])}
