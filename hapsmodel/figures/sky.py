"""Skyplots: the satellites' tracks over the day and the HAPS of configurations per count and
solver seen from the region centre (overlapping HAPS marked), and receivers' skyline masks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.figures.common import colour, new_figure, no_data, polar_sky
from hapsmodel.gnss import geodesy
from hapsmodel.scenario.scenario import Scenario

__all__ = [
    "OVERLAP_DEG",
    "SkyPoints",
    "configuration_skyplots",
    "overlaps",
    "satellite_tracks",
    "skyline_skyplots",
]

OVERLAP_DEG = 2.0
"""HAPS closer than this angle to another (as seen from the centre) are marked as overlapping."""

SkyPoints = tuple[NDArray[np.float64], NDArray[np.float64]]
"""``(az_deg, el_deg)`` of the HAPS of one configuration."""

_MARKERS = "o^sDvP*Xh<>"


def satellite_tracks(scenario: Scenario) -> Figure:
    """The tracks of every satellite over the scenario's epochs seen from the region centre
    (above the horizon; the elevation mask dashed), each labelled where it culminates."""
    centre = geodesy.lla_to_ecef(*scenario.center_lla)
    az_deg, el_deg = geodesy.azimuth_elevation(centre, scenario.sat_ecef_m)
    fig = new_figure(7.0, 7.0)
    ax = fig.add_subplot(projection="polar")
    polar_sky(ax, scenario.settings.elevation_mask_deg)
    for s, name in enumerate(scenario.sat_names):
        up = el_deg[:, s] >= 0
        if not up.any():
            continue
        radius = np.where(up, 90.0 - el_deg[:, s], np.nan)
        ax.plot(np.radians(az_deg[:, s]), radius, lw=1, color=colour(s))
        top = int(np.argmax(el_deg[:, s]))
        ax.text(np.radians(az_deg[top, s]), radius[top], name, fontsize=6, color=colour(s))
    hours = (scenario.epochs_unix_s[-1] - scenario.epochs_unix_s[0]) / 3600.0
    ax.set_title(f"Satellite tracks from the region centre ({scenario.epochs_unix_s.size} "
                 f"epochs over {hours:.1f} h)")  # fmt: skip
    return fig


def overlaps(az_deg: NDArray[np.float64], el_deg: NDArray[np.float64], within_deg: float
             ) -> NDArray[np.bool_]:  # fmt: skip
    """Which of the sky points lie within ``within_deg`` (great-circle angle) of another."""
    unit = geodesy.enu_unit_vector(np.radians(az_deg), np.radians(el_deg)).reshape(-1, 3)
    cos = np.clip(unit @ unit.T, -1.0, 1.0)
    np.fill_diagonal(cos, -1.0)
    return np.degrees(np.arccos(cos.max(axis=1, initial=-1.0))) < within_deg


def configuration_skyplots(
    configurations: Mapping[str, Mapping[int, SkyPoints]],
    counts: Sequence[int],
    mask_deg: float,
    overlap_deg: float = OVERLAP_DEG,
) -> Figure:
    """One skyplot per HAPS count with every solver's configuration of that count (one marker
    and colour per solver); HAPS within ``overlap_deg`` of another HAPS (of any solver) are
    ringed in red.

    Parameters
    ----------
    configurations : mapping of str -> (mapping of int -> (az_deg, el_deg))
        Per solver label, per count, the HAPS directions seen from the centre.
    counts : sequence of int
        The counts to draw, one panel each.
    mask_deg : float
        The elevation mask (dashed).
    """
    columns = min(4, max(1, len(counts)))
    rows = -(-max(1, len(counts)) // columns)
    fig = new_figure(3.2 * columns + 1.0, 3.4 * rows + 0.6)
    axes = fig.subplots(rows, columns, subplot_kw={"projection": "polar"}, squeeze=False).ravel()
    for ax, n in zip(axes, counts, strict=False):
        polar_sky(ax, mask_deg)
        ax.set_title(f"{n} HAPS", fontsize=10)
        _draw_count(ax, configurations, n, overlap_deg)
    for ax in axes[len(counts):]:
        ax.set_axis_off()
    if not counts:
        no_data(axes[0], "no configurations")
    legend = {}
    for ax in axes:
        legend.update(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
    labels = [k for k in legend if k != "mask"]
    fig.legend([legend[k] for k in labels], labels, loc="outside lower center",
               ncols=min(6, len(labels) or 1), fontsize=8)  # fmt: skip
    return fig


def _draw_count(ax, configurations: Mapping[str, Mapping[int, SkyPoints]], n: int,
                overlap_deg: float) -> None:  # fmt: skip
    points = []
    for i, (label, by_count) in enumerate(configurations.items()):
        if n not in by_count:
            continue
        az_deg, el_deg = (np.asarray(v, float) for v in by_count[n])
        ax.scatter(np.radians(az_deg), 90.0 - el_deg, marker=_MARKERS[i % len(_MARKERS)],
                   s=40, color=colour(i), label=label, zorder=3)  # fmt: skip
        points.append((az_deg, el_deg))
    if not points:
        return
    az_deg = np.concatenate([p[0] for p in points])
    el_deg = np.concatenate([p[1] for p in points])
    close = overlaps(az_deg, el_deg, overlap_deg)
    if close.any():
        ax.scatter(np.radians(az_deg[close]), 90.0 - el_deg[close], s=170, facecolors="none",
                   edgecolors="red", linewidths=1.3, zorder=4,
                   label=f"overlap (< {overlap_deg:g}°)")  # fmt: skip


def skyline_skyplots(masks_by_site: Mapping[str, Mapping[str, ArrayLike]]) -> Figure:
    """Skyline masks of a few receivers, one skyplot per receiver, one curve per variant.

    Parameters
    ----------
    masks_by_site : mapping
        Receiver label -> {variant label (e.g. ``"buildings"``, ``"with bridges"``) -> mask
        (360,) degrees}. The first variant's blocked sky is shaded grey, each later variant's
        extra blocked sky in its colour; a mask of 90 deg (a structure overhead) fills the plot.
    """
    sites = list(masks_by_site)
    if not sites:
        raise InvalidInputError("skyline_skyplots needs at least one receiver's masks")
    fig = new_figure(4.2 * len(sites), 4.8)
    theta = np.radians(np.append(np.arange(360), 360.0))
    horizon = np.full(theta.shape, 90.0)
    for column, site in enumerate(sites):
        ax = fig.add_subplot(1, len(sites), column + 1, projection="polar")
        polar_sky(ax)
        previous = horizon
        for index, (label, mask) in enumerate(masks_by_site[site].items()):
            radius = 90.0 - np.append(np.asarray(mask, float), np.asarray(mask, float)[0])
            shade = "0.75" if index == 0 else colour(index)
            ax.fill_between(theta, radius, previous, color=shade, alpha=0.6, lw=0)
            ax.plot(theta, radius, color="k" if index == 0 else colour(index), lw=1, label=label)
            previous = np.minimum(previous, radius)
        ax.set_title(site, fontsize=10)
    fig.axes[0].legend(loc="lower left", bbox_to_anchor=(-0.15, -0.2), fontsize=8)
    return fig
