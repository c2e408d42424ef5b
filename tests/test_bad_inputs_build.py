"""Every bad input a user can give ``hapsmodel build``, as a table.

Each case runs the command in a fresh folder of input files and asserts: exit code 2, no
traceback, exactly one line on stderr, starting with ``error:`` and matching the case's
pattern, and nothing written or changed (the folder's files, links and SHA-256 are the same
before and after: no output, no checkpoint, no temporary file, every input unchanged). A case
also says how far the build may get before it refuses (``STAGES``): most are refused before
any build step, and none casts a ray it does not need.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from hapsmodel.cli import main
from hapsmodel.scenario import build, visibility

REPO = Path(__file__).resolve().parents[1]
SYNTH = "--synthetic calgary_like --center 51.047,-114.066 --city-extent-m 300 --grid-spacing-m 20"
CITY = "--buildings {w}/city.geojson --height-field h"
TLE_LINES = [
    "GPS BIIR-2  (PRN 13)",
    "1 24876U 97035A   25324.79512598  .00000016  00000+0  00000+0 0  9998",
    "2 24876  55.8845 106.7273 0096552  57.0235 303.8733  2.00563519207770",
]
BOX = (
    '{"type": "Feature", "properties": {"h": %s}, "geometry": {"type": "Polygon", '
    '"coordinates": [[[-74.0, 40.7], [-73.9996, 40.7], [-73.9996, 40.7003], [-74.0, 40.7]]]}}'
)
SPEC = (
    'name = "town"\n[city]\nsynthetic = "calgary_like"\ncenter = [51.047, -114.066]\n'
    "extent_m = 300.0\n[receivers]\ngrid_spacing_m = 20.0\n[orbits]\nnominal_gps = true\n"
)
WALLSTREET_DATA = "shared/data/nyc-lower-manhattan-buildings/manhattan-skyline-smoke.geojson"

STAGES = ("none", "orbits", "city", "rays")
"""How far a case may get: no build step at all; the orbits (read before the city, so a bad
TLE fails fast); the city; the ray tracing (a refusal that depends on the traced skylines)."""


@dataclass(frozen=True)
class Case:
    """One bad command line: ``args`` (``{w}`` is the case's folder) and what it must say."""

    name: str
    args: str
    pattern: str
    stage: str = "none"


SPECS = {
    "good.toml": SPEC,
    "five.toml": SPEC.replace("grid_spacing_m = 20.0", 'grid_spacing_m = "five"'),
    "center.toml": SPEC.replace("[51.047, -114.066]", '"51,-114"'),
    "list.toml": SPEC + "[settings]\nskyline_threshold_deg = [30.0]\n",
    "bool.toml": SPEC.replace("extent_m = 300.0", "extent_m = true"),
    "worst.toml": SPEC + "[settings]\nn_worst = 2.5\n",
    "alt.toml": SPEC + "[settings]\nalt_min_m = 25000.0\n",
    "preset.toml": SPEC + '[errors]\npreset = "nope"\n',
    "source.toml": SPEC.replace("[receivers]\n", '[receivers]\nsource = "street"\n'),
    "section.toml": SPEC + "[antenna]\nheight_m = 2.0\n",
    "key.toml": SPEC.replace("extent_m = 300.0", "extent_m = 300.0\nradius_m = 9.0"),
    "syntax.toml": SPEC.replace("[orbits]", "[orbits"),
    "step.toml": SPEC + "step_s = 0.0\n",
    "feet.toml": '[city]\nbuildings = "city.geojson"\nheight_unit = "feet"\n',
}


def _geojson(height: float) -> str:
    """One 34 m x 33 m building of the given height near Wall Street."""
    return '{"type": "FeatureCollection", "features": [%s]}' % (BOX % height)


def _workspace(w: Path) -> None:
    """The input files of every case, in the folder ``w``."""
    for name, text in SPECS.items():
        (w / name).write_text(text)
    (w / "city.geojson").write_text(_geojson(30))
    (w / "empty-city.geojson").write_text(_geojson(-9999))
    (w / "city.gpkg").write_text("not read")
    (w / "sites.csv").write_text("lat,lon\n40.70015,-74.0003\n")
    (w / "gps.tle").write_text("\n".join(TLE_LINES) + "\n")
    bad = [*TLE_LINES[:2], TLE_LINES[2][:-1] + "1"]
    (w / "bad.tle").write_text("\n".join(bad) + "\n")
    shutil.copy(w / "gps.tle", w / "x.h5.masks-partial.npz")
    (w / "exists.h5").write_bytes(b"an earlier output")
    for folder in ("adir", "sub", "a/b"):
        (w / folder).mkdir(parents=True)
    shutil.copy(REPO / "scenarios" / "wallstreet.toml", w / "a" / "b" / "wallstreet.toml")
    (w / "link.h5").symlink_to(w / "good.toml")
    os.link(w / "good.toml", w / "hard.h5")


INPUT_IS_OUTPUT = "is one of the command's inputs .*; inputs are never overwritten"
CASES = [
    # input files
    Case("tle missing", f"{SYNTH} --tle {{w}}/nope.txt", r"TLE file \S+/nope\.txt does not exist"),
    Case("tle a folder", f"{SYNTH} --tle {{w}}/adir", r"--tle.*is a directory"),
    Case("tle bad checksum", f"{SYNTH} --tle {{w}}/bad.tle", "bad checksum", "orbits"),
    Case(
        "real data absent",
        "{w}/a/b/wallstreet.toml",
        r"buildings file {w}/" + re.escape(WALLSTREET_DATA) + " does not exist; put the file "
        r"there \(docs/scenarios\.md.*or pass another path with --buildings",
    ),
    Case("spec missing", "{w}/none.toml", r"spec file \S+none\.toml not found"),
    Case("spec a folder", "{w}/adir", r"SPEC_FILE.*is a directory"),
    Case(
        "sites missing",
        f"{CITY} --receivers sites --sites {{w}}/no.csv --nominal-gps",
        r"sites file \S+/no\.csv does not exist",
    ),
    Case("sites not given", f"{CITY} --receivers sites --nominal-gps", "needs a sites CSV"),
    Case(
        "no buildings left",
        "--buildings {w}/empty-city.geojson --height-field h --nominal-gps",
        r"no buildings left .*check the height property and its unit \(height_field",
        "city",
    ),
    Case(
        "buildings suffix",
        "--buildings {w}/city.gpkg --nominal-gps",
        "no city loader reads buildings file",
    ),
    Case("unknown unit", "{w}/feet.toml --nominal-gps", "unknown height_unit 'feet'"),
    # city, receiver and orbit options
    Case(
        "seed negative",
        f"{SYNTH} --nominal-gps --seed -1",
        r"seed -1 is not a whole number from 0 to 9223372036854775807",
    ),
    Case(
        "seed huge",
        f"{SYNTH} --nominal-gps --seed 99999999999999999999999",
        r"seed 99999999999999999999999 is not a whole number from 0 to 9223372036854775807",
    ),
    Case(
        "preset unknown",
        "--synthetic no_city --center 51,10 --nominal-gps",
        "unknown synthetic city preset 'no_city'; choose one of manhattan_like",
    ),
    Case(
        "city too small", f"{SYNTH} --nominal-gps --city-extent-m 10", "extent_m 10.0 is too small"
    ),
    Case("center one number", f"{SYNTH} --nominal-gps --center 51", "'51' is not LAT,LON"),
    Case("center latitude", f"{SYNTH} --nominal-gps --center 95,10", "latitude 95.0 is outside"),
    Case("center longitude", f"{SYNTH} --nominal-gps --center 51,200", "longitude .*-180, 180"),
    Case("center missing", "--synthetic calgary_like --nominal-gps", "needs --center LAT,LON"),
    Case("no city source", "--nominal-gps", "give exactly one city source.*got none"),
    Case("two city sources", f"{SYNTH} {CITY} --nominal-gps", r"\(got buildings, synthetic\)"),
    Case(
        "receivers unknown",
        f"{SYNTH} --nominal-gps --receivers street",
        r"Invalid value for '--receivers'",
    ),
    Case(
        "grid spacing negative",
        f"{SYNTH} --nominal-gps --grid-spacing-m -5",
        r"grid_spacing_m must be a finite number > 0 m, got -5\.0 \(--grid-spacing-m",
    ),
    Case("grid spacing nan", f"{SYNTH} --nominal-gps --grid-spacing-m nan", "got nan"),
    Case(
        "receiver extent zero",
        f"{SYNTH} --nominal-gps --receiver-extent-m 0",
        "receiver_extent_m must be a finite number > 0",
    ),
    Case(
        "antenna negative",
        f"{SYNTH} --nominal-gps --antenna-height-m -1",
        r"antenna height must be a finite number >= 0 m, got -1\.0",
    ),
    Case(
        "two orbit sources",
        f"{SYNTH} --tle {{w}}/gps.tle --nominal-gps",
        "give exactly one orbit source",
    ),
    Case("no orbit source", SYNTH, "give exactly one orbit source"),
    Case("start unreadable", f"{SYNTH} --nominal-gps --start yesterday", "cannot read the time"),
    Case(
        "error preset",
        f"{SYNTH} --nominal-gps --errors no_such_preset",
        "unknown error preset 'no_such_preset'; choose one of baseline",
    ),
    # settings
    Case(
        "worst above epochs",
        f"{SYNTH} --nominal-gps --worst 200",
        "200 worst snapshots .* more than the 97 epochs",
    ),
    Case("worst zero", f"{SYNTH} --nominal-gps --worst 0", r"n_worst \(0\) >= 1"),
    Case(
        "threshold above 90",
        f"{SYNTH} --nominal-gps --skyline-threshold-deg 95",
        r"skyline_threshold_deg \(95\.0\) in \[0, 90\]",
    ),
    Case(
        "empty roi",
        f"{SYNTH} --nominal-gps --skyline-threshold-deg 89.9",
        "no receiver has a mean skyline elevation above 89.9 deg",
        "rays",
    ),
    # spec files
    Case(
        "spec text number",
        "{w}/five.toml",
        r'five\.toml: \[receivers\] grid_spacing_m = "five" '
        r"is not a number; write e\.g\. grid_spacing_m = 5\.0",
    ),
    Case(
        "spec text center",
        "{w}/center.toml",
        r'center\.toml: \[city\] center = "51,-114" is '
        r"not \[latitude, longitude\] in degrees; write e\.g\. center = \[40\.7063, -74\.0093\]",
    ),
    Case(
        "spec list number",
        "{w}/list.toml",
        r"list\.toml: \[settings\] skyline_threshold_deg = "
        r"\[30\.0\] is not a number; write e\.g\. skyline_threshold_deg = 50\.0",
    ),
    Case(
        "spec bool number",
        "{w}/bool.toml",
        r"bool\.toml: \[city\] extent_m = true is not a "
        r"number; write e\.g\. extent_m = 600\.0",
    ),
    Case(
        "spec float count", "{w}/worst.toml", r"\[settings\] n_worst = 2\.5 is not a whole number"
    ),
    Case("spec alt band", "{w}/alt.toml", r"alt_min_m \(25000\.0\) < alt_max_m \(22000\.0\)"),
    Case("spec preset", "{w}/preset.toml", "unknown error preset 'nope'"),
    Case("spec receivers", "{w}/source.toml", "unknown receiver source 'street'"),
    Case("spec section", "{w}/section.toml", r"section\.toml: unknown section or key 'antenna'"),
    Case("spec key", "{w}/key.toml", r"key\.toml: unknown key\(s\) radius_m in \[city\]"),
    Case("spec syntax", "{w}/syntax.toml", r"syntax\.toml is not valid TOML \(.*line \d+"),
    Case("spec step", "{w}/step.toml", "step_s = 0.0 s is not a positive time step"),
    # the executor
    Case(
        "workers zero",
        f"{SYNTH} --nominal-gps --workers 0",
        r"workers \(--workers\) must be a whole number >= 1, got 0",
    ),
    Case("workers negative", f"{SYNTH} --nominal-gps --workers -2", "whole number >= 1, got -2"),
    Case("workers not a number", f"{SYNTH} --nominal-gps --workers two", "'two' is not a valid"),
    Case(
        "scheduler malformed",
        f"{SYNTH} --nominal-gps --scheduler 10.0.0.5",
        r"scheduler address \(--scheduler\) '10\.0\.0\.5' is not tcp://HOST:PORT",
    ),
    Case(
        "scheduler unreachable",
        f"{SYNTH} --nominal-gps --scheduler tcp://127.0.0.1:1",
        r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:1 within 5 s .*check that",
    ),
    Case(
        "workers and scheduler",
        f"{SYNTH} --nominal-gps --workers 2 --scheduler tcp://127.0.0.1:1",
        r"give --workers N .* or --scheduler tcp://HOST:PORT .*not both",
    ),
    # the output
    Case("output exists", f"{SYNTH} --nominal-gps -o {{w}}/exists.h5", "exists; pass --overwrite"),
    Case(
        "output folder missing",
        f"{SYNTH} --nominal-gps -o {{w}}/nofolder/x.h5",
        r"folder \S+nofolder does not exist; create it first",
    ),
    Case("output a folder", f"{SYNTH} --nominal-gps -o {{w}}/adir", r"'-o'.*is a directory"),
    Case("output is the spec", "{w}/good.toml -o {w}/good.toml --overwrite", INPUT_IS_OUTPUT),
    Case(
        "output spelled otherwise",
        "{w}/good.toml -o {w}/sub/../good.toml --overwrite",
        INPUT_IS_OUTPUT,
    ),
    Case("output symlink to spec", "{w}/good.toml -o {w}/link.h5 --overwrite", INPUT_IS_OUTPUT),
    Case("output hard link to spec", "{w}/good.toml -o {w}/hard.h5 --overwrite", INPUT_IS_OUTPUT),
    Case(
        "output is the buildings",
        f"{CITY} --nominal-gps -o {{w}}/city.geojson --overwrite",
        INPUT_IS_OUTPUT,
    ),
    Case(
        "output is the tle",
        f"{SYNTH} --tle {{w}}/gps.tle -o {{w}}/gps.tle --overwrite",
        INPUT_IS_OUTPUT,
    ),
    Case(
        "output is the sites",
        f"{CITY} --receivers sites --sites {{w}}/sites.csv --nominal-gps -o {{w}}/sites.csv "
        "--overwrite",
        INPUT_IS_OUTPUT,
    ),
    Case(
        "checkpoint is an input",
        f"{SYNTH} --tle {{w}}/x.h5.masks-partial.npz -o {{w}}/x.h5",
        r"mask checkpoint \S+x\.h5\.masks-partial\.npz is one of the command's inputs",
    ),
]


def _snapshot(folder: Path) -> dict[str, str]:
    """Every entry under ``folder``: a file's SHA-256, a link's target, or ``dir``."""
    entries = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        if path.is_symlink():
            entries[key] = "-> " + os.readlink(path)
        elif path.is_dir():
            entries[key] = "dir"
        else:
            entries[key] = hashlib.sha256(path.read_bytes()).hexdigest()
    return entries


def _argv(case: Case, w: Path) -> list[str]:
    argv = ["build", *case.args.replace("{w}", str(w)).split()]
    return argv if "-o" in argv else [*argv, "-o", str(w / "out.h5")]


def _fail(step: str) -> Callable[..., None]:
    def run(*_args: object, **_kwargs: object) -> None:
        raise AssertionError(f"the case went on to {step}")

    return run


def _refuse_stages_after(stage: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every build step after ``stage`` fail the test if it runs."""
    steps = [(build, "_orbits"), (build, "_load_city"), (visibility, "RayTracer")]
    for module, name in steps[STAGES.index(stage) :]:
        monkeypatch.setattr(module, name, _fail(name))


def _assert_one_clear_line(code: int, err: str, pattern: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert "Traceback" not in err and len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert re.search(pattern, lines[0]), (pattern, lines[0])


def test_the_table_covers_enough_cases() -> None:
    assert len(CASES) >= 30 and len({case.name for case in CASES}) == len(CASES)
    assert {case.stage for case in CASES} <= set(STAGES)


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.name.replace(" ", "-"))
def test_a_bad_build_input_is_one_clear_line_and_writes_nothing(
    case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    w = tmp_path / "w"
    w.mkdir()
    _workspace(w)
    before = _snapshot(w)
    _refuse_stages_after(case.stage, monkeypatch)
    monkeypatch.chdir(w)
    with pytest.raises(SystemExit) as exit_info:
        main(_argv(case, w))
    err = capsys.readouterr().err
    pattern = case.pattern.replace("{w}", re.escape(str(w)))
    _assert_one_clear_line(int(exit_info.value.code), err, pattern)
    assert _snapshot(w) == before


def _read_only_build(folder: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``hapsmodel build`` into the read-only ``folder`` (as root: without root's override)."""
    argv = _argv(Case("read-only", f"{SYNTH} --nominal-gps -o {{w}}/x.h5", ""), folder)
    if os.geteuid() != 0:
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        return int(exit_info.value.code), capsys.readouterr().err
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: no folder is read-only to root")
    drop = [setpriv, "--bounding-set", "-dac_override,-dac_read_search", "--"]
    done = subprocess.run(
        [*drop, sys.executable, "-m", "hapsmodel", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    return done.returncode, done.stderr


def test_a_build_into_a_read_only_folder_is_one_clear_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        code, err = _read_only_build(folder, capsys)
        pattern = r"cannot write \S+x\.h5: the folder \S+ro does not let us create files"
        _assert_one_clear_line(code, err, pattern)
        assert list(folder.iterdir()) == []
    finally:
        folder.chmod(0o755)
