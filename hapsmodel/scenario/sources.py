"""What each receiver sees of a set of sources: unit vectors, availability, LOS, weights.

A source (satellite or HAPS) is *available* to a receiver when its elevation is at least the
elevation mask (10 deg); an available source is line-of-sight (LOS) when its elevation
exceeds the receiver's skyline at the source's azimuth bin, non-line-of-sight (NLOS)
otherwise. Its information weight psi is that of its error model; unavailable sources weigh 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.gnss import geodesy
from hapsmodel.scenario.visibility import line_of_sight

__all__ = ["SourceGeometry", "source_geometry"]


@dataclass(frozen=True)
class SourceGeometry:
    """Sources seen from receivers, broadcast shape ``(..., R, S)``.

    Attributes
    ----------
    unit : ndarray (..., R, S, 3)
        ECEF unit vectors from each receiver to each source.
    az_deg, el_deg : ndarray (..., R, S)
    available : ndarray (..., R, S) bool
        Elevation at or above the mask.
    los : ndarray (..., R, S) bool
        Available and above the skyline.
    """

    unit: NDArray[np.float64]
    az_deg: NDArray[np.float64]
    el_deg: NDArray[np.float64]
    available: NDArray[np.bool_]
    los: NDArray[np.bool_]

    def weights(self, psi_los: float, psi_nlos: float) -> NDArray[np.float64]:
        """Information weights (1/m^2): psi_los for LOS, psi_nlos for NLOS, 0 if unavailable."""
        return np.where(self.los, psi_los, np.where(self.available, psi_nlos, 0.0))


def source_geometry(
    receivers_ecef_m: ArrayLike,
    skyline_el_deg: ArrayLike,
    sources_ecef_m: ArrayLike,
    elevation_mask_deg: float = 10.0,
) -> SourceGeometry:
    """Geometry of sources seen from receivers.

    Parameters
    ----------
    receivers_ecef_m : array_like (R, 3)
    skyline_el_deg : array_like (R, 360)
    sources_ecef_m : array_like (..., S, 3)
        Source positions; leading axes (e.g. epochs or individuals) are kept.
    elevation_mask_deg : float
        Minimum elevation of an available source.

    Returns
    -------
    SourceGeometry
        Arrays of shape (..., R, S).
    """
    rx = np.asarray(receivers_ecef_m, float)[:, None, :]  # (R, 1, 3)
    src = np.asarray(sources_ecef_m, float)[..., None, :, :]  # (..., 1, S, 3)
    los_vec = src - rx
    unit = los_vec / np.linalg.norm(los_vec, axis=-1, keepdims=True)
    az_deg, el_deg = geodesy.azimuth_elevation(rx, src)
    available = el_deg >= elevation_mask_deg
    mask = np.asarray(skyline_el_deg, float)[:, None, :]  # (R, 1, 360)
    los = available & line_of_sight(mask, az_deg, el_deg)
    return SourceGeometry(unit, az_deg, el_deg, available, los)
