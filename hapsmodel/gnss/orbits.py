"""GPS satellite positions: epoch grids, TLE files (SGP4) and the nominal 24-slot constellation.

The TLE files themselves are read and validated by :mod:`hapsmodel.gnss.tle`; this module
propagates their element sets.

Conventions
-----------
* Epochs are float UTC unix seconds (``epochs_unix_s``), i.e. seconds since
  1970-01-01T00:00Z with every day 86,400 s long (leap seconds are not counted), as
  returned by :meth:`datetime.datetime.timestamp`.
* Positions are ITRS/ECEF metres in an :class:`OrbitSet` of shape (epochs, satellites, 3).
  Polar motion is neglected (skyfield's default without IERS data), which moves GPS
  satellites by well under 15 m.

Time scales come from skyfield's built-in leap-second and Delta-T tables
(``load.timescale(builtin=True)``): nothing here ever touches the network.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from functools import cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from skyfield.api import EarthSatellite, load
from skyfield.framelib import itrs
from skyfield.timelib import Time, Timescale

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.gnss.systems import SYSTEMS, system_of_name
from hapsmodel.gnss.tle import TleRecord, load_tle_file

__all__ = [
    "GPS_MU_M3_S2",
    "NOMINAL_GPS_EPOCH_UTC",
    "NOMINAL_GPS_INCLINATION_DEG",
    "NOMINAL_GPS_RAAN_RATE_DEG_S",
    "NOMINAL_GPS_SEMI_MAJOR_AXIS_M",
    "NOMINAL_GPS_SLOTS",
    "OrbitSet",
    "epoch_grid",
    "nominal_gps_positions",
    "parse_utc",
    "tle_positions",
]

_DAY_S = 86400.0

# ---------------------------------------------------------------------------------------
# Epochs
# ---------------------------------------------------------------------------------------


def parse_utc(start: datetime | str) -> datetime:
    """A timezone-aware UTC :class:`datetime` from a datetime or an ISO-8601 string.

    Parameters
    ----------
    start : datetime or str
        E.g. ``"2025-11-21T00:00Z"``, ``"2025-11-21T00:00:00+00:00"`` or
        ``"2025-11-21 03:30"``. A naive datetime or string is taken as UTC; an aware one
        is converted to UTC.

    Raises
    ------
    InvalidInputError
        If ``start`` is neither a datetime nor ISO-8601 text.
    """
    if isinstance(start, str):
        try:
            start = datetime.fromisoformat(start.strip())
        except ValueError:
            raise InvalidInputError(
                f"cannot read the time {start!r}; give an ISO-8601 UTC time such as "
                "'2025-11-21T00:00Z' or '2025-11-21T00:00:00+00:00'"
            ) from None
    if not isinstance(start, datetime):
        raise InvalidInputError(
            f"a start time must be a datetime or an ISO-8601 string, got "
            f"{type(start).__name__}; e.g. pass '2025-11-21T00:00Z'"
        )
    if start.tzinfo is None or start.utcoffset() is None:
        return start.replace(tzinfo=UTC)
    return start.astimezone(UTC)


def _check_step_count(step_s: float, count: int) -> None:
    if isinstance(step_s, bool) or not isinstance(step_s, int | float | np.number):
        raise InvalidInputError(f"step_s must be a number of seconds, got {step_s!r}")
    if not (np.isfinite(step_s) and step_s > 0.0):
        raise InvalidInputError(
            f"step_s = {step_s} s is not a positive time step; pass e.g. step_s=900.0 for "
            "15-minute epochs"
        )
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InvalidInputError(
            f"count = {count!r} is not a whole number of epochs >= 1; pass e.g. count=97 "
            "for one day at 15-minute steps"
        )


def epoch_grid(
    start: datetime | str, step_s: float = 900.0, count: int = 97
) -> NDArray[np.float64]:
    """Evenly spaced epochs as UTC unix seconds.

    Parameters
    ----------
    start : datetime or str
        First epoch (see :func:`parse_utc`; naive means UTC).
    step_s : float
        Spacing in seconds, > 0. The default 900 s with ``count=97`` spans one day,
        both ends included.
    count : int
        Number of epochs, >= 1.

    Returns
    -------
    ndarray, shape (count,)
        ``start + step_s * k`` for ``k = 0 .. count-1``, unix seconds.
    """
    _check_step_count(step_s, count)
    start_unix_s = parse_utc(start).timestamp()
    return start_unix_s + float(step_s) * np.arange(int(count), dtype=float)


def as_epochs(epochs_unix_s: ArrayLike) -> NDArray[np.float64]:
    epochs = np.asarray(epochs_unix_s, dtype=float)
    if epochs.ndim != 1 or epochs.size == 0 or not np.all(np.isfinite(epochs)):
        raise InvalidInputError(
            f"epochs must be a non-empty 1-D array of finite unix seconds, got shape "
            f"{epochs.shape}; build one with epoch_grid('2025-11-21T00:00Z')"
        )
    return epochs


@cache
def _timescale() -> Timescale:
    """The skyfield Timescale built from its bundled tables (built once, never downloads)."""
    return load.timescale(builtin=True)


def skyfield_time(epochs_unix_s: NDArray[np.float64]) -> Time:
    # Split into whole days and seconds of day: ts.utc(1970, 1, 1, 0, 0, unix_s) would count
    # the leap seconds inserted since 1970 as elapsed seconds, which unix time does not.
    days, seconds = np.divmod(epochs_unix_s, _DAY_S)
    return _timescale().utc(1970, 1, 1 + days, 0, 0, seconds)


# ---------------------------------------------------------------------------------------
# Orbit container
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OrbitSet:
    """Satellite positions at a common set of epochs.

    Attributes
    ----------
    names : tuple of str, length S
        Satellite names.
    epochs_unix_s : ndarray, shape (E,)
        UTC unix seconds.
    ecef_m : ndarray, shape (E, S, 3)
        ITRS/ECEF positions, metres.
    systems : tuple of str, length S
        GNSS system of every satellite (one of :data:`hapsmodel.gnss.systems.SYSTEMS`);
        empty (the default) means all ``"gps"``.

    The arrays are stored as read-only float64 copies.
    """

    names: tuple[str, ...]
    epochs_unix_s: NDArray[np.float64]
    ecef_m: NDArray[np.float64]
    systems: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        names = tuple(str(name) for name in self.names)
        systems = tuple(str(s) for s in self.systems) or ("gps",) * len(names)
        if len(systems) != len(names) or not set(systems) <= set(SYSTEMS):
            raise InvalidInputError(
                f"systems must give one of {', '.join(SYSTEMS)} for each of the {len(names)} "
                f"satellites, got {systems!r:.200}"
            )
        epochs = np.array(self.epochs_unix_s, dtype=float)
        ecef = np.array(self.ecef_m, dtype=float)
        if epochs.ndim != 1:
            raise InvalidInputError(f"epochs_unix_s must be 1-D, got shape {epochs.shape}")
        expected = (epochs.size, len(names), 3)
        if ecef.shape != expected:
            raise InvalidInputError(
                f"ecef_m must have shape (epochs, satellites, 3) = {expected}, got {ecef.shape}"
            )
        epochs.setflags(write=False)
        ecef.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "systems", systems)
        object.__setattr__(self, "epochs_unix_s", epochs)
        object.__setattr__(self, "ecef_m", ecef)


def _satellite_ecef_m(record: TleRecord, t: Time, path: Path) -> NDArray[np.float64]:
    """ITRS positions (E, 3) in metres of one element set at the times ``t``."""
    name, line1, line2 = record
    try:
        sat = EarthSatellite(line1, line2, name, _timescale())
    except (ValueError, IndexError) as exc:
        raise DataFileError(f"TLE file {path}: satellite {name!r} cannot be read ({exc})") from None
    position = sat.at(t)
    xyz_m = np.asarray(position.frame_xyz(itrs).m, dtype=float).reshape(3, -1).T
    messages = np.broadcast_to(np.asarray(position.message, dtype=object), xyz_m.shape[:1])
    failed = np.flatnonzero(
        np.array([bool(m) for m in messages]) | ~np.all(np.isfinite(xyz_m), axis=1)
    )
    if failed.size:
        k = int(failed[0])
        raise DataFileError(
            f"TLE file {path}: SGP4 cannot propagate satellite {name!r} to epoch index {k} "
            f"({messages[k] or 'non-finite position'}); use a fresher element set or drop "
            "this satellite"
        )
    return xyz_m


def _tle_systems(records: list[TleRecord], system: str, path: Path) -> tuple[str, ...]:
    """The system of every record: ``system`` for all, or by name for ``"auto"``."""
    if system != "auto":
        if system not in SYSTEMS:
            raise InvalidInputError(
                f"unknown TLE system {system!r}; give 'auto' (by satellite name) or one of "
                f"{', '.join(SYSTEMS)}"
            )
        return (system,) * len(records)
    systems = []
    for name, _, _ in records:
        found = system_of_name(name)
        if found is None:
            raise DataFileError(
                f"TLE file {path}: cannot tell the GNSS system of satellite {name!r} from its "
                "name (CelesTrak names such as 'GPS BIIR-2 (PRN 13)', 'GSAT0101 (PRN E11)', "
                "'BEIDOU-3 M1 (C19)', 'COSMOS 2425 (GLONASS)' are recognised); rename it, or "
                'take the whole file as one system with tle_system = "gps" in [orbits] '
                "(--tle-system gps)"
            )
        systems.append(found)
    return tuple(systems)


def tle_positions(path: str | Path, epochs_unix_s: ArrayLike, system: str = "gps") -> OrbitSet:
    """Positions of every satellite of a TLE file, propagated with SGP4 (skyfield).

    Parameters
    ----------
    path : str or Path
        CelesTrak-style TLE file (see :func:`hapsmodel.gnss.tle.load_tle_file`).
    epochs_unix_s : array_like, shape (E,)
        UTC unix seconds.
    system : str
        GNSS system of every satellite of the file (one of
        :data:`hapsmodel.gnss.systems.SYSTEMS`; default GPS), or ``"auto"`` to tell each
        satellite's system from its name (:func:`hapsmodel.gnss.systems.system_of_name`).

    Returns
    -------
    OrbitSet
        Names and systems from the file, positions in ITRS metres, shape (E, S, 3).

    Raises
    ------
    DataFileError
        For a bad file (see :func:`hapsmodel.gnss.tle.load_tle_file`), a name whose system
        ``"auto"`` cannot tell, or if SGP4 reports an error for a satellite at some epoch
        (the message names the satellite).
    """
    epochs = as_epochs(epochs_unix_s)
    path = Path(path)
    records = load_tle_file(path)
    systems = _tle_systems(records, system, path)
    t = skyfield_time(epochs)
    ecef_m = np.stack([_satellite_ecef_m(record, t, path) for record in records], axis=1)
    return OrbitSet(tuple(r[0] for r in records), epochs, ecef_m, systems)


# ---------------------------------------------------------------------------------------
# Nominal 24-slot GPS constellation
# ---------------------------------------------------------------------------------------

GPS_MU_M3_S2 = 3.986005e14
"""WGS-84 Earth gravitational parameter as used by GPS (IS-GPS-200), m^3/s^2."""
NOMINAL_GPS_SEMI_MAJOR_AXIS_M = 26_559_700.0
"""Semi-major axis of the nominal slots (SPS PS 2001, Section 3.1), metres."""
NOMINAL_GPS_INCLINATION_DEG = 55.0
"""Inclination of the nominal slots (SPS PS 2001, Section 3.1), degrees."""
NOMINAL_GPS_RAAN_RATE_DEG_S = -4.4874e-7
"""Rate of right ascension of the nominal slots (SPS PS 2001, Table A-2-1), deg/s.

This is the J2 nodal regression of a 55 deg, 26,559.7 km circular orbit
(-1.5 n J2 (a_e/a)^2 cos i = -4.489e-7 deg/s), about -0.0388 deg/day.
"""
NOMINAL_GPS_EPOCH_UTC = datetime(1993, 7, 1, tzinfo=UTC)
"""Reference epoch of the slot table (0000Z, 1 July 1993)."""

_PLANE_RAAN_A_DEG = 272.847
_SLOT_ARG_LAT_DEG = {
    "A": (268.126, 161.786, 11.676, 41.806),
    "B": (80.956, 173.336, 309.976, 204.376),
    "C": (111.876, 11.796, 339.666, 241.556),
    "D": (135.226, 265.446, 35.156, 167.356),
    "E": (197.046, 302.596, 66.066, 333.686),
    "F": (238.886, 345.226, 105.206, 135.346),
}

NOMINAL_GPS_SLOTS: tuple[tuple[str, float, float], ...] = tuple(
    (f"{plane}{k + 1}", (_PLANE_RAAN_A_DEG + 60.0 * p) % 360.0, arg_lat_deg)
    for p, (plane, arg_lats) in enumerate(_SLOT_ARG_LAT_DEG.items())
    for k, arg_lat_deg in enumerate(arg_lats)
)
"""The 24 baseline slots as ``(name, RAAN_deg, argument_of_latitude_deg)`` at the epoch.

SPS PS 2001, Table 3-1 ("Reference Orbit Slot Assignments as of the Defined Epoch"),
RAAN referenced to FK5/J2000 with a Greenwich hour angle of 18h36m14.4s at the epoch.
"""

# GMST at the epoch from skyfield (IAU 2006 with its built-in UT1-UTC = +0.60 s) is
# 18h36m13.875s, 0.525 s of time (0.0022 deg, ~1 km along the GPS orbit) less than the
# standard's Greenwich hour angle of 18h36m14.4s; GAST is 18h36m14.894s. The standard's value
# lies between the two, so using GMST for the Earth rotation is consistent with it.


def elapsed_since_nominal_epoch_s(t: Time) -> NDArray[np.float64]:
    """SI seconds (TT) since the slot epoch; includes leap seconds, unlike unix time."""
    t0 = _timescale().from_datetime(NOMINAL_GPS_EPOCH_UTC)
    return ((t.whole - t0.whole) + (t.tt_fraction - t0.tt_fraction)) * _DAY_S


def _circular_ecef_m(
    node_lon_rad: NDArray[np.float64], arg_lat_rad: NDArray[np.float64]
) -> NDArray[np.float64]:
    """ECEF positions of circular nominal orbits from node longitude and argument of latitude."""
    inc = np.radians(NOMINAL_GPS_INCLINATION_DEG)
    cos_u, sin_u = np.cos(arg_lat_rad), np.sin(arg_lat_rad)
    cos_n, sin_n = np.cos(node_lon_rad), np.sin(node_lon_rad)
    x = cos_n * cos_u - sin_n * sin_u * np.cos(inc)
    y = sin_n * cos_u + cos_n * sin_u * np.cos(inc)
    z = sin_u * np.sin(inc)
    return NOMINAL_GPS_SEMI_MAJOR_AXIS_M * np.stack([x, y, z], axis=-1)


def nominal_gps_positions(epochs_unix_s: ArrayLike) -> OrbitSet:
    """Positions of the 24-slot baseline GPS constellation of the SPS Performance Standard.

    Model (GPS SPS Performance Standard, 3rd ed., October 2001, Section 3.1 Table 3-1 and
    Appendix A Table A-2-1, the almanac form of the same nominal constellation plan):

    * at the epoch 1993-07-01 00:00 UTC each slot is on a circular orbit of semi-major
      axis 26,559.7 km and inclination 55 deg, with the RAAN and argument of latitude of
      :data:`NOMINAL_GPS_SLOTS` (plane A..F: RAAN = 272.847 + 60 k deg);
    * the argument of latitude advances at the Keplerian mean motion
      ``sqrt(mu / a^3)`` with ``mu = 3.986005e14`` (the almanac's A with no correction,
      as in IS-GPS-200 almanac propagation), a period of 43,077.0 s;
    * the RAAN drifts at the standard's almanac rate -4.4874e-7 deg/s (J2 nodal
      regression);
    * elapsed time is SI seconds since the epoch (TT differences, so leap seconds count);
    * the inertial position is turned into ECEF by the Greenwich mean sidereal time of
      each epoch from skyfield (``Time.gmst``), so any date works. The standard gives a
      Greenwich hour angle only at its epoch (18h36m14.4s); skyfield's GMST then is
      18h36m13.875s, 0.0022 deg less, well inside the slot tolerances (+-2 deg). As the
      standard does, the RAAN is rotated by the hour angle directly: the ~0.1 deg of
      precession between J2000 and the equinox of date is not applied.

    The relative geometry of the 24 slots is preserved exactly at any date. Their
    orientation with respect to the Earth far from 1993 is that of this free propagation
    (real satellites are manoeuvred to keep their ground tracks), so the result is a
    realistic *nominal* sky, not the sky of the given date.

    Parameters
    ----------
    epochs_unix_s : array_like, shape (E,)
        UTC unix seconds.

    Returns
    -------
    OrbitSet
        Satellites named ``"A1" .. "F4"``, ECEF metres, shape (E, 24, 3).
    """
    epochs = as_epochs(epochs_unix_s)
    t = skyfield_time(epochs)
    elapsed_s = elapsed_since_nominal_epoch_s(t)[:, None]
    names, raan_deg, arg_lat_deg = zip(*NOMINAL_GPS_SLOTS, strict=True)
    mean_motion_rad_s = np.sqrt(GPS_MU_M3_S2 / NOMINAL_GPS_SEMI_MAJOR_AXIS_M**3)
    arg_lat_rad = np.radians(arg_lat_deg) + mean_motion_rad_s * elapsed_s
    raan_rad = np.radians(raan_deg) + np.radians(NOMINAL_GPS_RAAN_RATE_DEG_S) * elapsed_s
    gmst_rad = np.radians(15.0 * np.asarray(t.gmst, dtype=float))[:, None]
    return OrbitSet(names, epochs, _circular_ecef_m(raan_rad - gmst_rad, arg_lat_rad))
