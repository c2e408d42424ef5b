"""Position error bound (PEB) and GDOP: a fast batched kernel, and the plain numpy references
it is tested against (full FIMs built and inverted by the definition: :func:`fim_reference`
with one clock, :func:`fim_reference_multi` with one clock per system).

The state is ``theta = [x, y, z, c*b]``: receiver position plus one clock bias common to all
sources. Every available source ``k`` adds ``psi_k * h_k h_k^T`` to the Fisher information
matrix (FIM), with ``h_k = [u_k, 1]`` and ``u_k`` the unit line-of-sight vector from the
receiver to the source (the sign convention does not change the PEB). Unavailable sources have
``psi_k = 0``. The 3D PEB is ``sqrt(trace((FIM^-1)[:3, :3]))`` and GDOP is
``sqrt(trace(FIM^-1))`` for unit weights on the available sources.

A FIM whose condition number exceeds ``1 / RCOND`` (fewer than four independent sources) is
singular: its PEB and GDOP are ``+inf``, never NaN.

The fast kernel uses the structure of the problem: the FIM is
``[[A, b], [b^T, c]]`` with ``A = sum psi u u^T``, ``b = sum psi u`` and ``c = sum psi``, so
it is carried as its 10 distinct *terms* (``FIM_TERMS``). The top-left block of the inverse is
the inverse of the Schur complement ``S = A - b b^T / c``; with ``M = c S = c A - b b^T`` the
PEB is ``sqrt(c * trace(adj M) / det M)``, one division and one square root per FIM. Sources
are split into a satellite part (depends on the snapshot) summed once per problem, and a HAPS
part (depends on the candidate, not on the snapshot, because receivers and HAPS are static)
summed once per individual and receiver and reused for every snapshot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError

__all__ = [
    "BLOCK_PAIRS",
    "FIM_TERMS",
    "RCOND",
    "SatelliteFim",
    "fim_inverse_entries",
    "fim_reference",
    "fim_reference_multi",
    "fim_terms",
    "gdop_reference",
    "peb_from_terms",
    "peb_reference",
    "population_gdop",
    "population_peb",
    "population_reference",
    "schur_parts",
    "summed_terms",
]

RCOND = 1e-12
"""A FIM with condition number above 1 / RCOND is singular (PEB = GDOP = +inf)."""


FIM_TERMS = ("a00", "a01", "a02", "a11", "a12", "a22", "b0", "b1", "b2", "c")
"""Names of the 10 distinct FIM entries carried by the fast kernel, in storage order."""

BLOCK_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
"""The (row, column) of the FIM's position-block terms a00 .. a22, in FIM_TERMS order."""
_FASTMATH = {"nsz", "arcp", "contract"}
"""No 'nnan'/'ninf' (+inf is a real result) and no 'reassoc': with it, a loop's vectorized
body and LLVM's scalar fallback round differently, and which one runs depends on run-time
overlap checks of heap addresses (see :func:`snapshot_mean`)."""


# ----------------------------------------------------------------------------- fast kernel


def fim_terms(unit_vectors: ArrayLike, weights: ArrayLike) -> NDArray[np.float64]:
    """The 10 distinct FIM terms summed over the source axis, structure-of-arrays.

    Parameters
    ----------
    unit_vectors : array_like, shape (..., K, 3)
    weights : array_like, shape (..., K)

    Returns
    -------
    ndarray, shape (10, ...)
        Terms in the order of :data:`FIM_TERMS`, C-contiguous.
    """
    u = np.asarray(unit_vectors, float)
    w = np.asarray(weights, float)
    wu = w[..., None] * u
    rows = [np.einsum("...k,...k->...", wu[..., i], u[..., j]) for i, j in BLOCK_PAIRS]
    rows += [wu[..., i].sum(axis=-1) for i in range(3)] + [w.sum(axis=-1)]
    return np.ascontiguousarray(np.stack(rows))


@dataclass(frozen=True)
class SatelliteFim:
    """Satellite FIM terms per snapshot and receiver, summed once per problem.

    Attributes
    ----------
    terms : ndarray, shape (10, T, R)
        FIM terms (order :data:`FIM_TERMS`) for T snapshots and R receivers.
    """

    terms: NDArray[np.float64]

    def __post_init__(self) -> None:
        terms = np.ascontiguousarray(self.terms, dtype=float)
        if terms.ndim != 3 or terms.shape[0] != len(FIM_TERMS):
            raise InvalidInputError(f"satellite FIM terms need shape (10, T, R), got {terms.shape}")
        object.__setattr__(self, "terms", terms)

    @classmethod
    def from_geometry(cls, unit_vectors: ArrayLike, weights: ArrayLike) -> SatelliteFim:
        """Sum the satellite sources.

        Parameters
        ----------
        unit_vectors : array_like, shape (T, R, S, 3)
            Receiver-to-satellite unit vectors per snapshot, receiver and satellite.
        weights : array_like, shape (T, R, S)
            Information weights (1/m^2), 0 where the satellite is unavailable.
        """
        u = np.asarray(unit_vectors, float)
        w = np.asarray(weights, float)
        if u.ndim != 4 or u.shape[-1] != 3 or w.shape != u.shape[:-1]:
            raise InvalidInputError(
                f"satellite geometry needs unit vectors (T, R, S, 3) and weights (T, R, S), got "
                f"{u.shape} and {w.shape}"
            )
        return cls(fim_terms(u, w))

    @property
    def n_snapshots(self) -> int:
        """Number of snapshots T."""
        return self.terms.shape[1]

    @property
    def n_receivers(self) -> int:
        """Number of receivers R."""
        return self.terms.shape[2]


@numba.njit(inline="always", fastmath=_FASTMATH)
def _schur(t: tuple) -> tuple:
    """Entries of M = c A - b b^T, its adjugate diagonal cofactors and determinant."""
    a00, a01, a02, a11, a12, a22, b0, b1, b2, c = t
    m00 = c * a00 - b0 * b0
    m01 = c * a01 - b0 * b1
    m02 = c * a02 - b0 * b2
    m11 = c * a11 - b1 * b1
    m12 = c * a12 - b1 * b2
    m22 = c * a22 - b2 * b2
    k00 = m11 * m22 - m12 * m12
    k11 = m00 * m22 - m02 * m02
    k22 = m00 * m11 - m01 * m01
    k01 = m02 * m12 - m01 * m22
    k02 = m01 * m12 - m02 * m11
    k12 = m01 * m02 - m00 * m12
    det = m00 * k00 + m01 * k01 + m02 * k02
    return m00 + m11 + m22, k00, k11, k22, k01, k02, k12, det


@numba.njit(inline="always", fastmath=_FASTMATH)
def _regular(c: float, trace_m: float, trace_adj: float, det: float) -> bool:
    """Condition-number test on S = M / c, safe against round-off in every rank deficiency.

    ``trace(S) trace(S^-1) = trace(M) trace(adj M) / det(M)`` estimates cond(S) within a
    factor 9. Its second and third clauses catch rank 1 and rank 0 of M (two sources, one
    source), where round-off makes the estimate itself meaningless: they are implied by
    cond(S) < 1 / RCOND because every eigenvalue of M is at most c^2.
    """
    return (
        (c > 0.0)
        & (trace_m > RCOND * c * c)
        & (trace_adj > RCOND * trace_m * trace_m)
        & (det > RCOND * trace_m * trace_adj)
    )


@numba.njit(inline="always", fastmath=_FASTMATH)
def schur_parts(t: tuple) -> tuple:
    """``(regular, c, trace(adj M), k00, k11, k22, k01, k02, k12, det M)`` of the FIM with the
    10 terms ``t``: the condition test, the clock weight used (see :func:`_observed_clock`) and
    the adjugate of ``M = c A - b b^T`` (its upper triangle), from which
    ``P = c adj(M) / det(M)`` is the position block of the inverse."""
    c = _observed_clock(t[9])
    trace_m, k00, k11, k22, k01, k02, k12, det = _schur(_with_clock(t, c))
    trace_adj = k00 + k11 + k22
    regular = _regular(c, trace_m, trace_adj, det)
    return regular, c, trace_adj, k00, k11, k22, k01, k02, k12, det


@numba.njit(inline="always", fastmath=_FASTMATH)
def _observed_clock(c: float) -> float:
    """The clock weight the PEB uses: ``c``, or 1 when no source observes the clock.

    ``c = 0`` means ``b = 0`` too (both sum the same sources), so ``M = c A - b b^T`` would
    vanish; with 1 instead, ``M = A`` and the PEB is that of the position alone,
    ``sqrt(trace(A^-1))``. That is the case of a multi-system receiver whose clock-keeping
    system has no satellite (the other clocks already eliminated into ``A``) and of satellites
    alone when the HAPS keep their own clock; with one system it means no source at all, and
    ``A = 0`` stays singular. For ``c > 0`` the value is ``c``, bit for bit.
    """
    return c if c > 0.0 else 1.0


@numba.njit(inline="always", fastmath=_FASTMATH)
def _with_clock(t: tuple, c: float) -> tuple:
    return (t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], c)


@numba.njit(inline="always", fastmath=_FASTMATH)
def _peb_value(t: tuple) -> float:
    c = _observed_clock(t[9])
    trace_m, k00, k11, k22, _, _, _, det = _schur(_with_clock(t, c))
    trace_adj = k00 + k11 + k22
    value = np.sqrt(c * trace_adj / det)
    return value if _regular(c, trace_m, trace_adj, det) else np.inf  # branch-free select


@numba.njit(inline="always", fastmath=_FASTMATH)
def _gdop_value(t: tuple) -> float:
    trace_m, k00, k11, k22, k01, k02, k12, det = _schur(t)
    trace_adj = k00 + k11 + k22
    c, b0, b1, b2 = t[9], t[6], t[7], t[8]
    if not _regular(c, trace_m, trace_adj, det):
        return np.inf
    bkb = (
        k00 * b0 * b0
        + k11 * b1 * b1
        + k22 * b2 * b2
        + 2.0 * (k01 * b0 * b1 + k02 * b0 * b2 + k12 * b1 * b2)
    )
    return np.sqrt(c * trace_adj / det + 1.0 / c + bkb / (c * det))


@numba.njit(inline="always", fastmath=_FASTMATH)
def peb_from_terms(a00, a01, a02, a11, a12, a22, b0, b1, b2, c):  # type: ignore[no-untyped-def]
    """PEB of one FIM given by its 10 terms (inf when singular), as the population kernels."""
    return _peb_value((a00, a01, a02, a11, a12, a22, b0, b1, b2, c))


@numba.njit(inline="always", fastmath=_FASTMATH)
def fim_inverse_entries(t, out):  # type: ignore[no-untyped-def]
    """Entries of the inverse of the FIM with terms ``t`` (10,) into ``out`` (10,): the
    upper triangle row by row (00 01 02 03 11 12 13 22 23 33). By blocks, with ``M = c A -
    b b^T``: position block ``c adj(M) / det(M)``, position-clock column ``-adj(M) b /
    det(M)``, clock entry ``1/c + b^T adj(M) b / (c det(M))``. Returns False (and zeros)
    when the FIM is singular by the kernels' condition test."""
    terms = (t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9])
    trace_m, k00, k11, k22, k01, k02, k12, det = _schur(terms)
    c, b0, b1, b2 = t[9], t[6], t[7], t[8]
    if not _regular(c, trace_m, k00 + k11 + k22, det):
        out[:] = 0.0
        return False
    f = c / det
    q0 = -(k00 * b0 + k01 * b1 + k02 * b2) / det
    q1 = -(k01 * b0 + k11 * b1 + k12 * b2) / det
    q2 = -(k02 * b0 + k12 * b1 + k22 * b2) / det
    out[0], out[1], out[2], out[3] = f * k00, f * k01, f * k02, q0
    out[4], out[5], out[6] = f * k11, f * k12, q1
    out[7], out[8] = f * k22, q2
    out[9] = (1.0 - (b0 * q0 + b1 * q1 + b2 * q2)) / c
    return True


@numba.njit(fastmath=_FASTMATH, cache=True)
def _haps_terms(unit: NDArray, weight: NDArray, out: NDArray) -> None:
    """HAPS FIM terms of one individual: unit (H, R, 3), weight (H, R) -> out (10, R)."""
    out[:] = 0.0
    for h in range(unit.shape[0]):
        for r in range(unit.shape[1]):
            w = weight[h, r]
            ux, uy, uz = unit[h, r, 0], unit[h, r, 1], unit[h, r, 2]
            out[0, r] += w * ux * ux
            out[1, r] += w * ux * uy
            out[2, r] += w * ux * uz
            out[3, r] += w * uy * uy
            out[4, r] += w * uy * uz
            out[5, r] += w * uz * uz
            out[6, r] += w * ux
            out[7, r] += w * uy
            out[8, r] += w * uz
            out[9, r] += w


@numba.njit(inline="always", fastmath=_FASTMATH)
def summed_terms(sat, hc, t, r):  # type: ignore[no-untyped-def]
    """The 10 FIM terms of receiver ``r`` at snapshot ``t``: satellites ``sat`` (10, T, R)
    plus the individual's HAPS ``hc`` (10, R)."""
    return (
        sat[0, t, r] + hc[0, r],
        sat[1, t, r] + hc[1, r],
        sat[2, t, r] + hc[2, r],
        sat[3, t, r] + hc[3, r],
        sat[4, t, r] + hc[4, r],
        sat[5, t, r] + hc[5, r],
        sat[6, t, r] + hc[6, r],
        sat[7, t, r] + hc[7, r],
        sat[8, t, r] + hc[8, r],
        sat[9, t, r] + hc[9, r],
    )


@numba.njit(inline="always", fastmath=_FASTMATH)
def snapshot_mean(sat, hc, gdop, per_receiver, out_each):  # type: ignore[no-untyped-def]
    """Mean PEB (or GDOP) over snapshots and receivers of one individual.

    ``sat`` (10, T, R) satellite terms, ``hc`` (10, R) the individual's HAPS terms; when
    ``per_receiver`` every value is also stored in ``out_each`` (T, R). Each snapshot's values
    are computed in one loop over the receivers (vectorized: no reduction in it) and then
    added to the total one by one, in snapshot-then-receiver order. The kernels allow no
    reassociation, so the vectorized loop and LLVM's scalar fallback (taken when its run-time
    overlap checks fail) give the same bits: a result never depends on heap addresses.
    Shared by every population kernel (numba).
    """
    n_t, n_r = sat.shape[1], sat.shape[2]
    values = np.empty(n_r)
    total = 0.0
    for t in range(n_t):
        for r in range(n_r):
            terms = summed_terms(sat, hc, t, r)
            values[r] = _gdop_value(terms) if gdop else _peb_value(terms)
        for r in range(n_r):
            total += values[r]
            if per_receiver:
                out_each[t, r] = values[r]
    return total / (n_t * n_r)


@numba.njit(parallel=True, fastmath=_FASTMATH, cache=True)
def _population_kernel(sat, unit, weight, gdop, per_receiver, out_mean, out_each):  # type: ignore[no-untyped-def]
    """Average (and optionally per-receiver) PEB or GDOP of every individual, in parallel."""
    for p in numba.prange(unit.shape[0]):
        hc = np.empty((10, sat.shape[2]))
        _haps_terms(unit[p], weight[p], hc)
        each = out_each[p] if per_receiver else out_each[0]
        out_mean[p] = snapshot_mean(sat, hc, gdop, per_receiver, each)


def _run_population(
    quantity: str,
    sat: SatelliteFim,
    haps_unit: ArrayLike,
    haps_weight: ArrayLike,
    per_receiver: bool,
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    unit = np.ascontiguousarray(haps_unit, dtype=float)
    weight = np.ascontiguousarray(haps_weight, dtype=float)
    n_r = sat.n_receivers
    if (
        unit.ndim != 4
        or unit.shape[-1] != 3
        or weight.shape != unit.shape[:-1]
        or (unit.shape[2] != n_r)
    ):
        raise InvalidInputError(
            f"HAPS geometry needs unit vectors (P, H, R={n_r}, 3) and weights (P, H, R), got "
            f"{unit.shape} and {weight.shape}"
        )
    mean = np.empty(unit.shape[0])
    each = np.empty((unit.shape[0], sat.n_snapshots, n_r) if per_receiver else (1, 0, 0))
    _population_kernel(sat.terms, unit, weight, quantity == "gdop", per_receiver, mean, each)
    return (mean, each) if per_receiver else mean


def population_peb(
    sat: SatelliteFim,
    haps_unit: ArrayLike,
    haps_weight: ArrayLike,
    per_receiver: bool = False,
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Average 3D PEB (metres) over snapshots and receivers for a whole population.

    Parameters
    ----------
    sat : SatelliteFim
        Satellite FIM terms, shape (10, T, R).
    haps_unit : array_like, shape (P, H, R, 3)
        Receiver-to-HAPS unit vectors per individual, HAPS and receiver. Individuals with
        fewer HAPS than H pad with weight 0 (any unit vector).
    haps_weight : array_like, shape (P, H, R)
        Information weights (1/m^2), 0 where the HAPS is unavailable or absent.
    per_receiver : bool
        Also return the PEB of every snapshot and receiver.

    Returns
    -------
    avg_peb_m : ndarray, shape (P,)
        +inf for an individual with any singular FIM.
    peb_m : ndarray, shape (P, T, R)
        Only when ``per_receiver``.
    """
    return _run_population("peb", sat, haps_unit, haps_weight, per_receiver)


def population_gdop(
    sat_unit_weight: SatelliteFim,
    haps_unit: ArrayLike,
    haps_available: ArrayLike,
    per_receiver: bool = False,
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Average GDOP over snapshots and receivers, like :func:`population_peb`.

    ``sat_unit_weight`` must be built with weight 1 for available satellites (0 otherwise) and
    ``haps_available`` is a (P, H, R) boolean (or 0/1) availability array.
    """
    available = np.asarray(haps_available).astype(bool).astype(float)
    return _run_population("gdop", sat_unit_weight, haps_unit, available, per_receiver)


# ---------------------------------------------------------------- the references by the definition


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
    :func:`hapsmodel.scenario.snapshots.reduced_terms`.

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
