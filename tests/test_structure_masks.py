"""Skyline masks with structures (decks, viaducts, meshes): closed forms, raster, invariants."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest
import shapely
import trimesh

from hapsmodel.scenario import visibility as v
from hapsmodel.scenario.cities import City, synthetic_city
from hapsmodel.scenario.cities.structures import Structures
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.silhouette import structure_skyline_rad

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
ORIGIN = (40.7, -74.0, 0.0)


def _boxes(*specs: tuple[tuple[float, float, float], tuple[float, float, float]]) -> Structures:
    """One structure per (size, centre) box."""
    parts = [trimesh.creation.box(size).apply_translation(centre) for size, centre in specs]
    triangles = np.concatenate([p.triangles for p in parts])
    owner = np.concatenate([np.full(len(p.faces), i) for i, p in enumerate(parts)])
    return Structures(triangles, owner, tuple(f"s{i}" for i in range(len(parts))))


def _street_with_bridge() -> City:
    """Two buildings either side of a north-south street, a deck across it on two pillars."""
    city = City(
        ORIGIN,
        (shapely.box(-30, -50, -8, 50), shapely.box(8, -50, 30, 50)),
        np.zeros(2),
        np.array([40.0, 25.0]),
    )
    deck = _boxes(
        ((16.0, 6.0, 1.0), (0.0, 10.0, 8.5)),  # deck 8-9 m up, y 7..13
        ((0.8, 0.8, 8.0), (-6.0, 10.0, 4.0)),  # pillars from the ground to the deck
        ((0.8, 0.8, 8.0), (6.0, 10.0, 4.0)),
    )
    return dataclasses.replace(city, structures=deck)


def _deck_closed_form(rx: np.ndarray, top: shapely.Polygon, top_m: float, sub: int) -> np.ndarray:
    """Bin max over sub-azimuths of atan((top - z) / d), d = distance to the deck's top face.

    Seen from outside its footprint, a box floating above the receiver is highest at the near
    edge of its top face, so the first point of a horizontal ray's path over that face gives it.
    """
    offsets = (np.arange(sub) - 0.5 * (sub - 1)) / sub
    out = np.zeros(360)
    origin = shapely.Point(rx[0], rx[1])
    for k in range(360):
        for off in offsets:
            a = np.radians(k + off)
            end = (rx[0] + 1e4 * np.sin(a), rx[1] + 1e4 * np.cos(a))
            hit = shapely.LineString([(rx[0], rx[1]), end]).intersection(top)
            if not hit.is_empty:
                el = np.degrees(np.arctan2(top_m - rx[2], origin.distance(hit)))
                out[k] = max(out[k], el)
    return out


def test_a_floating_deck_matches_its_closed_form_and_is_90_overhead() -> None:
    deck = _boxes(((20.0, 10.0, 1.0), (30.0, 0.0, 8.5)))  # x 20..40, y -5..5, z 8..9
    mesh = dataclasses.replace(City(ORIGIN, (), np.zeros(0), np.zeros(0)), structures=deck).mesh()
    rx = np.array([[0.0, 0.0, 1.5], [10.0, -12.0, 1.5], [30.0, 0.0, 1.5], [25.0, 4.9, 1.5]])
    masks = v.skyline_masks(mesh, rx, sub_azimuths=3)
    top = shapely.box(20.0, -5.0, 40.0, 5.0)
    for i in (0, 1):
        np.testing.assert_allclose(masks[i], _deck_closed_form(rx[i], top, 9.0, 3), atol=1e-6)
    assert masks[0, 90] == pytest.approx(np.degrees(np.arctan2(7.5, 20.0)), abs=1e-9)
    assert masks[0, 270] == 0.0  # open sky behind the receiver
    np.testing.assert_array_equal(masks[2:], 90.0)  # under the deck: no sky at all


def test_bridge_over_a_street_matches_a_brute_force_raster() -> None:
    city = _street_with_bridge()
    mesh = city.mesh()
    rx = np.array(
        [
            [0.0, 10.0, 1.5],  # under the deck
            [-6.0, 12.0, 1.5],  # under the deck, beside a pillar
            [0.0, 0.0, 1.5],  # 7 m south of the deck
            [0.0, 20.0, 1.5],  # 7 m north
            [0.0, 13.2, 1.5],  # 0.2 m outside the deck's north edge
            [4.0, -20.0, 1.5],
            [-7.5, 6.9, 1.5],  # near a corner of the deck, close to a building
        ]
    )
    masks = v.skyline_masks(mesh, rx)
    raster = v.skyline_masks_raster(mesh, rx, step_deg=0.1)
    assert np.abs(masks - raster).max() <= 0.1
    np.testing.assert_array_equal(masks[:2], 90.0)
    buildings_only = v.skyline_masks(
        dataclasses.replace(city, structures=Structures.empty()).mesh(), rx
    )
    raised = masks > buildings_only + 1e-9
    assert raised[2:5].any(axis=1).all()  # the deck raises the sky of nearby receivers
    assert np.all(masks >= buildings_only)  # and never lowers it
    # beside the deck, looking under it: the mask holds the deck's top edge, not the gap below
    # (bin 0's directions nearest north are at +-0.05 deg)
    edge_m = 7.0 / np.cos(np.radians(0.05))
    assert masks[2, 0] == pytest.approx(np.degrees(np.arctan2(9.0 - 1.5, edge_m)), abs=1e-9)


def test_structures_as_the_footprint_prisms_give_the_climbing_masks() -> None:
    city = synthetic_city("manhattan_like", *ORIGIN[:2], seed=3, extent_m=300.0)
    mesh = city.mesh()
    rng = np.random.default_rng(0)
    en = rng.uniform(-90.0, 90.0, (400, 2))
    en = en[~city.contains(en[:, 0], en[:, 1])][:40]
    rx = np.column_stack([en, np.full(len(en), 1.5)])
    triangles = mesh.vertices_enu_m[mesh.faces]
    prisms = Structures(
        triangles, mesh.face_building, tuple(f"b{i}" for i in range(city.n_buildings))
    )
    as_structures = dataclasses.replace(
        City(ORIGIN, (), np.zeros(0), np.zeros(0)), structures=prisms
    ).mesh()
    climbed = v.skyline_masks(mesh, rx)
    exact = v.skyline_masks(as_structures, rx)
    assert np.abs(exact - climbed).max() < 2e-3  # the climb is exact to 1e-5 rad per step
    assert climbed.mean() > 20.0  # a real street canyon, not open sky


GOLDEN = Path(__file__).parent / "data" / "masks_before_structures.npz"


def _golden_city() -> City:
    return synthetic_city("manhattan_like", 40.7063, -74.0093, seed=5, extent_m=300.0)


def test_a_city_without_structures_keeps_todays_masks_bit_for_bit() -> None:
    """``GOLDEN`` holds the masks that hapsmodel traced before structures existed (commit
    93fbc48's ``visibility.skyline_masks``, float64) for 60 street points of ``_golden_city``;
    a city without structures, or with one below the ground, must give the same bits."""
    golden = np.load(GOLDEN)
    city = _golden_city()
    rx = golden["receivers_enu_m"]
    assert not city.contains(rx[:, 0], rx[:, 1]).any()
    np.testing.assert_array_equal(v.skyline_masks(city.mesh(), rx), golden["skyline_el_deg"])
    below = _boxes(((300.0, 300.0, 1.0), (0.0, 0.0, -30.0)))  # a structure under the ground
    buried = dataclasses.replace(city, structures=below).mesh()
    np.testing.assert_array_equal(v.skyline_masks(buried, rx), golden["skyline_el_deg"])


def test_kernel_edge_cases_against_direct_geometry() -> None:
    rx = np.zeros((1, 3))
    # a vertical triangle in the plane of the north direction (every vertex has s = 0)
    in_plane = np.array([[[0.0, 10.0, 0.0], [0.0, 20.0, 0.0], [0.0, 10.0, 10.0]]])
    north = structure_skyline_rad(in_plane, rx, 1)[0]
    assert north[0] == pytest.approx(np.pi / 4)
    assert north[180] == -np.inf
    # a triangle straddling the receiver's vertical line below it: the sky stays open above
    under = np.array([[[-5.0, -5.0, -1.0], [5.0, -5.0, -1.0], [0.0, 5.0, -1.0]]])
    assert structure_skyline_rad(under, rx, 1).max() < 0.0
    # and above it: 90 deg in every direction
    over = under + np.array([0.0, 0.0, 6.0])
    np.testing.assert_array_equal(structure_skyline_rad(over, rx, 4), np.pi / 2)
    # a triangle across azimuth 0 (the wrap): directions on both sides of north see it
    wrap = np.array([[[-3.0, 10.0, 5.0], [3.0, 10.0, 5.0], [0.0, 12.0, 5.0]]])
    seen = np.isfinite(structure_skyline_rad(wrap, rx, 1)[0])
    assert seen[[0, 1, 359]].all() and not seen[[30, 180, 330]].any()
    assert structure_skyline_rad(wrap, rx, 1)[0, 0] == pytest.approx(np.arctan2(5.0, 10.0))


def test_inside_counts_closed_solids_not_open_sheets() -> None:
    solids = _boxes(((0.8, 0.8, 8.0), (6.0, 10.0, 4.0)), ((16.0, 6.0, 1.0), (0.0, 10.0, 8.5)))
    sheet_triangles = np.array(
        [[[-5, -5, 3.0], [5, -5, 3.0], [5, 5, 3.0]], [[-5, -5, 3], [5, 5, 3], [-5, 5, 3]]]
    )
    sheet = Structures(sheet_triangles, np.zeros(2, int), ("sheet",))
    points = np.array([[6.0, 10.0, 1.5], [0.0, 10.0, 1.5], [0.0, 10.0, 8.5], [0.0, 0.0, 1.5]])
    np.testing.assert_array_equal(solids.inside(points), [True, False, True, False])
    assert not sheet.inside(points).any()  # one sheet overhead encloses nothing
    assert not solids.merged(sheet).inside([[0.0, 0.0, 1.5]]).any()


def test_structures_round_trip_through_scenario_files(tmp_path: Path) -> None:
    demo = Scenario.load(DEMO_H5)
    deck = _boxes(((20.0, 10.0, 1.0), (30.0, 0.0, 8.5)), ((1.0, 1.0, 8.0), (25.0, 0.0, 4.0)))
    city = dataclasses.replace(
        demo.city,
        structure_triangles_enu_m=deck.triangles_enu_m,
        triangle_structure=deck.owner,
        structure_names=("deck", "pillar"),
    )
    path = tmp_path / "with_structures.h5"
    dataclasses.replace(demo, city=city).save(path)
    loaded = Scenario.load(path).city
    np.testing.assert_array_equal(loaded.structure_triangles_enu_m, deck.triangles_enu_m)
    np.testing.assert_array_equal(loaded.triangle_structure, deck.owner)
    assert loaded.structure_names == ("deck", "pillar") and loaded.has_structures
    v2 = tmp_path / "v2.h5"
    v2.write_bytes(path.read_bytes())
    with h5py.File(v2, "r+") as h5:
        for name in ("structure_triangles_enu_m", "triangle_structure", "structure_names"):
            del h5[f"/city/{name}"]
        h5.attrs["schema_version"] = np.int64(2)
    old = Scenario.load(v2)
    assert not old.city.has_structures and old.city.structure_names == ()
    np.testing.assert_array_equal(old.skyline_el_deg, demo.skyline_el_deg)


def test_a_structure_name_repeated_is_refused(tmp_path: Path) -> None:
    demo = Scenario.load(DEMO_H5)
    deck = _boxes(((20.0, 10.0, 1.0), (30.0, 0.0, 8.5)), ((1.0, 1.0, 8.0), (25.0, 0.0, 4.0)))
    city = dataclasses.replace(
        demo.city,
        structure_triangles_enu_m=deck.triangles_enu_m,
        triangle_structure=deck.owner,
        structure_names=("deck", "deck"),
    )
    with pytest.raises(Exception, match=r"repeats the id 'deck'.*every structure needs its own id"):
        dataclasses.replace(demo, city=city).save(tmp_path / "x.h5")
