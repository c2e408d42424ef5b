"""Storing ``Solver.get_state()`` in HDF5 without pickles: the checkpoint codec of result files.

:func:`write_state` puts the items of a state dict into an HDF5 group and
:func:`read_state_group` gives back an equal dict:

* numpy arrays of numbers or booleans become datasets (exact dtype and shape), string arrays
  UTF-8 string datasets;
* a :class:`numpy.random.Generator` becomes a string attribute holding the JSON of its
  ``bit_generator.state``, rebuilt as a Generator in exactly that state (only the bit
  generators of :data:`BIT_GENERATORS`);
* Python ``int`` (64-bit), ``float``, ``bool``, ``str`` and numpy scalars become attributes;
* a dict with string keys that contains arrays becomes a subgroup, stored the same way;
* anything else (lists, tuples, other dicts, None, big integers) becomes *tagged JSON*
  (:func:`dumps` / :func:`loads`): plain JSON plus one-key objects for tuples, dicts with
  non-string keys, arrays, numpy scalars and Generators.

The group attribute :data:`ENCODING_ATTR` records how each item is stored. Nothing is pickled
and no stored text is evaluated. The layout is specified in ``docs/file-formats.md``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import h5py
import numpy as np

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.files.hdf5 import FormatError, attr, text

__all__ = [
    "BIT_GENERATORS",
    "ENCODING_ATTR",
    "RESERVED_ATTRS",
    "dumps",
    "from_json",
    "loads",
    "read_state_group",
    "to_json",
    "write_state",
]

ENCODING_ATTR = "hapsmodel_encoding"
"""Group attribute (JSON object) naming how every state item is stored."""

RESERVED_ATTRS: tuple[str, ...] = (ENCODING_ATTR,)
"""Attribute names of a state group that state keys may not use."""

BIT_GENERATORS: tuple[str, ...] = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
"""Bit generators a stored Generator may name."""

_INT64 = np.iinfo(np.int64)


def to_json(value: Any, where: str) -> Any:
    """A JSON-able structure that :func:`from_json` turns back into an equal value.

    Tags - objects keyed ``__tuple__``, ``__items__``, ``__ndarray__``, ``__npscalar__`` or
    ``__generator__`` - mark what plain JSON cannot say: tuples, dicts with non-string keys,
    numpy arrays, numpy scalars and Generators.

    Raises
    ------
    InvalidInputError
        For a value of another type (``where`` names it).
    """
    if value is None or isinstance(value, bool | str | int | float):
        return value
    if isinstance(value, np.random.Generator):
        return {"__generator__": to_json(value.bit_generator.state, where)}
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biufU":
            raise InvalidInputError(
                f"cannot store {where}: arrays of dtype {value.dtype} are not supported"
            )
        return {
            "__ndarray__": value.ravel().tolist(),
            "dtype": value.dtype.str,
            "shape": list(value.shape),
        }
    if isinstance(value, np.generic):
        if value.dtype.kind not in "biuf":
            raise InvalidInputError(f"cannot store {where}: numpy scalar of dtype {value.dtype}")
        return {"__npscalar__": value.item(), "dtype": value.dtype.str}
    if isinstance(value, tuple):
        return {"__tuple__": [to_json(v, where) for v in value]}
    if isinstance(value, list):
        return [to_json(v, where) for v in value]
    if isinstance(value, Mapping):
        if all(isinstance(k, str) and not k.startswith("__") for k in value):
            return {k: to_json(v, f"{where}/{k}") for k, v in value.items()}
        return {"__items__": [[to_json(k, where), to_json(v, where)] for k, v in value.items()]}
    raise InvalidInputError(
        f"cannot store {where} of type {type(value).__name__} in a result file; get_state() "
        "may return numpy arrays, numbers, strings, None, lists, tuples, dicts and numpy "
        "Generators"
    )


def from_json(obj: Any) -> Any:
    """Inverse of :func:`to_json`."""
    if isinstance(obj, list):
        return [from_json(v) for v in obj]
    if not isinstance(obj, dict):
        return obj
    if "__generator__" in obj:
        return _generator(from_json(obj["__generator__"]))
    if "__ndarray__" in obj:
        dtype = np.dtype(obj["dtype"])
        return np.array(obj["__ndarray__"], dtype=dtype).reshape(obj["shape"])
    if "__npscalar__" in obj:
        return np.dtype(obj["dtype"]).type(obj["__npscalar__"])
    if "__tuple__" in obj:
        return tuple(from_json(v) for v in obj["__tuple__"])
    if "__items__" in obj:
        return {_hashable(from_json(k)): from_json(v) for k, v in obj["__items__"]}
    return {k: from_json(v) for k, v in obj.items()}


def _hashable(key: Any) -> Any:
    return tuple(_hashable(k) for k in key) if isinstance(key, list | tuple) else key


def _generator(state: Any) -> np.random.Generator:
    """A Generator in exactly the recorded bit-generator state."""
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in BIT_GENERATORS:
        raise FormatError(
            f"a stored random generator names the bit generator {name!r}; expected one of "
            f"{', '.join(BIT_GENERATORS)}"
        )
    bit_generator = getattr(np.random, name)()
    try:
        bit_generator.state = state
    except (TypeError, ValueError, KeyError) as err:
        raise FormatError(
            f"a stored {name} random-generator state is invalid ({err})"
        ) from None
    return np.random.Generator(bit_generator)


def dumps(value: Any, where: str) -> str:
    """Compact tagged-JSON text of ``value`` (see :func:`to_json`)."""
    return json.dumps(to_json(value, where), separators=(",", ":"))


def loads(text: Any, where: str) -> Any:
    """The value of tagged-JSON text; FormatError naming ``where`` if it is not that."""
    if isinstance(text, bytes | np.bytes_):
        text = text.decode("utf-8", "replace")
    if not isinstance(text, str):
        raise FormatError(f"{where} must be a JSON string, got {type(text).__name__}")
    try:
        return from_json(json.loads(text))
    except (json.JSONDecodeError, TypeError, ValueError) as err:
        raise FormatError(f"{where} is not valid JSON of hapsmodel ({err})") from None


def _has_array(value: Any) -> bool:
    if isinstance(value, np.ndarray):
        return True
    if isinstance(value, Mapping):
        return any(_has_array(v) for v in value.values())
    return False


def write_state(group: h5py.Group, state: Mapping[str, Any], where: str) -> None:
    """Store the items of ``state`` in ``group``; the encoding of each is recorded.

    Raises
    ------
    InvalidInputError
        For a key that is not a plain name or a value that cannot be stored (``where`` and
        the key name it); the caller's file is then not written.
    """
    if not isinstance(state, Mapping):
        raise InvalidInputError(f"{where} must be a dict (Solver.get_state()), got {state!r:.60}")
    encoding: dict[str, str] = {}
    for key, value in state.items():
        if not isinstance(key, str) or not key or "/" in key or key in RESERVED_ATTRS or key == ".":
            raise InvalidInputError(
                f"cannot store {where}: state keys must be non-empty strings without '/' other "
                f"than {', '.join(RESERVED_ATTRS)}, got {key!r}"
            )
        encoding[key] = _write_item(group, key, value, f"{where}/{key}")
    group.attrs[ENCODING_ATTR] = json.dumps(encoding)


def _write_item(group: h5py.Group, key: str, value: Any, where: str) -> str:
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        group.create_dataset(key, data=value)
        return "array"
    if isinstance(value, np.ndarray) and value.dtype.kind == "U":
        group.create_dataset(key, data=value.astype(object), dtype=h5py.string_dtype())
        return "str_array"
    if isinstance(value, np.random.Generator):
        group.attrs[key] = dumps(value.bit_generator.state, where)
        return "generator"
    if isinstance(value, bool):
        group.attrs[key] = np.bool_(value)
        return "bool"
    if isinstance(value, int) and _INT64.min <= value <= _INT64.max:
        group.attrs[key] = np.int64(value)
        return "int"
    if isinstance(value, float):
        group.attrs[key] = np.float64(value)
        return "float"
    if isinstance(value, str):
        group.attrs[key] = value
        return "str"
    if isinstance(value, np.generic) and value.dtype.kind in "biuf":
        group.attrs.create(key, value, dtype=value.dtype)
        return "numpy_scalar"
    if isinstance(value, Mapping) and _has_array(value):
        write_state(group.create_group(key, track_order=True), value, where)
        return "group"
    group.attrs[key] = dumps(value, where)
    return "json"


def read_state_group(group: h5py.Group) -> dict[str, Any]:
    """The state dict :func:`write_state` stored in ``group``, items in their original order.

    Raises
    ------
    FormatError
        If an item, the encoding attribute or a stored generator is missing or malformed.
    """
    encoding = loads(attr(group, ENCODING_ATTR), f"attribute `{ENCODING_ATTR}` of {group.name}")
    if not isinstance(encoding, dict):
        raise FormatError(f"attribute `{ENCODING_ATTR}` of {group.name} must be a JSON object")
    state: dict[str, Any] = {}
    for key, how in encoding.items():
        where = f"{group.name}/{key}"
        if how in ("array", "str_array", "group"):
            item = group.get(key)
            wanted = h5py.Group if how == "group" else h5py.Dataset
            if not isinstance(item, wanted):
                raise FormatError(f"{where} is missing")
            if how == "array":
                state[key] = item[()]
            elif how == "str_array":
                state[key] = np.asarray(item.asstr()[()], dtype=str)
            else:
                state[key] = read_state_group(item)
            continue
        value = attr(group, key)
        if how == "generator":
            state[key] = _generator(loads(value, where))
        elif how == "json":
            state[key] = loads(value, where)
        elif how == "bool":
            state[key] = bool(value)
        elif how == "int":
            state[key] = int(value)
        elif how == "float":
            state[key] = float(value)
        elif how == "str":
            state[key] = text(value, where)
        elif how == "numpy_scalar":
            state[key] = value
        else:
            raise FormatError(f"{where} has the unknown encoding {how!r}")
    return state
