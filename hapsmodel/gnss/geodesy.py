"""WGS-84 geodesy: geodetic <-> ECEF, local ENU frames, azimuth/elevation and ray points.

Conventions
-----------
* Geodetic coordinates are ``lat_deg`` (north positive), ``lon_deg`` (east positive) and
  ``alt_m`` (height above the WGS-84 ellipsoid, metres).
* ECEF coordinates are metres, last array axis of length 3.
* Azimuth is measured clockwise from north in ``[0, 360)`` degrees; elevation is the angle
  above the local geodetic horizon (the plane normal to the ellipsoid normal).

All numpy functions broadcast over leading axes. The CasADi twins at the end build symbolic
expressions used by the optimization constraints; they share the formulas of the numpy code.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import GeometryError, InvalidInputError

__all__ = [
    "WGS84_A_M",
    "WGS84_E2",
    "WGS84_F",
    "azimuth_elevation",
    "climb_to_altitude",
    "ecef_to_enu",
    "ecef_to_lla",
    "elevation_deg_casadi",
    "enu_rotation",
    "enu_to_ecef",
    "enu_unit_vector",
    "geodetic_altitude_m_casadi",
    "lla_to_ecef",
    "point_at_azimuth_elevation",
    "up_vector",
    "vermeille_latitude_height",
]

WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis (metres)."""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening."""
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
"""WGS-84 first eccentricity squared."""

_E4 = WGS84_E2**2
_ALT_TOL_M = 1e-7
_MAX_NEWTON = 30


def _check_latitude(lat_deg: NDArray[np.float64]) -> None:
    if not np.all(np.isfinite(lat_deg)) or np.any(np.abs(lat_deg) > 90.0):
        bad = lat_deg[~(np.abs(lat_deg) <= 90.0)].ravel()[0]
        raise InvalidInputError(
            f"latitude {bad} deg is outside [-90, 90]; pass latitude first and in degrees "
            "(lat_deg, lon_deg, alt_m)"
        )


def lla_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike) -> NDArray[np.float64]:
    """Geodetic latitude, longitude and ellipsoidal height to ECEF.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Geodetic latitude in [-90, 90] and longitude, degrees.
    alt_m : array_like
        Height above the WGS-84 ellipsoid, metres.

    Returns
    -------
    ndarray, shape (..., 3)
        ECEF coordinates in metres (broadcast shape of the inputs, plus 3).
    """
    lat_deg, lon_deg, alt_m = np.broadcast_arrays(
        np.asarray(lat_deg, float), np.asarray(lon_deg, float), np.asarray(alt_m, float)
    )
    _check_latitude(lat_deg)
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    n_m = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)
    x = (n_m + alt_m) * cos_lat * np.cos(lon)
    y = (n_m + alt_m) * cos_lat * np.sin(lon)
    z = (n_m * (1.0 - WGS84_E2) + alt_m) * sin_lat
    return np.stack([x, y, z], axis=-1)


def vermeille_latitude_height(
    x: Any, y: Any, z: Any, sqrt: Any, atan2: Any, cbrt: Any
) -> tuple[Any, Any]:
    """Exact ECEF -> (geodetic latitude in radians, height) of Vermeille (2004).

    Written once for numpy and CasADi (the math functions are passed in). Valid for every
    point outside the small evolute region around the Earth's centre (|r| < ~43 km), i.e. for
    all heights above about -6,300 km.
    """
    rho2 = x * x + y * y
    rho = sqrt(rho2)
    p = rho2 / WGS84_A_M**2
    q = (1.0 - WGS84_E2) / WGS84_A_M**2 * z * z
    r = (p + q - _E4) / 6.0
    s = _E4 * p * q / (4.0 * r * r * r)
    t = cbrt(1.0 + s + sqrt(s * (2.0 + s)))
    u = r * (1.0 + t + 1.0 / t)
    v = sqrt(u * u + _E4 * q)
    w = WGS84_E2 * (u + v - q) / (2.0 * v)
    k = sqrt(u + v + w * w) - w
    d = k * rho / (k + WGS84_E2)
    dz = sqrt(d * d + z * z)
    lat = 2.0 * atan2(z, d + dz)
    h = (k + WGS84_E2 - 1.0) / k * dz
    return lat, h


def ecef_to_lla(
    ecef_m: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ECEF to geodetic latitude, longitude and ellipsoidal height (closed form, exact).

    Parameters
    ----------
    ecef_m : array_like, shape (..., 3)
        ECEF coordinates, metres. Any point farther than 100 km from the Earth's centre.

    Returns
    -------
    lat_deg, lon_deg, alt_m : ndarray, shape (...)
        Longitude in (-180, 180].
    """
    ecef_m = np.asarray(ecef_m, float)
    if ecef_m.shape[-1:] != (3,):
        raise InvalidInputError(f"ECEF positions need a last axis of length 3, got {ecef_m.shape}")
    x, y, z = ecef_m[..., 0], ecef_m[..., 1], ecef_m[..., 2]
    if np.any(x * x + y * y + z * z < 1e10):
        raise GeometryError(
            "an ECEF point lies within 100 km of the Earth's centre; ECEF inputs must be in "
            "metres (not kilometres)"
        )
    lat, alt_m = vermeille_latitude_height(x, y, z, np.sqrt, np.arctan2, np.cbrt)
    return np.degrees(lat), np.degrees(np.arctan2(y, x)), alt_m


def enu_rotation(lat_deg: ArrayLike, lon_deg: ArrayLike) -> NDArray[np.float64]:
    """Rotation from ECEF to the local east-north-up frame.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows are the east, north and up unit vectors in ECEF.
    """
    lat_deg, lon_deg = np.broadcast_arrays(np.asarray(lat_deg, float), np.asarray(lon_deg, float))
    _check_latitude(lat_deg)
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    zero = np.zeros_like(sl)
    east = np.stack([-so, co, zero], axis=-1)
    north = np.stack([-sl * co, -sl * so, cl], axis=-1)
    up = np.stack([cl * co, cl * so, sl], axis=-1)
    return np.stack([east, north, up], axis=-2)


def up_vector(lat_deg: ArrayLike, lon_deg: ArrayLike) -> NDArray[np.float64]:
    """Unit ellipsoid normal (local up) in ECEF, shape (..., 3)."""
    return enu_rotation(lat_deg, lon_deg)[..., 2, :]


def _ref_frame(ref_lla: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    ref = np.asarray(ref_lla, float)
    if ref.shape != (3,):
        raise InvalidInputError(
            f"a reference point is (lat_deg, lon_deg, alt_m), got an array of shape {ref.shape}"
        )
    return lla_to_ecef(*ref), enu_rotation(ref[0], ref[1])


def ecef_to_enu(ecef_m: ArrayLike, ref_lla: ArrayLike) -> NDArray[np.float64]:
    """ECEF points to east/north/up metres relative to ``ref_lla = (lat_deg, lon_deg, alt_m)``."""
    origin, rot = _ref_frame(ref_lla)
    return (np.asarray(ecef_m, float) - origin) @ rot.T


def enu_to_ecef(enu_m: ArrayLike, ref_lla: ArrayLike) -> NDArray[np.float64]:
    """East/north/up metres relative to ``ref_lla`` back to ECEF (inverse of ecef_to_enu)."""
    origin, rot = _ref_frame(ref_lla)
    return np.asarray(enu_m, float) @ rot + origin


def azimuth_elevation(
    receiver_ecef_m: ArrayLike, source_ecef_m: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Azimuth and elevation of sources seen from receivers (geodetic local frame).

    Parameters
    ----------
    receiver_ecef_m, source_ecef_m : array_like, shape (..., 3)
        Broadcastable ECEF positions, metres.

    Returns
    -------
    az_deg : ndarray
        Azimuth clockwise from north in [0, 360).
    el_deg : ndarray
        Elevation above the receiver's horizon in [-90, 90].
    """
    rx = np.asarray(receiver_ecef_m, float)
    lat_deg, lon_deg, _ = ecef_to_lla(rx)
    rot = enu_rotation(lat_deg, lon_deg)
    los = np.asarray(source_ecef_m, float) - rx
    enu = np.einsum("...ij,...j->...i", rot, los)
    horiz = np.hypot(enu[..., 0], enu[..., 1])
    az_deg = np.degrees(np.arctan2(enu[..., 0], enu[..., 1])) % 360.0
    az_deg = np.where(az_deg >= 360.0, 0.0, az_deg)  # -0 and -tiny wrap to exactly 360.0
    el_deg = np.degrees(np.arctan2(enu[..., 2], horiz))
    return az_deg, el_deg


def point_at_azimuth_elevation(
    ref_lla: ArrayLike, az_deg: ArrayLike, el_deg: ArrayLike, alt_m: ArrayLike
) -> NDArray[np.float64]:
    """The point on the ray (az, el) from a reference whose geodetic altitude is ``alt_m``.

    The ray starts at ``ref_lla = (lat_deg, lon_deg, alt_m)`` and leaves it at azimuth
    ``az_deg`` and elevation ``el_deg`` of the reference's local frame. The range along the
    ray is found by Newton's method on the exact geodetic height (the gradient of geodetic
    height is the ellipsoid normal at the point), started from the spherical closed form, so
    the result's geodetic altitude equals ``alt_m`` to well below a millimetre: Earth's
    curvature and flattening are both honoured.

    Returns
    -------
    ndarray, shape (..., 3)
        ECEF metres.
    """
    az_deg, el_deg, alt_m = np.broadcast_arrays(
        np.asarray(az_deg, float), np.asarray(el_deg, float), np.asarray(alt_m, float)
    )
    origin, rot = _ref_frame(ref_lla)
    ref_alt_m = float(np.asarray(ref_lla, float)[2])
    if np.any(~(el_deg >= 0.0) | (el_deg > 90.0)):
        raise GeometryError("elevation must lie in [0, 90] deg for a ray to climb to an altitude")
    if np.any(~(alt_m > ref_alt_m)):
        raise GeometryError(
            f"target altitude must exceed the reference altitude {ref_alt_m:.1f} m; "
            "the ray climbs from the reference point"
        )
    direction = enu_unit_vector(np.radians(az_deg), np.radians(el_deg)) @ rot
    return climb_to_altitude(origin, ref_alt_m, direction, np.sin(np.radians(el_deg)), alt_m)


def enu_unit_vector(az_rad: ArrayLike, el_rad: ArrayLike) -> NDArray[np.float64]:
    """East/north/up unit vector (..., 3) of the direction (azimuth, elevation) in radians."""
    az, el = np.asarray(az_rad, float), np.asarray(el_rad, float)
    cos_el = np.cos(el)
    return np.stack([cos_el * np.sin(az), cos_el * np.cos(az), np.sin(el)], axis=-1)


def climb_to_altitude(
    origin_ecef_m: ArrayLike,
    origin_alt_m: float,
    direction: ArrayLike,
    sin_el: ArrayLike,
    alt_m: ArrayLike,
) -> NDArray[np.float64]:
    """Points (..., 3) where rays from ``origin_ecef_m`` reach the geodetic altitude ``alt_m``.

    ``direction`` (..., 3, ECEF unit vectors) and ``sin_el`` (..., their elevation sine at the
    origin) broadcast against ``alt_m``, so a ray shared by several altitudes is given once.
    Newton's method on the exact geodetic height along the ray (its derivative is the
    ellipsoid normal dotted with the direction), started from the spherical closed form; a
    range stops moving once its own step is below 0.1 micrometre, so a point's result does
    not depend on the others solved with it.
    """
    origin = np.asarray(origin_ecef_m, float)
    direction = np.asarray(direction, float)
    sin_el, alt_m = np.asarray(sin_el, float), np.asarray(alt_m, float)
    dx, dy, dz = direction[..., 0], direction[..., 1], direction[..., 2]
    r0_m = float(np.linalg.norm(origin))
    rt_m = r0_m + (alt_m - origin_alt_m)
    rng_m = -r0_m * sin_el + np.sqrt((r0_m * sin_el) ** 2 + rt_m**2 - r0_m**2)
    active = np.ones(rng_m.shape, dtype=bool)
    for _ in range(_MAX_NEWTON):
        x, y, z = origin[0] + rng_m * dx, origin[1] + rng_m * dy, origin[2] + rng_m * dz
        lat_rad, h_m = vermeille_latitude_height(x, y, z, np.sqrt, np.arctan2, np.cbrt)
        # up = (cos lat cos lon, cos lat sin lon, sin lat); cos lon = x / rho, sin lon = y / rho
        rho = np.hypot(x, y)
        horizontal = np.divide(x * dx + y * dy, rho, out=np.zeros_like(rho), where=rho > 0)
        slope = np.cos(lat_rad) * horizontal + np.sin(lat_rad) * dz
        step_m = np.where(active, (h_m - alt_m) / slope, 0.0)
        rng_m = rng_m - step_m
        active &= np.abs(step_m) >= _ALT_TOL_M
        if not active.any():
            break
    else:
        raise GeometryError(  # pragma: no cover - Newton converges for el in [0, 90]
            "the search for the point at the target altitude did not converge; check the "
            "reference point (lat_deg, lon_deg, alt_m) and the elevation"
        )
    return np.stack(
        [origin[0] + rng_m * dx, origin[1] + rng_m * dy, origin[2] + rng_m * dz], axis=-1
    )


def _casadi_cbrt(value: Any) -> Any:
    return value ** (1.0 / 3.0)


def geodetic_altitude_m_casadi(p: ca.MX | ca.SX) -> ca.MX | ca.SX:
    """Geodetic height (metres) of the ECEF point ``p`` (3-vector, metres) as a CasADi expression.

    Same closed form as :func:`ecef_to_lla`.
    """
    _, h = vermeille_latitude_height(p[0], p[1], p[2], ca.sqrt, ca.atan2, _casadi_cbrt)
    return h


def elevation_deg_casadi(p: ca.MX | ca.SX, ref_ecef_m: ArrayLike) -> ca.MX | ca.SX:
    """Elevation (degrees) of ECEF point ``p`` seen from a fixed ECEF reference, CasADi expression.

    Uses the reference's geodetic up vector, like :func:`azimuth_elevation`.
    """
    ref = np.asarray(ref_ecef_m, float).reshape(3)
    lat_deg, lon_deg, _ = ecef_to_lla(ref)
    up = up_vector(lat_deg, lon_deg)
    los = p - ca.DM(ref)
    vertical = ca.dot(ca.DM(up), los)
    horizontal = ca.norm_2(los - vertical * ca.DM(up))
    return ca.atan2(vertical, horizontal) * (180.0 / np.pi)
