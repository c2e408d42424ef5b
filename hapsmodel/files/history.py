"""A solver's step history in a result file: one dataset per field, one row per step.

A history is a list of dicts, one per step (generation), as the run loop records them
(:func:`hapsmodel.solvers.run.history_entry`). :func:`write_history` stores each field as a
dataset of one row per step - booleans, 64-bit integers (``-1`` where a step lacks the field)
or floats (NaN where missing) - except ``best_by_count`` (a dict count -> best average PEB),
which becomes the ``(steps, n_max)`` dataset ``best_peb_by_count_m``, and values of any other
type, stored as tagged JSON strings (:mod:`hapsmodel.files.statecodec`). :func:`read_history`
gives back the list of dicts. The history is stored once per result file and a resumed run
continues from it.
"""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from hapsmodel.files import statecodec
from hapsmodel.files.hdf5 import FormatError, attr

__all__ = ["BEST_DATASET", "BEST_KEY", "read_history", "read_int", "write_history"]

BEST_KEY = "best_by_count"
"""History field holding the best feasible average PEB per HAPS count."""

BEST_DATASET = "best_peb_by_count_m"
"""Dataset that stores :data:`BEST_KEY`."""

_UNITS = {"runtime_s": "s", "elite_peb_m": "m", BEST_DATASET: "m"}


def write_history(group: h5py.Group, history: list[dict[str, Any]], n_min: int, n_max: int) -> None:
    """Store a history in ``group`` (see the module notes)."""
    group.attrs["n_min"] = np.int64(n_min)
    group.attrs["n_max"] = np.int64(n_max)
    keys: list[str] = []
    for entry in history:
        keys += [key for key in entry if key not in keys]
    for key in keys:
        values = [entry.get(key) for entry in history]
        if key == BEST_KEY:
            _dataset(group, BEST_DATASET, _best_table(values, n_max), "m")
        elif all(isinstance(v, bool | np.bool_) for v in values if v is not None):
            _dataset(group, key, np.array([bool(v) for v in values], dtype=bool))
        elif all(_is_int(v) for v in values if v is not None):
            data = np.array([-1 if v is None else int(v) for v in values], dtype=np.int64)
            _dataset(group, key, data, _UNITS.get(key, ""))
        elif all(_is_real(v) for v in values if v is not None):
            data = np.array([np.nan if v is None else float(v) for v in values], dtype=float)
            _dataset(group, key, data, _UNITS.get(key, ""))
        else:
            texts = [statecodec.dumps(v, f"history {key}") for v in values]
            dataset = group.create_dataset(key, data=texts, dtype=h5py.string_dtype())
            dataset.attrs["encoding"] = "json"


def _best_table(values: list[Any], n_max: int) -> NDArray[np.float64]:
    best = np.full((len(values), n_max), np.nan)
    for row, per_count in enumerate(values):
        for count, peb_m in (per_count or {}).items():
            if 1 <= int(count) <= n_max:
                best[row, int(count) - 1] = peb_m
    return best


def read_history(group: h5py.Group) -> list[dict[str, Any]]:
    """The list of per-step dicts stored by :func:`write_history`.

    Raises
    ------
    FormatError
        If a dataset is not 1-D/2-D, the row counts disagree, or a value is malformed.
    """
    n_min, n_max = read_int(group, "n_min"), read_int(group, "n_max")
    columns: dict[str, list[Any]] = {}
    length: int | None = None
    for key, dataset in group.items():
        if not isinstance(dataset, h5py.Dataset) or dataset.ndim not in (1, 2):
            raise FormatError(f"{group.name}/{key} must be a 1-D or 2-D dataset")
        if length is None:
            length = dataset.shape[0]
        if dataset.shape[0] != length:
            raise FormatError(
                f"{group.name}/{key} has {dataset.shape[0]} rows, expected {length} steps"
            )
        if key == BEST_DATASET:
            best = _column(dataset, (length, n_max), "f")
            columns[BEST_KEY] = [
                {n: float(row[n - 1]) for n in range(n_min, n_max + 1)} for row in best
            ]
        elif dataset.attrs.get("encoding") == "json":
            columns[key] = [statecodec.loads(t, f"{group.name}/{key}") for t in dataset.asstr()[()]]
        else:
            columns[key] = _column(dataset, (length,), "biuf").tolist()
    rows = length or 0
    return [{key: values[i] for key, values in columns.items()} for i in range(rows)]


def _column(dataset: h5py.Dataset, shape: tuple[int, ...], kind: str) -> NDArray:
    data = dataset[()]
    if not isinstance(data, np.ndarray) or data.dtype.kind not in kind or data.shape != shape:
        raise FormatError(
            f"dataset {dataset.name} has dtype {dataset.dtype} and shape {dataset.shape}, "
            f"expected kind {kind!r} and shape {shape}"
        )
    return data


def read_int(node: h5py.Group, name: str) -> int:
    """Integer attribute ``name`` of a group, or a FormatError naming it."""
    value = attr(node, name)
    if not _is_int(value):
        raise FormatError(f"attribute `{name}` of {node.name} must be an integer, got {value!r}")
    return int(value)


def _dataset(group: h5py.Group, name: str, data: Any, units: str = "") -> None:
    dataset = group.create_dataset(name, data=data)
    if units:
        dataset.attrs["units"] = units


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
