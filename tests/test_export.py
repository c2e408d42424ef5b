"""``hapsmodel export`` and ``Result.to_dataframe`` end to end on one tiny solve of the demo.

Positions are checked against the result file read with h5py and converted to geodetic
coordinates with pyproj (not hapsmodel's geodesy); the per-receiver PEB against a
PlacementProblem rebuilt here from the file's recorded settings; GeoJSON against RFC 7946 by
a hand-written validator (itself tested on broken documents), KML by parsing it back with
xml.etree.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import h5py
import matplotlib as mpl
import numpy as np
import pyproj
import pytest
from matplotlib.colors import to_hex

from hapsmodel import PlacementProblem, Scenario
from hapsmodel.cli import main
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss.ranging import ErrorPreset
from hapsmodel.results.result import Result

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
KML = "{http://www.opengis.net/kml/2.2}"
SOLVER = "asdnsga2"
TOL_DEG = 1e-6


def _run(capsys: pytest.CaptureFixture[str], *args: Any) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def _main(*args: Any) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    assert exit_info.value.code == 0, args


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a tiny two-solver solve of the demo and every format of it exported
    with --all-counts."""
    folder = tmp_path_factory.mktemp("export")
    run = folder / "run.h5"
    _main(
        "solve",
        DEMO_H5,
        "--solver",
        SOLVER,
        "--solver",
        "mopso",
        "--generations",
        2,
        "--pop-size",
        8,
        "-o",
        run,
    )
    for fmt in ("geojson", "kml", "czml", "csv"):
        _main("export", run, "--scenario", DEMO_H5, "--all-counts", "-o", folder / f"all.{fmt}")
    return folder


@pytest.fixture(scope="module")
def stored(work: Path) -> dict[str, Any]:
    """The solver's Pareto set and the run's problem settings, read with h5py."""
    with h5py.File(work / "run.h5", "r") as f:
        pareto = f[SOLVER]["pareto"]
        out = {key: pareto[key][()] for key in ("count", "avg_peb_m", "ecef_m", "alt_m")}
        out["elite_index"] = int(f[SOLVER]["elite"].attrs["index"])
        out["problem"] = json.loads(f.attrs["problem"])
    to_lla = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    ecef = out["ecef_m"]
    lon, lat, h = to_lla.transform(ecef[..., 0], ecef[..., 1], ecef[..., 2])
    out |= {"lon_deg": np.asarray(lon), "lat_deg": np.asarray(lat), "h_m": np.asarray(h)}
    return out


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return Scenario.load(DEMO_H5)


@functools.cache
def _geojson(path: Path) -> dict[str, Any]:
    """A written GeoJSON file, parsed once (tests only read it)."""
    return json.loads(path.read_text())


@functools.cache
def _kml(path: Path) -> ET.Element:
    """A written KML file's root element, parsed once."""
    return ET.parse(path).getroot()


def _features(doc: dict[str, Any], kind: str) -> list[dict[str, Any]]:
    return [f for f in doc["features"] if f["properties"]["kind"] == kind]


# --------------------------------------------------------------------------- RFC 7946


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def rfc7946_problems(doc: Any) -> list[str]:
    """What breaks RFC 7946 in a FeatureCollection of Points (empty = valid)."""
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        return ["not a FeatureCollection object"]
    problems = ["has a crs member (removed in RFC 7946)"] if "crs" in doc else []
    if not isinstance(doc.get("features"), list):
        return [*problems, "features is not an array"]
    for i, feature in enumerate(doc["features"]):
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            problems.append(f"feature {i} is not a Feature")
            continue
        if "crs" in feature or not isinstance(feature.get("properties", 0), dict | None):
            problems.append(f"feature {i}: crs member or properties not an object/null")
        geometry = feature.get("geometry")
        if not isinstance(geometry, dict) or geometry.get("type") != "Point":
            problems.append(f"feature {i}: geometry is not a Point")
            continue
        position = geometry.get("coordinates")
        if not (isinstance(position, list) and 2 <= len(position) <= 3):
            problems.append(f"feature {i}: a position is an array of 2 or 3 numbers")
        elif not all(_is_number(v) for v in position):
            problems.append(f"feature {i}: a position holds non-numbers")
        elif not (-180 <= position[0] <= 180 and -90 <= position[1] <= 90):
            problems.append(f"feature {i}: longitude then latitude, in range")
    return problems


def test_the_rfc7946_validator_rejects_broken_documents() -> None:
    good = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [-74.0, 40.7, 5.0]},
                "properties": {},
            }
        ],
    }
    assert rfc7946_problems(good) == []
    feature = good["features"][0]

    def at(position: list[Any]) -> dict[str, Any]:
        geometry = {"type": "Point", "coordinates": position}
        return good | {"features": [feature | {"geometry": geometry}]}

    broken = [
        good | {"crs": {"type": "name"}},
        good | {"type": "Feature"},
        good | {"features": [{"type": "Feature", "geometry": feature["geometry"]}]},
        at([40.7, -174.0]),  # lat, lon swapped
        at([1.0, 2.0, 3.0, 4.0]),
        at([1.0, "2"]),
    ]
    assert all(len(rfc7946_problems(doc)) == 1 for doc in broken)


def test_geojson_follows_rfc7946_and_names_its_height(work: Path) -> None:
    doc = _geojson(work / "all.geojson")
    assert rfc7946_problems(doc) == []
    assert "ellipsoid" in doc["hapsmodel"]["altitude"]
    assert doc["hapsmodel"]["solver"] == SOLVER and doc["hapsmodel"]["scenario_file"] == "demo.h5"
    kinds = {f["properties"]["kind"] for f in doc["features"]}
    assert kinds == {"haps", "receiver", "center"}
    assert all(len(f["geometry"]["coordinates"]) == 3 for f in doc["features"])


def test_geojson_matches_a_json_schema_too(work: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    position = {"type": "array", "minItems": 2, "maxItems": 3, "items": {"type": "number"}}
    schema = {
        "type": "object",
        "required": ["type", "features"],
        "not": {"required": ["crs"]},
        "properties": {
            "type": {"const": "FeatureCollection"},
            "features": {
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["type", "geometry", "properties"],
                    "properties": {
                        "type": {"const": "Feature"},
                        "properties": {"type": ["object", "null"]},
                        "geometry": {
                            "type": "object",
                            "required": ["type", "coordinates"],
                            "properties": {"type": {"const": "Point"}, "coordinates": position},
                        },
                    },
                },
            },
        },
    }
    jsonschema.validate(_geojson(work / "all.geojson"), schema)


# --------------------------------------------------------------------------- positions


def _check_haps(stored: dict[str, Any], member: int, k: int, lon: float, lat: float, h: float):
    assert abs(lon - stored["lon_deg"][member, k]) < TOL_DEG
    assert abs(lat - stored["lat_deg"][member, k]) < TOL_DEG
    assert abs(h - stored["h_m"][member, k]) < 1e-3
    assert abs(h - stored["alt_m"][member, k]) < 1e-3


def test_geojson_positions_are_the_result_files(work: Path, stored: dict[str, Any]) -> None:
    doc = _geojson(work / "all.geojson")
    haps = _features(doc, "haps")
    assert len(haps) == int(stored["count"].sum())
    seen = set()
    for feature in haps:
        p = feature["properties"]
        member, k = p["member_index"], p["haps_index"]
        assert p["count"] == stored["count"][member]
        assert p["avg_peb_m"] == stored["avg_peb_m"][member]
        assert p["elite"] == (member == stored["elite_index"])
        _check_haps(stored, member, k, *feature["geometry"]["coordinates"])
        seen.add((member, k))
    assert seen == {(m, k) for m, n in enumerate(stored["count"]) for k in range(n)}


def test_receivers_and_center_are_the_scenarios(work: Path, scenario: Scenario) -> None:
    doc = _geojson(work / "all.geojson")
    roi = scenario.roi_indices
    receivers = _features(doc, "receiver")
    first = [f for f in receivers if f["properties"]["member_index"] == 0]
    assert [f["properties"]["receiver_id"] for f in first] == [
        scenario.receiver_ids[i] for i in roi
    ]
    lon_lat = np.array([f["geometry"]["coordinates"][:2] for f in first])
    np.testing.assert_allclose(lon_lat, scenario.receivers_lla[roi][:, [1, 0]], atol=1e-12)
    (center,) = _features(doc, "center")
    lat, lon, h = scenario.center_lla
    np.testing.assert_allclose(center["geometry"]["coordinates"], [lon, lat, h], atol=1e-12)


def test_kml_parses_and_holds_the_result_files_positions(
    work: Path, stored: dict[str, Any], scenario: Scenario
) -> None:
    root = _kml(work / "all.kml")
    assert root.tag == f"{KML}kml"
    document = root.find(f"{KML}Document")
    styles = {s.get("id"): s for s in document.findall(f"{KML}Style")}
    assert {"haps", "center", "peb00", "peb31"} <= set(styles)
    assert all(len(s.find(f".//{KML}color").text) == 8 for s in styles.values())
    folders = document.findall(f"{KML}Folder")
    assert len(folders) == len(stored["count"]) + 1  # one per member, then the center
    n_haps = n_receivers = 0
    for folder in folders[:-1]:
        haps_folder, receiver_folder = folder.findall(f"{KML}Folder")
        for mark in haps_folder.findall(f"{KML}Placemark"):
            data = {d.get("name"): d.find(f"{KML}value").text for d in mark.iter(f"{KML}Data")}
            point = mark.find(f"{KML}Point")
            assert point.find(f"{KML}altitudeMode").text == "absolute"
            assert point.find(f"{KML}extrude").text == "1"
            lon, lat, h = map(float, point.find(f"{KML}coordinates").text.split(","))
            _check_haps(stored, int(data["member_index"]), int(data["haps_index"]), lon, lat, h)
            n_haps += 1
        for mark in receiver_folder.findall(f"{KML}Placemark"):
            assert mark.find(f".//{KML}altitudeMode").text == "clampToGround"
            assert mark.find(f"{KML}styleUrl").text.lstrip("#") in styles
            n_receivers += 1
    assert n_haps == int(stored["count"].sum())
    assert n_receivers == len(stored["count"]) * scenario.roi.sum()


def test_kml_receiver_styles_step_with_the_peb(work: Path) -> None:
    scale = _geojson(work / "all.geojson")["hapsmodel"]["peb_colors"]  # the same plan's scale
    root = _kml(work / "all.kml")
    pairs = []
    for mark in root.iter(f"{KML}Placemark"):
        data = {d.get("name"): d.find(f"{KML}value").text for d in mark.iter(f"{KML}Data")}
        if data["kind"] == "receiver":
            pairs.append((float(data["peb_m"]), int(mark.find(f"{KML}styleUrl").text[4:])))
    peb_m, step = np.array(pairs).T
    t = (peb_m - scale["vmin_m"]) / (scale["vmax_m"] - scale["vmin_m"])
    np.testing.assert_array_equal(step, np.round(t * 31))
    assert step.min() == 0 and len(set(step)) > 10  # the lowest PEB is green, many steps used


def test_czml_structure_and_positions(work: Path, stored: dict[str, Any]) -> None:
    packets = json.loads((work / "all.czml").read_text())
    assert packets[0]["id"] == "document" and packets[0]["version"] == "1.0"
    ids = [p["id"] for p in packets]
    assert len(set(ids)) == len(ids)
    assert all(p["parent"] in ids for p in packets if "parent" in p)
    haps = [p for p in packets if p.get("properties", {}).get("kind") == "haps"]
    assert len(haps) == int(stored["count"].sum())
    for packet in haps:
        assert packet["label"]["text"] == f"HAPS {packet['properties']['haps_index'] + 1}"
        member, k = packet["properties"]["member_index"], packet["properties"]["haps_index"]
        _check_haps(stored, member, k, *packet["position"]["cartographicDegrees"])
    receivers = [p for p in packets if p.get("properties", {}).get("kind") == "receiver"]
    rgba = np.array([p["point"]["color"]["rgba"] for p in receivers])
    assert rgba.shape == (len(receivers), 4) and rgba.min() >= 0 and rgba.max() <= 255
    assert len({tuple(c) for c in rgba}) > 10  # coloured by PEB, not one colour


def test_csv_reads_back_as_the_geojson(work: Path, stored: dict[str, Any]) -> None:
    with (work / "all.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    kinds = [row["kind"] for row in rows]
    doc = _geojson(work / "all.geojson")
    assert kinds.count("haps") == int(stored["count"].sum())
    assert kinds.count("receiver") == len(_features(doc, "receiver"))
    assert kinds.count("center") == 1
    for row, feature in zip(rows, doc["features"], strict=True):
        lon, lat, h = feature["geometry"]["coordinates"]
        assert (float(row["lon_deg"]), float(row["lat_deg"]), float(row["alt_m"])) == (lon, lat, h)
        if row["kind"] == "receiver":
            assert float(row["peb_m"]) == feature["properties"]["peb_m"]
            assert row["receiver_id"] == feature["properties"]["receiver_id"]
            assert row["az_deg"] == ""
        if row["kind"] == "haps":
            _check_haps(stored, int(row["member_index"]), int(row["haps_index"]), lon, lat, h)


# --------------------------------------------------------------------------- PEB


def _problem(scenario: Scenario, settings: dict[str, Any]) -> PlacementProblem:
    """The problem of a result file's recorded settings, built independently of the reader."""
    return PlacementProblem(
        scenario,
        n_min=settings["n_min"], n_max=settings["n_max"],
        errors=ErrorPreset.from_dict(settings["errors"]),
        snapshots=tuple(settings["snapshot_indices"]),
        threshold_m=settings["threshold_m"],
        haps_availability=settings["haps_availability"],
    )


def test_receiver_peb_is_the_problems_per_receiver_mean(
    work: Path, stored: dict[str, Any], scenario: Scenario
) -> None:
    problem = _problem(scenario, stored["problem"])
    receivers = _features(_geojson(work / "all.geojson"), "receiver")
    _, sat_each = problem.avg_peb([np.zeros((0, 3))], per_receiver=True)
    sat_only_m = sat_each[0].mean(axis=0)
    # the build's satellite-only PEB per epoch, averaged over the recorded snapshots
    snapshot_mean_m = scenario.sat_only_peb_m[stored["problem"]["snapshot_indices"]].mean()
    np.testing.assert_allclose(sat_only_m.mean(), snapshot_mean_m, rtol=1e-9)
    for member, n in enumerate(stored["count"]):
        mine = [f["properties"] for f in receivers if f["properties"]["member_index"] == member]
        _, each = problem.avg_peb([stored["ecef_m"][member, :n]], per_receiver=True)
        expected_m = each[0].mean(axis=0)
        peb_m = np.array([p["peb_m"] for p in mine])
        np.testing.assert_allclose(peb_m, expected_m, rtol=1e-12)
        np.testing.assert_allclose(peb_m.mean(), stored["avg_peb_m"][member], rtol=1e-9)
        np.testing.assert_allclose([p["sat_only_peb_m"] for p in mine], sat_only_m, rtol=1e-12)
        reduction = 100 * (1 - expected_m / sat_only_m)
        np.testing.assert_allclose([p["reduction_pct"] for p in mine], reduction, atol=1e-9)
        assert np.all(peb_m <= sat_only_m + 1e-9)  # HAPS only add information


def test_receiver_colours_are_the_colormaps(work: Path) -> None:
    doc = _geojson(work / "all.geojson")
    scale = doc["hapsmodel"]["peb_colors"]
    receivers = [f["properties"] for f in _features(doc, "receiver")]
    peb_m = np.array([p["peb_m"] for p in receivers] + [p["sat_only_peb_m"] for p in receivers])
    assert (scale["vmin_m"], scale["vmax_m"]) == (peb_m.min(), peb_m.max())
    cmap = mpl.colormaps[scale["colormap"]]
    for p in receivers[:: max(1, len(receivers) // 50)]:
        t = (p["peb_m"] - scale["vmin_m"]) / (scale["vmax_m"] - scale["vmin_m"])
        assert p["marker-color"] == to_hex(cmap(t))


# --------------------------------------------------------------------------- choosing


def _members(path: Path) -> list[int]:
    haps = _features(_geojson(path), "haps")
    return list(dict.fromkeys(f["properties"]["member_index"] for f in haps))


def test_default_is_the_elite_and_counts_pick_their_best_member(
    work: Path, stored: dict[str, Any]
) -> None:
    _main("export", work / "run.h5", "--scenario", DEMO_H5, "-o", work / "elite.geojson")
    assert _members(work / "elite.geojson") == [stored["elite_index"]]
    counts = sorted(set(stored["count"].tolist()))[:2]
    args = [a for n in reversed(counts) for a in ("--count", n)]
    _main("export", work / "run.h5", "--scenario", DEMO_H5, *args, "-o", work / "counts.geojson")
    best = [
        int(np.argmin(np.where(stored["count"] == n, stored["avg_peb_m"], np.inf)))
        for n in reversed(counts)
    ]
    assert _members(work / "counts.geojson") == best


def test_solver_option_exports_that_solvers_plan(work: Path) -> None:
    _main(
        "export",
        work / "run.h5",
        "--scenario",
        DEMO_H5,
        "--solver",
        "mopso",
        "-o",
        work / "mopso.geojson",
    )
    doc = _geojson(work / "mopso.geojson")
    assert doc["hapsmodel"]["solver"] == "mopso"
    with h5py.File(work / "run.h5", "r") as f:
        elite = f["mopso"]["elite"]
        lon = [f["geometry"]["coordinates"][0] for f in _features(doc, "haps")]
        assert len(lon) == int(elite.attrs["count"])


def test_scenario_beside_the_result_is_found(work: Path, capsys: pytest.CaptureFixture) -> None:
    folder = work / "beside"
    folder.mkdir()
    (folder / "run.h5").write_bytes((work / "run.h5").read_bytes())
    (folder / "demo.h5").write_bytes(DEMO_H5.read_bytes())
    code, out, _ = _run(
        capsys, "export", folder / "run.h5", "--format", "csv", "-o", folder / "x.csv"
    )
    assert code == 0 and "wrote" in out and (folder / "x.csv").stat().st_size > 1000


# --------------------------------------------------------------------------- bad inputs


@pytest.fixture(scope="module")
def other_scenario(work: Path, scenario: Scenario) -> Path:
    """The demo saved with one more metadata entry: the same data, another SHA-256."""
    path = work / "other.h5"
    dataclasses.replace(scenario, metadata=scenario.metadata | {"note": "copy"}).save(path)
    return path


BAD = {
    "unknown format": (["--format", "kmz"], "--format"),
    "no format": (["-o", "{w}/plan.txt"], "pass --format"),
    "count not on the front": (["--count", "99", "-o", "{w}/x.csv"], "count 99"),
    "count and all counts": (["--count", "1", "--all-counts", "-o", "{w}/x.csv"], "not both"),
    "unknown solver": (["--solver", "nope", "-o", "{w}/x.csv"], "no solver 'nope'"),
    "sha mismatch": (["--scenario", "{o}", "-o", "{w}/x.csv"], "--force"),
    "existing output": (["-o", "{w}/all.csv"], "--overwrite"),
    "output is the result": (["--format", "csv", "-o", "{w}/run.h5", "--overwrite"], "inputs"),
    "output folder missing": (["-o", "{w}/nowhere/x.csv"], "does not exist"),
    "output under a file": (["-o", "{w}/all.csv/x.csv"], "does not exist"),
    "missing scenario": (["--scenario", "{w}/none.h5", "-o", "{w}/x.csv"], "--scenario"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_exit_2_and_touches_nothing(
    case: str, work: Path, other_scenario: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args, words = BAD[case]
    args = [a.format(w=work, o=other_scenario) for a in args]
    if "--scenario" not in args:
        args += ["--scenario", str(DEMO_H5)]
    before = {p.name: p.read_bytes() for p in work.iterdir() if p.is_file()}
    code, out, err = _run(capsys, "export", work / "run.h5", *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert words in err
    assert {p.name: p.read_bytes() for p in work.iterdir() if p.is_file()} == before


def test_force_exports_with_another_scenario_and_warns(
    work: Path, other_scenario: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _run(
        capsys,
        "export",
        work / "run.h5",
        "--scenario",
        other_scenario,
        "--force",
        "-o",
        work / "forced.csv",
    )
    assert code == 0 and err.startswith("warning: ") and "--force" in err
    assert (work / "forced.csv").read_text() == _export_text(work, "csv")


def _export_text(work: Path, fmt: str) -> str:
    path = work / f"again.{fmt}"
    _main("export", work / "run.h5", "--scenario", DEMO_H5, "-o", path, "--overwrite")
    return path.read_text()


def test_overwrite_replaces_an_export_completely(work: Path) -> None:
    path = work / "replace.kml"
    path.write_text("old")
    _main("export", work / "run.h5", "--scenario", DEMO_H5, "-o", path, "--overwrite")
    assert path.read_text().startswith("<?xml") and ET.parse(path).getroot().tag == f"{KML}kml"
    assert not list(work.glob(".replace.kml.*"))


# --------------------------------------------------------------------------- DataFrame


def test_to_dataframe_has_one_row_per_member_and_haps(work: Path, stored: dict[str, Any]) -> None:
    pytest.importorskip("pandas")
    df = Result.load(work / "run.h5", SOLVER).to_dataframe()
    assert len(df) == int(stored["count"].sum())
    member, k = df["member_index"].to_numpy(), df["haps_index"].to_numpy()
    np.testing.assert_allclose(df["lat_deg"], stored["lat_deg"][member, k], atol=1e-9)
    np.testing.assert_allclose(df["lon_deg"], stored["lon_deg"][member, k], atol=1e-9)
    np.testing.assert_array_equal(df["alt_m"], stored["alt_m"][member, k])
    ecef = df[["ecef_x_m", "ecef_y_m", "ecef_z_m"]].to_numpy()
    np.testing.assert_array_equal(ecef, stored["ecef_m"][member, k])
    np.testing.assert_array_equal(df["count"], stored["count"][member])
    np.testing.assert_array_equal(df["elite"], member == stored["elite_index"])


def test_to_dataframe_without_pandas_names_the_extra(
    work: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_pandas(name: str) -> None:
        raise ImportError(name)

    monkeypatch.setattr("hapsmodel.results.table.importlib.import_module", no_pandas)
    with pytest.raises(InvalidInputError, match=r"hapsmodel\[dataframe\]"):
        Result.load(work / "run.h5", SOLVER).to_dataframe()
