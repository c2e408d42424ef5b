"""The region of the HAPS search: where one HAPS may fly.

Seen from the region centre ``center_lla`` (lat_deg, lon_deg, alt_m), a HAPS's elevation is at
least ``elevation_mask_deg`` (a cone with apex at the centre around its geodetic up vector)
and its geodetic altitude lies in ``[alt_min_m, alt_max_m]``. One :class:`Region` value is
shared by the search chart (:mod:`hapsmodel.model.chart`), the built-in constraints
(:mod:`hapsmodel.model.constraints.region`), the projection
(:mod:`hapsmodel.model.repair.projection`) and :class:`hapsmodel.PlacementProblem`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy

__all__ = ["Region", "require_region", "validated_center_lla"]


def validated_center_lla(center_lla: ArrayLike) -> tuple[float, float, float]:
    """A region centre as three floats ``(lat_deg, lon_deg, alt_m)``.

    Raises
    ------
    InvalidInputError
        Not three finite numbers, or a latitude outside [-90, 90] deg.
    """
    try:
        center = np.asarray(center_lla, dtype=float)
    except (TypeError, ValueError):
        center = np.full(1, np.nan)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise InvalidInputError(
            f"center_lla must be 3 finite numbers (lat_deg, lon_deg, alt_m), got {center_lla!r}"
        )
    if abs(center[0]) > 90.0:
        raise InvalidInputError(
            f"center latitude {center[0]} deg is outside [-90, 90]; pass latitude first and "
            "in degrees (lat_deg, lon_deg, alt_m)"
        )
    return float(center[0]), float(center[1]), float(center[2])


def _number(name: str, value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None


@dataclass(frozen=True)
class Region:
    """Where one HAPS may fly: an elevation cone from the centre and an altitude band.

    Validated on construction; immutable, hashable and compared by value.

    Parameters
    ----------
    center_lla : array_like, shape (3,)
        Region centre (lat_deg, lon_deg, alt_m); stored as a tuple of floats.
    elevation_mask_deg : float
        Lowest elevation of a HAPS seen from the centre, degrees in [0, 90).
    alt_min_m, alt_max_m : float
        Geodetic altitude band, metres above the WGS-84 ellipsoid, ``alt_min_m < alt_max_m``
        and ``alt_min_m`` above the centre.

    Raises
    ------
    InvalidInputError
        A centre that is not three finite numbers with a valid latitude, a mask outside
        [0, 90), an empty or non-finite band, or a band not above the centre.
    """

    center_lla: tuple[float, float, float]
    elevation_mask_deg: float = 10.0
    alt_min_m: float = 18000.0
    alt_max_m: float = 22000.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_lla", validated_center_lla(self.center_lla))
        for name in ("elevation_mask_deg", "alt_min_m", "alt_max_m"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        self._check_mask_and_band()

    def _check_mask_and_band(self) -> None:
        alt_min_m, alt_max_m = self.alt_min_m, self.alt_max_m
        if not 0.0 <= self.elevation_mask_deg < 90.0:
            raise InvalidInputError(
                f"elevation_mask_deg = {self.elevation_mask_deg} is outside [0, 90); give the "
                "elevation mask in degrees"
            )
        if not (np.isfinite(alt_min_m) and np.isfinite(alt_max_m) and alt_min_m < alt_max_m):
            raise InvalidInputError(
                f"altitude band [{alt_min_m}, {alt_max_m}] m is empty; need alt_min_m < "
                "alt_max_m (metres, e.g. 18000 and 22000)"
            )
        if alt_min_m <= self.center_lla[2]:
            raise InvalidInputError(
                f"alt_min_m = {alt_min_m} m must exceed the centre's altitude "
                f"{self.center_lla[2]} m; altitudes are metres above the WGS-84 ellipsoid"
            )

    @cached_property
    def center_ecef_m(self) -> NDArray[np.float64]:
        """The centre in ECEF metres, shape (3,) (read-only)."""
        center_ecef_m = geodesy.lla_to_ecef(*self.center_lla)
        center_ecef_m.flags.writeable = False
        return center_ecef_m


def require_region(value: object, who: str) -> Region:
    """``value`` if it is a :class:`Region`; else an :class:`InvalidInputError` naming ``who``."""
    if not isinstance(value, Region):
        raise InvalidInputError(
            f"{who} needs a hapsmodel.model.region.Region(center_lla, elevation_mask_deg, "
            "alt_min_m, "
            f"alt_max_m), got {type(value).__name__}"
        )
    return value
