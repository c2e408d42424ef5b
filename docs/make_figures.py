"""Regenerate the figures of the README and docs from hapsmodel itself.

Run from the repository root: ``python docs/make_figures.py``. Writes ``docs/img/*.png``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hapsmodel.gnss import geodesy, orbits, peb, ranging

WALL_STREET_LLA = (40.7063, -74.0093, 10.0)
OUT = Path(__file__).resolve().parent / "img"


def skyplot_and_peb(path: Path) -> None:
    """Nominal GPS sky over Wall Street for a day, and the open-sky PEB at every epoch."""
    epochs = orbits.epoch_grid("2025-11-21T00:00Z")
    sats = orbits.nominal_gps_positions(epochs)
    rx = geodesy.lla_to_ecef(*WALL_STREET_LLA)
    az_deg, el_deg = geodesy.azimuth_elevation(rx, sats.ecef_m)
    visible = el_deg >= 10.0
    los = sats.ecef_m - rx
    unit = los / np.linalg.norm(los, axis=-1, keepdims=True)
    psi = ranging.preset("baseline").information_weights()
    weights = np.where(visible, psi.sat_los, 0.0)
    peb_m = peb.peb_reference(unit, weights)
    haps = geodesy.point_at_azimuth_elevation(
        WALL_STREET_LLA, [0, 120, 240], [30, 30, 30], [20e3] * 3
    )
    h_los = haps - rx
    h_unit = np.broadcast_to(
        h_los / np.linalg.norm(h_los, axis=-1, keepdims=True), (len(epochs), 3, 3)
    )
    with_haps = peb.peb_reference(
        np.concatenate([unit, h_unit], axis=1),
        np.concatenate([weights, np.full((len(epochs), 3), psi.haps_los)], axis=1),
    )

    fig = plt.figure(figsize=(10, 4.2))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    for s in range(az_deg.shape[1]):
        track = np.where(visible[:, s], 90.0 - el_deg[:, s], np.nan)
        ax.plot(np.radians(az_deg[:, s]), track, lw=1)
    ax.scatter(
        np.radians([0, 120, 240]),
        [60, 60, 60],
        marker="^",
        s=80,
        c="k",
        label="3 HAPS at 20 km, el 30 deg",
    )
    ax.set_rlim(0, 80)
    ax.set_yticks([20, 40, 60, 80], labels=["70", "50", "30", "10"])
    ax.set_title("Nominal 24-slot GPS over Wall Street\n(one day, el >= 10 deg)", fontsize=10)
    ax.legend(loc="upper left", fontsize=8, bbox_to_anchor=(-0.25, 1.22))
    ax2 = fig.add_subplot(1, 2, 2)
    hours = (epochs - epochs[0]) / 3600.0
    ax2.plot(hours, peb_m, label="GPS only")
    ax2.plot(hours, with_haps, label="GPS + 3 HAPS")
    ax2.set_xlabel("hours since 2025-11-21 00:00 UTC")
    ax2.set_ylabel("3D PEB, open sky, LOS sigma 10 m / 7 m (m)")
    ax2.set_title("Position error bound over the day", fontsize=10)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def demo_solution(path: Path, **options: Any) -> None:
    """The demo city, the elite HAPS of each solver, and best PEB per HAPS count.

    The solvers ``hapsmodel solve`` runs by default, side by side with seed 0 and the
    Table II options unless ``options`` (e.g. ``generations=2`` for a quick check) say
    otherwise.
    """
    from hapsmodel import PlacementProblem, Scenario, run
    from hapsmodel.solvers.run import DEFAULT_SOLVERS

    demo = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
    scn = Scenario.load(demo)
    prob = PlacementProblem(scn)
    results = run(prob, DEFAULT_SOLVERS, {"seed": 0, **options})

    fig = plt.figure(figsize=(13, 4.4))
    ax = fig.add_subplot(1, 3, 1)
    v, f = scn.city.vertices_enu_m, scn.city.faces
    roof = np.all(
        np.isclose(v[f][:, :, 2], scn.city.building_top_m[scn.city.face_building][:, None]), axis=1
    )
    tri = ax.tripcolor(
        v[:, 0],
        v[:, 1],
        f[roof],
        facecolors=scn.city.building_top_m[scn.city.face_building[roof]],
        cmap="Greys",
        vmin=0,
        vmax=300,
    )
    rx = geodesy.ecef_to_enu(scn.receivers_ecef_m[scn.roi], scn.city.origin_lla)
    ax.scatter(rx[:, 0], rx[:, 1], s=2, c="tab:red", label="ROI receivers")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("Demo city (roof height) and ROI receivers", fontsize=10)
    fig.colorbar(tri, ax=ax, label="roof height (m)", shrink=0.8)
    ax.legend(loc="lower left", fontsize=8)

    ax2 = fig.add_subplot(1, 3, 2, projection="polar")
    ax2.set_theta_zero_location("N")
    ax2.set_theta_direction(-1)
    markers = {"asdnsga2": "^", "nsga3": "s", "mopso": "o"}
    for name, res in results.items():
        elite = res.configuration(res.elite.index)
        flag = "" if res.elite.meets_threshold else " (above tau)"
        ax2.scatter(
            np.radians(elite.az_deg),
            90 - elite.el_deg,
            marker=markers.get(name, "x"),
            s=60,
            label=f"{name}: {elite.count} HAPS, {elite.avg_peb_m:.1f} m{flag}",
            alpha=0.8,
        )
    ax2.set_rlim(0, 80)
    ax2.set_yticks([20, 40, 60, 80], labels=["70", "50", "30", "10"])
    ax2.set_title("Elite HAPS seen from the region center", fontsize=10, pad=14)
    ax2.legend(loc="upper center", fontsize=7, bbox_to_anchor=(0.5, -0.08))

    ax3 = fig.add_subplot(1, 3, 3)
    for name, res in results.items():
        order = np.argsort(res.counts)
        ax3.plot(res.counts[order], res.avg_peb_m[order], marker=markers.get(name, "x"), label=name)
    ax3.axhline(prob.threshold_m, color="k", ls="--", lw=1, label="tau = 18 m")
    ax3.axhline(
        prob.avg_peb([np.zeros((0, 3))])[0], color="tab:red", ls=":", lw=1, label="satellites only"
    )
    ax3.set_xlabel("HAPS count")
    ax3.set_ylabel("average 3D PEB, 10 worst snapshots (m)")
    ax3.set_title("Pareto fronts (hapsmodel solve)", fontsize=10)
    ax3.grid(alpha=0.3)
    ax3.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    OUT.mkdir(exist_ok=True)
    skyplot_and_peb(OUT / "skyplot_peb.png")
    demo_solution(OUT / "demo_solution.png")
    print(f"wrote {OUT / 'skyplot_peb.png'} and {OUT / 'demo_solution.png'}")
