# ruff: noqa: E501 - the case tables read best one case per line
"""Every bad input a user can give ``info``, ``evaluate``, ``solve`` and the Python API.

Each command case asserts: exit code 2, no traceback, exactly one line on stderr that starts
with ``error:`` and names the problem (a regex per case), nothing written in the working
folder, and every input file byte-for-byte unchanged (SHA-256). Each API case asserts a
:class:`~hapsmodel.exceptions.HapsmodelError` subclass whose message names the problem.
``tests/test_bad_inputs_build.py`` holds the cases of ``hapsmodel build``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from _toy_solver import TOY_NAME, TOY_SCAN_NAME, registered

import hapsmodel as hm
from hapsmodel.cli import main
from hapsmodel.exceptions import DataFileError, HapsmodelError, InvalidInputError

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"
TINY = ["--solver", TOY_NAME, "--generations", "2", "--pop-size", "8"]


@pytest.fixture(autouse=True)
def toys() -> Iterator[None]:
    with registered():
        yield


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Input files of every kind, good and damaged, in one folder."""
    d = tmp_path_factory.mktemp("inputs")
    files = {"scenario": d / "demo.h5", "run": d / "run.h5"}
    files["scenario"].write_bytes(DEMO_H5.read_bytes())
    with registered(), pytest.raises(SystemExit):
        main(["solve", str(files["scenario"]), *TINY, "-o", str(files["run"])])

    def copy(name: str, source: Path, edit: Callable[[h5py.File], None]) -> None:
        files[name] = d / f"{name}.h5"
        files[name].write_bytes(source.read_bytes())
        with h5py.File(files[name], "r+") as f:
            edit(f)

    def no_roi(f: h5py.File) -> None:
        f["/receivers/roi"][...] = False

    def bad_rng(f: h5py.File) -> None:
        f[f"{TOY_NAME}/state"].attrs["rng_state"] = json.dumps({"bit_generator": "PCG64"})

    def bad_x(f: h5py.File) -> None:
        del f[f"{TOY_NAME}/state/X"]
        f[f"{TOY_NAME}/state"]["X"] = np.zeros((8, 3, 3))

    copy("no_roi", files["scenario"], no_roi)
    copy("newer", files["scenario"], lambda f: f.attrs.modify("schema_version", 99))
    copy("v1_result", files["run"], lambda f: f.attrs.modify("schema_version", 1))
    copy("no_history", files["run"], lambda f: f.__delitem__(f"{TOY_NAME}/history"))
    copy("bad_rng", files["run"], bad_rng)
    copy("bad_x", files["run"], bad_x)
    copy("other_kind", files["scenario"], lambda f: f.attrs.modify("kind", "hapsmodel-foo"))
    copy("other_scenario", files["scenario"], lambda f: f["metadata"].attrs.modify("name", "x"))
    files["text"] = d / "text.h5"
    files["text"].write_text("not hdf5")
    files["truncated"] = d / "truncated.h5"
    files["truncated"].write_bytes(DEMO_H5.read_bytes()[:5000])
    files["foreign"] = d / "foreign.h5"
    with h5py.File(files["foreign"], "w") as f:
        f["x"] = 1
    files["folder"] = d / "folder"
    files["folder"].mkdir()
    return files


def _digests(folder: Path) -> dict[str, str]:
    return {
        str(p): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


# (arguments with {name} placeholders for the input files, regex the one line must match)
CASES: list[tuple[str, list[str], str]] = [
    # info
    ("info-missing", ["info", "{folder}/nope.h5"], r"does not exist; check the path"),
    ("info-directory", ["info", "{folder}"], r"is a directory"),
    ("info-text", ["info", "{text}"], r"not an HDF5 file"),
    ("info-truncated", ["info", "{truncated}"], r"truncated or corrupted"),
    ("info-foreign", ["info", "{foreign}"], r"not a hapsmodel file"),
    ("info-other-kind", ["info", "{other_kind}"], r"'hapsmodel-foo'.*cannot summarize"),
    ("info-newer", ["info", "{newer}"], r"schema version 99.*upgrade hapsmodel"),
    ("info-empty-roi", ["info", "{no_roi}"], r"selects no receiver.*ROI rule"),
    ("info-v1-result", ["info", "{v1_result}"], r"schema version 1, but .* reads result"),
    ("info-damaged-result", ["info", "{no_history}"], r"history is missing"),
    ("info-no-argument", ["info"], r"Missing argument 'FILE'"),
    # evaluate
    ("evaluate-two-numbers", ["evaluate", "{scenario}", "--haps", "10,60"], r"AZ_DEG,EL_DEG,ALT_M"),
    ("evaluate-words", ["evaluate", "{scenario}", "--haps", "a,b,c"], r"AZ_DEG,EL_DEG,ALT_M"),
    ("evaluate-inf", ["evaluate", "{scenario}", "--haps", "10,60,inf"], r"finite"),
    ("evaluate-nan", ["evaluate", "{scenario}", "--haps", "nan,60,20000"], r"finite"),
    (
        "evaluate-nine-haps",
        ["evaluate", "{scenario}", *[a for i in range(9) for a in ("--haps", f"{40 * i},50,2e4")]],
        r"has 9 HAPS; this problem allows 1\.\.8",
    ),
    ("evaluate-preset", ["evaluate", "{scenario}", "--errors", "foggy"], r"unknown error preset"),
    ("evaluate-below", ["evaluate", "{scenario}", "--haps", "10,-95,20000"], r"elevation"),
    ("evaluate-missing", ["evaluate", "{folder}/nope.h5"], r"does not exist"),
    ("evaluate-result", ["evaluate", "{run}"], r"'hapsmodel-result' file, not a scenario"),
    ("evaluate-empty-roi", ["evaluate", "{no_roi}"], r"selects no receiver"),
    # solve: options
    ("solve-unknown-solver", ["solve", "{scenario}", "--solver", "nope"], r"unknown solver 'nope'"),
    ("solve-greedy-az-0", ["solve", "{scenario}", "--solver", "greedy", "--grid-az-deg", "0"], r"az_step_deg must be > 0"),
    ("solve-greedy-el-negative", ["solve", "{scenario}", "--solver", "greedy", "--grid-el-deg", "-1"], r"el_step_deg must be > 0"),
    ("solve-greedy-alt-0", ["solve", "{scenario}", "--solver", "greedy", "--grid-alt-km", "0"], r"alt_step_m must be > 0"),
    ("solve-greedy-refine-0", ["solve", "{scenario}", "--solver", "greedy", "--grid-refine", "0"], r"refine must be >= 1"),
    ("solve-grid-without-greedy", ["solve", "{scenario}", *TINY, "--grid-az-deg", "5"], r"unknown option\(s\) az_step_deg"),
    ("solve-generations-0", ["solve", "{scenario}", *TINY, "--generations", "0"], r"generations must be >= 1"),
    ("solve-generations-text", ["solve", "{scenario}", "--generations", "abc"], r"not a valid integer"),
    ("solve-odd-population", ["solve", "{scenario}", *TINY, "--pop-size", "7"], r"pop_size must be an even"),
    ("solve-huge-population", ["solve", "{scenario}", "--pop-size", "40000"], r"GiB of memory.*smaller population"),
    ("solve-negative-seed", ["solve", "{scenario}", *TINY, "--seed", "-1"], r"seed must lie in 0\.\.2\*\*63-1"),
    ("solve-huge-seed", ["solve", "{scenario}", *TINY, "--seed", "99999999999999999999999"], r"seed must lie in"),
    ("solve-counts", ["solve", "{scenario}", *TINY, "--n-min", "5", "--n-max", "3"], r"n_min=5, n_max=3"),
    ("solve-n-min-0", ["solve", "{scenario}", *TINY, "--n-min", "0"], r"n_min=0"),
    ("solve-tau", ["solve", "{scenario}", *TINY, "--threshold-m", "-1"], r"threshold_m must be a positive"),
    ("solve-tau-nan", ["solve", "{scenario}", *TINY, "--threshold-m", "nan"], r"threshold_m must be a positive"),
    ("solve-every", ["solve", "{scenario}", *TINY, "--checkpoint-every", "-1"], r"checkpoint_every must be >= 0"),
    ("solve-preset", ["solve", "{scenario}", *TINY, "--errors", "foggy"], r"unknown error preset"),
    ("solve-twice", ["solve", "{scenario}", *TINY, "--solver", TOY_NAME], r"named twice"),
    (
        "solve-option-not-taken",
        ["solve", "{scenario}", "--solver", TOY_SCAN_NAME, "--pop-size", "8"],
        r"unknown option\(s\) pop_size",
    ),
    ("solve-empty-roi", ["solve", "{no_roi}", *TINY], r"selects no receiver"),
    ("solve-missing-scenario", ["solve", "{folder}/nope.h5", *TINY], r"does not exist"),
    # solve: outputs
    ("solve-over-scenario", ["solve", "{scenario}", *TINY, "-o", "{scenario}", "--overwrite"], r"one of the command's inputs"),
    ("solve-existing", ["solve", "{scenario}", *TINY, "-o", "{run}"], r"exists; pass --overwrite"),
    ("solve-output-folder", ["solve", "{scenario}", *TINY, "-o", "{folder}"], r"is a directory"),
    ("solve-no-folder", ["solve", "{scenario}", *TINY, "-o", "{folder}/a/b.h5"], r"does not exist; create it first"),
    # solve: resume
    ("resume-missing", ["solve", "{scenario}", "--resume", "{folder}/nope.h5"], r"does not exist"),
    ("resume-scenario", ["solve", "{scenario}", "--resume", "{scenario}"], r"not a result file"),
    ("resume-bad-rng", ["solve", "{scenario}", "--resume", "{bad_rng}", "--generations", "4", "-o", "x.h5"], r"random-generator state"),
    ("resume-bad-x", ["solve", "{scenario}", "--resume", "{bad_x}", "--generations", "4", "-o", "x.h5"], r"X \(8, 3, 3\).*does not fit|does not fit the problem"),
    ("resume-other-scenario", ["solve", "{other_scenario}", "--resume", "{run}"], r"was made for scenario demo\.h5"),
    ("resume-seed", ["solve", "{scenario}", "--resume", "{run}", "--seed", "5"], r"--seed 5 differs"),
    ("resume-fewer", ["solve", "{scenario}", "--resume", "{run}", "--generations", "1"], r"beyond the 1 generations"),
    ("resume-v1", ["solve", "{scenario}", "--resume", "{v1_result}"], r"schema version 1"),
    ("resume-into-scenario", ["solve", "{scenario}", "--resume", "{run}", "-o", "{scenario}"], r"one of the command's inputs"),
]  # fmt: skip


@pytest.mark.parametrize(("args", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_command_refuses_with_one_line(
    args: list[str],
    message: str,
    inputs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    before = _digests(inputs["scenario"].parent)
    argv = [a.format(**{k: str(v) for k, v in inputs.items()}) for a in args]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    out = capsys.readouterr()
    assert exit_info.value.code == 2, out.err
    assert "Traceback" not in out.err and out.out == ""
    assert out.err.count("\n") == 1 and out.err.startswith("error: "), out.err
    assert __import__("re").search(message, out.err), out.err
    assert list(tmp_path.iterdir()) == []
    assert _digests(inputs["scenario"].parent) == before


def _problem(inputs: dict[str, Path]) -> hm.PlacementProblem:
    return hm.PlacementProblem(hm.Scenario.load(inputs["scenario"]))


API_CASES: list[tuple[str, Callable[[dict[str, Path]], Any], type[HapsmodelError], str]] = [
    ("problem-none", lambda i: hm.PlacementProblem(None), InvalidInputError, r"needs a hapsmodel\.Scenario"),
    ("problem-counts-text", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), n_min="abc"), InvalidInputError, r"n_min must be a whole number of HAPS"),
    ("problem-old-count-keyword", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), n_haps=(1, 3)), InvalidInputError, r"unknown problem setting\(s\) n_haps; the settings are n_min, n_max"),
    ("problem-counts-zero", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), n_min=0, n_max=3), InvalidInputError, r"n_min=0"),
    ("problem-counts-float", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), n_min=1.5, n_max=3), InvalidInputError, r"whole number of HAPS"),
    ("problem-tau-text", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), threshold_m="x"), InvalidInputError, r"threshold_m must be a positive"),
    ("problem-preset", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), errors="foggy"), HapsmodelError, r"unknown error preset"),
    ("problem-snapshots", lambda i: hm.PlacementProblem(hm.Scenario.load(i["scenario"]), snapshots=[999]).snapshot_indices, InvalidInputError, r"snapshot indices must lie in"),
    ("evaluate-text", lambda i: _problem(i).evaluate("abc"), InvalidInputError, r"configurations must be"),
    ("evaluate-shape", lambda i: _problem(i).evaluate([np.zeros((1, 6))]), InvalidInputError, r"\(n, 3\) array.*\(1, 6\)"),
    ("evaluate-inf", lambda i: _problem(i).evaluate([[np.inf, 0.0, 0.0]]), InvalidInputError, r"finite"),
    ("solve-seed", lambda i: hm.solve(_problem(i), "asdnsga2", seed=-1), InvalidInputError, r"seed must lie in"),
    ("solve-name", lambda i: hm.solve(_problem(i), "nope"), InvalidInputError, r"unknown solver 'nope'"),
    ("solve-generations-text", lambda i: hm.solve(_problem(i), "asdnsga2", generations="10"), InvalidInputError, r"generations must be a whole number"),
    ("solve-population", lambda i: hm.solve(_problem(i), "asdnsga2", pop_size=5), InvalidInputError, r"even number"),
    ("solve-option", lambda i: hm.solve(_problem(i), "asdnsga2", colour=3), InvalidInputError, r"unknown option\(s\) colour"),
    ("solve-budget", lambda i: hm.solve(_problem(i), "asdnsga2", max_evaluations=0), InvalidInputError, r"max_evaluations must be >= 1"),
    ("solve-not-a-problem", lambda i: hm.solve("x", "asdnsga2"), InvalidInputError, r"needs a hapsmodel\.PlacementProblem"),
    ("solve-warm-start", lambda i: hm.solve(_problem(i), "mopso", generations=1, pop_size=4, warm_start="abc"), InvalidInputError, r"configurations must be"),
    ("save-over-scenario", lambda i: hm.Result.load(i["run"]).save(i["scenario"], _problem(i), i["scenario"]), InvalidInputError, r"is the scenario file"),
    ("load-result-missing", lambda i: hm.Result.load(i["folder"] / "nope.h5"), DataFileError, r"does not exist"),
    ("load-result-solver", lambda i: hm.Result.load(i["run"], "nsga3"), DataFileError, r"holds no solver 'nsga3'"),
    ("load-scenario-result", lambda i: hm.Scenario.load(i["run"]), DataFileError, r"not a scenario file"),
    ("read-results-scenario", lambda i: hm.read_results(i["scenario"]), DataFileError, r"not a result file"),
]  # fmt: skip


@pytest.mark.parametrize(("call", "error", "message"), [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES])  # fmt: skip
def test_api_refuses_with_a_hapsmodel_error(
    call: Callable[[dict[str, Path]], Any],
    error: type[HapsmodelError],
    message: str,
    inputs: dict[str, Path],
) -> None:
    before = _digests(inputs["scenario"].parent)
    with pytest.raises(error, match=message):
        call(inputs)
    assert _digests(inputs["scenario"].parent) == before


def test_the_table_is_large_enough() -> None:
    assert len(CASES) + len(API_CASES) >= 60
