"""The curvature-aware conical candidate grid of HAPS positions around a region center.

A candidate is the point, on the ray leaving the region center ``center_lla`` at azimuth
``az`` and elevation ``el`` (of the center's local geodetic frame), whose geodetic altitude
is ``alt``. The grid is the Cartesian product of three axes (defaults in brackets):

* azimuth ``0, az_step, 2 az_step, ... < 360`` deg [0.1 deg: 3600 values];
* elevation ``el_min, el_min + el_step, ... <= el_max`` deg [10.0 .. 89.9 by 0.1: 800 values];
* altitude ``alt_min, alt_min + alt_step, ... <= alt_max`` m [18 km .. 22 km by 1 km: 5 values].

The defaults hold 3600 x 800 x 5 = 14,400,000 candidates. Every candidate sees the center at
exactly its nominal elevation (so at least ``el_min``) and sits at exactly its nominal
altitude: Earth's curvature and flattening are honoured, nothing is linearised.

Flat index order
----------------
Candidates are numbered like a C-ordered array of shape ``(n_az, n_el, n_alt)``: altitude
varies fastest, then elevation, then azimuth,
``index = (i_az * n_el + i_el) * n_alt + i_alt``.

Speed
-----
The cost is the ECEF position of each candidate, i.e. the range along the ray at which the
geodetic height reaches ``alt``. :class:`CandidateGrid` solves it by Newton's method on the
exact geodetic height (the closed form of :mod:`hapsmodel.gnss.geodesy`), like
:func:`hapsmodel.gnss.geodesy.point_at_azimuth_elevation`, but a ray's unit direction is computed
once and shared by all altitudes of the ray (solved together, vectorized), the ellipsoid
normal needed by the Newton slope is built from the geodetic latitude and the point's own
x/y (no 3x3 frame per point), and chunks are computed on a pool of threads (numpy releases
the GIL). Each range is iterated until its Newton step is below 0.1 micrometre, so the
results agree with ``point_at_azimuth_elevation`` to well below a micrometre (geodetic
altitude exact to far better than 1 mm, azimuth/elevation exact to rounding). The default
14.4 M candidates take about 3 s on one core and 1.8 s on two.
"""

from __future__ import annotations

import math
import os
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.region import Region, require_region, validated_center_lla

__all__ = ["DEFAULT_CHUNK_SIZE", "CandidateGrid", "GridChunk"]

DEFAULT_CHUNK_SIZE = 250_000
"""Default number of candidates per :meth:`CandidateGrid.chunks` chunk (12 MB per chunk)."""

_AXIS_DECIMALS = 10  # axis values are rounded to 1e-10 (deg or m): decimal steps stay exact
_COUNT_RTOL = 1e-9  # a span within this relative tolerance of k steps holds k + 1 values
_BLOCK_RAYS = 8192  # rays solved together inside a chunk (temporaries stay in cache)


@dataclass(frozen=True)
class GridChunk:
    """A contiguous run of candidates, flat indices ``start .. start + len(chunk) - 1``.

    Attributes
    ----------
    start : int
        Flat index of the first candidate of the chunk.
    az_deg, el_deg, alt_m : ndarray, shape (k,)
        Nominal azimuth and elevation (deg, seen from the center) and geodetic altitude (m).
    ecef_m : ndarray, shape (k, 3)
        ECEF positions, metres.
    """

    start: int
    az_deg: NDArray[np.float64]
    el_deg: NDArray[np.float64]
    alt_m: NDArray[np.float64]
    ecef_m: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.alt_m.shape[0])

    @property
    def stop(self) -> int:
        """Flat index one past the last candidate of the chunk."""
        return self.start + len(self)


def _axis_count(span: float, step: float) -> int:
    """Number of values ``0, step, 2 step, ...`` that fit in ``[0, span]`` (ends inclusive)."""
    ratio = span / step
    nearest = round(ratio)
    if abs(ratio - nearest) <= _COUNT_RTOL * max(1.0, ratio):
        return int(nearest) + 1
    return math.floor(ratio) + 1


def _axis_values(start: float, step: float, count: int) -> NDArray[np.float64]:
    values = np.round(start + step * np.arange(count, dtype=float), _AXIS_DECIMALS)
    values.flags.writeable = False
    return values


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class CandidateGrid:
    """Conical grid of HAPS candidates (azimuth x elevation x altitude) around a center.

    Parameters
    ----------
    center_lla : array_like, shape (3,)
        Region center ``(lat_deg, lon_deg, alt_m)``; the rays start here.
    az_step_deg : float
        Azimuth step; azimuths are ``0, step, ...`` strictly below 360 deg.
    el_step_deg, el_min_deg, el_max_deg : float
        Elevation step and inclusive range, degrees within [0, 90].
    alt_step_m, alt_min_m, alt_max_m : float
        Geodetic altitude step and inclusive range, metres above the WGS-84 ellipsoid; the
        lowest altitude must exceed the center's.

    Notes
    -----
    An axis holds ``start + k * step`` for every k that stays within its range (a range that
    is a whole number of steps, to 1e-9 relative, includes its end), rounded to 10 decimals
    so that decimal steps give exact decimal values (14.1, not 14.100000000000001). See the
    module docstring for the flat index order.
    """

    center_lla: tuple[float, float, float]
    az_step_deg: float = 0.1
    el_step_deg: float = 0.1
    el_min_deg: float = 10.0
    el_max_deg: float = 89.9
    alt_step_m: float = 1000.0
    alt_min_m: float = 18000.0
    alt_max_m: float = 22000.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_lla", validated_center_lla(self.center_lla))
        for name in (
            "az_step_deg",
            "el_step_deg",
            "el_min_deg",
            "el_max_deg",
            "alt_step_m",
            "alt_min_m",
            "alt_max_m",
        ):
            object.__setattr__(self, name, _finite_float(name, getattr(self, name)))
        self._validate_ranges()

    @classmethod
    def for_region(cls, region: Region, **steps: float) -> CandidateGrid:
        """The grid of a region: rays from its centre, elevations from its mask, altitudes
        spanning its band.

        Parameters
        ----------
        region : Region
        **steps : float
            ``az_step_deg``, ``el_step_deg``, ``el_max_deg`` and ``alt_step_m``, defaulting as
            in the constructor.
        """
        region = require_region(region, "CandidateGrid.for_region")
        return cls(
            region.center_lla,
            el_min_deg=region.elevation_mask_deg,
            alt_min_m=region.alt_min_m,
            alt_max_m=region.alt_max_m,
            **steps,
        )

    def _validate_ranges(self) -> None:
        for name in ("az_step_deg", "el_step_deg", "alt_step_m"):
            if not getattr(self, name) > 0.0:
                raise InvalidInputError(f"{name} = {getattr(self, name)} must be > 0")
        if self.el_min_deg < 0.0:
            raise InvalidInputError(
                f"el_min_deg = {self.el_min_deg} must be >= 0; rays below the horizon never "
                "climb to a HAPS altitude"
            )
        if self.el_max_deg > 90.0:
            raise InvalidInputError(
                f"el_max_deg = {self.el_max_deg} must be <= 90 (90 deg is the zenith)"
            )
        if self.el_min_deg > self.el_max_deg:
            raise InvalidInputError(
                f"el_min_deg = {self.el_min_deg} exceeds el_max_deg = {self.el_max_deg}; swap them"
            )
        if self.alt_min_m > self.alt_max_m:
            raise InvalidInputError(
                f"alt_min_m = {self.alt_min_m} exceeds alt_max_m = {self.alt_max_m}; swap them"
            )
        if not self.alt_min_m > self.center_lla[2]:
            raise InvalidInputError(
                f"alt_min_m = {self.alt_min_m} must exceed the center altitude "
                f"{self.center_lla[2]} m; altitudes are metres above the WGS-84 ellipsoid"
            )

    # ----------------------------------------------------------------------------- axes

    @cached_property
    def _axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        n_az = _axis_count(360.0, self.az_step_deg)
        az = _axis_values(0.0, self.az_step_deg, n_az)
        if az[-1] >= 360.0:  # 360 is azimuth 0 again
            az = az[:-1]
        n_el = _axis_count(self.el_max_deg - self.el_min_deg, self.el_step_deg)
        n_alt = _axis_count(self.alt_max_m - self.alt_min_m, self.alt_step_m)
        return (
            az,
            _axis_values(self.el_min_deg, self.el_step_deg, n_el),
            _axis_values(self.alt_min_m, self.alt_step_m, n_alt),
        )

    def axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The axis values ``(az_deg, el_deg, alt_m)`` (read-only arrays)."""
        return self._axes

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_az, n_el, n_alt)``."""
        az, el, alt = self._axes
        return az.size, el.size, alt.size

    def __len__(self) -> int:
        n_az, n_el, n_alt = self.shape
        return n_az * n_el * n_alt

    # -------------------------------------------------------------------------- indexing

    def _check_indices(self, indices: ArrayLike) -> NDArray[np.int64]:
        raw = np.asarray(indices)
        if raw.dtype.kind not in "iu":
            raise InvalidInputError(
                f"candidate indices must be integers, got dtype {raw.dtype}; "
                "pass flat indices from 0 to len(grid) - 1"
            )
        flat = raw.astype(np.int64)
        if flat.size and (flat.min() < 0 or flat.max() >= len(self)):
            bad = flat[(flat < 0) | (flat >= len(self))].ravel()[0]
            raise InvalidInputError(
                f"candidate index {bad} is outside 0 .. {len(self) - 1} (len(grid) - 1)"
            )
        return flat

    def index_to_az_el_alt(
        self, indices: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Nominal azimuth (deg), elevation (deg) and altitude (m) of flat indices.

        Parameters
        ----------
        indices : array_like of int
            Flat candidate indices in ``[0, len(grid))``, any shape.

        Returns
        -------
        az_deg, el_deg, alt_m : ndarray
            Same shape as ``indices``.
        """
        i_az, i_el, i_alt = np.unravel_index(self._check_indices(indices), self.shape)
        az, el, alt = self._axes
        return az[i_az], el[i_el], alt[i_alt]

    def position(self, indices: ArrayLike) -> NDArray[np.float64]:
        """ECEF positions (metres) of flat indices, shape ``(*indices.shape, 3)``."""
        az_deg, el_deg, alt_m = self.index_to_az_el_alt(indices)
        shape = az_deg.shape
        direction, sin_el = self._directions(az_deg.ravel(), el_deg.ravel())
        ecef_m = self._points(direction, sin_el, alt_m.ravel())
        return ecef_m.reshape(*shape, 3)

    # --------------------------------------------------------------------------- chunks

    def chunks(
        self, chunk_size: int = DEFAULT_CHUNK_SIZE, *, workers: int | None = None, start: int = 0
    ) -> Iterator[GridChunk]:
        """Yield the grid from flat index ``start`` on as consecutive :class:`GridChunk` runs,
        in flat index order.

        Only the chunks being computed (at most ``workers + 1``) are held in memory; the grid
        is never materialized.

        Parameters
        ----------
        chunk_size : int
            Candidates per chunk (the last chunk may be shorter).
        workers : int, optional
            Threads computing chunks ahead of the consumer; default: the CPUs available to
            the process. ``1`` computes each chunk in the calling thread when it is requested.
        start : int
            First flat index (0: the whole grid; a resumed search passes a chunk boundary).

        Yields
        ------
        GridChunk
            Chunks whose ``start`` and lengths tile ``start .. len(grid)`` exactly.
        """
        chunk_size = _positive_int("chunk_size", chunk_size)
        workers = _default_workers() if workers is None else _positive_int("workers", workers)
        if not 0 <= start <= len(self):
            raise InvalidInputError(f"start = {start} is outside 0 .. {len(self)} (len(grid))")
        starts = range(start, len(self), chunk_size)
        if workers == 1:
            for start in starts:
                yield self._chunk(start, min(start + chunk_size, len(self)))
            return
        yield from self._threaded_chunks(starts, chunk_size, workers)

    def _threaded_chunks(self, starts: range, chunk_size: int, workers: int) -> Iterator[GridChunk]:
        pending: deque[Future[GridChunk]] = deque()
        pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="hapsmodel-grid")
        try:
            for start in starts:
                pending.append(pool.submit(self._chunk, start, min(start + chunk_size, len(self))))
                if len(pending) > workers:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def materialize(
        self, chunk_size: int = DEFAULT_CHUNK_SIZE, *, workers: int | None = None
    ) -> NDArray[np.float64]:
        """ECEF positions of every candidate, shape ``(len(grid), 3)``, in flat index order.

        Warning: this holds the whole grid in memory, ``len(grid) * 3 * 8`` bytes, i.e.
        14.4 M x 3 x 8 B = 346 MB for the default grid. Prefer :meth:`chunks` when the
        candidates can be processed piecewise.
        """
        ecef_m = np.empty((len(self), 3))
        for chunk in self.chunks(chunk_size, workers=workers):
            ecef_m[chunk.start : chunk.stop] = chunk.ecef_m
        return ecef_m

    # -------------------------------------------------------------------------- geometry

    @cached_property
    def _frame(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Center ECEF (3,) and ECEF -> ENU rotation (3, 3) of the center."""
        lat_deg, lon_deg, alt_m = self.center_lla
        return geodesy.lla_to_ecef(lat_deg, lon_deg, alt_m), geodesy.enu_rotation(lat_deg, lon_deg)

    def _directions(
        self, az_deg: NDArray[np.float64], el_deg: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """ECEF unit directions (k, 3) of rays (az, el) and sin(el) (k,)."""
        az, el = np.radians(az_deg), np.radians(el_deg)
        return geodesy.enu_unit_vector(az, el) @ self._frame[1], np.sin(el)

    def _chunk(self, start: int, stop: int) -> GridChunk:
        """Candidates ``start .. stop - 1``, solved ray by ray (all altitudes of a ray at once)."""
        n_alt = self.shape[2]
        first_ray, end_ray = start // n_alt, -(-stop // n_alt)
        rays = np.arange(first_ray, end_ray)
        az_axis, el_axis, alt_axis = self._axes
        i_az, i_el = np.divmod(rays, self.shape[1])
        ecef_m = np.empty((rays.size, n_alt, 3))
        for lo in range(0, rays.size, _BLOCK_RAYS):
            block = slice(lo, lo + _BLOCK_RAYS)
            direction, sin_el = self._directions(az_axis[i_az[block]], el_axis[i_el[block]])
            ecef_m[block] = self._points(direction[:, None, :], sin_el[:, None], alt_axis)
        offset = first_ray * n_alt
        flat = slice(start - offset, stop - offset)
        return GridChunk(
            start=start,
            az_deg=np.repeat(az_axis[i_az], n_alt)[flat],
            el_deg=np.repeat(el_axis[i_el], n_alt)[flat],
            alt_m=np.tile(alt_axis, rays.size)[flat],
            ecef_m=ecef_m.reshape(-1, 3)[flat],
        )

    def _points(
        self,
        direction: NDArray[np.float64],
        sin_el: NDArray[np.float64],
        alt_m: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """ECEF points (..., 3) where rays from the center reach geodetic altitude ``alt_m``."""
        return geodesy.climb_to_altitude(
            self._frame[0], self.center_lla[2], direction, sin_el, alt_m
        )


def _finite_float(name: str, value: object) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise InvalidInputError(f"{name} must be finite, got {number}")
    return number


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InvalidInputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
