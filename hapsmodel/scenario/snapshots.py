"""Satellite-only PEB over a day and the selection of the worst snapshots.

The optimization does not look at all 97 epochs: it uses the ``n_worst`` (10) snapshots with
the highest satellite-only average PEB over the ROI, where HAPS help most.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.choices import HAPS_CLOCKS
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import peb
from hapsmodel.gnss.ranging import InformationWeights
from hapsmodel.gnss.systems import SYSTEMS, reference_system
from hapsmodel.scenario.sources import source_geometry
from hapsmodel.validation import one_of

__all__ = [
    "reduced_terms",
    "satellite_fim",
    "satellite_only_peb_per_epoch",
    "satellite_only_peb_per_receiver",
    "select_worst_epochs",
]

_EPOCH_CHUNK = 8


def reduced_terms(
    unit_vectors: ArrayLike,
    weights: ArrayLike,
    system_index: ArrayLike,
    reference: int | None = 0,
) -> NDArray[np.float64]:
    """The 10 FIM terms of sources with one clock per system, the others' clocks eliminated.

    With systems ``s`` the FIM is ``[[A, B], [B^T, diag(c_s)]]`` (``b_s = sum_s psi u``,
    ``c_s = sum_s psi``) and its position block of the inverse is that of the 4x4 FIM
    ``[[A', b_ref], [b_ref^T, c_ref]]`` with ``A' = A - sum_{s != ref} b_s b_s^T / c_s``: the
    returned terms, exact for any number of clocks, to which HAPS sharing the reference
    clock add their own terms. A system with ``c_s = 0`` (no available source) has an
    unobservable clock and no term. With every source of the reference system this is
    exactly :func:`hapsmodel.gnss.peb.fim_terms`.

    Parameters
    ----------
    unit_vectors : array_like, shape (..., K, 3)
    weights : array_like, shape (..., K)
        Information weights (1/m^2), 0 for an unavailable source.
    system_index : array_like of int, shape (K,)
        Clock of every source.
    reference : int or None
        The clock the terms keep (and HAPS share); None eliminates every satellite clock,
        leaving ``(A'', 0, 0)`` for HAPS with a clock of their own.

    Returns
    -------
    ndarray, shape (10, ...)
        Terms in the order of :data:`hapsmodel.gnss.peb.FIM_TERMS`.
    """
    u = np.asarray(unit_vectors, float)
    w = np.asarray(weights, float)
    index = np.asarray(system_index, np.intp)
    terms = peb.fim_terms(u, w)
    others = [int(s) for s in np.unique(index) if s != reference]
    if not others:
        return terms
    is_ref = index == reference
    terms[6:] = 0.0 if reference is None else peb.fim_terms(u[..., is_ref, :], w[..., is_ref])[6:]
    for system in others:
        own = index == system
        part = peb.fim_terms(u[..., own, :], w[..., own])
        b, c = part[6:9], part[9]
        inv_c = np.divide(1.0, c, out=np.zeros_like(c), where=c > 0.0)
        for k, (i, j) in enumerate(peb.BLOCK_PAIRS):
            terms[k] -= b[i] * b[j] * inv_c
    return terms


def satellite_fim(
    receivers_ecef_m: ArrayLike,
    skyline_el_deg: ArrayLike,
    sat_ecef_m: ArrayLike,
    psi: InformationWeights,
    elevation_mask_deg: float = 10.0,
    unit_weights: bool = False,
    systems: Sequence[str] | None = None,
    system_psi: Mapping[str, tuple[float, float]] | None = None,
    haps_clock: str = "gps",
) -> peb.SatelliteFim:
    """Satellite FIM terms (10, T, R) of receivers at the epochs of ``sat_ecef_m`` (T, S, 3).

    With ``unit_weights`` every available satellite weighs 1 (the GDOP geometry).

    Parameters
    ----------
    systems : sequence of str, shape (S,), optional
        GNSS system of every satellite; each system has its own clock unknown and the terms
        are :func:`reduced_terms` keeping the clock of
        :func:`~hapsmodel.gnss.systems.reference_system` (the HAPS' time scale). None, or a
        single system, gives the single-clock terms.
    system_psi : mapping of str to (float, float), optional
        ``{system: (psi_los, psi_nlos)}`` in 1/m^2 for systems whose satellites weigh
        otherwise than ``psi.sat_los`` / ``psi.sat_nlos``.
    haps_clock : {"gps", "own"}
        ``"gps"``: the HAPS share the reference system's time scale (the terms keep its
        clock); ``"own"``: they have a clock of their own, so every satellite clock is
        eliminated from the terms.
    """
    one_of("haps_clock", haps_clock, HAPS_CLOCKS)
    sat = np.asarray(sat_ecef_m, float)
    tags = tuple(systems) if systems is not None else ("gps",) * sat.shape[1]
    if len(tags) != sat.shape[1] or not set(tags) <= set(SYSTEMS):
        raise InvalidInputError(
            f"systems must name one of {', '.join(SYSTEMS)} for each of the {sat.shape[1]} "
            "satellites"
        )
    index = np.array([SYSTEMS.index(tag) for tag in tags], np.intp)
    reference = SYSTEMS.index(reference_system(tags)) if haps_clock == "gps" else None
    psi_los: float | NDArray[np.float64] = psi.sat_los
    psi_nlos: float | NDArray[np.float64] = psi.sat_nlos
    if system_psi:
        pairs = [system_psi.get(tag, (psi.sat_los, psi.sat_nlos)) for tag in tags]
        psi_los, psi_nlos = (np.array(column, float) for column in zip(*pairs, strict=True))
    chunks = []
    for start in range(0, sat.shape[0], _EPOCH_CHUNK):
        geo = source_geometry(
            receivers_ecef_m, skyline_el_deg, sat[start : start + _EPOCH_CHUNK], elevation_mask_deg
        )
        weights = geo.available.astype(float) if unit_weights else geo.weights(psi_los, psi_nlos)
        chunks.append(reduced_terms(geo.unit, weights, index, reference))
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
