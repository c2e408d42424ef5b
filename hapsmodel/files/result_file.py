"""The result file ``result.h5`` (schema version 2): writing and reading.

A result file holds one run of one or more solvers on a HAPS placement problem: on the root
the run (status, seed, steps, the problem's settings, the scenario's file name and SHA-256,
versions); per solver its Pareto set (counts, average PEB, total and per-constraint
violations, positions in the search chart, as azimuth/elevation/altitude from the region
centre and as ECEF), the elite picked by the decision rule, the step history
(:mod:`hapsmodel.files.history`) and, in a checkpoint, the solver's state
(:mod:`hapsmodel.files.statecodec`) from which a run continues bit-identically.

This module knows the layout only: :func:`write_result_file` takes result objects by their
attributes (:class:`hapsmodel.results.result.Result`) and :func:`read_result_file` returns plain
fields from which :mod:`hapsmodel.results.result` builds them again. Files are written atomically
and read through :func:`hapsmodel.files.hdf5.open_file`, so a damaged, foreign or outdated file
fails with one :class:`~hapsmodel.exceptions.DataFileError`. No pickles are used and no stored
string is ever evaluated. The layout is specified in ``docs/file-formats.md``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from hapsmodel._version import __version__
from hapsmodel.exceptions import DataFileError
from hapsmodel.files import statecodec
from hapsmodel.files.hdf5 import FileType, FormatError, atomic_write, attr, group, open_file, text
from hapsmodel.files.history import read_history, read_int, write_history

__all__ = [
    "POSITION_KEYS",
    "READABLE_RESULT_SCHEMA_VERSIONS",
    "RESULT_FILE",
    "RESULT_KIND",
    "RESULT_SCHEMA_VERSION",
    "RUN_STATUSES",
    "read_result_file",
    "read_states",
    "write_result_file",
]

RESULT_SCHEMA_VERSION = 2
"""Schema version that :func:`write_result_file` writes (2: per-constraint violations, elite
feasibility, the history stored once)."""

READABLE_RESULT_SCHEMA_VERSIONS: tuple[int, ...] = (2,)
"""Schema versions that :func:`read_result_file` reads."""

RESULT_KIND = "hapsmodel-result"
"""Root ``kind`` attribute of a result file."""

RESULT_FILE = FileType(
    RESULT_KIND, "result file", READABLE_RESULT_SCHEMA_VERSIONS, "run `hapsmodel solve` again"
)

RUN_STATUSES = ("running", "interrupted", "completed")
"""Root ``status``: a periodic checkpoint of a live run, a run stopped early, or done."""

POSITION_KEYS = {"az_deg": "deg", "el_deg": "deg", "alt_m": "m", "ecef_m": "m"}
"""Position datasets of the Pareto set and the elite, with their units."""

_ROOT_INTS = ("seed", "generation", "generations", "checkpoint_every")
_ROOT_TEXTS = ("hapsmodel_version", "scenario_file", "scenario_sha256", "written_utc")


# --------------------------------------------------------------------------- write


def write_result_file(
    path: str | Path,
    root: Mapping[str, Any],
    results: Mapping[str, Any],
    states: Mapping[str, Mapping[str, Any]],
) -> None:
    """Write a run's results (and the states of a checkpoint) to ``path``, atomically.

    Parameters
    ----------
    path : str or Path
    root : dict
        ``status``, ``seed``, ``generation``, ``generations``, ``checkpoint_every``,
        ``scenario_file``, ``scenario_sha256``, ``problem`` (settings), ``versions``,
        ``written_utc``, and optionally ``scenario_relpath`` (the scenario's path relative to
        the result file's folder).
    results : dict of str -> Result
        Per solver, in run order.
    states : dict of str -> dict
        ``Solver.get_state()`` of the solvers that can be continued.

    Raises
    ------
    InvalidInputError
        If a state item cannot be stored (nothing is written then).
    DataFileError
        If the file cannot be written.
    """

    def writer(h5: h5py.File) -> None:
        h5.attrs["kind"] = RESULT_KIND
        h5.attrs["schema_version"] = np.int64(RESULT_SCHEMA_VERSION)
        h5.attrs["hapsmodel_version"] = __version__
        h5.attrs["status"] = root["status"]
        h5.attrs["solvers"] = json.dumps(list(results))
        h5.attrs["options"] = statecodec.dumps(
            {name: r.options for name, r in results.items()}, "options"
        )
        for key in _ROOT_INTS:
            h5.attrs[key] = np.int64(int(root[key]))
        for key in ("scenario_file", "scenario_sha256", "written_utc"):
            h5.attrs[key] = str(root[key])
        if root.get("scenario_relpath"):
            h5.attrs["scenario_relpath"] = str(root["scenario_relpath"])
        h5.attrs["problem"] = statecodec.dumps(dict(root["problem"]), "problem")
        h5.attrs["versions"] = json.dumps(dict(root["versions"]))
        n_min, n_max = int(root["problem"]["n_min"]), int(root["problem"]["n_max"])
        for name, result in results.items():
            solver = h5.create_group(name, track_order=True)
            _write_solver(solver, result, n_min, n_max)
            if name in states:
                state = solver.create_group("state", track_order=True)
                statecodec.write_state(state, states[name], f"the state of solver {name!r}")

    atomic_write(path, writer)


def _dataset(group_: h5py.Group, name: str, data: Any, units: str = "") -> None:
    dataset = group_.create_dataset(name, data=data)
    if units:
        dataset.attrs["units"] = units


def _write_solver(solver: h5py.Group, result: Any, n_min: int, n_max: int) -> None:
    solver.attrs["status"] = str(result.status)
    solver.attrs["wall_time_s"] = np.float64(result.wall_time_s)
    solver.attrs["n_evaluations"] = np.int64(result.n_evaluations)
    solver.attrs["generation"] = np.int64(result.generation)
    pareto = solver.create_group("pareto", track_order=True)
    _dataset(pareto, "count", np.asarray(result.counts, np.int64))
    _dataset(pareto, "avg_peb_m", np.asarray(result.F, float)[:, 0], "m")
    _dataset(pareto, "violation", np.asarray(result.CV, float))
    _dataset(pareto, "chart", np.asarray(result.X, float))
    for key, units in POSITION_KEYS.items():
        _dataset(pareto, key, result.positions[key], units)
    violations = pareto.create_group("violations", track_order=True)
    for name, amounts in result.violations.items():
        _dataset(violations, name, np.asarray(amounts, float))
    _write_elite(solver.create_group("elite", track_order=True), result)
    if result.population is not None:
        _write_population(solver.create_group("population", track_order=True), result.population)
    write_history(solver.create_group("history", track_order=True), result.history, n_min, n_max)


def _write_population(node: h5py.Group, population: Any) -> None:
    _dataset(node, "count", np.asarray(population.counts, np.int64))
    _dataset(node, "avg_peb_m", np.asarray(population.F, float)[:, 0], "m")
    _dataset(node, "violation", np.asarray(population.CV, float))
    _dataset(node, "chart", np.asarray(population.X, float))


def _read_population(solver: h5py.Group, n_max: int) -> dict[str, NDArray] | None:
    if "population" not in solver:  # written before the final population was kept
        return None
    node = group(solver, "population")
    counts = _array(node, "count", (None,), "iu").astype(np.int64)
    k = counts.size
    avg_peb_m = _array(node, "avg_peb_m", (k,), "f")
    return {
        "X": _array(node, "chart", (k, n_max, 3), "f"),
        "counts": counts,
        "F": np.column_stack([avg_peb_m, counts.astype(float)]).reshape(k, 2),
        "CV": _array(node, "violation", (k,), "f"),
    }


def _write_elite(elite: h5py.Group, result: Any) -> None:
    choice = result.elite
    i = -1 if choice is None else int(choice.index)
    n = int(result.counts[i]) if i >= 0 else 0
    elite.attrs["index"] = np.int64(i)
    elite.attrs["count"] = np.int64(n)
    elite.attrs["avg_peb_m"] = np.float64(result.F[i, 0] if i >= 0 else np.nan)
    elite.attrs["meets_threshold"] = np.bool_(choice is not None and choice.meets_threshold)
    elite.attrs["feasible"] = np.bool_(choice is not None and choice.feasible)
    _dataset(elite, "chart", np.asarray(result.X, float)[i, :n] if i >= 0 else np.zeros((0, 3)))
    for key, units in POSITION_KEYS.items():
        empty = np.zeros((0, 3) if key == "ecef_m" else 0)
        _dataset(elite, key, result.positions[key][i, :n] if i >= 0 else empty, units)


# --------------------------------------------------------------------------- read


def read_result_file(path: str | Path) -> dict[str, Any]:
    """Read and check a result file.

    Returns
    -------
    dict
        The root values (``status``, ``solvers``, ``seed``, ``generation``, ``generations``,
        ``checkpoint_every``, ``scenario_file``, ``scenario_sha256``, ``scenario_relpath``
        (``""`` when not recorded), ``problem``, ``versions``, ``hapsmodel_version``,
        ``written_utc``), ``results``: per solver a dict
        of the fields of a :class:`~hapsmodel.results.result.Result` (``elite`` as a dict of the
        stored elite attributes, or None), and ``has_state``: per solver whether a
        checkpoint state is stored.

    Raises
    ------
    DataFileError
        If the file is missing, not HDF5, truncated, not a result file, of an unreadable
        schema version, or if a group, dataset or attribute is missing or malformed.
    """
    with open_file(path, RESULT_FILE) as h5:
        info = _root(h5)
        n_max = int(info["problem"]["n_max"])
        info["results"] = {}
        info["has_state"] = {}
        for name in info["solvers"]:
            solver = group(h5, name)
            fields = _read_solver(solver, n_max)
            fields.update(solver=name, options=dict(info["options"][name]))
            fields["versions"] = dict(info["versions"])
            info["results"][name] = fields
            info["has_state"][name] = "state" in solver
    return info


def _root(h5: h5py.File) -> dict[str, Any]:
    solvers = statecodec.loads(attr(h5, "solvers"), "root attribute `solvers`")
    if not isinstance(solvers, list) or not all(isinstance(s, str) for s in solvers):
        raise FormatError("root attribute `solvers` must be a JSON list of names")
    status = text(attr(h5, "status"), "root attribute `status`")
    if status not in RUN_STATUSES:
        raise FormatError(f"root attribute `status` is {status!r}, expected one of {RUN_STATUSES}")
    options = statecodec.loads(attr(h5, "options"), "root attribute `options`")
    if not isinstance(options, dict) or set(options) != set(solvers):
        raise FormatError("root attribute `options` must hold the options of every solver")
    problem = statecodec.loads(attr(h5, "problem"), "root attribute `problem`")
    if not isinstance(problem, dict) or not {"n_min", "n_max", "threshold_m"} <= set(problem):
        raise FormatError("root attribute `problem` must hold n_min, n_max and threshold_m")
    versions = statecodec.loads(attr(h5, "versions"), "root attribute `versions`")
    info: dict[str, Any] = {
        "status": status,
        "solvers": solvers,
        "options": options,
        "problem": problem,
        "versions": versions,
    }
    info.update({key: read_int(h5, key) for key in _ROOT_INTS})
    info.update({key: text(attr(h5, key), f"root attribute `{key}`") for key in _ROOT_TEXTS})
    relpath = h5.attrs.get("scenario_relpath")  # absent in files written before it existed
    info["scenario_relpath"] = "" if relpath is None else text(relpath, "`scenario_relpath`")
    return info


def _array(node: h5py.Group, name: str, shape: tuple[int | None, ...], kind: str) -> NDArray:
    """Dataset ``name`` of ``node`` with the given rank/sizes (None = any) and dtype kind."""
    where = f"{node.name}/{name}"
    dataset = node.get(name)
    if not isinstance(dataset, h5py.Dataset):
        raise FormatError(f"dataset {where} is missing")
    data = dataset[()]
    if not isinstance(data, np.ndarray) or data.dtype.kind not in kind:
        raise FormatError(f"dataset {where} has dtype {dataset.dtype}, expected kind {kind!r}")
    sizes_ok = data.ndim == len(shape) and all(
        w is None or w == g for w, g in zip(shape, data.shape, strict=True)
    )
    if not sizes_ok:
        want = "(" + ", ".join("any" if w is None else str(w) for w in shape) + ")"
        raise FormatError(f"dataset {where} has shape {data.shape}, expected {want}")
    return data


def _read_positions(node: h5py.Group, lead: tuple[int, ...]) -> dict[str, NDArray]:
    out = {key: _array(node, key, lead, "f") for key in ("az_deg", "el_deg", "alt_m")}
    out["ecef_m"] = _array(node, "ecef_m", (*lead, 3), "f")
    return out


def _read_solver(solver: h5py.Group, n_max: int) -> dict[str, Any]:
    pareto = group(solver, "pareto")
    counts = _array(pareto, "count", (None,), "iu").astype(np.int64)
    k = counts.size
    avg_peb_m = _array(pareto, "avg_peb_m", (k,), "f")
    violations = group(pareto, "violations")
    status = text(attr(solver, "status"), f"attribute `status` of {solver.name}")
    return {
        "status": status,
        "X": _array(pareto, "chart", (k, n_max, 3), "f"),
        "counts": counts,
        "F": np.column_stack([avg_peb_m, counts.astype(float)]).reshape(k, 2),
        "CV": _array(pareto, "violation", (k,), "f"),
        "positions": _read_positions(pareto, (k, n_max)),
        "violations": {name: _array(violations, name, (k,), "f") for name in violations},
        "elite": _read_elite(group(solver, "elite"), k),
        "population": _read_population(solver, n_max),
        "history": read_history(group(solver, "history")),
        "wall_time_s": _float_attr(solver, "wall_time_s"),
        "n_evaluations": read_int(solver, "n_evaluations"),
        "generation": read_int(solver, "generation"),
    }


def _read_elite(elite: h5py.Group, k: int) -> dict[str, Any] | None:
    index = read_int(elite, "index")
    if not -1 <= index < k:
        raise FormatError(f"attribute `index` of {elite.name} is {index}, not in -1..{k - 1}")
    if index < 0:
        return None
    return {
        "index": index,
        "count": read_int(elite, "count"),
        "objective_m": _float_attr(elite, "avg_peb_m"),
        "meets_threshold": bool(attr(elite, "meets_threshold")),
        "feasible": bool(attr(elite, "feasible")),
    }


def _float_attr(node: h5py.Group, name: str) -> float:
    value = attr(node, name)
    if not isinstance(value, int | float | np.integer | np.floating) or isinstance(
        value, bool | np.bool_
    ):
        raise FormatError(f"attribute `{name}` of {node.name} must be a number, got {value!r}")
    return float(value)


def read_states(path: str | Path, names: list[str] | None = None) -> dict[str, dict[str, Any]]:
    """The stored ``get_state()`` items of the named solvers (default all), in run order.

    Raises
    ------
    DataFileError
        If the file is not a readable result file, does not hold a named solver, or holds
        no checkpoint state for it.
    """
    path = Path(path)
    out: dict[str, dict[str, Any]] = {}
    with open_file(path, RESULT_FILE) as h5:
        recorded = _root(h5)["solvers"]
        for name in recorded if names is None else names:
            if name not in recorded:
                raise DataFileError(
                    f"result file {path} holds no solver {name!r}; it holds {', '.join(recorded)}"
                )
            state = h5[name].get("state") if isinstance(h5.get(name), h5py.Group) else None
            if not isinstance(state, h5py.Group):
                raise DataFileError(
                    f"result file {path} holds no checkpoint of solver {name!r} (it was written "
                    "without one), so the run cannot be continued; start a new run"
                )
            out[name] = statecodec.read_state_group(state)
    return out
