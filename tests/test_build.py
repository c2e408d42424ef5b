"""Scenario building: determinism of the embedded demo, the ROI/center/snapshot rules,
the round trip through scenario.h5, resumable ray tracing, the shipped and malformed spec
files, and the real-data regions.

A rebuilt scenario is compared with a reference by :func:`assert_same_scenario`: integers,
booleans and strings exactly, floats to the tolerances below (see docs/scenarios.md,
"Reproducibility"), or exactly with ``exact=True``.
"""

from __future__ import annotations

import functools
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pyproj
import pytest

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.scenario_schema import DATASETS
from hapsmodel.gnss import geodesy, peb
from hapsmodel.gnss.ranging import preset
from hapsmodel.scenario import build, receivers, visibility
from hapsmodel.scenario.cities import load_geojson
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.spec import BuildSpec, load_spec

REPO = Path(__file__).resolve().parents[1]
DEMO_SPEC = REPO / "scenarios" / "demo.toml"
DEMO_H5 = REPO / "scenarios" / "demo.h5"

FLOAT_RTOL = 1e-9
"""Float64 values: |a - b| <= FLOAT_RTOL * max|b| over the dataset (a NaN/inf must match).
Measured: a demo rebuilt with numpy's AVX-512 paths off and numba compiled for a generic CPU
differs from the committed one by 1.2e-16 relative (14 of the 97 satellite-only PEBs), and by
nothing elsewhere."""
SKYLINE_ATOL_DEG = 2e-5
"""Skyline elevations, compared as stored (float32, whose step is 7.6e-6 deg at 64-90 deg):
under three steps, far below the 5.7e-4 deg (1e-5 rad) resolution of the skyline search."""


def assert_close(name: str, a: Any, b: Any, exact: bool = False) -> None:
    """``a`` equals ``b``: exactly for integers, booleans and strings (and with ``exact``),
    else within FLOAT_RTOL of the largest magnitude, or SKYLINE_ATOL_DEG for float32."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype.kind == b.dtype.kind, (name, a.shape, b.shape)
    if exact or a.dtype.kind not in "fc":
        np.testing.assert_array_equal(a, b, err_msg=name)
    elif a.dtype == np.float32 or b.dtype == np.float32:
        np.testing.assert_allclose(a, b, rtol=0.0, atol=SKYLINE_ATOL_DEG, err_msg=name)
    else:
        finite = np.isfinite(b)
        scale = float(np.abs(b[finite]).max(initial=0.0))
        np.testing.assert_array_equal(np.isfinite(a), finite, err_msg=name)
        np.testing.assert_array_equal(a[~finite], b[~finite], err_msg=name)
        np.testing.assert_allclose(
            a[finite], b[finite], rtol=0, atol=FLOAT_RTOL * scale, err_msg=name
        )


def assert_same_scenario(a: Scenario, b: Scenario, exact: bool = False) -> None:
    """Every dataset of the scenario file, the satellites, error model and settings agree;
    skylines are compared as stored (float32)."""
    for spec in DATASETS:
        values = [functools.reduce(getattr, spec.field.split("."), s) for s in (a, b)]
        if spec.stored:
            values = [np.asarray(v).astype(spec.stored) for v in values]
        assert_close(spec.path, *values, exact=exact)
    assert a.sat_names == b.sat_names and a.errors == b.errors and a.settings == b.settings


@pytest.fixture(scope="module")
def demo() -> Scenario:
    return build.build_scenario(load_spec(DEMO_SPEC))


def test_committed_demo_is_what_the_spec_builds(demo: Scenario) -> None:
    committed = Scenario.load(DEMO_H5)
    assert_same_scenario(demo, committed)
    assert DEMO_H5.stat().st_size < 5_000_000
    assert 200 <= int(demo.roi.sum()) <= 900 and demo.roi.sum() < demo.n_receivers


def test_round_trip_build_save_load(demo: Scenario, tmp_path: Path) -> None:
    path = tmp_path / "demo.h5"
    demo.save(path)
    assert_same_scenario(demo, Scenario.load(path), exact=True)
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


def test_one_direction_masks_are_a_recorded_build_setting(demo: Scenario, tmp_path: Path) -> None:
    spec = replace(load_spec(DEMO_SPEC), skyline_sub_azimuths=1)
    one = build.build_scenario(spec)
    assert '"skyline_sub_azimuths": 1' in one.metadata["build_spec_json"]
    rx_enu = geodesy.ecef_to_enu(demo.receivers_ecef_m[:50], demo.city.origin_lla)
    direct = visibility.skyline_masks(demo.city, rx_enu, sub_azimuths=1)
    assert_close("skyline", one.skyline_el_deg[:50].astype(np.float32), direct.astype(np.float32))
    assert np.abs(one.skyline_el_deg - demo.skyline_el_deg).max() > 0.5  # the setting acts
    # a checkpoint of 10-direction masks is not resumed into a 1-direction trace
    checkpoint = tmp_path / "masks.npz"
    build._save_checkpoint(checkpoint, build._mask_key(demo.city, rx_enu, 10), direct * 0, 50)
    resumed = build.trace_masks(demo.city, rx_enu, checkpoint=checkpoint, sub_azimuths=1)
    np.testing.assert_array_equal(resumed, direct)


def test_a_damaged_checkpoint_is_traced_again(demo: Scenario, tmp_path: Path) -> None:
    rx_enu = geodesy.ecef_to_enu(demo.receivers_ecef_m[:20], demo.city.origin_lla)
    expected = build.trace_masks(demo.city, rx_enu)
    checkpoint = tmp_path / "masks.npz"
    for damage in (b"", b"garbage", b"PK\x03\x04 truncated zip"):
        checkpoint.write_bytes(damage)
        np.testing.assert_array_equal(
            build.trace_masks(demo.city, rx_enu, checkpoint=checkpoint), expected
        )
        assert not checkpoint.exists()


def test_a_checkpoint_that_cannot_be_written_is_one_clear_error(
    demo: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rx_enu = geodesy.ecef_to_enu(demo.receivers_ecef_m[:12], demo.city.origin_lla)
    monkeypatch.setattr(build, "_MASK_CHUNK", 5)
    checkpoint = tmp_path / "gone" / "masks.npz"
    with pytest.raises(DataFileError, match=r"cannot write the skyline-mask checkpoint .*gone"):
        build.trace_masks(demo.city, rx_enu, checkpoint=checkpoint)


# ----------------------------------------------------------------------------- spec files

SPEC_BASE = '[city]\nsynthetic = "calgary_like"\ncenter = [51.0, -114.0]\n'


@pytest.mark.parametrize("path", sorted((REPO / "scenarios").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_spec_loads(path: Path) -> None:
    spec = load_spec(path)  # validated, without reading any data file
    assert spec.name == path.stem and spec.validate() is spec
    for name, value in spec.input_files().items():
        assert Path(value).is_absolute(), name
        assert Path(value).parent.parent.name == "data", name  # ../shared/data/<set>/<file>


@pytest.mark.parametrize(
    ("text", "error", "pattern"),
    [
        ("[city\n", DataFileError, r"is not valid TOML \(.*line 1"),
        ('[city]\nsynthetic = "a"\nsynthetic = "b"\n', DataFileError, "is not valid TOML"),
        ("[cities]\nx = 1\n", InvalidInputError, r"unknown section or key 'cities'"),
        ("grid_spacing_m = 5.0\n", InvalidInputError, r"grid_spacing_m belongs in \[receivers\]"),
        (SPEC_BASE + "heigth_field = 'h'\n", InvalidInputError, r"heigth_field in \[city\]"),
        ("[settings]\nnworst = 3\n", InvalidInputError, r"nworst in \[settings\]"),
        ("settings = 3\n", InvalidInputError, "settings = 3 must be a section"),
        ("name = 3\n", InvalidInputError, r"name = 3 is not a string; write e\.g\. name = "),
        (
            "[receivers]\ngrid_spacing_m = 'five'\n",
            InvalidInputError,
            r'\[receivers\] grid_spacing_m = "five" is not a number; write e\.g\. '
            r"grid_spacing_m = 5\.0",
        ),
        (
            "[city]\ncenter = '51,-114'\n",
            InvalidInputError,
            r'\[city\] center = "51,-114" is not \[latitude, longitude\] in degrees; write '
            r"e\.g\. center = \[40\.7063, -74\.0093\]",
        ),
        (
            "[receivers]\nantenna_height_m = [1, 2]\n",
            InvalidInputError,
            r"antenna_height_m = \[1, 2\] is not a number",
        ),
        ("[orbits]\nnominal_gps = 1\n", InvalidInputError, "nominal_gps = 1 is not true or false"),
        ("[orbits]\ncount = 9.5\n", InvalidInputError, r"count = 9\.5 is not a whole number"),
        ("[city]\nseed = true\n", InvalidInputError, "seed = true is not a whole number"),
        (
            "[settings]\nalt_min_m = true\n",
            InvalidInputError,
            r"\[settings\] alt_min_m = true is not a number; write e\.g\. alt_min_m = 18000",
        ),
        ("[settings]\nn_worst = 'ten'\n", InvalidInputError, r'n_worst = "ten" is not a whole'),
    ],
)
def test_a_malformed_spec_file_is_one_clear_error(
    tmp_path: Path, text: str, error: type[Exception], pattern: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error) as info:
        load_spec(path)
    message = str(info.value)
    assert str(path) in message and "\n" not in message
    assert type(info.value) is error
    assert re.search(pattern, message), message


def test_a_spec_built_in_python_is_checked_like_a_file() -> None:
    base = BuildSpec(synthetic="calgary_like", center=(51.0, -114.0), nominal_gps=True)
    assert base.validate() is base and base.input_files() == {}
    for change, pattern in [
        ({"grid_spacing_m": "five"}, r'build value grid_spacing_m = "five" is not a number'),
        ({"seed": 1.0}, "build value seed = 1.0 is not a whole number"),
        ({"center": (51.0,)}, r"center = \[51\.0\] is not \[latitude, longitude\]"),
        ({"nominal_gps": "yes"}, 'nominal_gps = "yes" is not true or false'),
        ({"seed": 2**63}, "seed 9223372036854775808 is not a whole number from 0 to"),
        ({"epoch_count": 10**9}, "1000000000 epochs is more than the 100000"),
        ({"city_extent_m": float("inf")}, "city_extent_m must be a finite number > 0"),
        ({"street_spacing_m": 0.0}, "street_spacing_m must be a finite number > 0"),
    ]:
        with pytest.raises(InvalidInputError, match=pattern):
            replace(base, **change).validate()


def test_the_files_a_build_reads_must_exist(tmp_path: Path) -> None:
    tle = tmp_path / "gps.txt"
    spec = BuildSpec(synthetic="calgary_like", center=(51.0, -114.0), tle=str(tle))
    assert spec.input_files() == {"tle": str(tle)}
    with pytest.raises(DataFileError, match=f"TLE file {re.escape(str(tle))} does not exist"):
        spec.check_files()
    tle.mkdir()
    with pytest.raises(DataFileError, match="is a directory, not a file; put the file there"):
        spec.check_files()


@pytest.mark.parametrize(
    ("settings", "pattern"),
    [
        ("n_worst = 0", r"n_worst \(0\) >= 1"),
        ("n_worst = 98", "98 worst snapshots .* more than the 97 epochs"),
        ("alt_min_m = 23000.0", r"alt_min_m \(23000\.0\) < alt_max_m \(22000\.0\)"),
        ("elevation_mask_deg = 90.0", r"elevation_mask_deg \(90\.0\) in \[0, 90\)"),
        ("skyline_threshold_deg = nan", "skyline_threshold_deg` is nan, expected a finite"),
        ("peb_threshold_m = -1.0", r"peb_threshold_m \(-1\.0\) > 0"),
        ("n_min = 3\nn_max = 2", r"n_min \(3\) <= n_max \(2\)"),
    ],
)
def test_bad_settings_are_refused_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, settings: str, pattern: str
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(SPEC_BASE + "[orbits]\nnominal_gps = true\n[settings]\n" + settings + "\n")

    def no_work(*_args: object) -> None:
        raise AssertionError("the build started")

    monkeypatch.setattr(build, "_load_city", no_work)
    monkeypatch.setattr(build.orbits, "nominal_gps_positions", no_work)
    spec = load_spec(path, validate=False)
    with pytest.raises(InvalidInputError, match=pattern):
        build.build_scenario(spec)
    with pytest.raises(InvalidInputError, match=pattern):
        load_spec(path)


# ----------------------------------------------------------------------------- real data


def test_wall_street_from_nyc_footprints_and_tles(shared_data: Path) -> None:
    scn = build.build_scenario(load_spec(REPO / "scenarios" / "wallstreet.toml"))
    assert len(scn.sat_names) == 32 and scn.epochs_unix_s.size == 97
    assert scn.city.building_top_m.size == 650
    # receivers over the whole crop; the ROI rule keeps about a third, the method's size
    assert 2500 <= scn.n_receivers <= 3500 and 900 <= scn.roi.sum() <= 1000
    mean_skyline = scn.skyline_el_deg.mean(axis=1)
    np.testing.assert_array_equal(scn.roi, mean_skyline > scn.settings.skyline_threshold_deg)
    # the region centre is the ROI's centroid (pyproj on the mean ECEF), a few hundred m from
    # the crop's centre on Wall Street
    to_lla = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    lon, lat, _ = to_lla.transform(*scn.receivers_ecef_m[scn.roi].mean(axis=0))
    np.testing.assert_allclose(scn.center_lla[:2], [lat, lon], atol=1e-9)
    assert abs(scn.center_lla[0] - 40.7066) < 0.005 and abs(scn.center_lla[1] + 74.0105) < 0.005
    assert 20.0 < scn.sat_only_peb_m.min() and np.isfinite(scn.sat_only_peb_m).all()


def test_shibuya_receivers_are_the_45_surveyed_sites(shared_data: Path, tmp_path: Path) -> None:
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
    # every site is kept (moved ones too), so the ids are the file's site_id column in order
    assert scn.receiver_ids == tuple(str(site) for site in sites["site_id"])
    assert {"A11", "A12", "O08"} <= set(scn.receiver_ids)
    scn.save(tmp_path / "shibuya.h5")
    assert Scenario.load(tmp_path / "shibuya.h5").receiver_ids == scn.receiver_ids


@pytest.mark.slow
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
