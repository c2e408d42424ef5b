"""Benchmark: skyline masks of street receivers of a real city, fast search vs brute force.

``--city manhattan`` (default): every grid receiver of the Lower Manhattan footprints model
(>= 10,000 at 10 m) with the fast climbing search, then the brute-force 0.1 x 0.1 deg raster
on a subset; prints rays/s, receivers/s, the agreement and the speed ratio, in the same run.

``--city shibuya``: the grid receivers of Shibuya's PLATEAU buildings, traced without and
then with its bridges and viaducts (the exact structure silhouette on top of the climb); prints
receivers/s of both and their ratio, how many receivers the bridges reach, and the agreement
with the raster (buildings and bridges) on a subset.

Run from the repository root:
``python -m benchmarks.bench_skyline [--city manhattan|shibuya] [--spacing-m 10]
[--raster-receivers 20]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from numpy.typing import NDArray

from benchmarks._shared_data import shared_data
from hapsmodel.gnss import geodesy
from hapsmodel.scenario import receivers, visibility
from hapsmodel.scenario.cities import City, load_geojson, load_structure_geojson
from hapsmodel.scenario.scenario import CityMeshData

NYC = "nyc-lower-manhattan-buildings/manhattan-skyline-smoke.geojson"
SHIBUYA = "tokyo-shibuya-plateau"


def _timed_masks(mesh: CityMeshData, rx: NDArray) -> tuple[NDArray, float, int]:
    """Masks, seconds and building rays cast for every receiver (the fast search)."""
    tracer = visibility.RayTracer(mesh) if len(mesh.faces) else None
    start = time.perf_counter()
    masks = visibility.skyline_masks(mesh, rx, tracer=tracer)
    return masks, time.perf_counter() - start, tracer.rays_cast if tracer else 0


def _raster_check(mesh: CityMeshData, rx: NDArray, masks: NDArray, n: int, fast_s: float) -> None:
    """Trace the raster on ``n`` receivers; print its speed, agreement and the speed ratio."""
    subset = np.random.default_rng(0).choice(len(rx), min(n, len(rx)), replace=False)
    tracer = visibility.RayTracer(mesh, structures=True)
    start = time.perf_counter()
    raster = visibility.skyline_masks_raster(mesh, rx[subset], tracer=tracer)
    raster_s = time.perf_counter() - start
    print(
        f"raster      : {raster_s:7.2f} s for {len(subset)} receivers = "
        f"{len(subset) / raster_s:8.2f} receivers/s, "
        f"{tracer.rays_cast / raster_s / 1e6:6.2f} M rays/s"
    )
    print(f"max |fast - raster| on the subset: {np.max(np.abs(masks[subset] - raster)):.4f} deg")
    ratio = (raster_s / len(subset)) / (fast_s / len(rx))
    print(f"ratio (raster time / fast time per receiver): {ratio:8.1f}x")
    apart = np.argwhere(np.abs(masks[subset] - raster) > 0.1)
    if len(apart):
        fine = [_fine_bin(tracer, rx[subset[i]], k, masks[subset[i], k]) for i, k in apart]
        worst = max(abs(f - masks[subset[i], k]) for f, (i, k) in zip(fine, apart, strict=True))
        print(
            f"{len(apart)} bins differ by > 0.1 deg (thin parts the raster steps over); "
            f"re-traced at {_FINE_STEP_DEG:g} deg they agree with the fast search to "
            f"{worst:.4f} deg"
        )


_FINE_STEP_DEG = 0.0005


def _fine_bin(tracer: visibility.RayTracer, origin: NDArray, k: int, around_deg: float) -> float:
    """The bin's mask by occlusion rays every 0.0005 deg within 2 deg below ``around_deg``
    (and up to 0.5 deg above), at the fast search's 10 directions of the bin."""
    az = np.radians(k + (np.arange(10) - 4.5) / 10)
    el_deg = np.arange(max(around_deg - 2.0, 0.0), min(around_deg + 0.5, 90.0), _FINE_STEP_DEG)
    grid_az, grid_el = np.meshgrid(az, np.radians(el_deg), indexing="ij")
    directions = geodesy.enu_unit_vector(grid_az.ravel(), grid_el.ravel())
    blocked = tracer.occluded(np.broadcast_to(origin, directions.shape), directions)
    blocked = blocked.reshape(grid_az.shape)
    return float(max(el_deg[row].max() if row.any() else 0.0 for row in blocked))


def manhattan(spacing_m: float, raster_receivers: int) -> None:
    """Lower Manhattan: the fast search on every grid receiver, the raster on a subset."""
    nyc = load_geojson(
        shared_data() / NYC,
        "height_roof",
        height_unit="ft",
        base_field="ground_elevation",
        base_unit="ft",
    )
    mesh = nyc.mesh()
    rx = receivers.grid_receivers(nyc, spacing_m=spacing_m)
    print(
        f"city: {nyc.n_buildings} buildings, {len(mesh.faces)} triangles; "
        f"{len(rx)} receivers on a {spacing_m:g} m grid"
    )
    masks, fast_s, rays = _timed_masks(mesh, rx)
    print(
        f"fast search : {fast_s:7.2f} s for {len(rx)} receivers = {len(rx) / fast_s:8.1f} "
        f"receivers/s, {rays / fast_s / 1e6:6.2f} M rays/s ({rays / len(rx):.0f} rays per receiver)"
    )
    _raster_check(mesh, rx, masks, raster_receivers, fast_s)
    print(
        f"mean skyline elevation: {masks.mean():.1f} deg; receivers with mean > 50 deg: "
        f"{int((masks.mean(axis=1) > 50).sum())}"
    )


def _shibuya_cities() -> tuple[City, City]:
    folder = shared_data() / SHIBUYA
    buildings = load_geojson(
        folder / "shibuya_buildings.geojson", "measuredHeight", base_field="ground_z_m"
    )
    bridges = load_structure_geojson(folder / "shibuya_bridges.geojson", buildings.origin_lla)
    return buildings, dataclasses.replace(buildings, structures=bridges)


def shibuya(spacing_m: float, raster_receivers: int) -> None:
    """Shibuya: receivers/s without and with the bridges, and the raster agreement with them."""
    buildings, with_bridges = _shibuya_cities()
    inside = with_bridges.structures.inside
    rx = receivers.grid_receivers(buildings, spacing_m=spacing_m)
    rx = rx[~inside(rx)]  # as the build does: no receiver inside a bridge solid
    plain_mesh, bridge_mesh = buildings.mesh(), with_bridges.mesh()
    print(
        f"city: {buildings.n_buildings} buildings ({len(plain_mesh.faces)} triangles), "
        f"{with_bridges.structures.n_structures} bridges "
        f"({with_bridges.structures.n_triangles} triangles); {len(rx)} receivers on a "
        f"{spacing_m:g} m grid"
    )
    _timed_masks(bridge_mesh, rx[:2])  # compile the silhouette kernel outside the timing
    plain, plain_s, _ = _timed_masks(plain_mesh, rx)
    masks, bridge_s, _ = _timed_masks(bridge_mesh, rx)
    print(f"buildings only : {plain_s:7.2f} s = {len(rx) / plain_s:8.1f} receivers/s")
    print(f"with bridges   : {bridge_s:7.2f} s = {len(rx) / bridge_s:8.1f} receivers/s")
    print(f"ratio (with / without bridges, time per receiver): {bridge_s / plain_s:6.2f}x")
    raised = np.any(masks > plain, axis=1)
    print(
        f"receivers whose sky the bridges reach: {int(raised.sum())} of {len(rx)}; under a "
        f"bridge (no open sky): {int(np.all(masks >= 90.0, axis=1).sum())}"
    )
    _raster_check(bridge_mesh, rx, masks, raster_receivers, bridge_s)


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", choices=("manhattan", "shibuya"), default="manhattan")
    parser.add_argument("--spacing-m", type=float, default=10.0, help="receiver grid step")
    parser.add_argument("--raster-receivers", type=int, default=20, help="raster subset size")
    args = parser.parse_args()
    run = manhattan if args.city == "manhattan" else shibuya
    run(args.spacing_m, args.raster_receivers)


if __name__ == "__main__":
    main()
