"""Search chart of one HAPS: a bounded, continuous parameterisation of its feasible region.

Chart coordinates ``(x, y, w)`` map to a HAPS position seen from the centre of a
:class:`~hapsmodel.model.region.Region`:

* ``rho = sqrt(x^2 + y^2) = (90 - el_deg) / (90 - elevation_mask_deg)``, so the zenith is the
  origin and the elevation mask is the unit circle;
* ``azimuth = atan2(x, y)`` (clockwise from north: ``+y`` is north, ``+x`` east), so there is
  no wrap-around discontinuity at north, and all azimuths meet smoothly at the zenith;
* ``w`` in ``[0, 1]``: ``alt_m = alt_min_m + w (alt_max_m - alt_min_m)`` (geodetic).

The valid set is the unit disk in ``(x, y)`` times ``[0, 1]`` in ``w``; search operators work
in the box ``x, y in [-1, 1]``, ``w in [0, 1]`` (:meth:`Chart.bounds`) and :meth:`Chart.clip`
maps any point into the valid set. Every decoded valid point satisfies the built-in
constraints (elevation mask and altitude band).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.region import Region, require_region

__all__ = ["Chart", "clip", "decode", "encode"]


def _chart_array(chart: ArrayLike) -> NDArray[np.float64]:
    chart = np.asarray(chart, float)
    if chart.shape[-1:] != (3,):
        raise InvalidInputError(
            f"chart coordinates need a last axis of length 3 (x, y, w), got shape {chart.shape}"
        )
    if not np.all(np.isfinite(chart)):
        raise InvalidInputError("chart coordinates must be finite; got NaN or infinity")
    return chart


def clip(chart: ArrayLike) -> NDArray[np.float64]:
    """Map chart points into the valid set.

    ``(x, y)`` with ``rho > 1`` is scaled radially onto the unit circle (keeping the azimuth)
    and ``w`` is clipped to ``[0, 1]``. Valid points are returned unchanged, so
    ``clip(clip(c)) == clip(c)`` exactly.
    """
    chart = _chart_array(chart).copy()
    rho = np.hypot(chart[..., 0], chart[..., 1])
    scale = np.where(rho > 1.0, 1.0 / np.maximum(rho, 1.0), 1.0)
    chart[..., :2] *= scale[..., None]
    # rounding can leave rho a few ulps above 1; pull those inside so clip is idempotent
    over = np.hypot(chart[..., 0], chart[..., 1]) > 1.0
    chart[over, :2] *= 1.0 - 1e-15
    chart[..., 2] = np.clip(chart[..., 2], 0.0, 1.0)
    return chart


def decode(chart: ArrayLike, region: Region) -> NDArray[np.float64]:
    """Chart coordinates to ECEF positions.

    Points outside the valid set are clipped first (``decode(c) == decode(clip(c))``), so
    every result is feasible. The position is the point on the ray (azimuth, elevation) from
    the centre whose geodetic altitude is ``alt_m``
    (:func:`hapsmodel.gnss.geodesy.point_at_azimuth_elevation`).

    Parameters
    ----------
    chart : array_like, shape (..., 3)
        ``(x, y, w)``.
    region : Region
        Centre, elevation mask and altitude band of the chart.

    Returns
    -------
    ndarray, shape (..., 3)
        ECEF metres.
    """
    region = require_region(region, "chart.decode")
    return _decode(chart, region, _centre_rotation(region))


def _centre_rotation(region: Region) -> NDArray[np.float64]:
    """ECEF -> east/north/up rotation of the region centre."""
    return geodesy.enu_rotation(region.center_lla[0], region.center_lla[1])


def _decode(chart: ArrayLike, region: Region, rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`decode` with the centre's rotation given.

    The same operations as :func:`hapsmodel.gnss.geodesy.point_at_azimuth_elevation` (so the same
    bits), without its range checks, which every clipped chart point passes (elevation in
    [mask, 90] deg, altitude in the band above the centre).
    """
    chart = clip(chart)
    x, y, w = chart[..., 0], chart[..., 1], chart[..., 2]
    el_deg = 90.0 - np.hypot(x, y) * (90.0 - region.elevation_mask_deg)
    az_deg = np.degrees(np.arctan2(x, y))  # the zenith (0, 0) gets azimuth 0: any works
    alt_m = region.alt_min_m + w * (region.alt_max_m - region.alt_min_m)
    direction = geodesy.enu_unit_vector(np.radians(az_deg), np.radians(el_deg)) @ rotation
    return geodesy.climb_to_altitude(
        region.center_ecef_m, region.center_lla[2], direction, np.sin(np.radians(el_deg)), alt_m
    )


def encode(ecef_m: ArrayLike, region: Region) -> NDArray[np.float64]:
    """ECEF positions to chart coordinates (inverse of :func:`decode` on feasible points).

    Infeasible positions map outside the valid set (``rho > 1`` below the mask, ``w``
    outside ``[0, 1]`` out of the band); the result is not clipped.

    Parameters
    ----------
    ecef_m : array_like, shape (..., 3)
        ECEF metres.
    region : Region
        Centre, elevation mask and altitude band of the chart.

    Returns
    -------
    ndarray, shape (..., 3)
        ``(x, y, w)``.
    """
    region = require_region(region, "chart.encode")
    ecef_m = np.asarray(ecef_m, float)
    az_deg, el_deg = geodesy.azimuth_elevation(region.center_ecef_m, ecef_m)
    _, _, alt_m = geodesy.ecef_to_lla(ecef_m)
    rho = (90.0 - el_deg) / (90.0 - region.elevation_mask_deg)
    az = np.radians(az_deg)
    w = (alt_m - region.alt_min_m) / (region.alt_max_m - region.alt_min_m)
    return np.stack([rho * np.sin(az), rho * np.cos(az), w], axis=-1)


@dataclass(frozen=True)
class Chart:
    """The search chart of one region (see the module docstring).

    Parameters
    ----------
    region : Region
        Centre, elevation mask and altitude band.
    """

    region: Region

    def __post_init__(self) -> None:
        require_region(self.region, "Chart")

    def encode(self, ecef_m: ArrayLike) -> NDArray[np.float64]:
        """ECEF (..., 3) to chart (..., 3); see :func:`encode`."""
        return encode(ecef_m, self.region)

    @cached_property
    def _rotation(self) -> NDArray[np.float64]:
        return _centre_rotation(self.region)

    def decode(self, chart: ArrayLike) -> NDArray[np.float64]:
        """Chart (..., 3) to ECEF (..., 3), clipping first; see :func:`decode`."""
        return _decode(chart, self.region, self._rotation)

    @staticmethod
    def clip(chart: ArrayLike) -> NDArray[np.float64]:
        """Map chart points into the valid set; see :func:`clip`."""
        return clip(chart)

    def sample(self, uniforms: ArrayLike) -> NDArray[np.float64]:
        """Chart points uniform over the feasible cone by area in the sky (solid angle seen
        from the centre) and uniform in altitude, from uniforms (..., 3) in [0, 1).

        The zenith angle ``z`` has density proportional to ``sin z`` on ``[0, z_max]``
        (``z_max = 90 deg - mask``): ``cos z = 1 - u0 (1 - cos z_max)``; the azimuth is
        ``360 deg * u1`` and ``w = u2``. Every point is valid (none lies on the boundary
        unless ``u0`` rounds to 1).
        """
        u = np.asarray(uniforms, float)
        z_max = np.radians(90.0 - self.region.elevation_mask_deg)
        zenith = np.arccos(1.0 - u[..., 0] * (1.0 - np.cos(z_max)))
        rho, az = np.minimum(zenith / z_max, 1.0), 2.0 * np.pi * u[..., 1]
        return np.stack([rho * np.sin(az), rho * np.cos(az), u[..., 2]], axis=-1)

    @staticmethod
    def bounds() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Box bounds ``(lower, upper)`` of the chart coordinates for search operators."""
        return np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 1.0])
