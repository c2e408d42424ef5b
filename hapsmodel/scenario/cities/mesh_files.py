"""Load structures from triangle-mesh files (OBJ, PLY, STL, glTF/GLB, OFF) with trimesh.

The ``meshes`` key of a spec's ``[city]`` section (``--mesh FILE``). A file holding a scene is
flattened, every node's transform applied. The coordinates are scaled to metres, turned to
z-up and placed in the city's ENU frame: as they are (local ENU metres of the city), or, for an
entry with an ``origin``, from the mesh's own ENU frame at that point exactly through ECEF.
Each file is one structure named by its file name, or one per connected part (``FILE#k``).
Zero-area triangles are dropped and counted in :attr:`Structures.skipped
<hapsmodel.scenario.cities.structures.Structures.skipped>`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.sparse
import trimesh
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from hapsmodel.exceptions import DataFileError
from hapsmodel.gnss.geodesy import ecef_to_enu, enu_to_ecef
from hapsmodel.scenario.cities.faces import MIN_TRIANGLE_AREA_M2, cross
from hapsmodel.scenario.cities.frame import check_origin
from hapsmodel.scenario.cities.mesh_entries import MeshEntry
from hapsmodel.scenario.cities.structures import Structures

__all__ = ["load_mesh_file"]

SKIP_DEGENERATE = "degenerate (zero-area) triangle"


def _read_mesh(path: Path) -> trimesh.Trimesh:
    """The file's triangles as one mesh (a scene's geometry concatenated, transforms applied)."""
    if not path.is_file():
        state = "is a directory, not a file" if path.is_dir() else "does not exist"
        raise DataFileError(f"mesh file {path} {state}; check the path")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh's parsers raise many kinds of error on a bad file
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DataFileError(
            f"mesh file {path} cannot be read as {path.suffix.lower()[1:].upper()} "
            f"({detail}); re-export it (e.g. from Blender) as OBJ, PLY, STL, glTF/GLB or OFF"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or not len(mesh.faces):
        raise DataFileError(
            f"mesh file {path} holds no triangles (points or lines only, or nothing); export "
            "the structure's surfaces as a triangle mesh"
        )
    return mesh


def _to_city_enu(
    vertices: NDArray[np.float64], entry: MeshEntry, city_origin: tuple[float, float, float]
) -> NDArray[np.float64]:
    """File coordinates to the city's ENU metres: scale, up axis, then the entry's frame."""
    local = vertices * entry.scale
    if entry.up_axis == "y":
        local = np.column_stack([local[:, 0], -local[:, 2], local[:, 1]])
    if entry.origin is None:
        return local
    return ecef_to_enu(enu_to_ecef(local, check_origin(entry.origin)), city_origin)


def _part_labels(triangles: NDArray[np.float64]) -> NDArray[np.int64]:
    """Per triangle, its connected part (triangles sharing a vertex position), numbered in the
    order of each part's first triangle."""
    _, vertex = np.unique(triangles.reshape(-1, 3), axis=0, return_inverse=True)
    n_triangles, n_vertices = len(triangles), int(vertex.max()) + 1
    rows = np.repeat(np.arange(n_triangles), 3)
    incidence = scipy.sparse.coo_matrix(
        (np.ones(len(rows)), (rows, n_triangles + vertex.reshape(-1))),
        shape=(n_triangles + n_vertices,) * 2,
    )
    _, labels = connected_components(incidence, directed=False)
    _, first, renumbered = np.unique(labels[:n_triangles], return_index=True, return_inverse=True)
    return np.argsort(np.argsort(first))[renumbered]


def load_mesh_file(entry: MeshEntry | str | Path, city_origin_lla: Sequence[float]) -> Structures:
    """Read one triangle-mesh file into the city's ENU frame.

    Parameters
    ----------
    entry : MeshEntry, str or Path
        The file and its frame options (a bare path: local ENU metres of the city, z up,
        metres, one structure).
    city_origin_lla : (lat_deg, lon_deg, alt_m)
        The city's ENU origin (:attr:`City.origin_lla
        <hapsmodel.scenario.cities.core.City.origin_lla>`).

    Returns
    -------
    Structures
        One structure named by the file name, or with ``split`` one per connected part
        (``FILE#1``, ``FILE#2``, ... in the order of their first triangle in the file).

    Raises
    ------
    InvalidInputError
        An option value of the entry is bad (:meth:`MeshEntry.check`).
    DataFileError
        The file is missing, cannot be read, holds no triangles, has non-finite vertices, or
        has only zero-area triangles.
    """
    if not isinstance(entry, MeshEntry):
        entry = MeshEntry(str(entry))
    path = Path(entry.check(f"mesh {entry.path}").path)
    city_origin = check_origin(city_origin_lla)
    mesh = _read_mesh(path)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise DataFileError(
            f"mesh file {path}: {int(bad.sum())} of its {len(vertices)} vertices are not finite "
            "numbers (NaN or infinity); fix those vertices and export the mesh again"
        )
    triangles = _to_city_enu(vertices, entry, city_origin)[np.asarray(mesh.faces)]
    area_m2 = 0.5 * np.linalg.norm(
        cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
    )
    keep = area_m2 >= MIN_TRIANGLE_AREA_M2
    if not keep.any():
        raise DataFileError(
            f"mesh file {path}: all {len(triangles)} triangles have zero area; check the "
            "file's unit (scale) and export the mesh again"
        )
    triangles = triangles[keep]
    skipped = {SKIP_DEGENERATE: int((~keep).sum())} if not keep.all() else {}
    if entry.split:
        owner = _part_labels(triangles)
        names = tuple(f"{path.name}#{k}" for k in range(1, int(owner.max()) + 2))
    else:
        owner, names = np.zeros(len(triangles), np.int64), (path.name,)
    return Structures(triangles, owner, names, (path.name,), skipped)
