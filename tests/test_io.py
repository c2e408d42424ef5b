"""Tests of hapsmodel.files (hdf5, scenario_file, scenario_schema): scenario.h5 round trip,
atomic writes, checked opening and the reader's checks."""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files import hdf5, scenario_schema
from hapsmodel.files import scenario_file as scenario_io
from hapsmodel.gnss.geodesy import lla_to_ecef
from hapsmodel.gnss.ranging import preset
from hapsmodel.scenario.scenario import CityMeshData, Scenario, Settings

N, E, S, K = 50, 97, 24, 10
ARRAY_FIELDS = (
    "receivers_lla",
    "receivers_ecef_m",
    "roi",
    "center_lla",
    "epochs_unix_s",
    "worst_epochs",
    "sat_only_peb_m",
    "sat_ecef_m",
)
CITY_ARRAYS = ("vertices_enu_m", "faces", "face_building", "building_top_m")


def _box_mesh(offset_m: float, height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and the 12 triangles of a 10 m x 10 m box of ``height_m`` at east ``offset_m``."""
    vertices = np.array(
        [[x + offset_m, y, z] for z in (0.0, height_m) for y in (0, 10) for x in (0, 10)]
    )
    faces = np.array(
        [
            [0, 1, 3], [0, 3, 2], [4, 5, 7], [4, 7, 6],
            [0, 1, 5], [0, 5, 4], [2, 3, 7], [2, 7, 6],
            [0, 2, 6], [0, 6, 4], [1, 3, 7], [1, 7, 5],
        ]
    )  # fmt: skip
    return vertices.astype(float), faces


@pytest.fixture
def scenario() -> Scenario:
    """A small random (seeded) but schema-valid scenario."""
    rng = np.random.default_rng(20240611)
    lla = np.column_stack(
        [rng.uniform(48.85, 48.87, N), rng.uniform(2.33, 2.36, N), rng.uniform(30.0, 60.0, N)]
    )
    skyline = rng.uniform(0.0, 90.0, (N, 360))
    skyline[0, :3] = [0.0, 90.0, 1.0 / 3.0]
    roi = rng.random(N) < 0.4
    peb_m = rng.uniform(2.0, 40.0, E)
    peb_m[17] = np.inf
    verts_a, faces_a = _box_mesh(0.0, 25.0)
    verts_b, faces_b = _box_mesh(30.0, 42.5)
    city = CityMeshData(
        vertices_enu_m=np.vstack([verts_a, verts_b]),
        faces=np.vstack([faces_a, faces_b + len(verts_a)]),
        face_building=np.repeat([0, 1], 12),
        building_top_m=np.array([25.0, 42.5]),
        origin_lla=(48.86, 2.345, 35.0),
        source="synthetic:test",
    )
    return Scenario(
        receivers_lla=lla,
        receivers_ecef_m=lla_to_ecef(lla[:, 0], lla[:, 1], lla[:, 2]),
        skyline_el_deg=skyline,
        roi=roi,
        center_lla=lla[roi].mean(axis=0),
        epochs_unix_s=1.7e9 + 900.0 * np.arange(E),
        worst_epochs=np.argsort(-peb_m, kind="stable")[:K],
        sat_only_peb_m=peb_m,
        sat_ecef_m=rng.normal(0.0, 2.66e7, (E, S, 3)),
        sat_names=(*(f"GPS BIIF-{i} (PRN {i + 1:02d})" for i in range(S - 1)), "Ω-π"),
        city=city,
        errors=preset("baseline"),
        settings=Settings(n_max=6, peb_threshold_m=15.5, alt_min_m=17_500.0),
        metadata={"spec": "paris.toml", "receivers": N, "spacing_m": 2.5, "synthetic": True},
    )


@pytest.fixture
def scenario_file(tmp_path: Path, scenario: Scenario) -> Path:
    path = tmp_path / "scenario.h5"
    scenario_io.write_scenario(scenario, path)
    return path


# --------------------------------------------------------------------------- round trip


def test_round_trip_is_exact(scenario: Scenario, scenario_file: Path) -> None:
    loaded = Scenario.load(scenario_file)
    for name in ARRAY_FIELDS:
        original, read = getattr(scenario, name), getattr(loaded, name)
        np.testing.assert_array_equal(read, original, err_msg=name)
        assert read.dtype == np.asarray(original).dtype, name
    for name in CITY_ARRAYS:
        np.testing.assert_array_equal(getattr(loaded.city, name), getattr(scenario.city, name))
    assert loaded.skyline_el_deg.dtype == np.float64
    np.testing.assert_array_equal(loaded.skyline_el_deg, scenario.skyline_el_deg.astype(np.float32))
    np.testing.assert_allclose(loaded.skyline_el_deg, scenario.skyline_el_deg, atol=4e-6, rtol=0)
    assert loaded.roi.dtype == np.bool_
    assert loaded.sat_only_peb_m[17] == np.inf
    assert loaded.sat_names == scenario.sat_names
    assert all(type(name) is str for name in loaded.sat_names)
    assert loaded.receiver_ids == scenario.receiver_ids
    assert all(type(name) is str for name in loaded.receiver_ids)
    assert loaded.city.origin_lla == scenario.city.origin_lla
    assert loaded.city.source == scenario.city.source
    assert loaded.errors == scenario.errors
    assert loaded.settings == scenario.settings
    assert loaded.metadata == scenario.metadata
    assert list(loaded.metadata) == list(scenario.metadata)
    assert [type(v) for v in loaded.metadata.values()] == [str, int, float, bool]


def test_load_and_save_methods_use_the_scenario_file(tmp_path: Path, scenario: Scenario) -> None:
    path = tmp_path / "via_methods.h5"
    scenario.save(path)
    np.testing.assert_array_equal(Scenario.load(path).sat_ecef_m, scenario.sat_ecef_m)
    fields_read = scenario_io.read_scenario_fields(path)
    assert set(fields_read) == {field.name for field in fields(Scenario)}
    assert set(fields_read["city"]) == {field.name for field in fields(CityMeshData)}
    np.testing.assert_array_equal(fields_read["sat_ecef_m"], scenario.sat_ecef_m)
    assert Settings(**fields_read["settings"]) == scenario.settings  # the file layer: plain values


def test_file_is_small(scenario_file: Path) -> None:
    assert scenario_file.stat().st_size < 1_000_000


def test_read_arrays_are_read_only(scenario_file: Path) -> None:
    loaded = Scenario.load(scenario_file)
    arrays = [getattr(loaded, name) for name in (*ARRAY_FIELDS, "skyline_el_deg")]
    arrays += [getattr(loaded.city, name) for name in CITY_ARRAYS]
    for array in arrays:
        assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        loaded.receivers_lla[0, 0] = 0.0


def test_layout_matches_the_documented_schema(scenario: Scenario, scenario_file: Path) -> None:
    with h5py.File(scenario_file, "r") as h5:
        assert h5.attrs["schema_version"] == scenario_io.SCENARIO_SCHEMA_VERSION == 3
        assert scenario_io.READABLE_SCENARIO_SCHEMA_VERSIONS == (1, 2, 3)
        assert h5.attrs["kind"] == scenario_io.SCENARIO_KIND == "hapsmodel-scenario"
        assert isinstance(h5.attrs["hapsmodel_version"], str)
        skyline = h5["/receivers/skyline_el_deg"]
        assert skyline.dtype == np.float32
        assert (skyline.compression, skyline.compression_opts, skyline.shuffle) == ("gzip", 4, True)
        assert skyline.chunks is not None
        assert skyline.attrs["units"] == "deg"
        assert h5["/receivers/lla"].attrs["units"] == "deg, deg, m"
        assert h5["/epochs/unix_s"].attrs["units"] == "s"
        assert h5["/epochs/worst"].dtype == np.int64
        for path in ("/city/vertices_enu_m", "/city/faces", "/city/face_building"):
            assert h5[path].compression == "gzip", path
        for spec in scenario_schema.DATASETS:
            assert isinstance(h5.get(spec.path), h5py.Dataset), spec.path
            assert h5[spec.path].attrs.get("units", "") == spec.units, spec.path
            assert (h5[spec.path].compression == "gzip") == spec.compress, spec.path
        assert h5["/satellites/names"].asstr()[0] == scenario.sat_names[0]
        assert h5["/receivers/id"].asstr()[N - 1] == scenario.receiver_ids[N - 1] == "rx000049"
        assert h5["/city"].attrs["source"] == "synthetic:test"
        np.testing.assert_array_equal(h5["/city"].attrs["origin_lla"], scenario.city.origin_lla)
        expected = scenario.errors.to_dict() | scenario.errors.information_weights().to_dict()
        assert set(h5["/errors"].attrs) == set(expected) == set(scenario_schema.ERROR_ATTRS)
        np.testing.assert_array_equal(h5["/errors"].attrs["sat_nlos_means_m"], [20, 40, 120])
        assert set(h5["/settings"].attrs) == {field.name for field in fields(Settings)}
        assert dict(h5["/metadata"].attrs) == scenario.metadata


def test_overwrite_replaces_the_file(tmp_path: Path, scenario: Scenario) -> None:
    path = tmp_path / "s.h5"
    scenario_io.write_scenario(scenario, path)
    scenario_io.write_scenario(replace(scenario, metadata={"second": 2}), path)
    assert Scenario.load(path).metadata == {"second": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.h5"]


def test_empty_city_and_no_satellites_round_trip(tmp_path: Path, scenario: Scenario) -> None:
    empty_city = CityMeshData(
        np.zeros((0, 3)), np.zeros((0, 3), int), np.zeros(0, int), np.zeros(0), (0.0, 0.0, 0.0), ""
    )
    bare = replace(
        scenario, city=empty_city, sat_ecef_m=np.zeros((E, 0, 3)), sat_names=(), sat_systems=()
    )
    scenario_io.write_scenario(bare, tmp_path / "bare.h5")
    loaded = Scenario.load(tmp_path / "bare.h5")
    assert loaded.city.faces.shape == (0, 3)
    assert loaded.sat_names == ()
    assert loaded.sat_ecef_m.shape == (E, 0, 3)


# --------------------------------------------------------------------------- atomic writes


def _fail_on(path: str) -> Callable[..., None]:
    real = scenario_io._write_dataset

    def write_dataset(h5: h5py.File, spec: scenario_schema.DatasetSpec, array: np.ndarray) -> None:
        if spec.path == path:
            raise RuntimeError("disk on fire")
        real(h5, spec, array)

    return write_dataset


def test_failed_write_keeps_the_previous_file(
    monkeypatch: pytest.MonkeyPatch, scenario_file: Path, scenario: Scenario
) -> None:
    before = scenario_file.read_bytes()
    monkeypatch.setattr(scenario_io, "_write_dataset", _fail_on("/satellites/ecef_m"))
    with pytest.raises(RuntimeError, match="disk on fire"):
        scenario_io.write_scenario(replace(scenario, metadata={"new": 1}), scenario_file)
    assert scenario_file.read_bytes() == before
    assert [p.name for p in scenario_file.parent.iterdir()] == [scenario_file.name]
    assert Scenario.load(scenario_file).metadata == scenario.metadata


def test_failed_write_to_a_new_path_leaves_nothing(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, scenario: Scenario
) -> None:
    monkeypatch.setattr(scenario_io, "_write_dataset", _fail_on("/city/faces"))
    with pytest.raises(RuntimeError):
        scenario_io.write_scenario(scenario, tmp_path / "new.h5")
    assert list(tmp_path.iterdir()) == []


def test_interrupt_in_writer_removes_the_temp_file(tmp_path: Path) -> None:
    def writer(h5: h5py.File) -> None:
        h5.create_dataset("x", data=np.arange(10))
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        hdf5.atomic_write(tmp_path / "x.h5", writer)
    assert list(tmp_path.iterdir()) == []


def test_file_system_error_in_writer_is_a_data_file_error(tmp_path: Path) -> None:
    def writer(h5: h5py.File) -> None:
        raise OSError(28, "No space left on device")

    with pytest.raises(DataFileError, match=r"cannot write .*x.h5: .*No space left.*free space"):
        hdf5.atomic_write(tmp_path / "x.h5", writer)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
def test_new_file_gets_the_umask_permissions(tmp_path: Path, scenario: Scenario) -> None:
    old_umask = os.umask(0o022)
    try:
        scenario_io.write_scenario(scenario, tmp_path / "s.h5")
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE((tmp_path / "s.h5").stat().st_mode) == 0o644


def test_atomic_write_and_read_kind(tmp_path: Path) -> None:
    path = tmp_path / "result.h5"
    hdf5.atomic_write(path, lambda h5: h5.attrs.create("kind", "hapsmodel-result"))
    assert hdf5.read_kind(path) == "hapsmodel-result"


def test_atomic_write_into_a_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="does not exist; create it first"):
        hdf5.atomic_write(tmp_path / "nope" / "x.h5", lambda h5: None)


def test_read_kind_of_a_scenario(scenario_file: Path) -> None:
    assert hdf5.read_kind(scenario_file) == scenario_io.SCENARIO_KIND


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: None, "does not exist"),
        (lambda p: p.write_text("lat,lon\n1,2\n"), "is not an HDF5 file"),
        (lambda p: h5py.File(p, "w").close(), "not a hapsmodel file"),
    ],
)
def test_read_kind_errors(tmp_path: Path, make: Callable[[Path], None], message: str) -> None:
    path = tmp_path / "file.h5"
    make(path)
    with pytest.raises(DataFileError, match=message):
        hdf5.read_kind(path)


# --------------------------------------------------------------------------- write-side checks


def test_write_rejects_bad_metadata(tmp_path: Path, scenario: Scenario) -> None:
    bad = replace(scenario, metadata={"spec": {"nested": 1}})
    with pytest.raises(InvalidInputError, match=r"`spec` holds a dict.*str, int, float or bool"):
        scenario_io.write_scenario(bad, tmp_path / "s.h5")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"skyline_el_deg": np.full((N, 360), 120.0)}, "skyline_el_deg is 120"),
        ({"skyline_el_deg": np.zeros((N, 180))}, r"expected \(N, 360\)"),
        ({"sat_names": ("a", "b")}, "with S = 2"),
        ({"settings": Settings(n_min=5, n_max=3)}, r"n_min \(5\) <= n_max \(3\)"),
        ({"worst_epochs": np.array([0.0, 1.0])}, "expected integers"),
        ({"roi": np.zeros(N, bool)}, "/receivers/roi selects no receiver"),
    ],
)
def test_write_rejects_content_the_reader_would_refuse(
    tmp_path: Path, scenario: Scenario, change: dict, message: str
) -> None:
    with pytest.raises(InvalidInputError, match=message):
        scenario_io.write_scenario(replace(scenario, **change), tmp_path / "s.h5")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- reader checks


def _replace_dataset(path: str, data: object) -> Callable[[h5py.File], None]:
    def edit(h5: h5py.File) -> None:
        del h5[path]
        h5.create_dataset(path, data=data)

    return edit


def _set_element(path: str, index: tuple[int, ...], value: float) -> Callable[[h5py.File], None]:
    def edit(h5: h5py.File) -> None:
        h5[path][index] = value

    return edit


def _set_attr(group: str, name: str, value: object) -> Callable[[h5py.File], None]:
    def edit(h5: h5py.File) -> None:
        h5[group].attrs[name] = value

    return edit


def _delete(path: str, attr: str | None = None) -> Callable[[h5py.File], None]:
    def edit(h5: h5py.File) -> None:
        if attr is None:
            del h5[path]
        else:
            del h5[path].attrs[attr]

    return edit


EDITS = {
    "schema version 99": (
        _set_attr("/", "schema_version", 99),
        r"schema version 99, but hapsmodel .* reads scenario schema version\(s\) 1, 2, 3 only; "
        "upgrade",
    ),
    "schema version 0": (
        _set_attr("/", "schema_version", 0),
        r"schema version 0, but hapsmodel .* version\(s\) 1, 2, 3 only; rebuild it with `hapsmodel "
        r"build` with this version of hapsmodel",
    ),
    "schema version is text": (_set_attr("/", "schema_version", "1"), "non-integer"),
    "result file": (_set_attr("/", "kind", "hapsmodel-result"), "'hapsmodel-result' file, not"),
    "no schema version": (_delete("/", "schema_version"), "no root attribute `schema_version`"),
    "missing dataset": (
        _delete("/receivers/skyline_el_deg"),
        "dataset /receivers/skyline_el_deg is missing",
    ),
    "missing group": (_delete("/settings"), "group /settings is missing"),
    "missing settings attribute": (
        _delete("/settings", "n_worst"),
        "attribute `n_worst` of /settings is missing",
    ),
    "missing errors attribute": (
        _delete("/errors", "haps_nlos_weights"),
        "attribute `haps_nlos_weights` of /errors is missing",
    ),
    "missing city attribute": (
        _delete("/city", "origin_lla"),
        "attribute `origin_lla` of /city is missing",
    ),
    "skyline not 360 bins": (
        _replace_dataset("/receivers/skyline_el_deg", np.zeros((N, 359))),
        r"skyline_el_deg has shape \(50, 359\), expected \(N, 360\)",
    ),
    "ecef rows differ": (
        _replace_dataset("/receivers/ecef_m", np.zeros((N - 1, 3))),
        r"ecef_m has shape \(49, 3\), expected \(N, 3\) with N = 50 as in /receivers/lla",
    ),
    "sat ecef not (E,S,3)": (
        _replace_dataset("/satellites/ecef_m", np.zeros((E, S + 1, 3))),
        r"/satellites/ecef_m has shape \(97, 25, 3\), expected \(E, S, 3\) with S = 24",
    ),
    "lla is text": (
        _replace_dataset("/receivers/lla", np.array([["a", "b", "c"]] * N, dtype="S1")),
        "dataset /receivers/lla holds strings, expected real numbers",
    ),
    "lla is complex": (
        _replace_dataset("/receivers/lla", np.zeros((N, 3), complex)),
        "/receivers/lla has dtype complex128, expected real numbers",
    ),
    "lla is variable-length text": (
        _replace_dataset("/receivers/lla", ["x"] * N),
        "/receivers/lla holds strings",
    ),
    "worst is float": (
        _replace_dataset("/epochs/worst", np.zeros(K)),
        "/epochs/worst has dtype float64, expected integers",
    ),
    "NaN in lla": (
        _set_element("/receivers/lla", (3, 1), np.nan),
        r"/receivers/lla holds nan at index \(3, 1\); values must be finite",
    ),
    "inf in ecef": (_set_element("/receivers/ecef_m", (0, 2), np.inf), "holds inf"),
    "NaN in peb": (
        _set_element("/epochs/sat_only_peb_m", (4,), np.nan),
        r"sat_only_peb_m holds nan at index 4; NaN is not allowed \(\+inf is\)",
    ),
    "negative peb": (_set_element("/epochs/sat_only_peb_m", (4,), -1.0), "outside"),
    "latitude 95": (
        _set_element("/receivers/lla", (7, 0), 95.0),
        r"/receivers/lla latitude \(column 0\) is 95 at index 7, outside \[-90, 90\]",
    ),
    "longitude 200": (_set_element("/roi/center_lla", (1,), 200.0), "longitude"),
    "skyline 120": (
        _set_element("/receivers/skyline_el_deg", (2, 45), 120.0),
        r"skyline_el_deg is 120 at index \(2, 45\), outside \[0, 90\]",
    ),
    "negative skyline": (_set_element("/receivers/skyline_el_deg", (2, 45), -1.0), "outside"),
    "worst index out of range": (
        _set_element("/epochs/worst", (0,), E),
        r"/epochs/worst holds index 97 at position 0, but /epochs/unix_s has 97 rows "
        r"\(valid indices 0 to 96\)",
    ),
    "face index out of range": (
        _set_element("/city/faces", (5, 2), 16),
        r"/city/faces holds index 16 at position \(5, 2\), but /city/vertices_enu_m has 16 rows",
    ),
    "face building out of range": (
        _set_element("/city/face_building", (0,), -1),
        "/city/face_building holds index -1",
    ),
    "roi of 2": (
        _replace_dataset("/receivers/roi", np.full(N, 2, np.uint8)),
        r"/receivers/roi is 2 at index 0, outside \[0, 1\]",
    ),
    "empty roi": (
        _replace_dataset("/receivers/roi", np.zeros(N, bool)),
        r"/receivers/roi selects no receiver: .* skyline_threshold_deg = 50 deg",
    ),
    "altitudes swapped": (
        _set_attr("/settings", "alt_min_m", 30_000.0),
        r"alt_min_m \(30000.0\) < alt_max_m \(22000.0\)",
    ),
    "n_min above n_max": (_set_attr("/settings", "n_min", 9), r"n_min \(9\) <= n_max \(6\)"),
    "mask of 90": (_set_attr("/settings", "elevation_mask_deg", 90.0), r"in \[0, 90\)"),
    "float n_max": (_set_attr("/settings", "n_max", 6.0), "`n_max` is 6.0, expected an integer"),
    "bad error model": (
        _set_attr("/errors", "sat_los_std_m", -3.0),
        "not a valid error model: std_m must be > 0",
    ),
    "psi inconsistent": (
        _set_attr("/errors", "psi_sat_los_per_m2", 0.5),
        "`psi_sat_los_per_m2` of /errors is 0.5 but the stored error model gives 0.01",
    ),
    "array metadata": (
        _set_attr("/metadata", "spec", np.arange(3)),
        "/metadata `spec` holds a ndarray",
    ),
    "names not strings": (
        _replace_dataset("/satellites/names", np.arange(S)),
        "/satellites/names has dtype int64, expected UTF-8 strings",
    ),
    "no receiver ids in a v2 file": (
        _delete("/receivers/id"),
        "dataset /receivers/id is missing",
    ),
    "receiver ids repeated": (
        _replace_dataset("/receivers/id", ["A01", "A02"] * (N // 2)),
        r"/receivers/id repeats the id 'A01' \(25 times; 2 ids repeated\); every receiver",
    ),
    "receiver id empty": (
        _replace_dataset("/receivers/id", [f"s{i}" for i in range(N - 1)] + [""]),
        "/receivers/id holds '' at index 49; ids must be non-empty",
    ),
    "receiver id padded": (
        _replace_dataset("/receivers/id", [f"s{i}" for i in range(N - 1)] + [" s49"]),
        "/receivers/id holds ' s49' at index 49; ids must be non-empty, without leading",
    ),
    "receiver ids one short": (
        _replace_dataset("/receivers/id", [f"s{i}" for i in range(N - 1)]),
        r"/receivers/id has shape \(49,\), expected \(N\) with N = 50 as in /receivers/lla",
    ),
}


@pytest.mark.parametrize("case", list(EDITS))
def test_reader_rejects_damaged_content(scenario_file: Path, case: str) -> None:
    edit, message = EDITS[case]
    with h5py.File(scenario_file, "r+") as h5:
        edit(h5)
    with pytest.raises(DataFileError, match=message) as caught:
        Scenario.load(scenario_file)
    text = str(caught.value)
    assert str(scenario_file) in text
    assert "\n" not in text


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.h5"
    with pytest.raises(DataFileError, match=r"absent.h5 does not exist; check the path"):
        Scenario.load(path)


def test_directory_instead_of_file(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="is a directory"):
        Scenario.load(tmp_path)


def test_text_file_renamed_h5(tmp_path: Path) -> None:
    path = tmp_path / "scenario.h5"
    path.write_text("this is not HDF5\n" * 10)
    with pytest.raises(DataFileError, match=r"scenario.h5 is not an HDF5 file"):
        Scenario.load(path)


def test_truncated_file(tmp_path: Path, scenario_file: Path) -> None:
    data = scenario_file.read_bytes()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataFileError, match=r"truncated.h5 is truncated or corrupted"):
        Scenario.load(truncated)
    with pytest.raises(DataFileError, match="truncated or corrupted"):
        hdf5.read_kind(truncated)


def test_foreign_hdf5_file(tmp_path: Path) -> None:
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as h5:
        h5.create_dataset("temperature", data=np.arange(5.0))
        h5.attrs["kind"] = "weather-station"
    with pytest.raises(
        DataFileError,
        match=r"not a hapsmodel scenario file .*; rebuild it with `hapsmodel build`",
    ):
        Scenario.load(path)


def test_open_file_checks_the_type_and_names_format_errors(scenario_file: Path) -> None:
    with hdf5.open_file(scenario_file, scenario_io.SCENARIO_FILE) as h5:
        assert hdf5.text(hdf5.attr(h5, "kind"), "kind") == "hapsmodel-scenario"
    with (
        pytest.raises(
            DataFileError,
            match=r"scenario file .*scenario.h5: group /nope is missing; the file is damaged or "
            r"was not written by hapsmodel; rebuild it with `hapsmodel build`",
        ),
        hdf5.open_file(scenario_file, scenario_io.SCENARIO_FILE) as h5,
    ):
        hdf5.group(h5, "/nope")
    result_type = hdf5.FileType("hapsmodel-result", "result file", (2,), "run it again")
    with (
        pytest.raises(
            DataFileError,
            match=r"is a 'hapsmodel-scenario' file, not a result file \('hapsmodel-result'\); "
            r"pass a result file",
        ),
        hdf5.open_file(scenario_file, result_type),
    ):
        pytest.fail("the body must not run for a file of another kind")


def test_file_sha256_is_the_digest_of_the_bytes(tmp_path: Path, scenario_file: Path) -> None:
    expected = hashlib.sha256(scenario_file.read_bytes()).hexdigest()
    assert hdf5.file_sha256(scenario_file) == expected and len(expected) == 64
    with pytest.raises(DataFileError, match=r"cannot read .*absent.h5 to fingerprint it"):
        hdf5.file_sha256(tmp_path / "absent.h5")


def test_copy_of_a_valid_file_reads(tmp_path: Path, scenario_file: Path) -> None:
    copy = tmp_path / "copy.h5"
    shutil.copyfile(scenario_file, copy)
    assert Scenario.load(copy).n_receivers == N


def test_the_settings_attributes_are_the_settings_fields() -> None:
    """The file layer knows /settings by name and kind; the scenario's Settings by its fields:
    the two lists are the same."""
    kinds = {f.name: type(f.default) for f in fields(Settings)}
    assert kinds == scenario_schema.SETTINGS_ATTRIBUTES
