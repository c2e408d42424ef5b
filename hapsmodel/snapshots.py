"""Satellite-only PEB over a day and the selection of the worst snapshots.

The optimization does not look at all 97 epochs: it uses the ``n_worst`` (10) snapshots with
the highest satellite-only average PEB over the ROI, where HAPS help most.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel import peb
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.ranging import InformationWeights
from hapsmodel.sources import source_geometry

__all__ = [
    "satellite_fim",
    "satellite_only_peb_per_epoch",
    "satellite_only_peb_per_receiver",
    "select_worst_epochs",
]

_EPOCH_CHUNK = 8


def satellite_fim(
    receivers_ecef_m: ArrayLike,
    skyline_el_deg: ArrayLike,
    sat_ecef_m: ArrayLike,
    psi: InformationWeights,
    elevation_mask_deg: float = 10.0,
    unit_weights: bool = False,
) -> peb.SatelliteFim:
    """Satellite FIM terms (10, T, R) of receivers at the epochs of ``sat_ecef_m`` (T, S, 3).

    With ``unit_weights`` every available satellite weighs 1 (the GDOP geometry).
    """
    sat = np.asarray(sat_ecef_m, float)
    chunks = []
    for start in range(0, sat.shape[0], _EPOCH_CHUNK):
        geo = source_geometry(
            receivers_ecef_m, skyline_el_deg, sat[start : start + _EPOCH_CHUNK], elevation_mask_deg
        )
        weights = (
            geo.available.astype(float) if unit_weights else geo.weights(psi.sat_los, psi.sat_nlos)
        )
        chunks.append(peb.fim_terms(geo.unit, weights))
    return peb.SatelliteFim(np.concatenate(chunks, axis=1))


def satellite_only_peb_per_receiver(sat_fim: peb.SatelliteFim) -> NDArray[np.float64]:
    """Each receiver's PEB at every epoch with satellites alone, shape (T, R), metres
    (+inf where fewer than four independent satellites are available)."""
    no_haps = np.zeros((1, 0, sat_fim.n_receivers, 3)), np.zeros((1, 0, sat_fim.n_receivers))
    _, each = peb.population_peb(sat_fim, *no_haps, per_receiver=True)
    return each[0]


def satellite_only_peb_per_epoch(sat_fim: peb.SatelliteFim) -> NDArray[np.float64]:
    """Average PEB over receivers at every epoch with satellites alone, shape (T,)."""
    return satellite_only_peb_per_receiver(sat_fim).mean(axis=1)


def select_worst_epochs(sat_only_peb_m: ArrayLike, count: int) -> NDArray[np.int64]:
    """Indices of the ``count`` epochs with the highest satellite-only average PEB.

    Ordered from worst to least bad; ties keep the earlier epoch first. ``+inf`` (an epoch with
    a singular receiver) counts as the worst.

    Raises
    ------
    InvalidInputError
        If ``count`` is not in ``1..len(sat_only_peb_m)`` (never silently fewer).
    """
    peb_m = np.asarray(sat_only_peb_m, float)
    if not 1 <= int(count) <= peb_m.size:
        raise InvalidInputError(
            f"cannot select {count} worst snapshots out of {peb_m.size} epochs; give a count in "
            f"1..{peb_m.size}"
        )
    order = np.argsort(-peb_m, kind="stable")
    return order[: int(count)].astype(np.int64)
