"""Nominal MEO constellations of Galileo, BeiDou and GLONASS as Walker 24/3/1 patterns.

The nominal GPS constellation stays :func:`hapsmodel.gnss.orbits.nominal_gps_positions` (the 24
slots of the SPS Performance Standard); :func:`nominal_positions` combines it with these.

Figures (semi-major axis ``a``, inclination ``i``, pattern):

* **Galileo**: 24 satellites in 3 planes, Walker 56 deg: 24/3/1, altitude 23,222 km,
  ``a = 29,600.318 km`` - Galileo OS SIS ICD (Issue 2.0, 2021; its almanac reference
  semi-major axis and nominal inclination) and the EU GNSS Service Centre "Constellation
  information" page. Published period 14 h 04 min 45 s (17 revolutions in 10 sidereal
  days); the Keplerian period of this ``a`` is 14 h 04 min 42 s.
* **BeiDou-3 MEO**: 24 satellites in 3 planes, Walker 55 deg: 24/3/1, altitude 21,528 km,
  ``a = 27,906 km`` - BeiDou SIS ICD (Open Service, B1C/B2a signals, CSNO) and the CSNO
  white paper "Development of the BeiDou Navigation Satellite System". Period about
  12 h 53 min. The 3 GEO and 3 IGSO satellites are not modelled.
* **GLONASS**: 24 satellites in 3 planes, 64.8 deg, 8 per plane 45 deg apart, altitude
  19,100 km, ``a = 25,508 km`` - GLONASS ICD (Navigational radiosignal in bands L1, L2),
  Edition 5.1 (2008), constellation description. Period 11 h 15 min 44 s. Its
  plane-to-plane offset of 15 deg in argument of latitude is Walker phasing f = 1.

Conventions (Walker ``i: t/p/f``): planes ``j = 0, 1, 2`` have the RAAN ``360 j / p`` deg and
satellite ``k = 0 .. 7`` of plane ``j`` the argument of latitude ``360 p k / t + 360 f j / t``
deg (``45 k + 15 j``), both at the epoch 1993-07-01 00:00 UTC of the GPS slot table, in the
J2000 frame. Orbits are circular and Keplerian (mean motion ``sqrt(mu / a^3)``, with the
system's own ``mu``) and their RAAN drifts at the J2 nodal regression
``-1.5 n J2 (R_e / a)^2 cos i``, as the GPS slots drift at their almanac rate. Elapsed time,
the Earth rotation (Greenwich mean sidereal time) and the frames are those of
:func:`~hapsmodel.gnss.orbits.nominal_gps_positions`. As for GPS, the result is a realistic
nominal sky, not the sky of the given date. Satellites are named with the RINEX letter and
the slot, plane by plane: ``E01 .. E24``, ``C01 .. C24``, ``R01 .. R24``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss.orbits import (
    OrbitSet,
    as_epochs,
    elapsed_since_nominal_epoch_s,
    nominal_gps_positions,
    skyfield_time,
)
from hapsmodel.gnss.systems import SYSTEMS

__all__ = [
    "J2",
    "NOMINAL_SOURCES",
    "WALKER_CONSTELLATIONS",
    "WalkerConstellation",
    "nominal_positions",
]

J2 = 1.08262668e-3
"""Earth's second zonal harmonic (GRS80/WGS-84)."""
_EARTH_RADIUS_M = 6_378_137.0


@dataclass(frozen=True)
class WalkerConstellation:
    """A Walker delta pattern ``inclination: total/planes/phasing`` of circular orbits.

    Attributes
    ----------
    system : str
        GNSS system tag.
    prefix : str
        RINEX letter of its satellites' names.
    total, planes, phasing : int
        Walker t, p and f.
    semi_major_axis_m : float
    inclination_deg : float
    mu_m3_s2 : float
        Gravitational parameter of the system's reference frame.
    """

    system: str
    prefix: str
    total: int
    planes: int
    phasing: int
    semi_major_axis_m: float
    inclination_deg: float
    mu_m3_s2: float

    @property
    def mean_motion_rad_s(self) -> float:
        """Keplerian mean motion ``sqrt(mu / a^3)``, rad/s."""
        return float(np.sqrt(self.mu_m3_s2 / self.semi_major_axis_m**3))

    @property
    def period_s(self) -> float:
        """Orbital period, seconds."""
        return 2.0 * np.pi / self.mean_motion_rad_s

    @property
    def raan_rate_rad_s(self) -> float:
        """J2 nodal regression ``-1.5 n J2 (R_e / a)^2 cos i``, rad/s."""
        ratio = _EARTH_RADIUS_M / self.semi_major_axis_m
        return (
            -1.5 * self.mean_motion_rad_s * J2 * ratio**2 * np.cos(np.radians(self.inclination_deg))
        )

    def slots_deg(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """RAAN and argument of latitude (deg) of every slot at the epoch, shape (t,) each."""
        per_plane = self.total // self.planes
        plane, slot = np.divmod(np.arange(self.total), per_plane)
        raan_deg = 360.0 * plane / self.planes
        arg_lat_deg = (360.0 * self.planes * slot + 360.0 * self.phasing * plane) / self.total
        return raan_deg, arg_lat_deg % 360.0

    def positions(self, epochs_unix_s: ArrayLike) -> OrbitSet:
        """ECEF positions (E, t, 3) of the slots at the epochs (UTC unix seconds)."""
        epochs = as_epochs(epochs_unix_s)
        t = skyfield_time(epochs)
        elapsed_s = elapsed_since_nominal_epoch_s(t)[:, None]
        raan0_deg, arg_lat0_deg = self.slots_deg()
        arg_lat = np.radians(arg_lat0_deg) + self.mean_motion_rad_s * elapsed_s
        raan = np.radians(raan0_deg) + self.raan_rate_rad_s * elapsed_s
        gmst = np.radians(15.0 * np.asarray(t.gmst, dtype=float))[:, None]
        node, inc = raan - gmst, np.radians(self.inclination_deg)
        cos_u, sin_u, cos_n, sin_n = np.cos(arg_lat), np.sin(arg_lat), np.cos(node), np.sin(node)
        xyz = np.stack(
            [
                cos_n * cos_u - sin_n * sin_u * np.cos(inc),
                sin_n * cos_u + cos_n * sin_u * np.cos(inc),
                sin_u * np.sin(inc),
            ],
            axis=-1,
        )
        names = tuple(f"{self.prefix}{k + 1:02d}" for k in range(self.total))
        systems = (self.system,) * self.total
        return OrbitSet(names, epochs, self.semi_major_axis_m * xyz, systems)


WALKER_CONSTELLATIONS = {
    "galileo": WalkerConstellation("galileo", "E", 24, 3, 1, 29_600_318.0, 56.0, 3.986004418e14),
    "beidou": WalkerConstellation("beidou", "C", 24, 3, 1, 27_906_000.0, 55.0, 3.986004418e14),
    "glonass": WalkerConstellation("glonass", "R", 24, 3, 1, 25_508_000.0, 64.8, 3.9860044e14),
}
"""The nominal MEO constellations (see the module notes for the sources)."""

NOMINAL_SOURCES = {
    "gps": "nominal 24-slot GPS (SPS PS)",
    "galileo": "nominal Walker 56:24/3/1 Galileo (OS SIS ICD)",
    "beidou": "nominal Walker 55:24/3/1 BeiDou MEO (BDS ICD)",
    "glonass": "nominal 64.8:24/3/1 GLONASS (ICD 5.1)",
}
"""How a build names each nominal constellation in ``orbit_source``."""


def nominal_positions(systems: tuple[str, ...], epochs_unix_s: ArrayLike) -> OrbitSet:
    """Nominal constellations of the given systems, concatenated in that order.

    Parameters
    ----------
    systems : tuple of str
        Systems among :data:`hapsmodel.gnss.systems.SYSTEMS`; ``"gps"`` is
        :func:`~hapsmodel.gnss.orbits.nominal_gps_positions` (so ``("gps",)`` gives exactly it).
    epochs_unix_s : array_like, shape (E,)
        UTC unix seconds.

    Returns
    -------
    OrbitSet
        Shape (E, 24 * len(systems), 3), with its ``systems`` tags.
    """
    if not systems or not set(systems) <= set(SYSTEMS):
        raise InvalidInputError(f"nominal constellations exist for {', '.join(SYSTEMS)}")
    sets = [
        nominal_gps_positions(epochs_unix_s)
        if system == "gps"
        else WALKER_CONSTELLATIONS[system].positions(epochs_unix_s)
        for system in systems
    ]
    if len(sets) == 1:
        return sets[0]
    return OrbitSet(
        tuple(name for s in sets for name in s.names),
        sets[0].epochs_unix_s,
        np.concatenate([s.ecef_m for s in sets], axis=1),
        tuple(tag for s in sets for tag in s.systems),
    )
