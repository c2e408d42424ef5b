"""Scenario building: determinism of the embedded demo, the ROI/center/snapshot rules,
the round trip through scenario.h5, resumable ray tracing, and the real-data regions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyproj
import pytest

from hapsmodel import build, geodesy, peb, receivers, visibility
from hapsmodel.cities import load_geojson
from hapsmodel.ranging import preset
from hapsmodel.scenario import Scenario
from hapsmodel.spec import load_spec

REPO = Path(__file__).resolve().parents[1]
DEMO_SPEC = REPO / "scenarios" / "demo.toml"
DEMO_H5 = REPO / "scenarios" / "demo.h5"


@pytest.fixture(scope="module")
def demo() -> Scenario:
    return build.build_scenario(load_spec(DEMO_SPEC))


def _assert_same(a: Scenario, b: Scenario) -> None:
    for name in (
        "receivers_lla",
        "receivers_ecef_m",
        "skyline_el_deg",
        "roi",
        "center_lla",
        "epochs_unix_s",
        "worst_epochs",
        "sat_only_peb_m",
        "sat_ecef_m",
    ):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("vertices_enu_m", "faces", "face_building", "building_top_m"):
        np.testing.assert_array_equal(getattr(a.city, name), getattr(b.city, name), err_msg=name)
    assert a.sat_names == b.sat_names and a.errors == b.errors and a.settings == b.settings


def test_committed_demo_is_what_the_spec_builds(demo: Scenario) -> None:
    committed = Scenario.load(DEMO_H5)
    _assert_same(demo, committed)
    assert DEMO_H5.stat().st_size < 5_000_000
    assert 200 <= int(demo.roi.sum()) <= 900 and demo.roi.sum() < demo.n_receivers


def test_round_trip_build_save_load(demo: Scenario, tmp_path: Path) -> None:
    path = tmp_path / "demo.h5"
    demo.save(path)
    _assert_same(demo, Scenario.load(path))
    assert Scenario.load(path).metadata == demo.metadata


def test_roi_and_center_follow_the_rule(demo: Scenario) -> None:
    np.testing.assert_array_equal(demo.roi, demo.skyline_el_deg.mean(axis=1) > 50.0)
    # centroid recomputed with pyproj: mean ECEF of the ROI, back to geodetic
    mean_ecef = demo.receivers_ecef_m[demo.roi].mean(axis=0)
    to_lla = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    lon, lat, _ = to_lla.transform(*mean_ecef)
    assert demo.center_lla[0] == pytest.approx(lat, abs=1e-9)
    assert demo.center_lla[1] == pytest.approx(lon, abs=1e-9)
    assert demo.center_lla[2] == pytest.approx(demo.receivers_lla[demo.roi, 2].mean(), abs=1e-6)


def test_worst_snapshots_equal_an_independent_argsort(demo: Scenario) -> None:
    independent = np.argsort(demo.sat_only_peb_m)[::-1][:10]
    assert set(independent) == set(demo.worst_epochs)
    assert np.all(np.diff(demo.sat_only_peb_m[demo.worst_epochs]) <= 0)
    assert (
        demo.sat_only_peb_m[demo.worst_epochs].min()
        >= np.delete(demo.sat_only_peb_m, demo.worst_epochs).max()
    )


def test_sat_only_peb_matches_the_reference_per_receiver(demo: Scenario) -> None:
    """Recompute two epochs by hand: az/el, mask lookup, psi, np.linalg.inv reference."""
    psi = preset("baseline").information_weights()
    rx = demo.receivers_ecef_m[demo.roi]
    masks = demo.skyline_el_deg[demo.roi]
    for epoch in (int(demo.worst_epochs[0]), 0):
        sats = demo.sat_ecef_m[epoch]
        az, el = geodesy.azimuth_elevation(rx[:, None, :], sats[None, :, :])
        bins = np.floor(az + 0.5).astype(int) % 360
        los = el > np.take_along_axis(masks, bins, axis=1)
        w = np.where(el >= 10.0, np.where(los, psi.sat_los, psi.sat_nlos), 0.0)
        u = sats[None] - rx[:, None]
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        expected = peb.peb_reference(u, w).mean()
        assert demo.sat_only_peb_m[epoch] == pytest.approx(expected, rel=1e-9)


def test_interrupted_tracing_resumes_from_its_checkpoint(
    demo: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rx_enu = geodesy.ecef_to_enu(demo.receivers_ecef_m[:1200], demo.city.origin_lla)
    checkpoint = tmp_path / "masks.npz"
    calls = {"n": 0}

    def interrupt(stage: str, advance: int, total: int) -> None:
        calls["n"] += 1
        if calls["n"] == 3:  # after the second chunk of 500 receivers
            raise KeyboardInterrupt

    monkeypatch.setattr(build, "_MASK_CHUNK", 500)
    with pytest.raises(KeyboardInterrupt):
        build.trace_masks(demo.city, rx_enu, progress=interrupt, checkpoint=checkpoint)
    assert checkpoint.exists()
    traced = []
    resumed = build.trace_masks(
        demo.city, rx_enu, checkpoint=checkpoint, progress=lambda s, a, t: traced.append(a)
    )
    assert traced[0] == 1000 and sum(traced) == 1200  # resumed after 1000 receivers
    assert not checkpoint.exists()
    np.testing.assert_array_equal(resumed, build.trace_masks(demo.city, rx_enu))


# ----------------------------------------------------------------------------- real data


def test_wall_street_from_nyc_footprints_and_tles(shared_data: Path) -> None:
    scn = build.build_scenario(load_spec(REPO / "scenarios" / "wallstreet.toml"))
    assert len(scn.sat_names) == 32 and scn.epochs_unix_s.size == 97
    assert scn.city.building_top_m.size == 650
    assert 800 <= scn.n_receivers <= 1100 and scn.roi.sum() >= 0.9 * scn.n_receivers
    assert abs(scn.center_lla[0] - 40.7066) < 0.001 and abs(scn.center_lla[1] + 74.0105) < 0.001
    assert 20.0 < scn.sat_only_peb_m.min() and np.isfinite(scn.sat_only_peb_m).all()


def test_shibuya_receivers_are_the_45_surveyed_sites(shared_data: Path) -> None:
    scn = build.build_scenario(load_spec(REPO / "scenarios" / "shibuya.toml"))
    assert scn.n_receivers == 45
    assert scn.metadata["sites_moved_out_of_buildings"] == 15
    assert scn.metadata["sites_max_move_m"] < 4.0
    sites = np.genfromtxt(
        shared_data / "tokyo-shibuya-plateau" / "phase2_site_list_lonlat.csv",
        delimiter=",",
        names=True,
        dtype=None,
        encoding="utf-8",
    )
    north_m = np.radians(scn.receivers_lla[:, 0] - sites["lat_jgd2011"]) * 6.371e6
    assert np.abs(north_m).max() < 4.0


def test_embree_masks_equal_the_raster_on_50_manhattan_receivers(shared_data: Path) -> None:
    nyc = load_geojson(
        shared_data / "nyc-lower-manhattan-buildings" / "manhattan-skyline-smoke.geojson",
        "height_roof",
        height_unit="ft",
        base_field="ground_elevation",
        base_unit="ft",
    )
    rx = receivers.grid_receivers(nyc, spacing_m=7.0)
    rx = rx[np.random.default_rng(0).choice(len(rx), 50, replace=False)]
    mesh = nyc.mesh()
    tracer = visibility.RayTracer(mesh)
    fast = visibility.skyline_masks(mesh, rx, tracer=tracer)
    raster = visibility.skyline_masks_raster(mesh, rx, tracer=tracer)
    assert np.max(np.abs(fast - raster)) <= 0.1
    assert fast.mean() > 20.0
