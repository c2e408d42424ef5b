"""``hapsmodel build`` / ``info`` end to end, and every bad input a user can give them:
one line on stderr, exit code 2, no traceback, the input untouched, no output file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hapsmodel.cli import main
from hapsmodel.cli.build import build as build_command
from hapsmodel.scenario.spec import _OPTIONS

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"
SYNTH = [
    "--synthetic",
    "calgary_like",
    "--center",
    "51.047,-114.066",
    "--city-extent-m",
    "300",
    "--grid-spacing-m",
    "20",
    "--nominal-gps",
]
BOX = {
    "type": "Feature",
    "properties": {"h": "30"},
    "geometry": {
        "type": "Polygon",
        "coordinates": [[[-74.0, 40.7], [-73.9998, 40.7], [-73.9998, 40.7002], [-74.0, 40.7]]],
    },
}


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def test_build_from_options_then_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "calgary.h5"
    code, stdout, _ = _run(capsys, "build", *SYNTH, "--skyline-threshold-deg", "30", "-o", str(out))
    assert code == 0 and out.exists() and "wrote" in stdout
    code, stdout, _ = _run(capsys, "info", str(out))
    assert code == 0 and "street receivers" in stdout and "calgary_like" in stdout
    code, stdout, _ = _run(capsys, "info", str(out), "--json")
    summary = json.loads(stdout)
    assert summary["kind"] == "scenario" and summary["satellites"] == 24
    assert len(summary["worst_epochs"]) == 10 and summary["settings"]["skyline_threshold_deg"] == 30
    # an existing output is never replaced silently
    before = out.read_bytes()
    code, _, err = _run(capsys, "build", *SYNTH, "-o", str(out))
    assert code == 2 and "--overwrite" in err and out.read_bytes() == before


def test_info_of_the_demo_reports_its_satellite_only_figures(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, stdout, _ = _run(capsys, "info", str(DEMO_H5), "--json")
    summary = json.loads(stdout)
    assert code == 0 and summary["name"] == "demo" and summary["epochs"]["count"] == 97
    per_epoch = summary["sat_only_peb_m"]["per_epoch_m"]
    worst = [w["index"] for w in summary["worst_epochs"]]
    assert summary["sat_only_peb_m"]["worst"]["mean_m"] == pytest.approx(
        sum(per_epoch[i] for i in worst) / 10
    )


def _geojson(tmp_path: Path, name: str, content: object) -> Path:
    path = tmp_path / name
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def _bad_inputs(tmp_path: Path) -> list[tuple[list[str], str, Path | None]]:
    fc = {"type": "FeatureCollection", "features": [BOX]}
    no_height = {"type": "FeatureCollection", "features": [{**BOX, "properties": {"other": 3}}]}
    text_height = {"type": "FeatureCollection", "features": [{**BOX, "properties": {"h": "tall"}}]}
    unknown = {"type": "FeatureCollection", "features": [{**BOX, "properties": {"h": -9999}}]}
    tle = tmp_path / "bad.tle"
    good = REPO.parent / "shared" / "data" / "gps-orbits" / "gps-ops_2025-11-21.txt"
    lines = (
        good.read_text().splitlines()[:3]
        if good.exists()
        else [
            "GPS X",
            "1 24876U 97035A   25324.79512598  .00000016  00000+0  00000+0 0  9998",
            "2 24876  55.8845 106.7273 0096552  57.0235 303.8733  2.00563519207770",
        ]
    )
    lines[1] = lines[1][:-1] + str((int(lines[1][-1]) + 1) % 10)  # break the checksum
    tle.write_text("\n".join(lines) + "\n")
    gj = _geojson(tmp_path, "ok.geojson", fc)
    base = ["--height-field", "h", "--nominal-gps"]
    empty = _geojson(tmp_path, "empty.geojson", "")
    return [
        (["--buildings", str(tmp_path / "missing.geojson"), *base], "does not exist", None),
        (["--buildings", str(empty), *base], "empty", empty),
        (
            ["--buildings", str(_geojson(tmp_path, "nob.geojson", unknown)), *base],
            "no buildings",
            None,
        ),
        (["--buildings", str(_geojson(tmp_path, "noh.geojson", no_height)), *base], "h", None),
        (
            ["--buildings", str(_geojson(tmp_path, "txt.geojson", text_height)), *base],
            "non-numeric",
            None,
        ),
        (
            ["--buildings", str(_geojson(tmp_path, "feat.geojson", BOX)), *base],
            "FeatureCollection",
            None,
        ),
        (["--buildings", str(gj), "--height-field", "h", "--tle", str(tle)], "checksum", tle),
        ([*SYNTH, "--errors", "no_such_preset"], "baseline", None),
        (["--synthetic", "calgary_like", "--center", "95,10", "--nominal-gps"], "90", None),
        (
            ["--synthetic", "no_such_city", "--center", "51,10", "--nominal-gps"],
            "manhattan_like",
            None,
        ),
        (["--synthetic", "calgary_like", "--nominal-gps"], "--center", None),
        (
            ["--buildings", str(_geojson(tmp_path, "city.gpkg", "")), *base],
            "no city loader reads buildings file",
            None,
        ),
    ]


def test_every_bad_build_input_is_one_clear_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for args, expected, touched in _bad_inputs(tmp_path):
        before = touched.read_bytes() if touched else None
        out = tmp_path / "out.h5"
        code, _, err = _run(capsys, "build", *args, "-o", str(out))
        assert code == 2, (args, err)
        assert expected.lower() in err.lower(), (args, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists() and not list(tmp_path.glob("out.h5*")), args
        if touched is not None:
            assert touched.read_bytes() == before


def test_info_rejects_truncated_and_foreign_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    truncated = tmp_path / "half.h5"
    truncated.write_bytes(DEMO_H5.read_bytes()[: DEMO_H5.stat().st_size // 2])
    foreign = tmp_path / "foreign.h5"
    import h5py

    with h5py.File(foreign, "w") as f:
        f["x"] = [1, 2, 3]
    text = tmp_path / "notes.h5"
    text.write_text("hello")
    for path in (truncated, foreign, text, tmp_path / "missing.h5"):
        code, _, err = _run(capsys, "info", str(path))
        assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
        assert str(path.name) in err
    copy = tmp_path / "demo.h5"
    shutil.copy(DEMO_H5, copy)
    assert _run(capsys, "info", str(copy))[0] == 0


BLOCK_OSM = """<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="test">
  <node id="1" version="1" lat="60.17000" lon="24.94000"/>
  <node id="2" version="1" lat="60.17000" lon="24.94054"/>
  <node id="3" version="1" lat="60.17027" lon="24.94054"/>
  <node id="4" version="1" lat="60.17027" lon="24.94000"/>
  <node id="12" version="1" lat="60.16995" lon="24.93973"/>
  <node id="13" version="1" lat="60.16995" lon="24.94027"/>
  <node id="14" version="1" lat="60.16995" lon="24.94081"/>
  <node id="15" version="1" lat="60.16995" lon="24.94108"/>
  <way id="100" version="1">
    <nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/>
    <tag k="building" v="yes"/><tag k="height" v="60"/>
  </way>
  <way id="200" version="1">
    <nd ref="12"/><nd ref="13"/><nd ref="14"/><nd ref="15"/>
    <tag k="highway" v="residential"/>
  </way>
</osm>
"""


def test_buildings_takes_an_osm_extract_by_its_suffix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    block = _geojson(tmp_path, "block.osm", BLOCK_OSM)
    common = ["--receivers", "osm", "--nominal-gps", "--skyline-threshold-deg", "5"]
    built = {}
    for flag in ("--osm", "--buildings"):
        out = tmp_path / f"block{flag}.h5"
        code, _, err = _run(capsys, "build", flag, str(block), *common, "-o", str(out))
        assert code == 0, err
        built[flag] = json.loads(_run(capsys, "info", str(out), "--json")[1])
    assert built["--buildings"]["city"] == built["--osm"]["city"]
    assert built["--buildings"]["city"]["buildings"] == 1
    assert "1 streets; height from height tag: 1" in built["--buildings"]["city"]["report"]
    assert built["--buildings"]["receivers"] == built["--osm"]["receivers"] == 4


def test_build_from_openstreetmap_with_street_receivers(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "helsinki.h5"
    pbf = shared_data / "osm-pbf-helsinki" / "Helsinki.osm.pbf"
    code, stdout, _ = _run(
        capsys, "build", "--osm", str(pbf), "--receivers", "osm", "--nominal-gps", "-o", str(out)
    )
    assert code == 0, stdout
    summary = json.loads(_run(capsys, "info", str(out), "--json")[1])
    assert summary["name"] == "helsinki" and summary["city"]["buildings"] == 446
    assert summary["receivers"] > 5000 and 0 < summary["roi_receivers"] < 500
    assert "height from building:levels: 138" in summary["city"]["report"]


def test_messages_name_options_the_build_command_has() -> None:
    """The options spec messages suggest (``--worst`` for ``n_worst``, ...) all exist."""
    flags = {flag for param in build_command.params for flag in param.opts}
    assert set(_OPTIONS.values()) <= flags, set(_OPTIONS.values()) - flags


def test_a_spec_without_an_orbit_source_is_completed_by_an_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "town.toml"
    spec.write_text('[city]\nsynthetic = "calgary_like"\ncenter = [51.047, -114.066]\n')
    out = tmp_path / "town.h5"
    args = ["build", str(spec), "--city-extent-m", "300", "--grid-spacing-m", "20"]
    code, _, err = _run(capsys, *args, "-o", str(out))
    assert code == 2 and "give exactly one orbit source" in err and not out.exists()
    code, _, err = _run(capsys, *args, "--nominal-gps", "-o", str(out))
    assert code == 0 and out.exists(), err
