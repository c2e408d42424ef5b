"""Benchmark: skyline masks for >= 10,000 street receivers of the real Lower Manhattan model.

Traces the fast climbing search (``hapsmodel.visibility.skyline_masks``) for every grid
receiver of the NYC footprints model, then the brute-force 0.1 x 0.1 deg raster on a subset,
and prints rays/s, receivers/s, the agreement on the subset and the speed ratio, all in the
same run. Run from the repository root:
``python -m benchmarks.bench_skyline [--spacing-m 10] [--raster-receivers 20]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks._shared_data import shared_data
from hapsmodel import receivers, visibility
from hapsmodel.cities import load_geojson

NYC = "nyc-lower-manhattan-buildings/manhattan-skyline-smoke.geojson"


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing-m", type=float, default=10.0, help="receiver grid step")
    parser.add_argument("--raster-receivers", type=int, default=20, help="raster subset size")
    args = parser.parse_args()

    nyc = load_geojson(
        shared_data() / NYC,
        "height_roof",
        height_unit="ft",
        base_field="ground_elevation",
        base_unit="ft",
    )
    mesh = nyc.mesh()
    rx = receivers.grid_receivers(nyc, spacing_m=args.spacing_m)
    print(
        f"city: {nyc.n_buildings} buildings, {len(mesh.faces)} triangles; "
        f"{len(rx)} receivers on a {args.spacing_m:g} m grid"
    )

    tracer = visibility.RayTracer(mesh)
    start = time.perf_counter()
    masks = visibility.skyline_masks(mesh, rx, tracer=tracer)
    fast_s = time.perf_counter() - start
    fast_rays = tracer.rays_cast
    print(
        f"fast search : {fast_s:7.2f} s for {len(rx)} receivers = {len(rx) / fast_s:8.1f} "
        f"receivers/s, {fast_rays / fast_s / 1e6:6.2f} M rays/s "
        f"({fast_rays / len(rx):.0f} rays per receiver)"
    )

    subset = np.random.default_rng(0).choice(len(rx), args.raster_receivers, replace=False)
    raster_tracer = visibility.RayTracer(mesh)
    start = time.perf_counter()
    raster = visibility.skyline_masks_raster(mesh, rx[subset], tracer=raster_tracer)
    raster_s = time.perf_counter() - start
    per_rx_fast = fast_s / len(rx)
    per_rx_raster = raster_s / len(subset)
    print(
        f"raster      : {raster_s:7.2f} s for {len(subset)} receivers = "
        f"{len(subset) / raster_s:8.2f} receivers/s, "
        f"{raster_tracer.rays_cast / raster_s / 1e6:6.2f} M rays/s"
    )
    print(f"max |fast - raster| on the subset: {np.max(np.abs(masks[subset] - raster)):.4f} deg")
    print(f"ratio (raster time / fast time per receiver): {per_rx_raster / per_rx_fast:8.1f}x")
    print(
        f"mean skyline elevation: {masks.mean():.1f} deg; receivers with mean > 50 deg: "
        f"{int((masks.mean(axis=1) > 50).sum())}"
    )


if __name__ == "__main__":
    main()
