"""The PEB and GDOP by their definition: full FIMs built and inverted with numpy.

The references the fast kernels of :mod:`hapsmodel.peb` are tested against (and the slow
per-receiver paths of tests and benchmarks use): :func:`fim_reference` builds
``sum_k psi_k h_k h_k^T`` with one clock, :func:`fim_reference_multi` with one clock per
system, and the PEB is the square root of the trace of the inverse's position block. A FIM
whose condition number exceeds ``1 / RCOND`` is singular (+inf).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "RCOND",
    "fim_reference",
    "fim_reference_multi",
    "gdop_reference",
    "peb_reference",
    "population_reference",
]

RCOND = 1e-12
"""A FIM with condition number above 1 / RCOND is singular (PEB = GDOP = +inf)."""


def fim_reference(unit_vectors: ArrayLike, weights: ArrayLike) -> NDArray[np.float64]:
    """The 4x4 FIM ``sum_k psi_k h_k h_k^T``, by the definition.

    Parameters
    ----------
    unit_vectors : array_like, shape (..., K, 3)
        Unit line-of-sight vectors of K sources.
    weights : array_like, shape (..., K)
        Information weights psi (1/m^2); 0 for an unavailable source.

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    u = np.asarray(unit_vectors, float)
    w = np.asarray(weights, float)
    h = np.concatenate([u, np.ones((*u.shape[:-1], 1))], axis=-1)
    return np.swapaxes(h * w[..., None], -1, -2) @ h  # H^T diag(psi) H


def fim_reference_multi(
    unit_vectors: ArrayLike, weights: ArrayLike, system_index: ArrayLike, n_systems: int
) -> NDArray[np.float64]:
    """3D PEB (metres) with one clock unknown per GNSS system, by the full FIM and
    ``np.linalg.inv``; +inf where it is singular.

    The state is ``[x, y, z, cb_0 .. cb_{k-1}]`` and source ``j`` of system ``s`` has
    ``h_j = [u_j, e_s]``. A clock with no available source (``c_s = 0``) is unobservable and
    its row and column are dropped (its sources add nothing). The multi-clock counterpart of
    :func:`peb_reference`, for tests of the reduced terms of
    :func:`hapsmodel.snapshots.reduced_terms`.

    Parameters
    ----------
    unit_vectors : array_like, shape (..., K, 3)
    weights : array_like, shape (..., K)
        Information weights (1/m^2), 0 for an unavailable source.
    system_index : array_like of int, shape (K,)
        Clock (system) of every source, in ``0 .. n_systems - 1``.
    n_systems : int
        Number of clocks k.

    Returns
    -------
    ndarray, shape (...)
    """
    u = np.asarray(unit_vectors, float)
    w = np.asarray(weights, float)
    clocks = np.eye(int(n_systems))[np.asarray(system_index, np.intp)]  # (K, k)
    h = np.concatenate([u, np.broadcast_to(clocks, (*u.shape[:-1], clocks.shape[1]))], axis=-1)
    fim = (np.swapaxes(h * w[..., None], -1, -2) @ h).reshape((-1, *h.shape[-1:] * 2))
    out = np.full(fim.shape[0], np.inf)
    for n, full in enumerate(fim):
        keep = np.r_[np.ones(3, bool), np.diag(full)[3:] > 0.0]
        matrix = full[np.ix_(keep, keep)]
        eig = np.linalg.eigvalsh(matrix)
        if eig[0] > RCOND * eig[-1]:
            out[n] = np.trace(np.linalg.inv(matrix)[:3, :3])
    return np.sqrt(out).reshape(u.shape[:-2])


def _trace_of_inverse_reference(fim: NDArray[np.float64], block: int) -> NDArray[np.float64]:
    flat = fim.reshape((-1, 4, 4))
    out = np.full(flat.shape[0], np.inf)
    if flat.shape[0]:
        eig = np.linalg.eigvalsh(flat)  # ascending; the FIM is symmetric positive semidefinite
        regular = eig[:, 0] > RCOND * eig[:, -1]  # condition number below 1 / RCOND
        inv = np.linalg.inv(flat[regular])
        out[regular] = np.trace(inv[:, :block, :block], axis1=1, axis2=2)
    return np.sqrt(out).reshape(fim.shape[:-2])


def peb_reference(unit_vectors: ArrayLike, weights: ArrayLike) -> NDArray[np.float64]:
    """3D PEB (metres) by ``np.linalg.inv`` of the full FIM; +inf where it is singular.

    Shapes as in :func:`fim_reference`; returns shape ``(...)``.
    """
    return _trace_of_inverse_reference(fim_reference(unit_vectors, weights), 3)


def gdop_reference(unit_vectors: ArrayLike, available: ArrayLike) -> NDArray[np.float64]:
    """GDOP of the available sources (unit weights) by ``np.linalg.inv``; +inf if singular."""
    weights = np.asarray(available, bool).astype(float)
    return _trace_of_inverse_reference(fim_reference(unit_vectors, weights), 4)


def population_reference(
    sat_unit: ArrayLike,
    sat_weight: ArrayLike,
    haps_unit: ArrayLike,
    haps_weight: ArrayLike,
    quantity: str = "peb",
) -> NDArray[np.float64]:
    """Per-receiver PEB (or GDOP) of a population by the reference, shape (P, T, R).

    Arguments are those of :meth:`SatelliteFim.from_geometry` and :func:`population_peb`; the
    satellites and HAPS are simply concatenated as sources. For ``quantity="gdop"`` the
    weights are read as availability (non-zero = available).
    """
    su, sw = np.asarray(sat_unit, float), np.asarray(sat_weight, float)
    hu, hw = np.asarray(haps_unit, float), np.asarray(haps_weight, float)
    n_pop, n_t = hu.shape[0], su.shape[0]
    hu_b = np.broadcast_to(
        np.swapaxes(hu, 1, 2)[:, None], (n_pop, n_t, *hu.shape[2:3], hu.shape[1], 3)
    )
    hw_b = np.broadcast_to(np.swapaxes(hw, 1, 2)[:, None], (n_pop, n_t, hw.shape[2], hw.shape[1]))
    units = np.concatenate([np.broadcast_to(su, (n_pop, *su.shape)), hu_b], axis=-2)
    weights = np.concatenate([np.broadcast_to(sw, (n_pop, *sw.shape)), hw_b], axis=-1)
    if quantity == "gdop":
        return gdop_reference(units, weights != 0)
    return peb_reference(units, weights)
