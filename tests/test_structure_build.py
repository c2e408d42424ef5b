"""Structures through the build: mesh files into masks, receivers in pillars, Shibuya's bridges."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh

from hapsmodel.cli import main
from hapsmodel.gnss import geodesy
from hapsmodel.scenario import visibility as v
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.cities import City, MeshEntry, load_mesh_file, synthetic_city
from hapsmodel.scenario.snapshots import satellite_fim, satellite_only_peb_per_receiver
from hapsmodel.scenario.spec import load_spec

GOLDEN = Path(__file__).parent / "data" / "masks_before_structures.npz"
SHIBUYA = Path(__file__).resolve().parents[1] / "scenarios" / "shibuya.toml"
UNDER_BRIDGES = ("A11", "A12", "O08")


def _golden_city() -> City:
    return synthetic_city("manhattan_like", 40.7063, -74.0093, seed=5, extent_m=300.0)


def _no_buildings(city: City) -> City:
    return City(city.origin_lla, (), np.zeros(0), np.zeros(0))


def test_a_mesh_file_round_trips_into_the_footprint_masks(tmp_path: Path) -> None:
    golden = np.load(GOLDEN)
    city = _golden_city()
    mesh = city.mesh()
    obj = tmp_path / "city.obj"
    trimesh.Trimesh(mesh.vertices_enu_m, mesh.faces, process=False).export(obj)
    local = load_mesh_file(MeshEntry(str(obj)), city.origin_lla)
    masks = v.skyline_masks(dataclasses.replace(_no_buildings(city), structures=local).mesh(),
                            golden["receivers_enu_m"])  # fmt: skip
    assert np.abs(masks - golden["skyline_el_deg"]).max() < 2e-3  # the climb's 1e-5 rad steps
    # the same mesh stored 100 m further west, geo-referenced by its own origin
    origin_enu = np.array([100.0, 0.0, 0.0])
    origin_ecef = geodesy.enu_to_ecef(origin_enu, city.origin_lla)
    lat_deg, lon_deg, alt_m = (float(x) for x in geodesy.ecef_to_lla(origin_ecef))
    shifted = tmp_path / "shifted.ply"
    trimesh.Trimesh(mesh.vertices_enu_m - origin_enu, mesh.faces, process=False).export(shifted)
    entry = MeshEntry(str(shifted), origin=(lat_deg, lon_deg, alt_m))
    placed = load_mesh_file(entry, city.origin_lla)
    corners = mesh.vertices_enu_m[mesh.faces]
    assert np.abs(placed.triangles_enu_m - corners).max() < 6e-3  # Earth curvature, d^2 / 2R
    again = v.skyline_masks(dataclasses.replace(_no_buildings(city), structures=placed).mesh(),
                            golden["receivers_enu_m"])  # fmt: skip
    # moved by millimetres, a building corner can cross a traced direction at a bin's edge
    # and change that bin (the reason bins take 10 directions); elsewhere they agree
    differ = np.abs(again - golden["skyline_el_deg"]) > 0.01
    assert differ.mean() < 0.01


def _deck_file(folder: Path) -> tuple[Path, list[shapely.Polygon], shapely.Polygon]:
    """A deck 8-9 m up over open ground (x 167..183, y -4.5..4.5) on two 4 x 4 m pillars;
    no edge lies on the 3 m receiver grid, so every receiver is clearly in or out."""
    deck = trimesh.creation.box([16.0, 9.0, 1.0]).apply_translation([175.0, 0.0, 8.5])
    centres = ((170.5, 0.5), (179.5, 0.5))
    pillars = [
        trimesh.creation.box([4.0, 4.0, 9.0]).apply_translation([x, y, 3.5]) for x, y in centres
    ]
    path = folder / "deck.stl"
    trimesh.util.concatenate([deck, *pillars]).export(path)
    footprints = [shapely.box(x - 2.0, y - 2.0, x + 2.0, y + 2.0) for x, y in centres]
    return path, footprints, shapely.box(167.0, -4.5, 183.0, 4.5)


def _spec_file(folder: Path, meshes: str) -> Path:
    spec = folder / "deck.toml"
    spec.write_text(
        'name = "deck"\n[city]\nsynthetic = "manhattan_like"\ncenter = [40.7063, -74.0093]\n'
        f"seed = 5\nextent_m = 300.0\n{meshes}\n"
        "[receivers]\nsource = \"grid\"\ngrid_spacing_m = 3.0\nextent_m = 400.0\n"
        '[orbits]\nnominal_gps = true\nstart = "2025-11-21T00:00Z"\n',
        encoding="utf-8",
    )
    return spec


def test_a_build_keeps_receivers_under_a_deck_and_drops_those_in_its_pillars(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deck, pillars, top = _deck_file(tmp_path)
    plain = build_scenario(load_spec(_spec_file(tmp_path, "")))
    spec = load_spec(_spec_file(tmp_path, f'meshes = [{{ path = "{deck.name}" }}]'))
    built = build_scenario(spec)
    enu = geodesy.ecef_to_enu(plain.receivers_ecef_m, plain.city.origin_lla)
    in_pillar = np.zeros(len(enu), bool)
    for footprint in pillars:
        in_pillar |= shapely.intersects_xy(footprint, enu[:, 0], enu[:, 1])
    under = shapely.intersects_xy(top, enu[:, 0], enu[:, 1]) & ~in_pillar
    edges = shapely.union_all([p.boundary for p in (*pillars, top)])
    assert shapely.distance(edges, shapely.points(enu[:, :2])).min() > 0.1
    meta = built.metadata
    assert in_pillar.sum() > 0 and under.sum() > 10
    assert meta["receivers_dropped_inside_structures"] == in_pillar.sum()
    assert built.n_receivers == plain.n_receivers - in_pillar.sum()
    assert meta["receivers_under_structures"] == under.sum()
    kept = np.flatnonzero(~in_pillar)
    changed = np.any(built.skyline_el_deg != plain.skyline_el_deg[kept], axis=1)
    # a structure sets some bin exactly where the mask changed (no ties in this geometry)
    assert meta["receivers_with_structures_in_sky"] == changed.sum() > under.sum()
    np.testing.assert_array_equal(built.skyline_el_deg[under[kept]], 90.0)
    assert built.city.structure_names == ("deck.stl",)
    assert json.loads(meta["build_spec_json"])["meshes"][0]["path"].endswith("deck.stl")
    out = tmp_path / "deck.h5"
    built.save(out)
    with pytest.raises(SystemExit) as exit_info:
        main(["info", str(out)])
    assert exit_info.value.code == 0
    line = next(t for t in capsys.readouterr().out.splitlines() if t.startswith("structures"))
    assert f"{meta['receivers_under_structures']} under one" in line
    assert f"{in_pillar.sum()} dropped inside one" in line


@pytest.fixture(scope="module")
def shibuya(shared_data: Path) -> dict[str, object]:
    """Shibuya's 45 sites built with its bridges and without them (buildings only)."""
    spec = load_spec(SHIBUYA)
    return {
        "bridges": build_scenario(spec),
        "buildings": build_scenario(dataclasses.replace(spec, structures=None)),
    }


def _site_peb_m(scenario: object) -> np.ndarray:
    fim = satellite_fim(
        scenario.receivers_ecef_m,
        scenario.skyline_el_deg,
        scenario.sat_ecef_m,
        scenario.errors.information_weights(),
        scenario.settings.elevation_mask_deg,
    )
    return satellite_only_peb_per_receiver(fim)


def test_shibuya_bridges_shrink_the_sky_of_the_sites_under_them(shibuya) -> None:
    bridges, buildings = shibuya["bridges"], shibuya["buildings"]
    assert bridges.receiver_ids == buildings.receiver_ids  # no site inside a bridge solid
    ids = bridges.receiver_ids
    rows = [ids.index(site) for site in UNDER_BRIDGES]
    gain_deg = bridges.skyline_el_deg[rows].mean(axis=1) - buildings.skyline_el_deg[rows].mean(1)
    assert np.all(gain_deg > 20.0)
    np.testing.assert_array_equal(bridges.skyline_el_deg[ids.index("A12")], 90.0)
    assert np.all(bridges.skyline_el_deg >= buildings.skyline_el_deg)
    # the day-mean satellite-only PEB at those sites rises with the bridges
    with_m, without_m = _site_peb_m(bridges)[:, rows], _site_peb_m(buildings)[:, rows]
    assert np.all(with_m.mean(axis=0) > without_m.mean(axis=0) + 5.0)


def test_shibuya_sites_far_from_every_bridge_keep_their_masks(shibuya) -> None:
    bridges, buildings = shibuya["bridges"], shibuya["buildings"]
    triangles = bridges.city.structure_triangles_enu_m
    shadow = shapely.union_all(shapely.polygons(triangles[:, :, :2]))
    enu = geodesy.ecef_to_enu(bridges.receivers_ecef_m, bridges.city.origin_lla)
    # a tall span can rise above the buildings of a site 136 m away (S05); none farther
    far = shapely.distance(shadow, shapely.points(enu[:, :2])) > 140.0
    assert far.sum() >= 7
    np.testing.assert_array_equal(bridges.skyline_el_deg[far], buildings.skyline_el_deg[far])
    changed = np.any(bridges.skyline_el_deg != buildings.skyline_el_deg, axis=1)
    assert set(UNDER_BRIDGES) <= {bridges.receiver_ids[i] for i in np.flatnonzero(changed)}
    meta = bridges.metadata
    assert meta["receivers_with_structures_in_sky"] == changed.sum() <= 15
    assert meta["receivers_under_structures"] == 1  # A12
    assert meta["structures"] == 17
