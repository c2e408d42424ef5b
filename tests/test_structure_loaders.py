"""The structure loaders: 3D GeoJSON surfaces and triangle-mesh files into :class:`Structures`.

The GeoJSON cases are written in ENU metres of a Tokyo origin and turned into lon/lat with
pyproj, so the expected ENU vertices, areas and tallies are known in closed form; the mesh
cases are trimesh meshes written to OBJ, PLY, STL and GLB and read back. The Shibuya bridges
file is checked with the real counts; the spec keys and the command-line options last.
"""

from __future__ import annotations

import importlib
import json
import math
import re
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import trimesh
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from hapsmodel.cli import main
from hapsmodel.exceptions import DataFileError, HapsmodelError, InvalidInputError
from hapsmodel.scenario.cities import (
    MeshEntry,
    Structures,
    load_geojson,
    load_mesh_file,
    load_structure_geojson,
    load_structures,
)
from hapsmodel.scenario.scenario import Settings
from hapsmodel.scenario.spec import BuildSpec, load_spec

pyproj = pytest.importorskip("pyproj")
BUILD_CLI = importlib.import_module("hapsmodel.cli.build")  # the module, not the command

ORIGIN = (35.6590, 139.7006, 10.0)  # lat, lon, alt (m)
_TO_ECEF = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


def _rotation(lat_deg: float, lon_deg: float) -> NDArray[np.float64]:
    """ECEF -> ENU rotation, written here independently of hapsmodel.gnss.geodesy."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    return np.array(
        [
            [-math.sin(lon), math.cos(lon), 0.0],
            [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
            [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
        ]
    )


def _ecef(lla: tuple[float, float, float]) -> NDArray[np.float64]:
    return np.array(_TO_ECEF.transform(lla[1], lla[0], lla[2]))


def _enu_to_lla(enu_m: NDArray[np.float64], origin: tuple[float, ...]) -> NDArray[np.float64]:
    """(N, 3) ENU metres at ``origin`` to (N, 3) lon, lat, h with pyproj."""
    ecef = np.asarray(enu_m) @ _rotation(origin[0], origin[1]) + _ecef(origin)
    lon, lat, h = _TO_ECEF.transform(*ecef.T, direction="INVERSE")
    return np.column_stack([lon, lat, h])


def _expected_enu(lonlatz: NDArray[np.float64]) -> NDArray[np.float64]:
    """Where the loader must put file vertices: east/north of (lon, lat) at the origin's
    altitude, up = z - alt (pyproj and the rotation above, not hapsmodel)."""
    lon, lat = lonlatz[:, 0], lonlatz[:, 1]
    ecef = np.column_stack(_TO_ECEF.transform(lon, lat, np.full(len(lon), ORIGIN[2])))
    east_north = ((ecef - _ecef(ORIGIN)) @ _rotation(*ORIGIN[:2]).T)[:, :2]
    return np.column_stack([east_north, lonlatz[:, 2] - ORIGIN[2]])


def _lonlatz(ring_enu: list[tuple[float, float, float]]) -> list[list[float]]:
    """A closed GeoJSON ring (lon, lat, z) from ENU vertices (up 0 = the origin altitude).

    East/north are those of the point at the origin's altitude (as the loader reads them),
    found by lowering the ENU point onto that altitude (the Earth curves away below the plane).
    """
    enu = np.array(ring_enu, float)
    drop_m = np.zeros(len(enu))
    for _ in range(3):
        lla = _enu_to_lla(np.column_stack([enu[:, :2], drop_m]), ORIGIN)
        drop_m -= lla[:, 2] - ORIGIN[2]
    coords = np.column_stack([lla[:, :2], enu[:, 2] + ORIGIN[2]]).tolist()
    return [*coords, coords[0]]


def _box_faces(x0: float, y0: float, z0: float, dx: float, dy: float, dz: float) -> list:
    """The 6 outward-wound quads of an axis-aligned box, as ENU rings."""
    x1, y1, z1 = x0 + dx, y0 + dy, z0 + dz
    return [
        [(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)],  # bottom, facing down
        [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)],  # top
        [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],  # south
        [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)],  # east
        [(x1, y1, z0), (x0, y1, z0), (x0, y1, z1), (x1, y1, z1)],  # north
        [(x0, y1, z0), (x0, y0, z0), (x0, y0, z1), (x0, y1, z1)],  # west
    ]


def _slab_polygons() -> list[list]:
    """A 30 m x 30 m deck, 2 m thick, 20 m up, with a 10 m x 10 m hole: 10 faces."""
    outer = _box_faces(50, 0, 20, 30, 30, 2)
    inner = _box_faces(60, 10, 20, 10, 10, 2)
    bottom = [_lonlatz(outer[0]), _lonlatz(inner[0][::-1])]
    top = [_lonlatz(outer[1]), _lonlatz(inner[1][::-1])]
    walls = [[_lonlatz(face)] for face in outer[2:]] + [[_lonlatz(f[::-1])] for f in inner[2:]]
    walls[0][0] = walls[0][0][:-1]  # one ring left unclosed
    walls[1][0].insert(2, walls[1][0][1])  # one vertex repeated
    return [bottom, top, *walls]


def _feature(geometry_type: str, coordinates: object, fid: str | None) -> dict:
    props = {"id": fid} if fid else {}
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": geometry_type, "coordinates": coordinates},
    }


BOX_AREA_M2 = 2 * (20 * 10 + 20 * 8 + 10 * 8)
SLAB_AREA_M2 = 2 * (30 * 30 - 10 * 10) + 4 * 30 * 2 + 4 * 10 * 2
TIN_AREA_M2 = 3 * 6.0**2 / 2 + math.sqrt(3) / 2 * 6.0**2
BOWTIE_AREA_M2 = 2 * 25.0


def _surfaces_file(folder: Path) -> Path:
    box = [[_lonlatz(face)] for face in _box_faces(0, 0, 0, 20, 10, 8)]
    bent = [[(100, 0, 0), (110, 0, 0), (110, 10, 1), (100, 10, 0)]]  # 0.25 m off its plane
    bowtie = [[(200, 0, 5), (210, 10, 5), (210, 0, 5), (200, 10, 5)]]
    a, o = 6.0, (300.0, 0.0, 0.0)
    corner = [o, (o[0] + a, 0, 0), (o[0], a, 0), (o[0], 0, a)]
    tin = [
        [_lonlatz([corner[i] for i in face])]
        for face in ((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3))
    ]
    tin.append([[[139.7, 35.66, float("nan")], [139.71, 35.66, 1.0], [139.7, 35.67, 1.0]]])
    flat = [[[139.70, 35.66], [139.701, 35.66], [139.701, 35.661], [139.70, 35.66]]]
    degenerate = [
        [_lonlatz([(400, 0, 0), (401, 0, 0), (400, 0, 0)])],  # 2 distinct vertices
        [_lonlatz([(400, 0, 0), (401, 0, 0), (402, 0, 0)])],  # collinear: zero area
    ]
    features = [
        _feature("MultiPolygon", box, "box"),
        _feature("MultiPolygon", _slab_polygons(), "slab"),
        _feature("Polygon", [_lonlatz(bent[0])], "bent"),
        _feature("MultiPolygon", box, "box-again"),  # exact repeat: dropped
        _feature("Polygon", [_lonlatz(bowtie[0])], "bowtie"),
        _feature("TIN", tin, None),  # named surfaces.geojson#6
        _feature("Polygon", flat, "footprint"),
        _feature("Point", [139.7, 35.66, 3.0], "pole"),
        _feature("MultiPolygon", degenerate, "sliver"),
    ]
    path = folder / "surfaces.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


@pytest.fixture(scope="module")
def surfaces(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Structures]:
    path = _surfaces_file(tmp_path_factory.mktemp("geojson"))
    return path, load_structure_geojson(path, ORIGIN)


def _areas(triangles: NDArray[np.float64]) -> NDArray[np.float64]:
    return trimesh.triangles.area(triangles)


def test_geojson_surfaces_give_the_expected_structures_and_tallies(surfaces) -> None:
    _, structures = surfaces
    assert structures.names == ("box", "slab", "bent", "bowtie", "surfaces.geojson#6")
    counts = np.bincount(structures.owner, minlength=structures.n_structures)
    assert counts.tolist() == [12, 32, 2, 2, 4] and structures.n_triangles == 52
    assert structures.sources == ("surfaces.geojson",)
    assert structures.skipped == {
        "degenerate face (< 3 distinct vertices or zero area)": 2,
        "face with non-finite coordinates": 1,
        "feature with no usable face": 1,
        "feature without z (2D coordinates)": 1,
        "not a surface (Point)": 1,
    }
    assert structures.notes == {
        "duplicate feature removed (same geometry as an earlier one)": 1,
        "non-planar face (> 0.05 m off its plane), triangulated": 1,
        "repeated vertex removed": 2,  # a slab wall's, and the sliver's A B A (A) closure
        "self-intersecting face repaired (shapely make_valid)": 1,
        "unclosed ring closed": 1,
    }


def test_geojson_areas_match_the_closed_forms(surfaces) -> None:
    _, structures = surfaces
    areas = np.bincount(structures.owner, _areas(structures.triangles_enu_m))
    expected = [BOX_AREA_M2, SLAB_AREA_M2, None, BOWTIE_AREA_M2, TIN_AREA_M2]
    for name, area, closed_form in zip(structures.names, areas, expected, strict=True):
        if closed_form is not None:
            assert area == pytest.approx(closed_form, rel=1e-9), name


def test_geojson_triangles_use_the_input_vertices_and_keep_the_face_orientation(
    surfaces,
) -> None:
    path, structures = surfaces
    features = json.loads(path.read_text())["features"]
    rings = [
        f["geometry"]["coordinates"] for f in features if f["properties"].get("id") != "footprint"
    ]
    positions = [p for g in rings for p in np.asarray(_flatten(g), float).reshape(-1, 3)]
    inputs = _expected_enu(np.array([p for p in positions if np.isfinite(p).all()]))
    vertices = structures.triangles_enu_m.reshape(-1, 3)
    distance, _ = cKDTree(inputs).query(vertices)
    crossing = np.all(np.abs(vertices - (205.0, 5.0, 5.0)) < 1e-6, axis=1)  # the bow tie's
    assert crossing.sum() == 2 and np.max(distance[~crossing]) < 1e-9
    box = structures.triangles_enu_m[structures.owner == 0]
    normals = np.cross(box[:, 1] - box[:, 0], box[:, 2] - box[:, 0])
    centroids = box.mean(axis=1) - (10.0, 5.0, 4.0)
    assert np.all(np.sum(normals * centroids, axis=1) > 0)  # outward, as the rings were wound


def _flatten(nested: object) -> list[float]:
    if isinstance(nested, list) and nested and not isinstance(nested[0], list):
        return nested if len(nested) == 3 else []
    return [x for item in nested for x in _flatten(item)] if isinstance(nested, list) else []


def test_a_closed_box_and_deck_contain_their_insides_only(surfaces) -> None:
    _, structures = surfaces
    points = [(10, 5, 4), (30, 5, 4), (10, 5, 9), (52, 2, 21), (52, 2, 1), (65, 15, 21)]
    assert structures.inside(points).tolist() == [True, False, False, True, False, False]


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (None, r"GeoJSON file \S+s\.geojson does not exist; check the path"),
        ("{", r"is not valid JSON \(line 1"),
        ('{"type": "Feature"}', r"not a GeoJSON FeatureCollection .*export the structures as a"),
        ('{"type": "FeatureCollection", "features": []}', "no features; export a layer that "),
        (
            '{"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": '
            '{"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}]}',
            r"no usable structure in \S+: none of its 1 features .*1 feature without z",
        ),
        (
            '{"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": '
            '{"type": "Polygon", "coordinates": [[[380000, 3940000, 5], [380010, 3940000, 5],'
            " [380010, 3940010, 5], [380000, 3940000, 5]]]}}]}",
            r"not WGS-84 degrees; reproject the file to EPSG:4326",
        ),
    ],
)
def test_a_bad_structures_file_is_one_clear_error(
    tmp_path: Path, text: str | None, pattern: str
) -> None:
    path = tmp_path / "s.geojson"
    if text is not None:
        path.write_text(text)
    with pytest.raises(DataFileError, match=pattern) as info:
        load_structure_geojson(path, ORIGIN)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


# ----------------------------------------------------------------------------- mesh files


def _torus() -> trimesh.Trimesh:
    torus = trimesh.creation.torus(major_radius=5.0, minor_radius=1.0)
    return torus.apply_translation((3.0, -2.0, 1.5))


def _assert_same_triangles(
    got: NDArray[np.float64], want: NDArray[np.float64], tol_m: float
) -> None:
    """The same triangles, in any order and starting vertex, wound the same way."""
    assert got.shape == want.shape
    _, match = cKDTree(want.mean(axis=1)).query(got.mean(axis=1))
    assert len(np.unique(match)) == len(want)
    want = want[match]
    gaps = np.linalg.norm(got[:, :, None, :] - want[:, None, :, :], axis=-1).min(axis=2)
    assert gaps.max() < tol_m
    normal = lambda t: np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])  # noqa: E731
    assert np.all(np.sum(normal(got) * normal(want), axis=1) > 0)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb"])
def test_a_mesh_file_reads_back_as_written(tmp_path: Path, suffix: str) -> None:
    torus = _torus()
    path = tmp_path / f"torus{suffix}"
    torus.export(path)
    structures = load_mesh_file(path, ORIGIN)
    assert structures.names == (path.name,) and structures.sources == (path.name,)
    assert structures.skipped == {} and set(structures.owner.tolist()) == {0}
    _assert_same_triangles(structures.triangles_enu_m, torus.triangles, 1e-6)


def test_a_scene_is_flattened_with_its_transforms_and_split_into_parts(tmp_path: Path) -> None:
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box((2.0, 3.0, 4.0)), node_name="a")
    shift = trimesh.transformations.translation_matrix((40.0, 0.0, 0.0))
    scene.add_geometry(_torus(), node_name="b", transform=shift)
    path = tmp_path / "parts.glb"
    scene.export(path)
    whole = load_mesh_file(path, ORIGIN)
    parts = load_mesh_file(MeshEntry(str(path), split=True), ORIGIN)
    assert whole.n_structures == 1 and parts.names == ("parts.glb#1", "parts.glb#2")
    sizes = np.bincount(parts.owner)
    assert sorted(sizes) == [12, len(_torus().faces)] and whole.n_triangles == sizes.sum()
    torus = parts.triangles_enu_m[parts.owner == int(np.argmax(sizes))]
    assert torus[..., 0].min() == pytest.approx(40.0 + 3.0 - 6.0, abs=1e-5)  # moved by the node


def test_y_up_scale_and_a_geo_referenced_origin(tmp_path: Path) -> None:
    torus = _torus()
    path = tmp_path / "torus.glb"
    torus.export(path)
    y_up = load_mesh_file(MeshEntry(str(path), up_axis="y"), ORIGIN).triangles_enu_m
    x, y, z = np.moveaxis(torus.triangles, -1, 0)
    _assert_same_triangles(y_up, np.stack([x, -z, y], axis=-1), 1e-6)
    millimetres = tmp_path / "torus_mm.ply"
    torus.copy().apply_scale(1000.0).export(millimetres)
    scaled = load_mesh_file(MeshEntry(str(millimetres), scale=0.001), ORIGIN).triangles_enu_m
    _assert_same_triangles(scaled, torus.triangles, 1e-6)  # float32 PLY
    east = tuple(_enu_to_lla(np.array([[100.0, 0.0, 0.0]]), ORIGIN)[0])
    mesh_origin = (east[1], east[0], east[2])
    moved = load_mesh_file(MeshEntry(str(path), origin=mesh_origin), ORIGIN).triangles_enu_m
    _assert_same_triangles(moved, torus.triangles + np.array([100.0, 0.0, 0.0]), 1e-3)
    ecef = torus.triangles.reshape(-1, 3) @ _rotation(*mesh_origin[:2]) + _ecef(mesh_origin)
    exact = ((ecef - _ecef(ORIGIN)) @ _rotation(*ORIGIN[:2]).T).reshape(-1, 3, 3)
    _assert_same_triangles(moved, exact, 1e-6)


def test_zero_area_mesh_triangles_are_dropped_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "two.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")
    structures = load_mesh_file(path, ORIGIN)
    assert structures.n_triangles == 1
    assert structures.skipped == {"degenerate (zero-area) triangle": 1}


@pytest.mark.parametrize(
    ("name", "content", "entry", "error", "pattern"),
    [
        ("none.obj", None, {}, DataFileError, r"mesh file \S+none\.obj does not exist"),
        ("bad.glb", b"garbage", {}, DataFileError, r"bad\.glb cannot be read as GLB \(.*re-export"),
        ("points.obj", b"v 0 0 0\nv 1 0 0\n", {}, DataFileError, "holds no triangles"),
        (
            "nan.obj",
            b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            {},
            DataFileError,
            "1 of its 3 vertices are not finite",
        ),
        (
            "flat.obj",
            b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
            {},
            DataFileError,
            "all 1 triangles have zero area",
        ),
        ("deck.fbx", b"", {}, InvalidInputError, r"has none of the suffixes \.obj, .*convert it"),
        (
            "a.obj",
            b"",
            {"up_axis": "x"},
            InvalidInputError,
            r'up_axis = "x" is not "z" or "y"; write e\.g\. up_axis = "y"',
        ),
        (
            "a.obj",
            b"",
            {"scale": 0.0},
            InvalidInputError,
            r"scale = 0\.0 is not a finite number > 0; write e\.g\. scale = 0\.001",
        ),
        (
            "a.obj",
            b"",
            {"origin": (139.7, 35.6, 3.0)},
            InvalidInputError,
            r"origin = \[139\.7, 35\.6, 3\.0\] is not \[latitude",
        ),
        ("a.obj", b"", {"split": "yes"}, InvalidInputError, 'split = "yes" is not true or false'),
    ],
)
def test_a_bad_mesh_file_or_option_is_one_clear_error(
    tmp_path: Path, name: str, content: bytes | None, entry: dict, error: type, pattern: str
) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(error, match=pattern) as info:
        load_mesh_file(MeshEntry(str(path), **entry), ORIGIN)
    assert type(info.value) is error and "\n" not in str(info.value)


def test_load_structures_merges_the_geojson_and_the_meshes(surfaces, tmp_path: Path) -> None:
    path, geojson = surfaces
    torus = tmp_path / "torus.stl"
    _torus().export(torus)
    options = {"structures": str(path), "meshes": (MeshEntry(str(torus)),)}
    merged = load_structures(options, ORIGIN)
    assert merged.names == (*geojson.names, "torus.stl")
    assert merged.sources == ("surfaces.geojson", "torus.stl")
    assert merged.n_triangles == geojson.n_triangles + len(_torus().faces)
    assert merged.notes == geojson.notes
    empty = load_structures({"structures": None, "meshes": ()}, ORIGIN)
    assert empty.n_structures == 0 and empty.n_triangles == 0


# ----------------------------------------------------------------------------- real data


def test_the_shibuya_bridges(shared_data: Path) -> None:
    folder = shared_data / "tokyo-shibuya-plateau"
    city = load_geojson(
        folder / "shibuya_buildings.geojson", "measuredHeight", base_field="ground_z_m"
    )
    bridges = load_structure_geojson(folder / "shibuya_bridges.geojson", city.origin_lla)
    assert bridges.n_structures == 17 and bridges.n_triangles == 6891
    assert all(name.startswith("brid_") for name in bridges.names)
    assert bridges.notes["duplicate feature removed (same geometry as an earlier one)"] == 11
    assert bridges.skipped == {"degenerate face (< 3 distinct vertices or zero area)": 96}
    up = bridges.triangles_enu_m[..., 2]
    assert up.min() == pytest.approx(-2.27, abs=0.01) and up.max() == pytest.approx(37.70, abs=0.01)
    east, north = bridges.triangles_enu_m[..., 0], bridges.triangles_enu_m[..., 1]
    min_e, min_n, max_e, max_n = city.bounds_m
    assert east.min() > min_e and east.max() < max_e and north.min() > min_n and north.max() < max_n


# ----------------------------------------------------------------------------- spec and CLI

SPEC = (
    'name = "town"\n[city]\nsynthetic = "calgary_like"\ncenter = [51.047, -114.066]\n'
    "extent_m = 300.0\n{city}\n[receivers]\ngrid_spacing_m = 20.0\n[orbits]\nnominal_gps = true\n"
)
MESHES = (
    'meshes = ["deck.obj", {path = "sub/v.glb", origin = [51.05, -114.07, 1040], '
    'up_axis = "y", scale = 0.5, split = true}]'
)


def test_the_spec_keys_resolve_and_round_trip_through_json(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(SPEC.format(city=f'structures = "b.geojson"\n{MESHES}'))
    spec = load_spec(path)
    assert spec.structures == str(tmp_path / "b.geojson")
    assert spec.meshes == (
        MeshEntry(str(tmp_path / "deck.obj")),
        MeshEntry(str(tmp_path / "sub" / "v.glb"), (51.05, -114.07, 1040.0), "y", 0.5, True),
    )
    assert spec.city_options()["structures"] == spec.structures
    assert spec.city_options()["meshes"] == spec.meshes
    assert list(spec.input_files()) == ["structures", "meshes[0]", "meshes[1]"]
    data = json.loads(spec.to_json())
    assert data["meshes"][1] == {
        "path": str(tmp_path / "sub" / "v.glb"),
        "origin": [51.05, -114.07, 1040.0],
        "up_axis": "y",
        "scale": 0.5,
        "split": True,
    }
    rebuilt = BuildSpec(
        **{
            **data,
            "center": tuple(data["center"]),
            "meshes": tuple(MeshEntry(**entry) for entry in data["meshes"]),
            "systems": tuple(data["systems"]),
            "settings": Settings(**data["settings"]),
        }
    )
    assert rebuilt == spec and rebuilt.to_json() == spec.to_json()
    assert asdict(load_spec(path)) == asdict(spec)
    with pytest.raises(
        DataFileError,
        match=r"structures file \S+b\.geojson does not exist.* --structures or structures in",
    ):
        spec.check_files()
    (tmp_path / "b.geojson").write_text("{}")
    with pytest.raises(
        DataFileError, match=r"mesh file \S+deck\.obj does not exist.*--mesh or meshes in \[city\]"
    ):
        spec.check_files()


def _refusal(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.mark.parametrize(
    ("city", "pattern"),
    [
        (
            "structures = 3",
            r'\[city\] structures = 3 is not a string; write e\.g\. structures = "bridges\.',
        ),
        (
            'meshes = "deck.obj"',
            r'meshes = "deck\.obj" is not a list of mesh files; write e\.g\. meshes = \[',
        ),
        ("meshes = [3]", r"meshes\[0\] = 3 is neither a path nor a table"),
        (
            'meshes = [{path = "d.obj", axis = "y"}]',
            r"meshes\[0\]: unknown key\(s\) axis in a mesh table; valid keys are path, origin, "
            r"up_axis, scale, split",
        ),
        ("meshes = [{origin = [1, 2, 3]}]", r"meshes\[0\]: a mesh table needs a path"),
        (
            'meshes = [{path = "d.obj", up_axis = "x"}]',
            r'meshes\[0\]: up_axis = "x" is not "z" or "y"',
        ),
        (
            'meshes = [{path = "d.obj", scale = -1.0}]',
            r"meshes\[0\]: scale = -1\.0 is not a finite number > 0",
        ),
        (
            'meshes = [{path = "d.obj", origin = [51.0, -114.0]}]',
            r"origin = \[51\.0, -114\.0\] is not \[latitude, longitude, altitude\]",
        ),
        (
            'meshes = ["d.obj", "d.dae"]',
            r"meshes\[1\]: mesh file d\.dae has none of the suffixes",
        ),
    ],
)
def test_a_bad_structures_or_meshes_key_is_refused_with_exit_code_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    city: str,
    pattern: str,
) -> None:
    monkeypatch.setattr(BUILD_CLI, "build_scenario", _no_build)
    path = tmp_path / "s.toml"
    path.write_text(SPEC.format(city=city))
    line = _refusal(["build", str(path), "-o", str(tmp_path / "x.h5")], capsys)
    assert str(path) in line and re.search(pattern, line), line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def _no_build(*_args: object, **_kwargs: object) -> None:
    raise AssertionError("the build started")


def test_the_options_name_structures_and_meshes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    built: list[BuildSpec] = []

    def record(spec: BuildSpec, *_args: object) -> None:
        built.append(spec)
        raise HapsmodelError("recorded")

    monkeypatch.setattr(BUILD_CLI, "build_scenario", record)
    monkeypatch.chdir(tmp_path)
    for name in ("b.geojson", "c.geojson", "d.obj", "e.ply"):
        (tmp_path / name).write_text("")
    path = tmp_path / "s.toml"
    path.write_text(SPEC.format(city='structures = "b.geojson"\nmeshes = ["d.obj"]'))
    out = ["-o", str(tmp_path / "x.h5")]
    _refusal(["build", str(path), *out], capsys)
    _refusal(
        [
            "build",
            str(path),
            "--structures",
            "c.geojson",
            "--mesh",
            "e.ply",
            "--mesh",
            "d.obj",
            *out,
        ],
        capsys,
    )
    _refusal(["build", str(path), "--synthetic", "calgary_like", *out], capsys)
    assert built[0].structures == str(tmp_path / "b.geojson")
    assert built[0].meshes == (MeshEntry(str(tmp_path / "d.obj")),)
    assert built[1].structures == str(tmp_path / "c.geojson")
    assert built[1].meshes == (
        MeshEntry(str(tmp_path / "e.ply")),
        MeshEntry(str(tmp_path / "d.obj")),
    )
    assert built[2].structures is None and built[2].meshes == ()  # a new city, without them
    line = _refusal(["build", str(path), "--mesh", "x.h5", "-o", "x.h5"], capsys)
    assert "none of the suffixes" in line
    line = _refusal(["build", str(path), "--mesh", "d.obj", "-o", "d.obj"], capsys)
    assert "is one of the command's inputs" in line
