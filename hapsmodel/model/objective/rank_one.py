"""The average PEB after adding one HAPS, for many candidate positions at once.

A greedy search adds to a fixed set of sources (satellites and HAPS chosen so far) the one
candidate HAPS that lowers the average PEB most. Each receiver-snapshot's FIM is ``J`` (4 x 4,
position and clock; the 10 terms of :data:`hapsmodel.gnss.peb.FIM_TERMS`); a candidate adds
``psi h h^T`` with ``h = (u, 1)``, ``u`` the unit vector to it and ``psi`` its information
weight at that receiver (LOS or NLOS from the skyline mask, 0 below the elevation mask - the
rule of :mod:`hapsmodel.model.objective.kernel`). When ``J`` is regular, Sherman-Morrison gives

    PEB^2_new = PEB^2 - psi |(J^-1 h)_xyz|^2 / (1 + psi h^T J^-1 h),

so :class:`CurrentFim` keeps ``J^-1`` (10 entries) and ``PEB^2`` of every receiver-snapshot
and a candidate costs about 25 multiply-adds, a division and a square root per
receiver-snapshot. A receiver-snapshot whose ``J`` is singular (by the condition test of
:mod:`hapsmodel.gnss.peb`) uses the closed form of :func:`hapsmodel.gnss.peb.peb_values` on
``J + psi h h^T`` instead. :func:`candidate_means` runs over candidates in parallel (numba),
each one's HAPS geometry as in the objective kernel.

With ``screen=True`` the regular receiver-snapshots are updated in float32 (8 lanes per AVX2
register instead of 4, half the memory traffic; each snapshot's sum over receivers then added
in float64); the geometry, the LOS/NLOS decision and the singular cells stay float64. Measured
on Wall Street: relative error of the mean at most 1.4e-7, about 1.7x faster. Greedy-Add screens
the grid this way and re-evaluates the candidates near the best in float64
(:mod:`hapsmodel.solvers.greedy`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.gnss.peb import fim_inverse_entries, peb_from_terms
from hapsmodel.model.objective.kernel import ReceiverSet, group_terms, haps_weights

__all__ = ["CurrentFim", "candidate_means"]

_FASTMATH = {"nsz", "arcp", "contract", "reassoc"}


@dataclass(frozen=True)
class CurrentFim:
    """The FIM of every receiver-snapshot before a candidate is added.

    Attributes
    ----------
    terms : ndarray (10, T, R)
        FIM terms per snapshot and receiver.
    inverse : ndarray (10, T, R)
        Entries of ``J^-1`` (upper triangle row by row: 00 01 02 03 11 12 13 22 23 33); 0
        where ``J`` is singular.
    peb_sq : ndarray (T, R)
        Current PEB^2 (trace of the position block of ``J^-1``); 0 where singular.
    singular : ndarray (S, 2) int
        ``(t, r)`` of the singular receiver-snapshots.
    inverse_f32, peb_sq_f32 : ndarray, float32
        ``inverse`` and ``peb_sq`` rounded to float32, for screening.
    """

    terms: NDArray[np.float64]
    inverse: NDArray[np.float64]
    peb_sq: NDArray[np.float64]
    singular: NDArray[np.int64]
    inverse_f32: NDArray[np.float32]
    peb_sq_f32: NDArray[np.float32]

    @property
    def regular(self) -> NDArray[np.bool_]:
        """(T, R): whether each receiver-snapshot's FIM is regular."""
        out = np.ones(self.peb_sq.shape, bool)
        out[self.singular[:, 0], self.singular[:, 1]] = False
        return out

    @classmethod
    def from_terms(cls, terms: NDArray[np.float64]) -> CurrentFim:
        """From FIM terms (10, T, R), e.g. :attr:`hapsmodel.gnss.peb.SatelliteFim.terms` plus the
        terms of HAPS already placed."""
        terms = np.ascontiguousarray(terms, float)
        inverse = np.empty(terms.shape)
        peb_sq = np.empty(terms.shape[1:])
        regular = np.empty(terms.shape[1:], np.bool_)
        _inverses(terms, inverse, peb_sq, regular)
        singular = np.argwhere(~regular).astype(np.int64)
        single = (inverse.astype(np.float32), peb_sq.astype(np.float32))
        return cls(terms, inverse, peb_sq, singular, *single)

    @classmethod
    def with_haps(
        cls,
        satellite_terms: NDArray[np.float64],
        receivers: ReceiverSet,
        haps_ecef_m: NDArray[np.float64],
        psi_los: float,
        psi_nlos: float,
        haps_mask_deg: float,
    ) -> CurrentFim:
        """The FIM of satellites (terms (10, T, R)) plus HAPS at ``haps_ecef_m`` (H, 3):
        the HAPS terms of every receiver added to every snapshot, as the objective does."""
        pos = np.asarray(haps_ecef_m, float).reshape(1, -1, 3)
        weights = (psi_los, psi_nlos, haps_mask_deg)
        hc = group_terms(receivers, pos, np.array([pos.shape[1]]), *weights)[0]
        return cls.from_terms(np.asarray(satellite_terms, float) + hc[:, None, :])


@numba.njit(fastmath=_FASTMATH, error_model="numpy", cache=True)
def _inverses(terms, inverse, peb_sq, regular):  # type: ignore[no-untyped-def]
    cell, entries = np.empty(10), np.empty(10)
    for t in range(terms.shape[1]):
        for r in range(terms.shape[2]):
            cell[:] = terms[:, t, r]
            regular[t, r] = fim_inverse_entries(cell, entries)
            inverse[:, t, r] = entries
            peb_sq[t, r] = entries[0] + entries[4] + entries[7]


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _regular_sum(inv, peb_sq, unit):  # type: ignore[no-untyped-def]
    """Sum over receiver-snapshots of the PEB with the candidate (``unit`` (4, R): its unit
    vectors and weights) added, by Sherman-Morrison; singular ones contribute 0 here (their
    inverse and PEB^2 are stored as 0). One branch-free loop over receivers per snapshot."""
    total = 0.0
    for t in range(peb_sq.shape[0]):
        for r in range(peb_sq.shape[1]):
            ux, uy, uz, w = unit[0, r], unit[1, r], unit[2, r], unit[3, r]
            g0 = inv[0, t, r] * ux + inv[1, t, r] * uy + inv[2, t, r] * uz + inv[3, t, r]
            g1 = inv[1, t, r] * ux + inv[4, t, r] * uy + inv[5, t, r] * uz + inv[6, t, r]
            g2 = inv[2, t, r] * ux + inv[5, t, r] * uy + inv[7, t, r] * uz + inv[8, t, r]
            g3 = inv[3, t, r] * ux + inv[6, t, r] * uy + inv[8, t, r] * uz + inv[9, t, r]
            s = ux * g0 + uy * g1 + uz * g2 + g3
            x = peb_sq[t, r] - w * (g0 * g0 + g1 * g1 + g2 * g2) / (1.0 + w * s)
            total += np.sqrt(x if x > 0.0 else 0.0)  # a select: measured faster than max()
    return total


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _screened_sum(inv, peb_sq, unit):  # type: ignore[no-untyped-def]
    """:func:`_regular_sum` in float32 (``inv``, ``peb_sq``, ``unit`` float32), each
    snapshot's sum over receivers accumulated in float64."""
    total = 0.0
    zero, one = np.float32(0.0), np.float32(1.0)
    for t in range(peb_sq.shape[0]):
        row = zero
        for r in range(peb_sq.shape[1]):
            ux, uy, uz, w = unit[0, r], unit[1, r], unit[2, r], unit[3, r]
            g0 = inv[0, t, r] * ux + inv[1, t, r] * uy + inv[2, t, r] * uz + inv[3, t, r]
            g1 = inv[1, t, r] * ux + inv[4, t, r] * uy + inv[5, t, r] * uz + inv[6, t, r]
            g2 = inv[2, t, r] * ux + inv[5, t, r] * uy + inv[7, t, r] * uz + inv[8, t, r]
            g3 = inv[3, t, r] * ux + inv[6, t, r] * uy + inv[8, t, r] * uz + inv[9, t, r]
            s = ux * g0 + uy * g1 + uz * g2 + g3
            x = peb_sq[t, r] - w * (g0 * g0 + g1 * g1 + g2 * g2) / (one + w * s)
            row += np.sqrt(x if x > zero else zero)
        total += np.float64(row)
    return total


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _singular_sum(terms, singular, unit):  # type: ignore[no-untyped-def]
    """Sum of the closed-form PEB with the candidate added over the singular cells."""
    total = 0.0
    for k in range(singular.shape[0]):
        t, r = singular[k, 0], singular[k, 1]
        ux, uy, uz, w = unit[0, r], unit[1, r], unit[2, r], unit[3, r]
        wx, wy, wz = w * ux, w * uy, w * uz
        total += peb_from_terms(
            terms[0, t, r] + wx * ux,
            terms[1, t, r] + wx * uy,
            terms[2, t, r] + wx * uz,
            terms[3, t, r] + wy * uy,
            terms[4, t, r] + wy * uz,
            terms[5, t, r] + wz * uz,
            terms[6, t, r] + wx,
            terms[7, t, r] + wy,
            terms[8, t, r] + wz,
            terms[9, t, r] + w,
        )
    return total


@numba.njit(parallel=True, fastmath=_FASTMATH, error_model="numpy", cache=True)
def _means(current, cand, rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, screen, out):  # type: ignore[no-untyped-def]
    """Average PEB with each candidate added: the regular cells by :func:`_screened_sum`
    (``screen``; ``current``'s inverse and PEB^2 float32) or :func:`_regular_sum`, the
    singular ones by :func:`_singular_sum`."""
    terms, inv, peb_sq, singular = current
    n_t, n_r = peb_sq.shape
    for k in numba.prange(cand.shape[0]):
        unit, east_north = np.empty((4, n_r)), np.empty((2, n_r))
        haps_weights(cand[k, 0], cand[k, 1], cand[k, 2], rx, enu, sky_by_bin, sin_mask,
                     psi_los, psi_nlos, unit, east_north)  # fmt: skip
        if screen:
            total = _screened_sum(inv, peb_sq, unit.astype(np.float32))
        else:
            total = _regular_sum(inv, peb_sq, unit)
        out[k] = (total + _singular_sum(terms, singular, unit)) / (n_t * n_r)


def candidate_means(
    current: CurrentFim,
    receivers: ReceiverSet,
    candidates_ecef_m: NDArray[np.float64],
    psi_los: float,
    psi_nlos: float,
    haps_mask_deg: float,
    screen: bool = False,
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
    haps_mask_deg : float
        A candidate below this elevation at a receiver is unavailable to it.
    screen : bool
        Float32 updates of the regular receiver-snapshots (see the module notes): about 1.7x
        faster, relative error about 1e-7.

    Returns
    -------
    ndarray (K,)
        Metres; inf where some receiver-snapshot stays singular.
    """
    cand = np.ascontiguousarray(candidates_ecef_m, float).reshape(-1, 3)
    out = np.empty(len(cand))
    sin_mask = float(np.sin(np.radians(haps_mask_deg)))
    if screen:
        inv, peb_sq = current.inverse_f32, current.peb_sq_f32
    else:
        inv, peb_sq = current.inverse, current.peb_sq
    state = (current.terms, inv, peb_sq, current.singular)
    rx, enu, sky = receivers.ecef_m, receivers.enu_rows, receivers.sin_skyline_by_bin
    _means(state, cand, rx, enu, sky, sin_mask, float(psi_los), float(psi_nlos), bool(screen), out)
    return out
