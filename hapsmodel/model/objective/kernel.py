"""The PEB objective of a HAPS population: fused geometry + LOS + FIM kernel, and its reference.

For every individual the HAPS part of each receiver's FIM is formed HAPS by HAPS, in three
passes over the receivers: line-of-sight vector, sine of the elevation and azimuth bin
(vectorized); the information weight, LOS above the receiver's skyline at that bin and 0
below the mask (a gather, scalar); the 10 FIM terms added to the receivers' sums
(vectorized). The satellite part (per snapshot and receiver) is precomputed once;
:func:`hapsmodel.gnss.peb.snapshot_mean` then averages the PEB over snapshots and receivers.
Elevations are compared through their sines (monotonic on [-90, 90] deg) and the azimuth bin
comes from an exact table lookup, so the kernel takes no trigonometric function.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.gnss import geodesy
from hapsmodel.gnss.peb import SatelliteFim, fim_reference_multi, peb_reference, snapshot_mean
from hapsmodel.gnss.systems import SYSTEMS, reference_system
from hapsmodel.scenario.sources import SourceGeometry, source_geometry

__all__ = [
    "ReceiverSet",
    "group_terms",
    "haps_terms",
    "haps_weights",
    "population_objective",
    "population_objective_reference",
]

_FASTMATH = {"nsz", "arcp", "contract"}
_TABLE_CELLS = 4096


def _octant_bin_table() -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Lookup of the one-degree bin of theta = atan(a), a in [0, 1] (theta in [0, 45] deg).

    Bin j holds theta in [j - 0.5, j + 0.5), so its upper edge is a = tan(j + 0.5 deg). The
    edges are more than 1/4096 apart in a (d tan / d theta >= 1), so each of the 4096 equal
    cells of [0, 1] contains at most one edge: ``base[i]`` is the bin at the cell's start and
    ``edge[i]`` the edge inside it (2 if none); the bin of a is ``base + (a >= edge)``, exact.
    """
    edges = np.tan(np.radians(np.arange(45) + 0.5))
    starts = np.arange(_TABLE_CELLS) / _TABLE_CELLS
    base = np.searchsorted(edges, starts, side="right").astype(np.int64)
    inside = np.full(_TABLE_CELLS, 2.0)
    stops = (np.arange(_TABLE_CELLS) + 1) / _TABLE_CELLS
    has_edge = base < edges.size
    nxt = edges[np.minimum(base, edges.size - 1)]
    inside[has_edge & (nxt < stops)] = nxt[has_edge & (nxt < stops)]
    return base, inside


_BIN_BASE, _BIN_EDGE = _octant_bin_table()


@dataclass(frozen=True)
class ReceiverSet:
    """What the kernel needs of the receivers, precomputed once per problem.

    Attributes
    ----------
    ecef_m : ndarray (3, R)
        Receiver positions, structure-of-arrays.
    enu_rows : ndarray (9, R)
        East, north and up unit vectors (ECEF components) of each receiver's local frame.
    sin_skyline : ndarray (R, 360)
        Sine of each skyline bin.
    skyline_el_deg : ndarray (R, 360)
    sin_skyline_by_bin : ndarray (360, R)
        ``sin_skyline`` transposed: the kernel reads it for one HAPS across receivers, whose
        azimuth bins are close, so it reads neighbouring memory.
    """

    ecef_m: NDArray[np.float64]
    enu_rows: NDArray[np.float64]
    sin_skyline: NDArray[np.float64]
    skyline_el_deg: NDArray[np.float64]
    sin_skyline_by_bin: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "sin_skyline_by_bin", np.ascontiguousarray(np.asarray(self.sin_skyline).T)
        )

    @classmethod
    def from_arrays(cls, receivers_ecef_m: NDArray, skyline_el_deg: NDArray) -> ReceiverSet:
        """Build from (R, 3) ECEF positions and (R, 360) skyline masks."""
        ecef = np.asarray(receivers_ecef_m, float)
        lat_deg, lon_deg, _ = geodesy.ecef_to_lla(ecef)
        rows = geodesy.enu_rotation(lat_deg, lon_deg).reshape(-1, 9).T
        mask = np.asarray(skyline_el_deg, float)
        return cls(
            np.ascontiguousarray(ecef.T),
            np.ascontiguousarray(rows),
            np.ascontiguousarray(np.sin(np.radians(mask))),
            mask,
        )

    @property
    def n(self) -> int:
        """Number of receivers R."""
        return self.ecef_m.shape[1]

    def subset(self, indices: NDArray[np.int64] | slice) -> ReceiverSet:
        """The receivers at ``indices`` (an index array or a slice), as contiguous arrays."""
        return ReceiverSet(
            np.ascontiguousarray(self.ecef_m[:, indices]),
            np.ascontiguousarray(self.enu_rows[:, indices]),
            np.ascontiguousarray(self.sin_skyline[indices]),
            np.ascontiguousarray(self.skyline_el_deg[indices]),
        )


@numba.njit(inline="always", fastmath=_FASTMATH)
def azimuth_bin_of(east: float, north: float, base: NDArray, edge: NDArray) -> int:
    """One-degree azimuth bin (clockwise from north) of the direction (east, north).

    No trigonometry: the octant comes from the signs and the larger component, the angle
    within it from :func:`_octant_bin_table`'s exact lookup of ``small / big``.
    """
    ax, ay = abs(north), abs(east)
    big, small = max(ax, ay), min(ax, ay)
    a = small / big if big > 0.0 else 0.0
    cell = min(int(a * _TABLE_CELLS), _TABLE_CELLS - 1)
    j = base[cell] + (1 if a >= edge[cell] else 0)
    phi = j if ax >= ay else 90 - j  # bin of the angle from the north axis, 0..90
    if north >= 0.0:
        k = phi if east >= 0.0 else 360 - phi
    else:
        k = 180 - phi if east >= 0.0 else 180 + phi
    return k if k < 360 else 0  # k is in [0, 360]; a vector modulo would cost a division


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _directions(px, py, pz, rx, enu, unit, east_north):  # type: ignore[no-untyped-def]
    """Pass 1 of one HAPS, vectorized over receivers: unit LOS vector and local directions.

    ``unit`` (4, R) receives ux, uy, uz and the sine of the elevation, ``east_north`` (2, R)
    the east and north components of the unit vector. The frame rows are read before the
    receiver position: LLVM then associates the three dot products exactly as in the earlier
    per-receiver loop (bit-identical sines).
    """
    for r in range(rx.shape[1]):
        e0, e1, e2 = enu[0, r], enu[1, r], enu[2, r]
        n0, n1, n2 = enu[3, r], enu[4, r], enu[5, r]
        u0, u1, u2 = enu[6, r], enu[7, r], enu[8, r]
        dx, dy, dz = px - rx[0, r], py - rx[1, r], pz - rx[2, r]
        inv = 1.0 / np.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx * inv, dy * inv, dz * inv
        unit[0, r], unit[1, r], unit[2, r] = ux, uy, uz
        unit[3, r] = u0 * ux + u1 * uy + u2 * uz
        east_north[0, r] = e0 * ux + e1 * uy + e2 * uz
        east_north[1, r] = n0 * ux + n1 * uy + n2 * uz


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _weights(unit, east_north, sky_by_bin, sin_mask, psi_los, psi_nlos):  # type: ignore[no-untyped-def]
    """Pass 2, scalar (it branches and gathers from the skyline): replace each sine by the
    weight.

    LOS above the skyline at the azimuth bin, weight 0 below the mask (adding 0 leaves every
    sum as it would be without that HAPS).
    """
    bin_base, bin_edge = _BIN_BASE, _BIN_EDGE
    for r in range(unit.shape[1]):
        k = azimuth_bin_of(east_north[0, r], east_north[1, r], bin_base, bin_edge)
        sin_el = unit[3, r]
        w = psi_los if sin_el > sky_by_bin[k, r] else psi_nlos
        unit[3, r] = 0.0 if sin_el < sin_mask else w


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def haps_weights(px, py, pz, rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, unit, east_north):  # type: ignore[no-untyped-def]
    """Passes 1 and 2 for one HAPS at ``(px, py, pz)``: ``unit`` (4, R) receives the unit
    vectors from every receiver and the information weight (0 where unavailable);
    ``east_north`` (2, R) is scratch."""
    _directions(px, py, pz, rx, enu, unit, east_north)
    _weights(unit, east_north, sky_by_bin, sin_mask, psi_los, psi_nlos)


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def _accumulate(unit, out):  # type: ignore[no-untyped-def]
    """Pass 3, vectorized over receivers: add one HAPS's 10 FIM terms to ``out`` (10, R)."""
    for r in range(unit.shape[1]):
        ux, uy, uz, w = unit[0, r], unit[1, r], unit[2, r], unit[3, r]
        wx, wy, wz = w * ux, w * uy, w * uz
        out[0, r] += wx * ux
        out[1, r] += wx * uy
        out[2, r] += wx * uz
        out[3, r] += wy * uy
        out[4, r] += wy * uz
        out[5, r] += wz * uz
        out[6, r] += wx
        out[7, r] += wy
        out[8, r] += wz
        out[9, r] += w


@numba.njit(inline="always", fastmath=_FASTMATH, error_model="numpy")
def haps_terms(pos, count, rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, out):  # type: ignore[no-untyped-def]
    """FIM terms (10, R) of the first ``count`` HAPS at ``pos`` (H, 3) for all receivers.

    HAPS outside, receivers inside, in three passes per HAPS so that two of them vectorize;
    each receiver's terms still accumulate over the HAPS in order, bit for bit as summing
    them per receiver in registers.
    """
    unit = np.empty((4, rx.shape[1]))
    east_north = np.empty((2, rx.shape[1]))
    out[:] = 0.0
    for h in range(count):
        haps_weights(pos[h, 0], pos[h, 1], pos[h, 2], rx, enu, sky_by_bin, sin_mask,
                     psi_los, psi_nlos, unit, east_north)  # fmt: skip
        _accumulate(unit, out)


def group_terms(
    receivers: ReceiverSet,
    groups_ecef_m: NDArray[np.float64],
    counts: NDArray[np.int64],
    psi_los: float,
    psi_nlos: float,
    haps_mask_deg: float,
    fastmath: bool = True,
) -> NDArray[np.float64]:
    """HAPS FIM terms of groups of HAPS at every receiver, by :func:`haps_terms`.

    Parameters
    ----------
    receivers : ReceiverSet
        The R receivers.
    groups_ecef_m : ndarray (P, H, 3)
        HAPS positions per group, ECEF metres.
    counts : ndarray (P,) int
        Group ``p`` is its first ``counts[p]`` HAPS.
    psi_los, psi_nlos : float
        HAPS information weights (1/m^2).
    haps_mask_deg : float
        A HAPS below this elevation at a receiver is unavailable to it.
    fastmath : bool
        Compiled with the objective's fastmath flags (the terms the objective kernel forms)
        or without them; the two differ in the last bits (about 1e-17 absolute), so each
        caller keeps the one its results were computed with.

    Returns
    -------
    ndarray (P, 10, R)
        Each group's terms (order of :data:`hapsmodel.gnss.peb.FIM_TERMS`), summed HAPS by HAPS.
    """
    pos = np.ascontiguousarray(groups_ecef_m, float)
    cnt = np.ascontiguousarray(counts, np.int64)
    out = np.empty((pos.shape[0], 10, receivers.n))
    sin_mask = float(np.sin(np.radians(haps_mask_deg)))
    rx, enu, sky = receivers.ecef_m, receivers.enu_rows, receivers.sin_skyline_by_bin
    kernel = _group_terms_fast if fastmath else _group_terms_strict
    kernel(pos, cnt, rx, enu, sky, sin_mask, float(psi_los), float(psi_nlos), out)
    return out


# Two compilations of one loop: numba fixes fastmath per function, and its cache does not
# tell flags apart, so each set of flags has its own definition.
@numba.njit(fastmath=_FASTMATH, error_model="numpy", cache=True)
def _group_terms_fast(pos, counts, rx, enu, sky, sin_mask, psi_los, psi_nlos, out):  # type: ignore[no-untyped-def]
    for p in range(pos.shape[0]):
        haps_terms(pos[p], counts[p], rx, enu, sky, sin_mask, psi_los, psi_nlos, out[p])


@numba.njit(cache=True)
def _group_terms_strict(pos, counts, rx, enu, sky, sin_mask, psi_los, psi_nlos, out):  # type: ignore[no-untyped-def]
    for p in range(pos.shape[0]):
        haps_terms(pos[p], counts[p], rx, enu, sky, sin_mask, psi_los, psi_nlos, out[p])


@numba.njit(parallel=True, fastmath=_FASTMATH, cache=True)
def _population_kernel(
    sat,
    pos,
    counts,
    rx,
    enu,
    sky_by_bin,
    sin_mask,
    psi_los,
    psi_nlos,  # type: ignore[no-untyped-def]
    gdop,
    per_receiver,
    out_mean,
    out_each,
):
    for p in numba.prange(pos.shape[0]):
        hc = np.empty((10, rx.shape[1]))
        haps_terms(pos[p], counts[p], rx, enu, sky_by_bin, sin_mask, psi_los, psi_nlos, hc)
        each = out_each[p] if per_receiver else out_each[0]
        out_mean[p] = snapshot_mean(sat, hc, gdop, per_receiver, each)


def population_objective(
    sat: SatelliteFim,
    receivers: ReceiverSet,
    positions_ecef_m: NDArray[np.float64],
    counts: NDArray[np.int64],
    psi_los: float,
    psi_nlos: float,
    haps_mask_deg: float = 10.0,
    gdop: bool = False,
    per_receiver: bool = False,
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Average PEB (or GDOP with unit weights) of every individual of a population.

    Parameters
    ----------
    sat : SatelliteFim
        Satellite terms (10, T, R) of the same receivers (with unit weights for GDOP).
    receivers : ReceiverSet
    positions_ecef_m : ndarray (P, H, 3)
        HAPS positions; only the first ``counts[p]`` rows of individual p are read.
    counts : ndarray (P,) int
    psi_los, psi_nlos : float
        HAPS information weights (1/m^2); pass 1, 1 for GDOP.
    haps_mask_deg : float
        A HAPS below this elevation seen from a receiver is unavailable to it.
    gdop, per_receiver : bool
        Compute GDOP instead of PEB; also return the (P, T, R) values.
    """
    pos = np.ascontiguousarray(positions_ecef_m, dtype=float)
    cnt = np.ascontiguousarray(counts, dtype=np.int64)
    n_pop = pos.shape[0]
    mean = np.empty(n_pop)
    shape = (n_pop, sat.n_snapshots, sat.n_receivers) if per_receiver else (1, 0, 0)
    each = np.empty(shape)
    sin_mask = float(np.sin(np.radians(haps_mask_deg)))
    _population_kernel(
        sat.terms,
        pos,
        cnt,
        receivers.ecef_m,
        receivers.enu_rows,
        receivers.sin_skyline_by_bin,
        sin_mask,
        float(psi_los),
        float(psi_nlos),
        gdop,
        per_receiver,
        mean,
        each,
    )
    return (mean, each) if per_receiver else mean


def population_objective_reference(
    receivers_ecef_m: NDArray,
    skyline_el_deg: NDArray,
    sat_ecef_m: NDArray,
    sat_psi: tuple[float, float],
    haps_psi: tuple[float, float],
    configurations: list[NDArray],
    elevation_mask_deg: float = 10.0,
    haps_mask_deg: float | None = None,
    sat_systems: tuple[str, ...] = (),
    system_psi: Mapping[str, tuple[float, float]] | None = None,
    haps_clock: str = "gps",
) -> NDArray[np.float64]:
    """Slow per-receiver reference of the average PEB, one configuration at a time.

    For every configuration, snapshot and receiver it lists the sources with
    :func:`hapsmodel.scenario.sources.source_geometry` (az/el from geodesy, LOS from the mask) and
    calls :func:`hapsmodel.gnss.peb.peb_reference` (``np.linalg.inv``) on that receiver alone.
    Satellites below ``elevation_mask_deg`` at a receiver are unavailable to it, HAPS below
    ``haps_mask_deg`` (default the same; -90 deg makes every HAPS available). With
    ``sat_systems`` of more than one system, each has its own clock and the HAPS share the
    reference system's: :func:`hapsmodel.gnss.peb.fim_reference_multi` builds the full FIM;
    ``system_psi`` gives ``(psi_los, psi_nlos)`` of the systems weighted otherwise than
    ``sat_psi``. With ``haps_clock="own"`` the HAPS have a clock of their own as well.
    """
    haps_mask = elevation_mask_deg if haps_mask_deg is None else haps_mask_deg
    psi_sat: tuple[Any, Any] = sat_psi
    if system_psi:
        pairs = [system_psi.get(tag, sat_psi) for tag in sat_systems]
        psi_sat = (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    tags = tuple(sat_systems) or ("gps",) * sat_ecef_m.shape[1]
    multi = len(set(tags)) > 1 or haps_clock == "own"
    if multi:
        sat_index = [SYSTEMS.index(tag) for tag in tags]
        reference = SYSTEMS.index(reference_system(tags)) if haps_clock == "gps" else len(SYSTEMS)
    out = np.empty(len(configurations))
    for i, config in enumerate(configurations):
        haps = np.asarray(config, float).reshape(-1, 3)
        values = []
        for t in range(sat_ecef_m.shape[0]):
            for r in range(receivers_ecef_m.shape[0]):
                rx, sky = receivers_ecef_m[r : r + 1], skyline_el_deg[r : r + 1]
                sat = source_geometry(rx, sky, sat_ecef_m[t], elevation_mask_deg)
                hap = source_geometry(rx, sky, haps, haps_mask)
                w = np.concatenate([_weights_of(sat, psi_sat), _weights_of(hap, haps_psi)])
                unit = np.concatenate([sat.unit[0], hap.unit[0]])
                if multi:
                    index = [*sat_index, *[reference] * len(haps)]
                    values.append(fim_reference_multi(unit, w, index, len(SYSTEMS) + 1))
                else:
                    values.append(peb_reference(unit, w))
        out[i] = np.mean(values)
    return out


def _weights_of(geometry: SourceGeometry, psi: tuple[Any, Any]) -> NDArray[np.float64]:
    """Information weight of each source of one receiver's geometry (0 if unavailable)."""
    los, available = geometry.los[0], geometry.available[0]
    return np.where(available, np.where(los, psi[0], psi[1]), 0.0)
