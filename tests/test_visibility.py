"""Skyline masks: closed forms for simple buildings, and the fast search vs the raster."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.scenario import visibility as v
from hapsmodel.scenario.scenario import CityMeshData

FLOOR_M = -1.0


def _mesh(polygons: list[shapely.Polygon], tops_m: list[float]) -> CityMeshData:
    """Prisms from FLOOR_M up to each top, built directly with trimesh (not
    hapsmodel.scenario.cities)."""
    parts, owner = [], []
    for b, (poly, top) in enumerate(zip(polygons, tops_m, strict=True)):
        prism = trimesh.creation.extrude_polygon(poly, top - FLOOR_M)
        prism.vertices[:, 2] += FLOOR_M
        parts.append(prism)
        owner.append(np.full(len(prism.faces), b))
    mesh = trimesh.util.concatenate(parts)
    return CityMeshData(
        mesh.vertices,
        mesh.faces,
        np.concatenate(owner),
        np.array(tops_m),
        (40.7, -74.0, 0.0),
        "test",
    )


def _closed_form(polygons, tops_m, rx: np.ndarray, sub: int = 10) -> np.ndarray:
    """Bin max over sub-azimuths of max_b atan((top_b - z) / d_b(az)), with shapely distances."""
    offsets = (np.arange(sub) - 0.5 * (sub - 1)) / sub
    origin = shapely.Point(rx[0], rx[1])
    out = np.zeros(360)
    for k in range(360):
        best = 0.0
        for off in offsets:
            a = np.radians(k + off)
            ray = shapely.LineString(
                [(rx[0], rx[1]), (rx[0] + 1e5 * np.sin(a), rx[1] + 1e5 * np.cos(a))]
            )
            for poly, top in zip(polygons, tops_m, strict=True):
                hit = ray.intersection(poly)
                if not hit.is_empty and top > rx[2]:
                    best = max(best, np.degrees(np.arctan2(top - rx[2], origin.distance(hit))))
        out[k] = best
    return out


def test_single_box_matches_atan_height_over_distance() -> None:
    box = shapely.box(10.0, -15.0, 30.0, 15.0)
    mesh = _mesh([box], [50.0])
    rx = np.array([[0.0, 0.0, 1.5], [-5.0, 3.0, 1.5], [20.0, -40.0, 1.5]])
    masks = v.skyline_masks(mesh, rx)
    # due east of the first receiver the wall is 10 m away: atan(48.5 / 10)
    assert masks[0, 90] == pytest.approx(np.degrees(np.arctan(48.5 / 10.0)), abs=1e-3)
    assert masks[0, 270] == 0.0  # open sky to the west
    for i, r in enumerate(rx):
        np.testing.assert_allclose(masks[i], _closed_form([box], [50.0], r), atol=0.01)


def test_far_tall_building_dominates_near_low_one_and_concave_footprint() -> None:
    near = shapely.box(8.0, -5.0, 12.0, 5.0)  # 8 m away, 20 m tall
    far = shapely.box(60.0, -20.0, 80.0, 20.0)  # 60 m away, 300 m tall: higher angle
    ell = shapely.Polygon([(-40, -40), (-10, -40), (-10, -30), (-30, -30), (-30, 10), (-40, 10)])
    polys, tops = [near, far, ell], [20.0, 300.0, 45.0]
    mesh = _mesh(polys, tops)
    rx = np.array([[0.0, 0.0, 1.5], [-20.0, -20.0, 1.5]])  # second one inside the L's corner
    masks = v.skyline_masks(mesh, rx)
    assert masks[0, 90] == pytest.approx(np.degrees(np.arctan(298.5 / 60.0)), abs=1e-3)
    for i, r in enumerate(rx):
        np.testing.assert_allclose(masks[i], _closed_form(polys, tops, r), atol=0.01)


def test_fast_masks_equal_raster_within_a_tenth_of_a_degree() -> None:
    rng = np.random.default_rng(3)
    polys, tops = [], []
    while len(polys) < 25:
        x, y = rng.uniform(-150, 150, 2)
        p = shapely.box(x, y, x + rng.uniform(8, 30), y + rng.uniform(8, 30))
        if all(not p.buffer(2.0).intersects(q) for q in polys) and not p.buffer(3).contains(
            shapely.Point(0, 0)
        ):
            polys.append(p)
            tops.append(float(rng.uniform(10, 200)))
    mesh = _mesh(polys, tops)
    union = shapely.union_all(polys).buffer(1.0)
    pts = rng.uniform(-100, 100, (40, 2))
    pts = pts[~shapely.contains_xy(union, pts[:, 0], pts[:, 1])][:4]
    rx = np.column_stack([pts, np.full(len(pts), 1.5)])
    fast = v.skyline_masks(mesh, rx)
    raster = v.skyline_masks_raster(mesh, rx)
    assert np.max(np.abs(fast - raster)) <= 0.1
    assert fast.mean() > 5.0  # the scene does block the sky


def test_azimuth_bins_and_line_of_sight() -> None:
    np.testing.assert_array_equal(
        v.azimuth_bin([0.0, 0.49, 0.5, 359.5, 359.49, 180.0, 720.2]), [0, 0, 1, 0, 359, 180, 0]
    )
    mask = np.zeros((2, 360))
    mask[0, 90] = 40.0
    mask[1, :] = 20.0
    az = np.array([[90.2, 10.0], [90.2, 300.0]])
    el = np.array([[39.0, 39.0], [25.0, 15.0]])
    np.testing.assert_array_equal(
        v.line_of_sight(mask[:, None, :], az, el), [[False, True], [True, False]]
    )
    # exactly at the skyline is not above it
    assert not v.line_of_sight(mask[0], 90.0, 40.0)


def test_bad_receivers_raise() -> None:
    mesh = _mesh([shapely.box(0, 0, 1, 1)], [10.0])
    with pytest.raises(InvalidInputError, match=r"\(N, 3\)"):
        v.skyline_masks(mesh, np.zeros((3, 2)))


def test_one_direction_per_degree_equals_brute_force_rays_at_integer_azimuths() -> None:
    ell = shapely.Polygon([(-40, -40), (-10, -40), (-10, -30), (-30, -30), (-30, 10)])
    polys = [shapely.box(10.0, -15.0, 30.0, 15.0), shapely.box(-25.0, 12.0, -5.0, 40.0), ell]
    tops = [50.0, 120.0, 45.0]
    mesh = _mesh(polys, tops)
    rx = np.array([[0.0, 0.0, 1.5], [-20.0, -25.0, 1.5]])
    one = v.skyline_masks(mesh, rx, sub_azimuths=1)
    ten = v.skyline_masks(mesh, rx)
    assert np.any(np.abs(one - ten) > 0.5)  # at corners the bin maximum is higher
    step = 0.01
    el = np.radians(np.arange(0.5 * step, 90.0, step))
    az = np.radians(np.arange(360.0))
    directions = v.geodesy.enu_unit_vector(np.repeat(az, el.size), np.tile(el, az.size))
    tracer = v.RayTracer(mesh)
    for i, origin in enumerate(rx):
        blocked = tracer.occluded(np.broadcast_to(origin, directions.shape), directions)
        blocked = blocked.reshape(az.size, el.size)
        top = np.where(blocked.any(axis=1), el.size - np.argmax(blocked[:, ::-1], axis=1), 0)
        np.testing.assert_allclose(one[i], top * step, atol=step)  # the ray cast, per degree
        np.testing.assert_allclose(one[i], _closed_form(polys, tops, origin, sub=1), atol=0.01)
