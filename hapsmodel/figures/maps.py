"""Maps of the city: building footprints with the receivers and the region centre, and the
ROI receivers coloured by their PEB with a configuration and by its reduction against the
satellites alone."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from hapsmodel.figures.common import new_figure
from hapsmodel.gnss import geodesy
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.scenario.scenario import Scenario

__all__ = ["city_map", "peb_maps", "receiver_peb_m"]

_ARROW_FRACTION = 0.3
"""HAPS directions are arrows from the centre this fraction of the map's extent long."""

_LABEL_BOX = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}
"""A label's background, so it reads over the receivers' dots."""


def receiver_peb_m(
    problem: PlacementProblem, configurations: list[ArrayLike]
) -> NDArray[np.float64]:
    """Each ROI receiver's PEB averaged over the problem's snapshots, per configuration.

    Parameters
    ----------
    problem : PlacementProblem
    configurations : list of array_like (n, 3)
        ECEF metres; an empty (0, 3) configuration is the satellites alone.

    Returns
    -------
    ndarray (P, R)
        Metres (+inf where the FIM is singular at some snapshot).
    """
    blocks = [np.asarray(c, float).reshape(-1, 3) for c in configurations]
    _, each = problem.avg_peb(blocks, per_receiver=True)
    return np.asarray(each).mean(axis=1)


def _footprints(ax: Axes, scenario: Scenario) -> None:
    """The roofs (top view) of the city's buildings, shaded by height."""
    city = scenario.city
    triangles = city.vertices_enu_m[city.faces]
    tops = city.building_top_m[city.face_building]
    roofs = np.all(np.abs(triangles[:, :, 2] - tops[:, None]) < 1e-6, axis=1) & (tops > 0)
    polys = PolyCollection(
        triangles[roofs, :, :2], array=tops[roofs], cmap="Greys", edgecolors="none", alpha=0.7
    )
    polys.set_clim(0, max(float(tops.max(initial=1.0)), 1.0))
    ax.add_collection(polys)
    ax.get_figure().colorbar(polys, ax=ax, label="building height (m)", shrink=0.8)


def _enu(scenario: Scenario, ecef_m: ArrayLike) -> NDArray[np.float64]:
    return geodesy.ecef_to_enu(ecef_m, scenario.city.origin_lla)


def _centre_enu(scenario: Scenario) -> NDArray[np.float64]:
    return _enu(scenario, geodesy.lla_to_ecef(*scenario.center_lla))


def city_map(scenario: Scenario) -> Figure:
    """Footprint map: the buildings, every street receiver (the ROI highlighted) and the
    region centre, in east/north metres from the city's origin."""
    fig = new_figure(8.0, 7.0)
    ax = fig.add_subplot()
    _footprints(ax, scenario)
    rx = _enu(scenario, scenario.receivers_ecef_m)
    roi = scenario.roi
    ax.scatter(*rx[~roi, :2].T, s=3, c="#9ecae1", label=f"receivers ({int((~roi).sum())})")
    ax.scatter(*rx[roi, :2].T, s=5, c="#e6550d", label=f"ROI receivers ({int(roi.sum())})")
    centre = _centre_enu(scenario)
    ax.scatter(*centre[:2], marker="*", s=250, c="gold", edgecolors="k", zorder=5,
               label="region centre")  # fmt: skip
    _frame(ax, rx)
    ax.set_title(f"City model: {scenario.city.source}")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    return fig


def _frame(ax: Axes, points_enu: NDArray[np.float64]) -> None:
    pad = 0.05 * float(np.ptp(points_enu[:, :2], axis=0).max(initial=1.0))
    ax.set_xlim(points_enu[:, 0].min() - pad, points_enu[:, 0].max() + pad)
    ax.set_ylim(points_enu[:, 1].min() - pad, points_enu[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")


def _haps_arrows(ax: Axes, centre: NDArray[np.float64], az_deg: ArrayLike, el_deg: ArrayLike,
                 extent_m: float) -> None:  # fmt: skip
    """Arrows from the centre towards each HAPS's azimuth, as long as the horizontal part of
    its direction (short for a HAPS near the zenith), labelled with its elevation."""
    for k, (az, el) in enumerate(zip(np.radians(az_deg), el_deg, strict=True)):
        length = _ARROW_FRACTION * extent_m * max(float(np.cos(np.radians(el))), 0.1)
        dx, dy = length * np.sin(az), length * np.cos(az)
        ax.annotate("", (centre[0] + dx, centre[1] + dy), (centre[0], centre[1]),
                    arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.5})  # fmt: skip
        ax.text(centre[0] + 1.08 * dx, centre[1] + 1.08 * dy, f"H{k + 1}\n{el:.0f}°",
                fontsize=8, ha="center", va="center", zorder=6, bbox=_LABEL_BOX)  # fmt: skip


def _reduction_colours(reduction_pct: NDArray[np.float64]) -> dict[str, object]:
    """A scale fitted to the data (2nd to 98th percentile): greens when every receiver gains
    (light = the least gain, dark = the most), else red below and green above a white 0."""
    low, top = (float(v) for v in np.percentile(reduction_pct, (2, 98)))
    if low >= 0:
        spread = max(top - low, 1.0)  # at least one percentage point across the scale
        # the scale starts a third of the spread below the data, so the least gain is a light
        # green that still shows on the white page
        return {"cmap": "Greens", "norm": Normalize(max(top - 1.35 * spread, 0.0), top)}
    return {"cmap": "RdYlGn", "norm": TwoSlopeNorm(0.0, min(low, -1.0), max(top, 1.0))}


def peb_maps(
    scenario: Scenario, problem: PlacementProblem, configuration_ecef_m: ArrayLike, label: str = ""
) -> Figure:
    """Two maps of the ROI receivers: their PEB (averaged over the problem's snapshots) with
    the configuration, and its reduction against the satellites alone (percent; positive =
    better). Arrows from the region centre point to the HAPS (azimuth; elevation written;
    the shorter, the higher)."""
    config = np.asarray(configuration_ecef_m, float).reshape(-1, 3)
    sat_m, haps_m = receiver_peb_m(problem, [np.zeros((0, 3)), config])
    with np.errstate(divide="ignore", invalid="ignore"):
        reduction = np.where(np.isinf(sat_m), 100.0, 100.0 * (1.0 - haps_m / sat_m))
    rx = _enu(scenario, scenario.receivers_ecef_m[scenario.roi])
    centre = _centre_enu(scenario)
    where = problem.describe(config)
    fig = new_figure(12.0, 5.6)
    left, right = fig.subplots(1, 2)
    finite = np.isfinite(haps_m)
    low, top = np.percentile(haps_m[finite], (2, 98)) if finite.any() else (0.0, 1.0)
    dots = left.scatter(*rx[finite, :2].T, c=haps_m[finite], s=12, cmap="viridis_r", vmin=low,
                        vmax=top)  # fmt: skip
    left.scatter(*rx[~finite, :2].T, marker="x", c="k", s=14, label="singular (inf)")
    fig.colorbar(dots, ax=left, label="PEB (m)", shrink=0.85)
    bars = right.scatter(*rx[:, :2].T, c=reduction, s=12, **_reduction_colours(reduction))
    fig.colorbar(bars, ax=right, label="reduction vs satellites alone (%)", shrink=0.85)
    extent = float(np.ptp(rx[:, :2], axis=0).max(initial=1.0))
    for ax, title in ((left, "PEB per ROI receiver"), (right, "PEB reduction")):
        _frame(ax, rx)
        _haps_arrows(ax, centre, where["az_deg"], where["el_deg"], extent)
        ax.scatter(*centre[:2], marker="*", s=160, c="gold", edgecolors="k", zorder=5)
        ax.set_title(f"{title}: {config.shape[0]} HAPS {label}".rstrip())
    return fig
