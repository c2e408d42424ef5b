"""City loading (GeoJSON, OSM, synthetic), the loader registry (dispatch of ``buildings`` files
by suffix, a new file format end to end) and the extruded mesh."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyproj
import pytest
import shapely
import trimesh
from numpy.typing import NDArray
from shapely.geometry import LineString, Polygon, box, shape

from hapsmodel.cli import main
from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.gnss.geodesy import ecef_to_enu, lla_to_ecef
from hapsmodel.scenario import build
from hapsmodel.scenario.cities import (
    CITY_FILE_FIELD,
    SYNTHETIC_PRESETS,
    City,
    CityLoader,
    CityOptions,
    city_loaders,
    load_geojson,
    load_osm,
    parse_osm_height,
    registry,
    synthetic_city,
    synthetic_preset,
)
from hapsmodel.scenario.cities.registry import register_city_loader
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.spec import BuildSpec, load_spec

NYC = "nyc-lower-manhattan-buildings/manhattan-skyline-smoke.geojson"
SHIBUYA = "tokyo-shibuya-plateau/shibuya_buildings.geojson"
HELSINKI = "osm-pbf-helsinki/Helsinki.osm.pbf"
ORIGIN = (40.7, -74.0, 0.0)


def _trimesh(mesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices_enu_m, mesh.faces, process=False)


# ------------------------------------------------------------------------------- City and mesh


def test_single_box_building_mesh_is_a_closed_prism_down_to_the_floor() -> None:
    city = City(ORIGIN, (box(0.0, 0.0, 10.0, 20.0),), np.array([2.0]), np.array([10.0]))
    mesh = city.mesh()
    solid = _trimesh(mesh)
    assert mesh.faces.shape == (12, 3)
    assert solid.is_watertight
    assert solid.volume == pytest.approx(200.0 * (12.0 - 1.0))  # floor = base - 1 m
    np.testing.assert_array_equal(mesh.face_building, np.zeros(12))
    np.testing.assert_allclose(mesh.building_top_m, [12.0])
    np.testing.assert_allclose(mesh.vertices_enu_m.min(axis=0), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(mesh.vertices_enu_m.max(axis=0), [10.0, 20.0, 12.0])
    assert mesh.vertices_enu_m.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert mesh.origin_lla == ORIGIN


def test_prisms_on_sloping_ground_all_reach_the_common_floor() -> None:
    footprints = (
        box(0, 0, 10, 10),
        box(20, 0, 30, 10),
        Polygon(box(40, 0, 60, 20).exterior, [box(45, 5, 55, 15).exterior.coords]),
    )
    city = City(ORIGIN, footprints, np.array([0.0, 5.0, 3.0]), np.array([10.0, 20.0, 4.0]))
    mesh = city.mesh()
    assert city.floor_m == -1.0
    for index, expected_volume in enumerate([100 * 11.0, 100 * 26.0, 300 * 8.0]):
        part = trimesh.Trimesh(mesh.vertices_enu_m, mesh.faces[mesh.face_building == index])
        assert part.is_watertight
        assert part.volume == pytest.approx(expected_volume)
        assert part.vertices[np.unique(part.faces)][:, 2].min() == pytest.approx(-1.0)
    np.testing.assert_allclose(mesh.building_top_m, [10.0, 25.0, 7.0])


def test_ground_z_interpolates_building_bases() -> None:
    city = City(
        ORIGIN,
        (box(-5, -5, 5, 5), box(95, -5, 105, 5)),
        np.array([0.0, 10.0]),
        np.array([5.0, 5.0]),
    )
    z = city.ground_z_m([0.0, 100.0, 50.0, 25.0], [0.0, 0.0, 0.0, 0.0])
    # IDW power 2: at 25 m from the first centroid and 75 m from the second
    expected_25 = (10.0 / 75.0**2) / (1 / 25.0**2 + 1 / 75.0**2)
    np.testing.assert_allclose(z, [0.0, 10.0, 5.0, expected_25])
    flat = City(ORIGIN, city.footprints, np.zeros(2), np.array([5.0, 5.0]))
    np.testing.assert_array_equal(flat.ground_z_m(np.ones((2, 3)), 0.0), np.zeros((2, 3)))


def test_contains_counts_the_boundary_as_inside_and_keeps_holes_open() -> None:
    ring = Polygon(box(0, 0, 30, 30).exterior, [box(10, 10, 20, 20).exterior.coords])
    city = City(ORIGIN, (ring, box(40, 0, 50, 10)), np.zeros(2), np.ones(2))
    inside = city.contains([5.0, 0.0, 15.0, 45.0, 35.0, 10.0], [5.0, 3.0, 15.0, 10.0, 5.0, 15.0])
    np.testing.assert_array_equal(inside, [True, True, False, True, False, True])
    assert city.union().area == pytest.approx(900 - 100 + 100)


def test_city_rejects_inconsistent_arrays() -> None:
    with pytest.raises(InvalidInputError, match=r"shape \(1,\)"):
        City(ORIGIN, (box(0, 0, 1, 1),), np.zeros(2), np.ones(2))
    with pytest.raises(InvalidInputError, match="> 0 m"):
        City(ORIGIN, (box(0, 0, 1, 1),), np.zeros(1), np.zeros(1))
    with pytest.raises(InvalidInputError, match="latitude"):
        City((120.0, 0.0, 0.0), (box(0, 0, 1, 1),), np.zeros(1), np.ones(1))


# ------------------------------------------------------------------------------- GeoJSON (real)


def test_nyc_geojson_heights_bases_and_mesh(shared_data: Path) -> None:
    path = shared_data / NYC
    before = path.read_bytes()
    city = load_geojson(path, "height_roof", "ft", base_field="ground_elevation")
    assert path.read_bytes() == before
    assert city.n_buildings == 650 and city.skipped == {}
    assert city.height_m.max() == pytest.approx(1408.377901 * 0.3048)  # Tower 1 WTC, 429.27 m
    assert np.median(city.height_m) == pytest.approx(38.0, abs=0.3)
    assert city.origin_lla[2] == pytest.approx(4 * 0.3048)  # lowest ground_elevation: 4 ft
    assert city.base_m.min() == 0.0
    assert city.base_m.max() == pytest.approx((41 - 4) * 0.3048)
    assert city.notes == {"base interpolated (missing or non-numeric)": 1}
    assert "650 buildings kept" in city.report()
    mesh = city.mesh()
    assert _trimesh(mesh).is_watertight
    areas = np.array([p.area for p in city.footprints])
    expected = np.sum(areas * (city.top_m - city.floor_m))
    assert _trimesh(mesh).volume == pytest.approx(expected, rel=1e-9)
    np.testing.assert_array_equal(np.unique(mesh.face_building), np.arange(650))


def test_nyc_footprint_areas_match_independent_projections(shared_data: Path) -> None:
    path = shared_data / NYC
    city = load_geojson(path, "height_roof", "ft")
    features = json.loads(path.read_text())["features"]
    to_state_plane = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:2263", always_xy=True)

    def project(coords: np.ndarray) -> np.ndarray:
        return np.stack(to_state_plane.transform(coords[:, 0], coords[:, 1]), axis=-1)

    geoms = [shape(f["geometry"]) for f in features]
    state_plane_m2 = np.array([shapely.transform(g, project).area for g in geoms]) * 0.3048**2
    enu_m2 = np.array([p.area for p in city.footprints])
    np.testing.assert_allclose(enu_m2, state_plane_m2, rtol=1e-4)
    # shape_area is labelled sq ft but holds Web-Mercator m^2 of the unsimplified polygons:
    # true area = mercator area x cos^2(lat).
    lat = np.radians([g.centroid.y for g in geoms])
    file_m2 = np.array([float(f["properties"]["shape_area"]) for f in features]) * np.cos(lat) ** 2
    assert np.median(enu_m2 / file_m2) == pytest.approx(1.0, abs=0.01)
    assert enu_m2.sum() / file_m2.sum() == pytest.approx(1.0, abs=0.03)


def test_shibuya_geojson_skips_the_sentinel_and_reads_ground(shared_data: Path) -> None:
    city = load_geojson(shared_data / SHIBUYA, "measuredHeight", base_field="ground_z_m")
    assert city.n_buildings == 793
    assert city.skipped == {"unknown height (-9999)": 9}
    assert city.origin_lla[2] == pytest.approx(11.92)
    assert city.base_m.max() - city.base_m.min() == pytest.approx(22.203, abs=1e-6)
    assert city.height_m.max() == pytest.approx(220.0)
    assert np.sum(city.height_m > 100.0) == 4
    lat, lon = city.origin_lla[:2]
    assert (lat, lon) == pytest.approx((0.5 * (35.656790 + 35.661303), 139.700628), abs=2e-6)
    z = city.ground_z_m(*np.array([p.centroid.coords[0] for p in city.footprints[:5]]).T)
    np.testing.assert_allclose(z, city.base_m[:5], atol=1e-6)


# ------------------------------------------------------------------------------- GeoJSON (small)


def _square(lon: float, lat: float, d: float = 1e-4, z: float | None = None) -> list:
    ring = [(lon, lat), (lon + d, lat), (lon + d, lat + d), (lon, lat + d), (lon, lat)]
    return [[*p, z] if z is not None else list(p) for p in ring]


def _feature(geometry: dict | None, **props) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def _write(tmp_path: Path, payload, name: str = "b.geojson") -> Path:
    path = tmp_path / name
    path.write_text(payload if isinstance(payload, str) else json.dumps(payload))
    return path


def _collection(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def test_geojson_parsing_rules(tmp_path: Path) -> None:
    bowtie = [
        [(-74.0, 40.7), (-73.9999, 40.7001), (-73.9999, 40.7), (-74.0, 40.7001), (-74.0, 40.7)]
    ]
    features = [
        _feature(
            {"type": "Polygon", "coordinates": [_square(-74.0, 40.70, z=7.0)]}, h="30", g="10"
        ),
        _feature(
            {
                "type": "MultiPolygon",
                "coordinates": [[_square(-74.0, 40.71)], [_square(-73.99, 40.71)]],
            },
            h=100,
            g=16,
        ),
        _feature({"type": "Polygon", "coordinates": bowtie}, h=50.0, g=12),
        _feature({"type": "Polygon", "coordinates": [_square(-74.0, 40.72)]}, h=-9999),
        _feature({"type": "Polygon", "coordinates": [_square(-74.0, 40.72)]}, h="tall"),
        _feature({"type": "Polygon", "coordinates": [_square(-74.0, 40.72)]}, h=0),
        _feature({"type": "Polygon", "coordinates": [_square(-74.0, 40.72)]}, h=1.0),
        _feature({"type": "Polygon", "coordinates": [_square(-74.0, 40.72)]}, g=3),
        _feature({"type": "LineString", "coordinates": [[-74.0, 40.7], [-74.0, 40.8]]}, h=9),
        _feature(None, h=9),
    ]
    path = _write(tmp_path, _collection(*features))
    city = load_geojson(path, "h", "ft", base_field="g", min_height_m=0.5)
    assert city.skipped == {
        "height below 0.5 m": 1,
        "missing geometry": 1,
        "missing height": 1,
        "non-numeric height": 1,
        "non-positive height": 1,
        "not a polygon (LineString)": 1,
        "unknown height (-9999)": 1,
    }
    assert city.notes == {"repaired invalid geometry": 1}
    # 1 polygon + 2 multipolygon parts + the bow-tie split into 2 triangles
    np.testing.assert_allclose(city.height_m, np.array([30, 100, 100, 50, 50]) * 0.3048)
    np.testing.assert_allclose(city.base_m, np.array([0, 6, 6, 2, 2]) * 0.3048)
    assert city.origin_lla[2] == pytest.approx(10 * 0.3048)
    # exact metres: the first square's corner matches a direct geodesy conversion
    corner = ecef_to_enu(lla_to_ecef(40.70, -74.0, city.origin_lla[2]), city.origin_lla)[:2]
    assert np.min(np.hypot(*(shapely.get_coordinates(city.footprints[0]) - corner).T)) < 1e-9
    assert city.footprints[0].area == pytest.approx(8.43 * 11.1, rel=0.01)
    assert city.footprints[3].area + city.footprints[4].area == pytest.approx(
        0.5 * city.footprints[0].area, rel=1e-3
    )


def test_geojson_origin_and_units(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        _collection(
            _feature({"type": "Polygon", "coordinates": [_square(139.70, 35.65, 1e-3)]}, h=20),
            _feature({"type": "Polygon", "coordinates": [_square(139.71, 35.66, 1e-3)]}, h=40),
        ),
    )
    city = load_geojson(path, "h")
    assert city.origin_lla == pytest.approx((35.6555, 139.7055, 0.0))
    min_e, min_n, max_e, max_n = city.bounds_m
    assert abs(min_e + max_e) < 0.1 and abs(min_n + max_n) < 0.1  # meridians converge
    np.testing.assert_array_equal(city.height_m, [20.0, 40.0])
    np.testing.assert_array_equal(city.base_m, [0.0, 0.0])
    moved = load_geojson(path, "h", origin_lla=(35.65, 139.70, 5.0))
    assert moved.origin_lla == (35.65, 139.70, 5.0)
    np.testing.assert_allclose(moved.footprints[0].bounds[:2], [0.0, 0.0], atol=1e-6)
    assert load_geojson(path, "h", "ft").height_m[1] == pytest.approx(40 * 0.3048)


def _valid_collection() -> dict:
    return _collection(
        _feature(
            {"type": "Polygon", "coordinates": [_square(-74.0, 40.7)]}, height=20, name="x", bin="1"
        )
    )


@pytest.mark.parametrize(
    ("content", "kwargs", "error", "words"),
    [
        ("", {}, DataFileError, ["empty"]),
        ("{not json", {}, DataFileError, ["not valid JSON", "line 1"]),
        (
            {"type": "Feature", "geometry": None},
            {},
            DataFileError,
            ["FeatureCollection", "'Feature'"],
        ),
        ({"type": "FeatureCollection", "features": []}, {}, DataFileError, ["no features"]),
        (
            _collection(
                _feature({"type": "Polygon", "coordinates": [_square(-74, 40.7)]}, height=-9999)
            ),
            {},
            DataFileError,
            ["no buildings left", "1 unknown height (-9999)", "height_field", "--height-unit"],
        ),
        (
            _valid_collection(),
            {"height_field": "roof"},
            InvalidInputError,
            ["'roof'", "bin, height, name"],
        ),
        (_valid_collection(), {"base_field": "elev"}, InvalidInputError, ["'elev'", "height"]),
        (_valid_collection(), {"height_unit": "yards"}, InvalidInputError, ["'yards'", "'ft'"]),
        (_valid_collection(), {"base_unit": "km"}, InvalidInputError, ["'km'", "'m'"]),
        (
            _collection(
                _feature(
                    {
                        "type": "Polygon",
                        "coordinates": [[[5e5, 4e6], [5e5, 4.1e6], [5.1e5, 4e6], [5e5, 4e6]]],
                    },
                    height=3,
                )
            ),
            {},
            DataFileError,
            ["EPSG:4326"],
        ),
    ],
)
def test_geojson_errors_name_the_problem_and_leave_the_file(
    tmp_path: Path, content, kwargs: dict, error: type, words: list[str]
) -> None:
    path = _write(tmp_path, content)
    before = path.read_bytes()
    args = {"height_field": "height", **kwargs}
    with pytest.raises(error) as info:
        load_geojson(path, **args)
    for word in words:
        assert word in str(info.value)
    if error is DataFileError and kwargs == {}:
        assert str(path) in str(info.value)
    assert path.read_bytes() == before


def test_geojson_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="does not exist"):
        load_geojson(tmp_path / "nope.geojson", "height")


# ------------------------------------------------------------------------------- OSM

_OSM_XML = """<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="hapsmodel-test">
{nodes}
{ways}
 <relation id="500">
  <member type="way" ref="106" role="outer"/><member type="way" ref="107" role="inner"/>
  <tag k="type" v="multipolygon"/><tag k="building" v="yes"/><tag k="building:levels" v="3"/>
 </relation>
</osm>
"""


def _osm_fixture(tmp_path: Path) -> Path:
    nodes, ways = [], []
    next_id = [1]

    def square(lon: float, lat: float, d: float) -> list[int]:
        ids = []
        for dlon, dlat in [(0, 0), (d, 0), (d, d), (0, d)]:
            nodes.append(
                f' <node id="{next_id[0]}" lat="{lat + dlat:.7f}" lon="{lon + dlon:.7f}"/>'
            )
            ids.append(next_id[0])
            next_id[0] += 1
        return [*ids, ids[0]]

    def way(way_id: int, refs: list[int], tags: dict[str, str]) -> None:
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        tag_xml = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())
        ways.append(f' <way id="{way_id}">{nds}{tag_xml}</way>')

    way(101, square(25.0000, 60.0, 1e-4), {"building": "yes", "height": "40ft"})
    way(102, square(25.0010, 60.0, 1e-4), {"building": "yes", "building:levels": "4"})
    way(103, square(25.0020, 60.0, 1e-4), {"building": "house"})
    way(
        104,
        square(25.0030, 60.0, 1e-4),
        {"building": "yes", "height": "tall", "building:levels": "2"},
    )
    way(105, square(25.0040, 60.0, 1e-4), {"building": "no", "height": "99"})
    way(106, square(25.0050, 60.0, 4e-4), {})
    way(107, square(25.0051, 60.0001, 1e-4), {})
    broken = square(25.0060, 60.0, 1e-4)
    way(108, [broken[0], 9999, *broken[2:]], {"building": "yes"})  # node 9999 is absent
    street = [next_id[0] + i for i in range(4)]
    for i, node_id in enumerate(street):
        nodes.append(f' <node id="{node_id}" lat="59.9995" lon="{25.0 + 1e-3 * i:.7f}"/>')
    way(109, [street[0], street[1], 9998, street[2], street[3]], {"highway": "residential"})
    path = tmp_path / "tiny.osm"
    path.write_text(_OSM_XML.format(nodes="\n".join(nodes), ways="\n".join(ways)))
    return path


def test_osm_height_rules_and_streets(tmp_path: Path) -> None:
    path = _osm_fixture(tmp_path)
    city = load_osm(path, storey_height_m=3.0, default_height_m=10.0)
    heights = dict(
        zip(np.round([p.centroid.x for p in city.footprints]), city.height_m, strict=True)
    )
    assert sorted(city.height_m.round(3)) == sorted([12.192, 12.0, 10.0, 6.0, 9.0])
    assert heights[min(heights)] == pytest.approx(40 * 0.3048)
    assert city.notes == {
        "height from building:levels": 2,
        "height from building:levels (height tag unparsable)": 1,
        "height from default": 1,
        "height from height tag": 1,
    }
    assert city.skipped == {"incomplete geometry (nodes or members outside the extract)": 1}
    courtyard = max(city.footprints, key=lambda p: p.area)
    assert len(courtyard.interiors) == 1
    assert courtyard.area == pytest.approx(15 / 16 * (4e-4 * 55_800) * (4e-4 * 111_400), rel=0.01)
    assert len(city.streets) == 2  # split where node 9998 is missing
    assert all(len(s.coords) == 2 for s in city.streets)
    assert city.streets[0].length == pytest.approx(55.8, rel=0.01)
    assert np.all(city.base_m == 0.0)
    scaled = load_osm(path, storey_height_m=4.0, default_height_m=7.5)
    assert sorted(scaled.height_m.round(3)) == sorted([12.192, 16.0, 7.5, 8.0, 12.0])


@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("12", 12.0),
        ("12 m", 12.0),
        ("12.13 m", 12.13),
        ("40ft", 12.192),
        ("40 feet", 12.192),
        ("12,5", 12.5),
        ("10'6\"", 3.2004),
        ("tall", None),
        ("-3", None),
        ("0", None),
        ("", None),
    ],
)
def test_parse_osm_height(text: str, metres: float | None) -> None:
    value = parse_osm_height(text)
    assert value == (pytest.approx(metres) if metres is not None else None)


def test_helsinki_pbf(shared_data: Path) -> None:
    city = load_osm(shared_data / HELSINKI)
    # 500 building objects (433 closed ways + 67 multipolygons); 54 reference nodes or member
    # ways clipped off by the extract and cannot be assembled.
    assert city.n_buildings == 446
    assert city.skipped == {"incomplete geometry (nodes or members outside the extract)": 54}
    assert city.notes == {
        "height from default": 292,
        "height from building:levels": 138,
        "height from height tag": 16,
    }
    assert np.sum(city.height_m == 10.0) >= 292
    assert city.height_m.max() == pytest.approx(70.0)
    assert 12.13 in city.height_m.round(2)
    assert len(city.streets) == 2584
    lat, lon, alt = city.origin_lla
    assert 60.164155 < lat < 60.179107 and 24.935177 < lon < 24.953413 and alt == 0.0
    assert _trimesh(city.mesh()).is_watertight


def test_osm_errors(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="does not exist"):
        load_osm(tmp_path / "none.osm.pbf")
    wrong = _write(tmp_path, "{}", "city.json")
    with pytest.raises(DataFileError, match=r"\.osm\.pbf"):
        load_osm(wrong)
    empty_osm = _write(tmp_path, '<?xml version="1.0"?><osm version="0.6"></osm>', "e.osm")
    with pytest.raises(DataFileError, match="no buildings"):
        load_osm(empty_osm)
    with pytest.raises(InvalidInputError, match="storey_height_m"):
        load_osm(empty_osm, storey_height_m=0.0)


# ------------------------------------------------------------------------------- synthetic


def test_synthetic_is_deterministic_per_seed() -> None:
    first = synthetic_city("manhattan_like", 40.758, -73.9855, seed=3)
    again = synthetic_city("manhattan_like", 40.758, -73.9855, seed=3)
    other = synthetic_city("manhattan_like", 40.758, -73.9855, seed=4)
    np.testing.assert_array_equal(first.height_m, again.height_m)
    assert all(
        a.equals_exact(b, 0.0) for a, b in zip(first.footprints, again.footprints, strict=True)
    )
    np.testing.assert_array_equal(first.mesh().vertices_enu_m, again.mesh().vertices_enu_m)
    assert first.n_buildings != other.n_buildings or not np.array_equal(
        first.height_m, other.height_m
    )


def _street_gap_m(city: City) -> float:
    """Mean over streets of twice the distance from the centre line to the nearest building."""
    union = city.union()
    return float(np.mean([2.0 * line.distance(union) for line in city.streets]))


@pytest.mark.parametrize("preset", SYNTHETIC_PRESETS)
def test_synthetic_geometry_is_sound(preset: str) -> None:
    city = synthetic_city(preset, -33.8688, 151.2093, seed=1)
    assert city.origin_lla == (-33.8688, 151.2093, 0.0)
    assert city.source == f"synthetic:{preset}"
    tree = shapely.STRtree(city.footprints)
    pairs = tree.query(city.footprints, predicate="intersects")
    assert np.all(pairs[0] == pairs[1])  # each footprint touches only itself
    min_e, min_n, max_e, max_n = city.bounds_m
    assert np.hypot(min_e + max_e, min_n + max_n) < 50.0
    spec = synthetic_preset(preset)
    assert 0.7 * spec.extent_m < max_e - min_e <= spec.extent_m
    assert not any(line.intersects(city.union()) for line in city.streets)
    assert city.height_m.min() >= spec.min_height_m
    assert city.height_m.max() <= spec.tower_height_m[1]
    assert _trimesh(city.mesh()).is_watertight


def test_synthetic_presets_differ_as_designed() -> None:
    cities = {p: synthetic_city(p, 31.2397, 121.4998, seed=0) for p in SYNTHETIC_PRESETS}
    median = {p: float(np.median(c.height_m[c.height_m < 100.0])) for p, c in cities.items()}
    gap = {p: _street_gap_m(c) for p, c in cities.items()}
    coverage = {p: c.union().area / shapely.box(*c.bounds_m).area for p, c in cities.items()}
    towers = {p: int(np.sum(c.height_m >= 100.0)) for p, c in cities.items()}
    assert median["calgary_like"] < median["manhattan_like"]
    assert 20.0 < median["calgary_like"] < 30.0 and 35.0 < median["manhattan_like"] < 45.0
    assert gap["manhattan_like"] < gap["calgary_like"] < gap["lujiazui_like"]
    assert coverage["lujiazui_like"] < 0.5 * coverage["manhattan_like"]
    assert cities["lujiazui_like"].height_m.max() > 400.0
    assert towers["manhattan_like"] > 50 and towers["calgary_like"] < towers["manhattan_like"]
    assert cities["lujiazui_like"].n_buildings < cities["manhattan_like"].n_buildings / 4


def test_synthetic_errors() -> None:
    with pytest.raises(InvalidInputError, match="manhattan_like, lujiazui_like, calgary_like"):
        synthetic_city("paris_like", 48.85, 2.35)
    with pytest.raises(InvalidInputError, match=r"latitude in \[-90, 90\]"):
        synthetic_city("calgary_like", 151.0, 51.0)
    with pytest.raises(InvalidInputError, match="extent_m"):
        synthetic_city("calgary_like", 51.05, -114.07, extent_m=50.0)
    for seed in (-1, 2**63, 99999999999999999999999, 1.5, True, "1"):
        with pytest.raises(InvalidInputError, match="is not a whole number from 0 to 922337"):
            synthetic_city("calgary_like", 51.05, -114.07, seed=seed)  # type: ignore[arg-type]
    assert synthetic_city("calgary_like", 51.05, -114.07, seed=np.int64(2**63 - 1)).n_buildings


def test_loaders_check_their_options_before_reading_anything(tmp_path: Path) -> None:
    """The spec's validation runs each loader's check: no file is read, no city is built."""
    missing = str(tmp_path / "never-read.geojson")
    cases = [
        (BuildSpec(buildings=missing, height_unit="feet"), "unknown height_unit 'feet'"),
        (BuildSpec(buildings=missing, base_unit="yd"), "unknown base_unit 'yd'"),
        (BuildSpec(synthetic="paris_like", center=(48.85, 2.35)), "unknown synthetic city"),
        (BuildSpec(synthetic="calgary_like", center=(51.0, -114.0), seed=-2), "seed -2 is not"),
        (BuildSpec(synthetic="calgary_like", center=(51.0, -114.0), city_extent_m=50.0), "small"),
    ]
    for spec, pattern in cases:
        with pytest.raises(InvalidInputError, match=pattern):
            replace(spec, nominal_gps=True).validate()


def test_synthetic_streets_are_grid_centre_lines() -> None:
    city = synthetic_city("calgary_like", 51.0447, -114.0719, extent_m=600.0)
    assert all(isinstance(s, LineString) for s in city.streets)
    vertical = [s for s in city.streets if np.ptp(np.asarray(s.coords)[:, 0]) == 0.0]
    horizontal = [s for s in city.streets if np.ptp(np.asarray(s.coords)[:, 1]) == 0.0]
    assert len(vertical) + len(horizontal) == len(city.streets)
    assert all(len(s.coords) == len(horizontal) for s in vertical)  # a vertex at every crossing


# ------------------------------------------------------------------------------- loader registry


def test_every_loader_is_registered_for_a_city_key_of_the_spec() -> None:
    loaders = city_loaders()
    assert [loader.name for loader in loaders] == ["geojson", "osm", "synthetic"]
    assert [loader.spec_field for loader in loaders] == ["buildings", "osm", "synthetic"]
    assert {loader.spec_field for loader in loaders} <= set(BuildSpec().city_options())
    assert [loader.name for loader in loaders if loader.needs_center] == ["synthetic"]
    assert [loader.suffixes for loader in loaders] == [
        (".geojson", ".json"),
        (".osm", ".pbf", ".osm.pbf"),
        (),
    ]


def test_a_clashing_loader_is_refused() -> None:
    geojson, osm, _ = city_loaders()
    with pytest.raises(ValueError, match="clashes with the registered loader 'geojson'"):
        register_city_loader(replace(geojson, name="other"))  # same suffixes
    with pytest.raises(ValueError, match="clashes"):
        register_city_loader(replace(geojson, suffixes=(".other",)))  # same name
    with pytest.raises(ValueError, match="'osm': both claim the spec field 'osm'"):
        register_city_loader(replace(osm, name="other", suffixes=(".other",)))
    assert city_loaders()[0] is geojson and len(city_loaders()) == 3


def test_the_spec_picks_the_loader_of_the_one_source_it_names() -> None:
    spec = BuildSpec(synthetic="calgary_like", center=(51.0447, -114.0719), seed=2)
    loader = spec.city_loader()
    assert loader.name == "synthetic" and spec.city_source() == "calgary_like"
    city = loader.load(spec.city_source(), spec.city_options())
    direct = synthetic_city("calgary_like", 51.0447, -114.0719, seed=2)
    np.testing.assert_array_equal(city.height_m, direct.height_m)
    with pytest.raises(InvalidInputError, match=r"--osm FILE.osm.pbf or --synthetic PRESET \(got"):
        BuildSpec(osm="a.osm", synthetic="calgary_like").city_loader()
    with pytest.raises(InvalidInputError, match=r"\(got none\)"):
        BuildSpec().city_source()


def test_loading_through_the_registry_equals_the_direct_call(shared_data: Path) -> None:
    path = shared_data / NYC
    spec = BuildSpec(
        buildings=str(path),
        height_field="height_roof",
        height_unit="ft",
        base_field="ground_elevation",
        base_unit="ft",
    )
    via_registry = spec.city_loader().load(spec.city_source(), spec.city_options())
    direct = load_geojson(path, "height_roof", "ft", "ground_elevation", "ft")
    np.testing.assert_array_equal(via_registry.mesh().vertices_enu_m, direct.mesh().vertices_enu_m)
    assert via_registry.report() == direct.report()


# ------------------------------------------------------- buildings files dispatched by their suffix


def test_a_buildings_file_goes_to_the_loader_of_its_suffix_ignoring_case() -> None:
    for path, name in [
        ("a.geojson", "geojson"),
        ("/data/A.GeoJSON", "geojson"),
        ("a.json", "geojson"),
        ("a.osm", "osm"),
        ("a.OSM.PBF", "osm"),
        ("a.pbf", "osm"),
    ]:
        assert BuildSpec(buildings=path).city_loader().name == name, path
    assert BuildSpec(osm="a.osm.pbf").city_loader().name == "osm"  # the osm key, as before
    assert BuildSpec(osm="a.osm.pbf").city_source() == "a.osm.pbf"


def test_a_buildings_file_no_loader_reads_is_one_clear_error(tmp_path: Path) -> None:
    spec_file = tmp_path / "gpkg.toml"
    spec_file.write_text('[city]\nbuildings = "city.gpkg"\n[orbits]\nnominal_gps = true\n')
    with pytest.raises(InvalidInputError) as info:
        load_spec(spec_file)  # refused when the spec is read, before any build step
    message = str(info.value)
    assert str(tmp_path / "city.gpkg") in message
    assert ".geojson, .json (geojson); .osm, .pbf, .osm.pbf (osm)" in message
    assert "convert it to one of these formats" in message and "add a loader" in message
    with pytest.raises(InvalidInputError, match="no city loader reads buildings file city"):
        BuildSpec(buildings="city", nominal_gps=True).validate()  # no suffix at all


# ----------------------------------------- a new file format: one module plus one registration


def _load_toycity(path: str, options: CityOptions) -> City:
    """A text format: ``LAT LON`` on the first line, then ``E0 N0 E1 N1 HEIGHT`` per building."""
    first, *rows = Path(path).read_text().splitlines()
    lat_deg, lon_deg = (float(word) for word in first.split())
    boxes = np.array([[float(word) for word in row.split()] for row in rows])
    scale = 0.3048 if options["height_unit"] == "ft" else 1.0  # an option it reads
    return City(
        (lat_deg, lon_deg, 0.0),
        tuple(box(*corners) for corners in boxes[:, :4]),
        np.zeros(len(boxes)),
        boxes[:, 4] * scale,
        source=Path(path).name,
    )


TOYCITY = CityLoader(
    name="toycity",
    description="boxes listed in a text file (a test format)",
    spec_field=CITY_FILE_FIELD,
    option="--buildings FILE.toycity",
    load=_load_toycity,
    suffixes=(".toycity",),
)


@contextmanager
def _registered(*loaders: CityLoader) -> Iterator[None]:
    """The registry with ``loaders`` added inside the block, restored as it was after it."""
    saved = dict(registry._LOADERS)
    try:
        for loader in loaders:
            register_city_loader(loader)
        yield
    finally:
        registry._LOADERS.clear()
        registry._LOADERS.update(saved)


def _write_town(path: Path) -> NDArray[np.float64]:
    """Nine 30 m x 30 m blocks on 15 m streets; returns their heights in feet."""
    heights_ft = 150.0 + 10.0 * np.arange(9)
    rows = [
        f"{45.0 * i} {45.0 * j} {45.0 * i + 30.0} {45.0 * j + 30.0} {heights_ft[3 * i + j]}"
        for i in range(3)
        for j in range(3)
    ]
    path.write_text("\n".join(["40.7 -74.0", *rows]) + "\n")
    return heights_ft


def test_a_new_file_format_builds_from_a_spec_and_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    town = tmp_path / "Town.TOYCITY"
    heights_m = _write_town(town) * 0.3048
    spec_file = tmp_path / "town.toml"
    spec_file.write_text(
        'name = "town"\n[city]\nbuildings = "Town.TOYCITY"\nheight_unit = "ft"\n'
        "[receivers]\ngrid_spacing_m = 6.0\n[orbits]\nnominal_gps = true\ncount = 24\n"
        "[settings]\nskyline_threshold_deg = 20.0\n"
    )
    with _registered(TOYCITY):
        spec = load_spec(spec_file)
        assert spec.city_loader() is TOYCITY and spec.city_source() == str(town)
        scenario = build.build_scenario(spec)
        out = tmp_path / "town.h5"
        args = ["build", "--buildings", str(town), "--height-unit", "ft", "--nominal-gps"]
        args += ["--grid-spacing-m", "6", "--skyline-threshold-deg", "20", "-o", str(out)]
        with pytest.raises(SystemExit) as exit_info:
            main(args)
        assert exit_info.value.code == 0, capsys.readouterr().err
    assert city_loaders()[-1].name == "synthetic"  # the registry is restored
    assert scenario.metadata["city_report"].startswith("Town.TOYCITY: 9 buildings kept")
    np.testing.assert_allclose(scenario.city.building_top_m, heights_m)
    assert scenario.roi.any()
    from_cli = Scenario.load(out)
    np.testing.assert_array_equal(from_cli.city.vertices_enu_m, scenario.city.vertices_enu_m)
    np.testing.assert_array_equal(from_cli.skyline_el_deg, scenario.skyline_el_deg)


def test_the_longest_claimed_suffix_wins() -> None:
    cityjson = replace(TOYCITY, name="cityjson", suffixes=(".city.json",))
    with _registered(cityjson):
        assert BuildSpec(buildings="berlin.CITY.json").city_loader() is cityjson
        assert BuildSpec(buildings="berlin.json").city_loader().name == "geojson"


def test_a_loader_claiming_a_registered_suffix_is_refused() -> None:
    before = city_loaders()
    with _registered():
        with pytest.raises(ValueError, match=r"'osm': both claim the suffix\(es\) \.pbf"):
            register_city_loader(replace(TOYCITY, suffixes=(".toycity", ".pbf")))
        register_city_loader(TOYCITY)
        with pytest.raises(ValueError, match=r"'toycity': both claim the suffix\(es\) \.toycity"):
            register_city_loader(replace(TOYCITY, name="other"))
        with pytest.raises(ValueError, match="claims no suffixes"):
            register_city_loader(replace(TOYCITY, name="other", suffixes=()))
        for suffix in (".TOY", "toy", "."):
            with pytest.raises(ValueError, match=r"must be a lower-case '\.ext'"):
                register_city_loader(replace(TOYCITY, name="other", suffixes=(suffix,)))
    assert city_loaders() == before
