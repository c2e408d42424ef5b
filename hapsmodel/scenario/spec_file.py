"""Reading a spec file: its TOML text, its ``[settings]`` table, and values written as TOML.

Helpers of :mod:`hapsmodel.scenario.spec` (and of the messages of
:mod:`hapsmodel.scenario.cities.mesh_entries`, which show a user's value as it is written in a spec
file).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.hdf5 import FormatError
from hapsmodel.files.scenario_schema import settings_from
from hapsmodel.scenario.scenario import Settings

__all__ = ["read_toml", "settings_values", "toml_text"]


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML tables of the spec file at ``path``.

    Raises
    ------
    DataFileError
        If the file is missing, unreadable, or not valid TOML (naming the problem).
    """
    if not path.is_file():
        state = "is a directory" if path.is_dir() else "not found"
        raise DataFileError(f"spec file {path} {state}; pass the path of a .toml spec file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DataFileError(f"spec file {path} is not valid TOML ({exc}); fix its syntax") from None
    except OSError as exc:
        raise DataFileError(f"cannot read spec file {path} ({exc.strerror}); check it") from None


def settings_values(table: dict[str, Any], path: Path) -> Settings:
    """``[settings]`` of a spec file as Settings, every key known and of the right type."""
    valid = {f.name for f in fields(Settings)}
    unknown = sorted(set(table) - valid)
    if unknown:
        raise InvalidInputError(
            f"spec file {path}: unknown key(s) {', '.join(unknown)} in [settings]; valid "
            f"keys are {', '.join(sorted(valid))}"
        )
    defaults = asdict(Settings())
    for key, value in table.items():
        try:
            settings_from({**defaults, key: value})
        except FormatError:
            kind = "a whole number" if isinstance(defaults[key], int) else "a number"
            raise InvalidInputError(
                f"spec file {path}: [settings] {key} = {toml_text(value)} is not {kind}; write "
                f"e.g. {key} = {defaults[key]}"
            ) from None
    return Settings(**settings_from({**defaults, **table}))


def toml_text(value: Any) -> str:
    """``value`` written as in a TOML file."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_text(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_text(v)}" for k, v in value.items()) + "}"
    return str(value)
