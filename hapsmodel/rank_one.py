"""The average PEB after adding one HAPS, for many candidate positions at once.

A greedy search adds to a fixed set of sources (satellites and HAPS chosen so far) the one
candidate HAPS that lowers the average PEB most. Each receiver-snapshot's FIM is ``J`` (4 x 4,
position and clock; the 10 terms of :data:`hapsmodel.peb.FIM_TERMS`); a candidate adds
``psi h h^T`` with ``h = (u, 1)``, ``u`` the unit vector to it and ``psi`` its information
weight at that receiver (LOS or NLOS from the skyline mask, 0 below the elevation mask - the
rule of :mod:`hapsmodel.objective`). When ``J`` is regular, Sherman-Morrison gives

    PEB^2_new = PEB^2 - psi |(J^-1 h)_xyz|^2 / (1 + psi h^T J^-1 h),

so :class:`CurrentFim` keeps ``J^-1`` (10 entries) and ``PEB^2`` of every receiver-snapshot
and a candidate costs about 25 multiply-adds, a division and a square root per
receiver-snapshot. A receiver-snapshot whose ``J`` is singular (by the condition test of
:mod:`hapsmodel.peb`) uses the closed form of :func:`hapsmodel.peb.peb_values` on
``J + psi h h^T`` instead. :func:`candidate_means` runs over candidates in parallel (numba),
each one's HAPS geometry as in the objective kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.objective import ReceiverSet, haps_terms, haps_weights
from hapsmodel.peb import fim_inverse_entries, peb_from_terms

__all__ = ["CurrentFim", "candidate_means"]

_FASTMATH = {"nsz", "arcp", "contract", "reassoc"}


@dataclass(frozen=True)
class CurrentFim:
    """The FIM of every receiver-snapshot before a candidate is added.

    Attributes
    ----------
    terms : ndarray (T, R, 10)
        FIM terms per snapshot and receiver.
    inverse : ndarray (T, R, 10)
        Entries of ``J^-1`` (upper triangle row by row: 00 01 02 03 11 12 13 22 23 33); 0
        where ``J`` is singular.
    peb_sq : ndarray (T, R)
        Current PEB^2 (trace of the position block of ``J^-1``); inf where singular.
    regular : ndarray (T, R) bool
    """

    terms: NDArray[np.float64]
    inverse: NDArray[np.float64]
    peb_sq: NDArray[np.float64]
    regular: NDArray[np.bool_]

    @classmethod
    def from_terms(cls, terms: NDArray[np.float64]) -> CurrentFim:
        """From FIM terms (10, T, R), e.g. :attr:`hapsmodel.peb.SatelliteFim.terms` plus the
        terms of HAPS already placed."""
        by_cell = np.ascontiguousarray(np.moveaxis(np.asarray(terms, float), 0, -1))
        inverse = np.empty(by_cell.shape)
        peb_sq = np.empty(by_cell.shape[:2])
        regular = np.empty(by_cell.shape[:2], np.bool_)
        _inverses(by_cell, inverse, peb_sq, regular)
        return cls(by_cell, inverse, peb_sq, regular)

    @classmethod
    def with_haps(
        cls,
        satellite_terms: NDArray[np.float64],
        receivers: ReceiverSet,
        haps_ecef_m: NDArray[np.float64],
        psi_los: float,
        psi_nlos: float,
        elevation_mask_deg: float,
    ) -> CurrentFim:
        """The FIM of satellites (terms (10, T, R)) plus HAPS at ``haps_ecef_m`` (H, 3):
        the HAPS terms of every receiver added to every snapshot, as the objective does."""
        pos = np.ascontiguousarray(haps_ecef_m, float).reshape(-1, 3)
        hc = np.zeros((10, receivers.n))
        sin_mask = float(np.sin(np.radians(elevation_mask_deg)))
        rx, enu, sky = receivers.ecef_m, receivers.enu_rows, receivers.sin_skyline_by_bin
        _terms(pos, rx, enu, sky, sin_mask, float(psi_los), float(psi_nlos), hc)
        return cls.from_terms(np.asarray(satellite_terms, float) + hc[:, None, :])


@numba.njit(fastmath=_FASTMATH, error_model="numpy", cache=True)
def _terms(pos, rx, enu, sky, sin_mask, psi_los, psi_nlos, out):  # type: ignore[no-untyped-def]
    haps_terms(pos, pos.shape[0], rx, enu, sky, sin_mask, psi_los, psi_nlos, out)


@numba.njit(fastmath=_FASTMATH, error_model="numpy", cache=True)
def _inverses(terms, inverse, peb_sq, regular):  # type: ignore[no-untyped-def]
    for t in range(terms.shape[0]):
        for r in range(terms.shape[1]):
            ok = fim_inverse_entries(terms[t, r], inverse[t, r])
            regular[t, r] = ok
            p = inverse[t, r]
            peb_sq[t, r] = p[0] + p[4] + p[7] if ok else np.inf


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _added_peb(current, t, r, ux, uy, uz, w):  # type: ignore[no-untyped-def]
    """PEB of receiver-snapshot (t, r) with a source of weight w in direction u added;
    ``current`` is (terms, inverse, peb_sq, regular) of :class:`CurrentFim`."""
    if current[3][t, r]:  # regular: Sherman-Morrison on the inverse
        i = current[1][t, r]
        g0 = i[0] * ux + i[1] * uy + i[2] * uz + i[3]
        g1 = i[1] * ux + i[4] * uy + i[5] * uz + i[6]
        g2 = i[2] * ux + i[5] * uy + i[7] * uz + i[8]
        g3 = i[3] * ux + i[6] * uy + i[8] * uz + i[9]
        s = ux * g0 + uy * g1 + uz * g2 + g3
        drop = w * (g0 * g0 + g1 * g1 + g2 * g2) / (1.0 + w * s)
        return np.sqrt(max(current[2][t, r] - drop, 0.0))
    j = current[0][t, r]
    wx, wy, wz = w * ux, w * uy, w * uz
    return peb_from_terms(
        j[0] + wx * ux,
        j[1] + wx * uy,
        j[2] + wx * uz,
        j[3] + wy * uy,
        j[4] + wy * uz,
        j[5] + wz * uz,
        j[6] + wx,
        j[7] + wy,
        j[8] + wz,
        j[9] + w,
    )


@numba.njit(parallel=True, fastmath=_FASTMATH, error_model="numpy", cache=True)
def _means(current, cand, rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, out):  # type: ignore[no-untyped-def]
    n_t, n_r = current[2].shape
    for k in numba.prange(cand.shape[0]):
        unit = np.empty((4, n_r))
        bins = np.empty(n_r, np.int64)
        haps_weights(cand[k, 0], cand[k, 1], cand[k, 2], rx, enu, sky_by_bin, sin_mask,
                     psi_los, psi_nlos, unit, bins)  # fmt: skip
        total = 0.0
        for t in range(n_t):
            for r in range(n_r):
                total += _added_peb(current, t, r, unit[0, r], unit[1, r], unit[2, r], unit[3, r])
        out[k] = total / (n_t * n_r)


def candidate_means(
    current: CurrentFim,
    receivers: ReceiverSet,
    candidates_ecef_m: NDArray[np.float64],
    psi_los: float,
    psi_nlos: float,
    elevation_mask_deg: float,
) -> NDArray[np.float64]:
    """Average PEB over receivers and snapshots after adding each candidate alone.

    Parameters
    ----------
    current : CurrentFim
        The FIM before the candidate (satellites and HAPS already placed).
    receivers : ReceiverSet
        The receivers of ``current`` (same order).
    candidates_ecef_m : ndarray (K, 3)
        Candidate HAPS positions, ECEF metres.
    psi_los, psi_nlos : float
        HAPS information weights (1/m^2).
    elevation_mask_deg : float
        A candidate below this elevation at a receiver is unavailable to it.

    Returns
    -------
    ndarray (K,)
        Metres; inf where some receiver-snapshot stays singular.
    """
    cand = np.ascontiguousarray(candidates_ecef_m, float).reshape(-1, 3)
    out = np.empty(len(cand))
    sin_mask = float(np.sin(np.radians(elevation_mask_deg)))
    state = (current.terms, current.inverse, current.peb_sq, current.regular)
    rx, enu, sky = receivers.ecef_m, receivers.enu_rows, receivers.sin_skyline_by_bin
    _means(state, cand, rx, enu, sky, sin_mask, float(psi_los), float(psi_nlos), out)
    return out
