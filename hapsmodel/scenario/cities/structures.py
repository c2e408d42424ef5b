"""Structures: occluders that are not ground-standing prisms (viaducts, bridges, decks, meshes).

A :class:`Structures` holds triangulated 3D surfaces in the city's ENU frame, each triangle
tagged with the structure it belongs to. Unlike building prisms, a structure may hang over a
street (a deck on pillars), so a ray from a receiver can pass under it and still be blocked
higher up; the skyline of structures is therefore found by an exact silhouette search
(:mod:`hapsmodel.scenario.silhouette`) rather than by climbing over walls.

:meth:`Structures.inside` says which points lie inside a closed solid (a pillar, a ramp), where
a receiver cannot stand: a point is inside when a vertical line through it crosses the
structure's surface an odd number of times above the point *and* an odd number of times below
it (a single open surface overhead, such as a deck modelled as one sheet, never encloses a
point).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError

__all__ = ["Structures"]


@dataclass(frozen=True, eq=False)
class Structures:
    """Triangulated non-prism occluders in a city's ENU frame.

    Attributes
    ----------
    triangles_enu_m : ndarray (T, 3, 3) float64
        The three vertices (east, north, up metres) of every triangle.
    owner : ndarray (T,) int64
        Index (into ``names``) of the structure each triangle belongs to.
    names : tuple of str (S,)
        Identifier of every structure (a feature id, or ``FILE#k``).
    sources : tuple of str
        The files the structures came from.
    skipped : dict
        Reason -> number of input features or faces that were dropped.
    notes : dict
        Validation and repair tallies (rule -> count), e.g. duplicate features removed.
    """

    triangles_enu_m: NDArray[np.float64]
    owner: NDArray[np.int64]
    names: tuple[str, ...]
    sources: tuple[str, ...] = ()
    skipped: dict[str, int] = field(default_factory=dict)
    notes: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        triangles = np.array(self.triangles_enu_m, dtype=np.float64).reshape(-1, 3, 3)
        owner = np.array(self.owner, dtype=np.int64).reshape(-1)
        names = tuple(str(name) for name in self.names)
        if len(owner) != len(triangles):
            raise InvalidInputError(
                f"structures: {len(triangles)} triangles but {len(owner)} owner indices; "
                "give one owner per triangle"
            )
        if not np.all(np.isfinite(triangles)):
            raise InvalidInputError("structure triangles must have finite ENU coordinates")
        if owner.size and (owner.min() < 0 or owner.max() >= len(names)):
            raise InvalidInputError(
                f"structure owner indices must lie in [0, {len(names)}); got "
                f"{owner.min()}..{owner.max()}"
            )
        for array in (triangles, owner):
            array.setflags(write=False)
        object.__setattr__(self, "triangles_enu_m", triangles)
        object.__setattr__(self, "owner", owner)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "sources", tuple(self.sources))

    @classmethod
    def empty(cls) -> Structures:
        """No structures (a city of building prisms only)."""
        return cls(np.zeros((0, 3, 3)), np.zeros(0, np.int64), ())

    @property
    def n_structures(self) -> int:
        """Number of structures S."""
        return len(self.names)

    @property
    def n_triangles(self) -> int:
        """Number of triangles T."""
        return len(self.triangles_enu_m)

    def merged(self, other: Structures) -> Structures:
        """These structures followed by ``other`` (owners renumbered, tallies added)."""
        return Structures(
            np.concatenate([self.triangles_enu_m, other.triangles_enu_m]),
            np.concatenate([self.owner, other.owner + self.n_structures]),
            self.names + other.names,
            self.sources + other.sources,
            _added(self.skipped, other.skipped),
            _added(self.notes, other.notes),
        )

    def inside(self, points_enu_m: ArrayLike) -> NDArray[np.bool_]:
        """Whether each point lies inside a closed structure (vertical crossing parity).

        Parameters
        ----------
        points_enu_m : array_like (N, 3)
            Points in the city's ENU frame, metres.

        Returns
        -------
        ndarray (N,) bool
        """
        points = np.ascontiguousarray(np.asarray(points_enu_m, float).reshape(-1, 3))
        if not self.n_triangles or not len(points):
            return np.zeros(len(points), dtype=bool)
        above, below = _vertical_crossings(
            points, self.triangles_enu_m, self.owner, self.n_structures
        )
        return np.any((above % 2 == 1) & (below % 2 == 1), axis=1)

    def report(self) -> str:
        """One line: structures and triangles kept, what was dropped or repaired."""
        line = f"{self.n_structures} structures ({self.n_triangles} triangles)"
        if self.skipped:
            line += ", skipped " + ", ".join(f"{n} {why}" for why, n in self.skipped.items())
        if self.notes:
            line += "; " + ", ".join(f"{why}: {n}" for why, n in self.notes.items())
        return line


def _added(a: dict[str, int], b: dict[str, int]) -> dict[str, int]:
    total = dict(a)
    for key, value in b.items():
        total[key] = total.get(key, 0) + value
    return total


@numba.njit(cache=True, parallel=True)
def _vertical_crossings(
    points: NDArray, triangles: NDArray, owner: NDArray, n_structures: int
) -> tuple[NDArray, NDArray]:  # pragma: no cover - compiled
    """Per point and structure, how many triangles the vertical line crosses above / below.

    A crossing on a shared edge or vertex is counted by the half-open rule (a triangle owns
    the points strictly left of, or on the left-going side of, each edge), so a closed
    surface is crossed once per sheet.
    """
    n = points.shape[0]
    above = np.zeros((n, n_structures), np.int64)
    below = np.zeros((n, n_structures), np.int64)
    for i in numba.prange(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for t in range(triangles.shape[0]):
            ax, ay, az = triangles[t, 0, 0] - px, triangles[t, 0, 1] - py, triangles[t, 0, 2]
            bx, by, bz = triangles[t, 1, 0] - px, triangles[t, 1, 1] - py, triangles[t, 1, 2]
            cx, cy, cz = triangles[t, 2, 0] - px, triangles[t, 2, 1] - py, triangles[t, 2, 2]
            area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            if area == 0.0:
                continue  # vertical face: the vertical line runs along it, never through
            if area < 0.0:  # make it counter-clockwise seen from above
                bx, by, bz, cx, cy, cz = cx, cy, cz, bx, by, bz
                area = -area
            w0 = bx * cy - by * cx
            w1 = cx * ay - cy * ax
            w2 = ax * by - ay * bx
            if not (
                _owns(w0, cx - bx, cy - by)
                and _owns(w1, ax - cx, ay - cy)
                and _owns(w2, bx - ax, by - ay)
            ):
                continue
            z = (w0 * az + w1 * bz + w2 * cz) / area
            if z > pz:
                above[i, owner[t]] += 1
            elif z < pz:
                below[i, owner[t]] += 1
    return above, below


@numba.njit(cache=True, inline="always")
def _owns(weight: float, edge_x: float, edge_y: float) -> bool:  # pragma: no cover - compiled
    """Top-left rule: a point on an edge belongs to one of the two triangles sharing it."""
    if weight > 0.0:
        return True
    if weight < 0.0:
        return False
    return edge_y > 0.0 or (edge_y == 0.0 and edge_x < 0.0)
