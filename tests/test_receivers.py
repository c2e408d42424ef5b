"""Street receivers: grid, street lines, explicit sites, and the ENU <-> geodetic round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon, box

from hapsmodel.exceptions import DataFileError, GeometryError, InvalidInputError
from hapsmodel.gnss.geodesy import WGS84_A_M
from hapsmodel.scenario.cities import City, load_geojson, load_osm, synthetic_city
from hapsmodel.scenario.receivers import (
    enu_to_lla,
    grid_receivers,
    lla_to_enu,
    load_sites_csv,
    points_receivers,
    street_receivers,
)

SHIBUYA = "tokyo-shibuya-plateau/shibuya_buildings.geojson"
SITES = "tokyo-shibuya-plateau/phase2_site_list_lonlat.csv"
HELSINKI = "osm-pbf-helsinki/Helsinki.osm.pbf"
ORIGIN = (35.0, 139.0, 0.0)


def _assert_clear(city: City, enu_m: np.ndarray, margin_m: float) -> None:
    """Independent check: no receiver in or on a footprint, all at >= margin_m from them."""
    points = shapely.points(enu_m[:, :2])
    tree = shapely.STRtree(city.footprints)
    assert tree.query(points, predicate="intersects").size == 0
    _, dist_m = tree.query_nearest(points, return_distance=True, all_matches=False)
    assert dist_m.min() >= margin_m - 1e-9


@pytest.fixture(scope="module")
def shibuya(shared_data: Path) -> City:
    return load_geojson(shared_data / SHIBUYA, "measuredHeight", base_field="ground_z_m")


@pytest.fixture(scope="module")
def helsinki(shared_data: Path) -> City:
    return load_osm(shared_data / HELSINKI)


# ------------------------------------------------------------------------------- grid


def test_grid_around_one_building_is_exact() -> None:
    city = City(ORIGIN, (box(0, 0, 10, 10),), np.zeros(1), np.full(1, 20.0))
    rx = grid_receivers(city, spacing_m=5.0, margin_m=1.0, bounds=(-10, -10, 20, 20))
    assert rx.shape == (7 * 7 - 9, 3)  # the 3 x 3 points in [0, 10]^2 are in or on the box
    np.testing.assert_array_equal(np.unique(rx[:, 0]), [-10, -5, 0, 5, 10, 15, 20])
    np.testing.assert_array_equal(rx[:, 2], np.full(len(rx), 1.5))
    at_margin = grid_receivers(city, spacing_m=5.0, margin_m=5.0, bounds=(-10, -10, 20, 20))
    assert len(at_margin) == 40  # points exactly 5 m away are kept ("at least margin_m")
    wide = grid_receivers(city, spacing_m=5.0, margin_m=5.01, bounds=(-10, -10, 20, 20))
    assert len(wide) == 40 - 12
    _assert_clear(city, wide, 5.01)


def test_grid_keeps_courtyards_and_respects_margin() -> None:
    ring = Polygon(box(0, 0, 40, 40).exterior, [box(10, 10, 30, 30).exterior.coords])
    city = City(ORIGIN, (ring,), np.zeros(1), np.full(1, 20.0))
    rx = grid_receivers(city, spacing_m=2.0, margin_m=1.5)
    # inside the bounds, only the courtyard is open: x, y in {12, ..., 28}
    np.testing.assert_array_equal(np.unique(rx[:, 0]), np.arange(12.0, 29.0, 2.0))
    assert len(rx) == 9 * 9
    _assert_clear(city, rx, 1.5)


def test_grid_on_sloping_real_city(shibuya: City) -> None:
    rx = grid_receivers(shibuya, spacing_m=4.0, antenna_height_m=2.0, margin_m=1.0)
    min_e, min_n, _, _ = shibuya.bounds_m
    assert len(rx) > 5000
    steps = (rx[:, :2] - [min_e, min_n]) / 4.0
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    _assert_clear(shibuya, rx, 1.0)
    np.testing.assert_allclose(rx[:, 2], shibuya.ground_z_m(rx[:, 0], rx[:, 1]) + 2.0)
    assert np.ptp(rx[:, 2]) > 15.0  # the ground rises ~22 m across the area


def test_grid_errors() -> None:
    city = City(ORIGIN, (box(0, 0, 10, 10),), np.zeros(1), np.ones(1))
    with pytest.raises(InvalidInputError, match="spacing_m must be a finite number > 0"):
        grid_receivers(city, spacing_m=0.0)
    with pytest.raises(InvalidInputError, match="swap"):
        grid_receivers(city, bounds=(10, 0, 0, 10))
    with pytest.raises(InvalidInputError, match="raise spacing_m"):
        grid_receivers(city, spacing_m=0.001, bounds=(0, 0, 1e4, 1e4))
    with pytest.raises(InvalidInputError, match="margin_m"):
        grid_receivers(city, margin_m=-1.0)


# ------------------------------------------------------------------------------- streets


def _assert_on_streets(city: City, enu_m: np.ndarray) -> None:
    tree = shapely.STRtree(city.streets)
    _, dist_m = tree.query_nearest(
        shapely.points(enu_m[:, :2]), return_distance=True, all_matches=False
    )
    assert dist_m.max() < 1e-6


def test_helsinki_street_nodes(helsinki: City) -> None:
    rx = street_receivers(helsinki, margin_m=1.0)
    vertices = np.concatenate([shapely.get_coordinates(s) for s in helsinki.streets])
    assert 4000 < len(rx) < len(vertices)
    _assert_on_streets(helsinki, rx)
    _assert_clear(helsinki, rx, 1.0)
    nearest_m, _ = cKDTree(rx[:, :2]).query(rx[:, :2], k=2)
    assert nearest_m[:, 1].min() >= 0.1  # deduplicated
    np.testing.assert_array_equal(rx[:, 2], np.full(len(rx), 1.5))  # OSM: flat ground
    dense = street_receivers(helsinki, spacing_m=5.0, margin_m=1.0)
    assert len(dense) > 3 * len(rx)
    _assert_on_streets(helsinki, dense)
    _assert_clear(helsinki, dense, 1.0)


def test_synthetic_street_points_every_spacing() -> None:
    city = synthetic_city("manhattan_like", 40.758, -73.9855, seed=2, extent_m=500.0)
    rx = street_receivers(city, spacing_m=10.0, antenna_height_m=1.0, margin_m=2.0)
    _assert_on_streets(city, rx)
    _assert_clear(city, rx, 2.0)
    line = city.streets[0]
    along_m = np.array(
        [
            line.project(shapely.Point(p))
            for p in rx[:, :2]
            if line.distance(shapely.Point(p)) < 1e-6
        ]
    )
    expected_m = np.arange(0.0, line.length, 10.0)
    # every 10 m mark has a receiver, unless a street crossing within 0.1 m replaced it
    gap_m = np.min(np.abs(along_m[:, None] - expected_m[None, :]), axis=0)
    assert gap_m.max() < 0.1 and np.mean(gap_m < 1e-9) > 0.9
    n_vertices = sum(len(s.coords) for s in city.streets)
    n_marks = sum(int(s.length // 10.0) + 1 for s in city.streets)
    assert n_marks < len(rx) < n_vertices + n_marks
    np.testing.assert_array_equal(rx[:, 2], np.full(len(rx), 1.0))


def test_street_receivers_need_streets() -> None:
    city = City(ORIGIN, (box(0, 0, 10, 10),), np.zeros(1), np.ones(1), source="b.geojson")
    with pytest.raises(InvalidInputError, match="no streets; use grid_receivers"):
        street_receivers(city)


# ------------------------------------------------------------------------------- sites


def test_shibuya_sites_round_trip_and_placement(shared_data: Path, shibuya: City) -> None:
    sites = load_sites_csv(shared_data / SITES, "lat_jgd2011", "lon_jgd2011", "site_id")
    assert len(sites) == 45 and sites.ids[:2] == ("A01", "A02")
    assert sites.columns["class"].count("street") == 15
    enu = lla_to_enu(shibuya, sites.lat_deg, sites.lon_deg)
    assert np.abs(enu[:, :2]).max() < 400.0
    back = enu_to_lla(shibuya, enu)
    north_err_m = np.radians(back[:, 0] - sites.lat_deg) * WGS84_A_M
    east_err_m = np.radians(back[:, 1] - sites.lon_deg) * WGS84_A_M * np.cos(np.radians(35.66))
    assert np.abs(north_err_m).max() < 1e-3 and np.abs(east_err_m).max() < 1e-3
    np.testing.assert_allclose(back[:, 2], shibuya.origin_lla[2], atol=1e-3)
    rx, kept, moved = points_receivers(
        shibuya, sites.lat_deg, sites.lon_deg, antenna_height_m=1.5, inside="drop"
    )
    # 15 of the 45 site coordinates fall up to ~3 m inside a PLATEAU footprint
    assert len(kept) == 30 and "A02" not in [sites.ids[i] for i in kept]
    np.testing.assert_allclose(rx[:, :2], enu[kept, :2])
    np.testing.assert_array_equal(moved, 0.0)
    np.testing.assert_allclose(rx[:, 2], shibuya.ground_z_m(rx[:, 0], rx[:, 1]) + 1.5)
    _assert_clear(shibuya, rx, 0.0)
    with pytest.raises(GeometryError, match=r"15 of 45 sites .*A02.*inside='snap'"):
        points_receivers(shibuya, sites.lat_deg, sites.lon_deg, inside="error", ids=sites.ids)
    # snapping keeps all 45: the 15 move just outside their footprint, by at most ~4 m
    rx, kept, moved = points_receivers(shibuya, sites.lat_deg, sites.lon_deg)
    assert len(kept) == 45
    assert np.count_nonzero(moved) == 15 and 0.5 < moved.max() < 4.0
    _assert_clear(shibuya, rx, 0.001)  # strictly outside (one alley is a sliver)


def test_points_receivers_drop_and_keep() -> None:
    city = City(ORIGIN, (box(0, 0, 10, 10),), np.zeros(1), np.ones(1))
    lla = enu_to_lla(city, np.array([[5.0, 5.0, 0.0], [20.0, 0.0, 0.0], [10.0, 5.0, 0.0]]))
    rx, kept, _ = points_receivers(city, lla[:, 0], lla[:, 1], antenna_height_m=2.0, inside="drop")
    np.testing.assert_array_equal(kept, [1])
    np.testing.assert_allclose(rx, [[20.0, 0.0, 2.0]], atol=1e-6)
    with pytest.raises(GeometryError, match=r"2 of 3 sites .*\(0, 2\)"):
        points_receivers(city, lla[:, 0], lla[:, 1], inside="error")
    # snapping: (5, 5) is 5 m from every edge -> moved to an edge + 0.5 m; (10, 5) on the edge
    rx, kept, moved = points_receivers(city, lla[:, 0], lla[:, 1], antenna_height_m=2.0)
    np.testing.assert_array_equal(kept, [0, 1, 2])
    np.testing.assert_allclose(moved, [5.5, 0.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(rx[2], [10.5, 5.0, 2.0], atol=1e-6)
    _, kept, _ = points_receivers(city, lla[:, 0], lla[:, 1], max_snap_m=2.0)
    np.testing.assert_array_equal(kept, [1, 2])


def test_load_sites_errors(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="does not exist"):
        load_sites_csv(tmp_path / "none.csv", "lat", "lon")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(DataFileError, match="no header or no data rows"):
        load_sites_csv(empty, "lat", "lon")
    good = tmp_path / "sites.csv"
    good.write_text("name,lat,lon\nP1,35.1,139.2\nP2,35.2,139.3\n")
    with pytest.raises(InvalidInputError, match=r"'latitude' is not in .*available columns: name"):
        load_sites_csv(good, "latitude", "lon")
    with pytest.raises(InvalidInputError, match="'id'"):
        load_sites_csv(good, "lat", "lon", "id")
    bad = tmp_path / "bad.csv"
    bad.write_text("name,lat,lon\nP1,35.1,139.2\nP2,north,139.3\n")
    with pytest.raises(DataFileError, match=r"line 3: column 'lat' holds 'north'"):
        load_sites_csv(bad, "lat", "lon")
    swapped = tmp_path / "swapped.csv"
    swapped.write_text("name,lat,lon\nP1,139.2,35.1\n")
    with pytest.raises(DataFileError, match="swapped"):
        load_sites_csv(swapped, "lat", "lon")
    sites = load_sites_csv(good, "lat", "lon")
    assert sites.ids == ("0", "1") and sites.lat_deg.tolist() == [35.1, 35.2]


def test_enu_to_lla_shape_error() -> None:
    city = City(ORIGIN, (box(0, 0, 10, 10),), np.zeros(1), np.ones(1))
    with pytest.raises(InvalidInputError, match=r"shape \(N, 3\)"):
        enu_to_lla(city, np.zeros((4, 2)))
    np.testing.assert_allclose(enu_to_lla(city, np.zeros((1, 3)))[0], ORIGIN, atol=1e-6)
