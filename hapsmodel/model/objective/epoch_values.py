"""Per-snapshot ROI means of the 3D, horizontal or vertical PEB, for a whole population.

The average-PEB kernel (:func:`hapsmodel.model.objective.kernel.population_objective`) folds
snapshots and receivers into one mean; objectives that take a percentile over epochs, or the
horizontal or vertical error, need each snapshot's mean over the receivers, which this kernel
returns.

Horizontal and vertical bounds split the position block of the inverse FIM in each
receiver's local frame: with ``P = S^-1`` (``S`` the Schur complement of the clock) and ``u``
the receiver's up unit vector (ECEF), ``VPEB^2 = u^T P u`` and ``HPEB^2 = trace(P) - VPEB^2``,
so ``PEB^2 = HPEB^2 + VPEB^2``. In the 10-term form, ``P = c adj(M) / det(M)`` with
``M = c A - b b^T``.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.gnss.peb import SatelliteFim, schur_parts, summed_terms
from hapsmodel.model.objective.kernel import ReceiverSet, haps_terms

__all__ = ["METRICS", "snapshot_means"]

METRICS = ("3d", "horizontal", "vertical")
"""The position error bounds an objective can take: 3D, horizontal (east-north), vertical."""

_FASTMATH = {"nsz", "arcp", "contract"}  # as the other kernels: no reassociation


@numba.njit(inline="always", fastmath=_FASTMATH)
def _bound(t: tuple, ux: float, uy: float, uz: float, metric: int) -> float:  # pragma: no cover
    """The metric's bound (metres) of one FIM given by its 10 terms; +inf when singular."""
    regular, c, trace_adj, k00, k11, k22, k01, k02, k12, det = schur_parts(t)
    if not regular:
        return np.inf
    if metric == 0:
        return np.sqrt(c * trace_adj / det)
    up = k00 * ux * ux + k11 * uy * uy + k22 * uz * uz
    up += 2.0 * (k01 * ux * uy + k02 * ux * uz + k12 * uy * uz)
    vertical_sq = max(c * up / det, 0.0)
    if metric == 2:
        return np.sqrt(vertical_sq)
    return np.sqrt(max(c * trace_adj / det - vertical_sq, 0.0))


@numba.njit(parallel=True, fastmath=_FASTMATH, cache=True)
def _kernel(
    sat, pos, counts, rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, metric, out
):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    n_t, n_r = sat.shape[1], sat.shape[2]
    for p in numba.prange(pos.shape[0]):
        hc = np.empty((10, n_r))
        haps_terms(pos[p], counts[p], rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, hc)
        values = np.empty(n_r)
        for t in range(n_t):
            for r in range(n_r):
                terms = summed_terms(sat, hc, t, r)
                values[r] = _bound(terms, enu[6, r], enu[7, r], enu[8, r], metric)
            total = 0.0
            for r in range(n_r):
                total += values[r]
            out[p, t] = total / n_r


def snapshot_means(
    sat: SatelliteFim,
    receivers: ReceiverSet,
    positions_ecef_m: NDArray[np.float64],
    counts: NDArray[np.int64],
    psi_los: float,
    psi_nlos: float,
    haps_mask_deg: float,
    metric: str = "3d",
) -> NDArray[np.float64]:
    """Mean bound over the receivers at every snapshot, for every individual.

    Parameters
    ----------
    sat : SatelliteFim
        Satellite terms (10, T, R) of the receivers.
    receivers : ReceiverSet
    positions_ecef_m : ndarray (P, H, 3)
        HAPS positions; only the first ``counts[p]`` rows of individual p are read.
    counts : ndarray (P,) int
    psi_los, psi_nlos : float
        HAPS information weights (1/m^2).
    haps_mask_deg : float
        A HAPS below this elevation seen from a receiver is unavailable to it.
    metric : {"3d", "horizontal", "vertical"}

    Returns
    -------
    ndarray (P, T)
        Metres; +inf at a snapshot where some receiver's FIM is singular.
    """
    out = np.empty((len(counts), sat.n_snapshots))
    _kernel(
        sat.terms,
        np.ascontiguousarray(positions_ecef_m, dtype=float),
        np.ascontiguousarray(counts, dtype=np.int64),
        receivers.ecef_m,
        receivers.enu_rows,
        receivers.sin_skyline_by_bin,
        float(np.sin(np.radians(haps_mask_deg))),
        float(psi_los),
        float(psi_nlos),
        METRICS.index(metric),
        out,
    )
    return out
