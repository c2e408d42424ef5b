"""The mesh files a build spec names (``[city] meshes``), and the checks of their options.

A ``meshes`` entry is a path, or a table with the path and the mesh's frame::

    meshes = ["deck.obj", {path = "viaduct.glb", origin = [35.658, 139.70, 30.0], up_axis = "y"}]

:func:`mesh_entries` reads the TOML value (paths relative to the spec file's folder) and
:meth:`MeshEntry.check` refuses a bad option value naming the key with an example, before any
file is read. :mod:`hapsmodel.scenario.cities.mesh_files` loads the files.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, NoReturn

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.scenario.spec_file import toml_text

__all__ = ["MESH_SUFFIXES", "UP_AXES", "MeshEntry", "check_mesh_entries", "mesh_entries"]

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")
"""The (lower-case) suffixes of the triangle-mesh files read with trimesh."""

UP_AXES = ("z", "y")
"""The file axis that points up: z (x east, y north), or y as in glTF (x east, -z north)."""

_EXAMPLE = 'meshes = ["deck.obj", {path = "viaduct.glb", origin = [35.658, 139.70, 30.0]}]'
_ORIGIN_EXAMPLE = "origin = [35.658, 139.70, 30.0]"


@dataclass(frozen=True)
class MeshEntry:
    """One mesh file of a build and the frame of its coordinates.

    Attributes
    ----------
    path : str
        The OBJ, PLY, STL, glTF/GLB or OFF file.
    origin : (lat_deg, lon_deg, alt_m), optional
        Where the mesh's own origin lies; its x points east, y north and z up there (after
        ``up_axis``). ``alt_m`` is in the buildings' vertical datum. None: the coordinates are
        ENU metres of the city's frame, relative to the city origin.
    up_axis : {"z", "y"}
        The file's axis that points up: ``"z"`` (x east, y north, z up), or ``"y"`` as in
        glTF, where file (x, y, z) is (east, up, -north): east = x, north = -z, up = y.
    scale : float
        Metres per file unit (0.001 for millimetres), > 0.
    split : bool
        One structure per connected part of the mesh (``FILE#k``) instead of one per file.
    """

    path: str
    origin: tuple[float, float, float] | None = None
    up_axis: str = "z"
    scale: float = 1.0
    split: bool = False

    def __post_init__(self) -> None:
        # numbers as floats (a list origin as a tuple), so that equal entries have equal JSON
        if isinstance(self.origin, list | tuple) and all(map(_is_number, self.origin)):
            object.__setattr__(self, "origin", tuple(float(x) for x in self.origin))
        if _is_number(self.scale):
            object.__setattr__(self, "scale", float(self.scale))

    def check(self, where: str = "mesh") -> MeshEntry:
        """Refuse an option value the loader cannot use (no file is read); returns self.

        Parameters
        ----------
        where : str
            How the entry is named in messages, e.g. ``"spec file s.toml: [city] meshes[1]"``.

        Raises
        ------
        InvalidInputError
            Naming the key, the value and an example of a good one.
        """
        if not isinstance(self.path, str) or not self.path:
            _refuse(where, "path", self.path, "a file name", 'path = "deck.glb"')
        if Path(self.path).suffix.lower() not in MESH_SUFFIXES:
            raise InvalidInputError(
                f"{where}: mesh file {self.path} has none of the suffixes "
                f"{', '.join(MESH_SUFFIXES)} that are read; convert it to one of these "
                "formats (e.g. with Blender or trimesh)"
            )
        if self.origin is not None and not _is_lla(self.origin):
            _refuse(
                where,
                "origin",
                self.origin,
                "[latitude, longitude, altitude] (degrees in [-90, 90] and [-180, 180], metres)",
                _ORIGIN_EXAMPLE,
            )
        if self.up_axis not in UP_AXES:
            _refuse(where, "up_axis", self.up_axis, '"z" or "y"', 'up_axis = "y"')
        if not (_is_number(self.scale) and math.isfinite(self.scale) and self.scale > 0):
            _refuse(where, "scale", self.scale, "a finite number > 0", "scale = 0.001")
        if not isinstance(self.split, bool):
            _refuse(where, "split", self.split, "true or false", "split = true")
        return self


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_lla(value: Any) -> bool:
    if not (isinstance(value, list | tuple) and len(value) == 3 and all(map(_is_number, value))):
        return False
    lat_deg, lon_deg, alt_m = value
    return abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0 and math.isfinite(alt_m)


def _refuse(where: str, key: str, value: Any, expected: str, example: str) -> NoReturn:
    raise InvalidInputError(
        f"{where}: {key} = {toml_text(value)} is not {expected}; write e.g. {example}"
    )


_KEYS = tuple(f.name for f in fields(MeshEntry))


def _entry(item: Any, where: str, folder: Path | None) -> MeshEntry:
    """One TOML list item (a path or a table) as a checked entry with a resolved path."""
    if isinstance(item, str):
        item = {"path": item}
    if not isinstance(item, dict):
        raise InvalidInputError(
            f"{where} = {toml_text(item)} is neither a path nor a table; write e.g. {_EXAMPLE}"
        )
    unknown = sorted(set(item) - set(_KEYS))
    if unknown:
        raise InvalidInputError(
            f"{where}: unknown key(s) {', '.join(unknown)} in a mesh table; valid keys are "
            f"{', '.join(_KEYS)}, e.g. {_EXAMPLE}"
        )
    if "path" not in item:
        raise InvalidInputError(f"{where}: a mesh table needs a path; write e.g. {_EXAMPLE}")
    entry = MeshEntry(**item).check(where)
    if folder is None:
        return entry
    return replace(entry, path=str((folder / entry.path).resolve()))


def mesh_entries(value: Any, where: str, folder: Path | None = None) -> tuple[MeshEntry, ...]:
    """The ``meshes`` value of a spec file as checked entries.

    Parameters
    ----------
    value : list of (str or dict)
        The TOML value: paths, or tables with ``path`` and optionally ``origin``, ``up_axis``,
        ``scale`` and ``split``.
    where : str
        How the key is named in messages, e.g. ``"spec file s.toml: [city] meshes"``.
    folder : Path, optional
        The folder that relative paths are relative to (the spec file's).

    Raises
    ------
    InvalidInputError
        If the value is not a list, an item is neither a path nor a table, a table has an
        unknown key or no path, or an option value is bad (:meth:`MeshEntry.check`).
    """
    if not isinstance(value, list | tuple):
        raise InvalidInputError(
            f"{where} = {toml_text(value)} is not a list of mesh files; write e.g. {_EXAMPLE}"
        )
    return tuple(_entry(item, f"{where}[{k}]", folder) for k, item in enumerate(value))


def check_mesh_entries(entries: Any, where: str) -> None:
    """Refuse ``entries`` unless it is a tuple of good :class:`MeshEntry` (a Python spec)."""
    if not isinstance(entries, tuple) or not all(isinstance(e, MeshEntry) for e in entries):
        raise InvalidInputError(
            f"{where} must be a tuple of MeshEntry (hapsmodel.scenario.cities.MeshEntry), got "
            f"{entries!r}; in a spec file write e.g. {_EXAMPLE}"
        )
    for entry in entries:
        entry.check(f"mesh {entry.path}")
