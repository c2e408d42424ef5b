"""``hapsmodel report`` end to end: a report of a short demo ``solve`` and of a short
``compare`` (every figure a non-blank PNG of sensible size, the tables' numbers those of the
runs, a self-contained page), a greedy-only cell (the history figures skipped and said so),
a scenario that is not the recorded one (refused, or accepted with --force and a warning) and
unusable outputs (one line, exit code 2), and the page in headless Chromium (loads without
console errors or broken images, on a phone's and a laptop's width)."""

from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from matplotlib.image import imread

from hapsmodel.cli import main
from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.atomic import atomic_write_bytes
from hapsmodel.reporting.figure_set import FIGURE_FILES
from hapsmodel.reporting.inputs import load_inputs
from hapsmodel.results.result import read_results

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
HISTORY_FIGURES = ("convergence.png", "elite_history.png", "runtime.png")
SMALL = ["--generations", "2", "--pop-size", "8", "--n-max", "4"]


def _cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def _run(*args: object) -> None:
    """Run a command that must succeed (module fixtures cannot use capsys)."""
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    assert exit_info.value.code == 0


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A short demo solve, a short compare (asdnsga2 and greedy) and their reports."""
    root = tmp_path_factory.mktemp("report")
    solve_h5, compare_dir = root / "solve.h5", root / "compare"
    _run("solve", DEMO_H5, *SMALL, "-o", solve_h5)
    _run("compare", DEMO_H5, "--solver", "asdnsga2,greedy", "--seeds", "1", *SMALL,
         "--grid-az-deg", "45", "--grid-el-deg", "20", "-o", compare_dir)  # fmt: skip
    _run("report", solve_h5, "--scenario", DEMO_H5, "-o", root / "solve_report")
    _run("report", compare_dir, "--scenario", DEMO_H5, "-o", root / "compare_report")
    return {
        "solve": solve_h5,
        "compare": compare_dir,
        "solve_report": root / "solve_report",
        "compare_report": root / "compare_report",
        "root": root,
    }


def _png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk (after checking the signature)."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _assert_figure_png(path: Path) -> None:
    """A PNG of sensible size that is not blank: many colours, a fair share of ink."""
    width, height = _png_size(path)
    assert 500 <= width <= 2500 and 300 <= height <= 2500, (path.name, width, height)
    pixels = (imread(path)[..., :3] * 255).astype(np.uint32)
    assert pixels.shape[:2] == (height, width)
    ink = np.mean(pixels.min(axis=-1) < 230)
    packed = (pixels[..., 0] << 16) | (pixels[..., 1] << 8) | pixels[..., 2]
    colours = np.unique(packed).size
    assert ink > 0.02 and colours > 50, (path.name, ink, colours)


@pytest.mark.parametrize("which", ["solve_report", "compare_report"])
def test_every_figure_is_a_nonblank_png(runs: dict[str, Path], which: str) -> None:
    folder = runs[which]
    for name in FIGURE_FILES:
        _assert_figure_png(folder / name)
    text = (folder / "report.md").read_text()
    assert [m for m in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)] == list(FIGURE_FILES)
    assert "Skipped figures" not in text


def test_page_is_self_contained_with_every_image(runs: dict[str, Path]) -> None:
    folder = runs["compare_report"]
    page = (folder / "report.html").read_text()
    assert '<meta name="viewport" content="width=device-width, initial-scale=1">' in page
    assert "max-width: 100%" in page and "<script" not in page
    assert not re.search(r"""(src|href)=["'](https?:|//)""", page)
    embedded = re.findall(r'<img alt="[^"]*" src="data:image/png;base64,([^"]+)">', page)
    assert [base64.b64decode(data) for data in embedded] == [
        (folder / name).read_bytes() for name in FIGURE_FILES
    ]


def test_tables_hold_the_runs_numbers(runs: dict[str, Path]) -> None:
    text = (runs["solve_report"] / "report.md").read_text()
    for solver, result in read_results(runs["solve"]).results.items():
        best = result.best_by_count()
        cells = [f"{best[n]:.3f}" if n in best else "-" for n in range(1, 5)]
        assert f"| {solver} | - | {' | '.join(cells)} |" in text
    # the compare report's tables are compare's own summary.md, row for row
    report = (runs["compare_report"] / "report.md").read_text()
    rows = [r for r in (runs["compare"] / "summary.md").read_text().splitlines() if r[:1] == "|"]
    assert len(rows) > 10 and all(row in report for row in rows)
    assert re.search(r"\| greedy \| - \| 1 \| 0 \| 0\.\d{4} \|", report)


def test_generation_history_left_out_for_greedy(runs: dict[str, Path]) -> None:
    text = (runs["compare_report"] / "report.md").read_text()
    assert text.count("Not shown (no generation history): greedy.") == len(HISTORY_FIGURES)


def test_greedy_only_with_another_scenario_forced(
    runs: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    cell = runs["compare"] / "cells" / "demo__baseline__greedy__seed0.h5"
    other = runs["root"] / "demo.h5"  # the recorded name, but other bytes
    shutil.copy(DEMO_H5, other)
    with h5py.File(other, "a") as h5:
        h5.attrs["note"] = "changed"
    out_dir = runs["root"] / "greedy_report"
    code, _, err = _cli(capsys, "report", cell, "--scenario", other, "-o", out_dir)
    assert code == 2 and not out_dir.exists()
    assert err.count("\n") == 1 and "is not the file the results were made for" in err
    assert "--force" in err and "Traceback" not in err
    code, out, err = _cli(capsys, "report", cell, "--scenario", other, "--force", "-o", out_dir)
    assert code == 0 and err.startswith("warning: scenario") and "--force" in err
    for name in HISTORY_FIGURES:
        assert f"skipped {name}: no solver of the inputs has a generation history (greedy" in out
        assert not (out_dir / name).exists()
    made = [name for name in FIGURE_FILES if name not in HISTORY_FIGURES]
    for name in made:
        _assert_figure_png(out_dir / name)
    text = (out_dir / "report.md").read_text()
    assert "## Skipped figures" in text and "**Warning:** scenario" in text
    assert text.count("generation history (greedy run steps of another kind)") == 3


def test_recorded_scenario_is_found_beside_the_results(
    runs: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    result = tmp_path / "solve.h5"
    shutil.copy(runs["solve"], result)
    with h5py.File(result, "r+") as h5:  # as written before the relative path was recorded
        del h5.attrs["scenario_relpath"]
    code, _, err = _cli(capsys, "report", result, "-o", tmp_path / "out")
    assert code == 2 and "demo.h5" in err and "--scenario PATH" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("output", "message"),
    [
        ("a_file", "is a file; pass a folder for the report"),
        ("a_file/sub", "cannot write the report into"),
    ],
)
def test_unusable_output_is_refused(
    runs: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path, output: str,
    message: str,
) -> None:  # fmt: skip
    (tmp_path / "a_file").write_text("x")
    code, _, err = _cli(capsys, "report", runs["solve"], "--scenario", DEMO_H5, "-o",
                        tmp_path / output)  # fmt: skip
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.h5"], "missing.h5 does not exist"),
        (["--counts", "2,x"], "--counts takes HAPS counts separated by commas"),
        (["--counts", "7"], "--counts 7: no front holds a feasible configuration"),
    ],
)
def test_bad_options_are_refused(
    runs: dict[str, Path], capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str],
    message: str,
) -> None:  # fmt: skip
    inputs = [] if args[0].endswith(".h5") else [runs["solve"]]
    code, _, err = _cli(capsys, "report", *inputs, *args, "--scenario", DEMO_H5, "-o",
                        tmp_path / "out")  # fmt: skip
    assert code == 2 and message in err and "Traceback" not in err


def test_refused_atomic_write_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "x.png"
    atomic_write_bytes(target, b"old")

    def refuse(*_args: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("hapsmodel.files.atomic.os.replace", refuse)
    with pytest.raises(DataFileError, match=r"cannot write .*x\.png: Permission denied; check"):
        atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["x.png"]


CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium through selenium; skips when it is absent (fails instead when
    HAPSMODEL_REQUIRE_BROWSER=1, as CI sets it)."""
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.is_file()]
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        missing.append("the selenium package (pip install -e '.[dev]')")
    if missing:
        reason = f"headless-browser test needs {', '.join(missing)} (apt-get install chromium " \
            "chromium-driver)"
        if os.environ.get("HAPSMODEL_REQUIRE_BROWSER") == "1":
            pytest.fail(f"{reason}; HAPSMODEL_REQUIRE_BROWSER=1, so this is an error")
        pytest.skip(reason)
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


@pytest.mark.parametrize(("width", "height"), [(390, 844), (1366, 768)])
def test_page_loads_in_chromium(runs: dict[str, Path], browser, width: int, height: int) -> None:
    browser.set_window_size(width, height)
    browser.get((runs["compare_report"] / "report.html").resolve().as_uri())
    from selenium.webdriver.support.ui import WebDriverWait

    # a second get of the same page may return before its load event: wait for it (30 s)
    WebDriverWait(browser, 30).until(
        lambda driver: driver.execute_script("return document.readyState") == "complete"
    )
    severe = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert severe == []
    sizes = browser.execute_script(
        "return Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.width]);"
    )
    assert len(sizes) == len(FIGURE_FILES) and all(done and w > 0 for done, w, _ in sizes)
    if width < 700:  # a phone: every figure at its own pixel size, its labels readable
        assert all(shown == natural for _, natural, shown in sizes), sizes
    else:  # a laptop: no figure wider than the page
        assert all(shown <= min(natural, width) for _, natural, shown in sizes), sizes
    # nothing wider than the screen: images shrink, wide tables scroll in their own box
    page_width = browser.execute_script("return document.documentElement.scrollWidth")
    view_width = browser.execute_script("return window.innerWidth")
    assert page_width <= view_width
    shot = imread(io.BytesIO(browser.get_screenshot_as_png()))[..., :3]
    assert np.ptp(shot.reshape(-1, 3), axis=0).max() > 0.5  # not a single colour


def test_inputs_find_the_recorded_scenario_and_name_cells(runs: dict[str, Path], tmp_path: Path
                                                          ) -> None:  # fmt: skip
    folder = tmp_path / "cmp"
    (folder / "cells").mkdir(parents=True)
    shutil.copy(DEMO_H5, folder / "demo.h5")  # the recorded name, in the comparison folder
    cell = runs["compare"] / "cells" / "demo__baseline__asdnsga2__seed0.h5"
    shutil.copy(cell, folder / "cells" / "demo__baseline__asdnsga2__dth0.3__seed2.h5")
    data = load_inputs([folder])
    assert data.scenario_path == folder / "demo.h5" and data.warnings == []
    assert [(c.solver, c.dth, c.seed) for c in data.cells] == [("asdnsga2", 0.3, 2)]
    assert data.problem.count_bounds == (1, 4) and data.scenario.n_receivers == 2397
    run = read_results(runs["solve"])
    data = load_inputs([runs["solve"]], DEMO_H5)
    assert [(c.solver, c.dth, c.seed) for c in data.cells] == [
        (name, None, run.seed) for name in run.solvers
    ]


def test_inputs_of_two_problems_are_refused(runs: dict[str, Path], tmp_path: Path) -> None:
    other = tmp_path / "tau20.h5"
    shutil.copy(runs["solve"], other)
    with h5py.File(other, "a") as h5:
        problem = json.loads(h5.attrs["problem"])
        h5.attrs["problem"] = json.dumps(problem | {"threshold_m": 20.0})
    with pytest.raises(InvalidInputError, match="made for 2 different problems"):
        load_inputs([runs["solve"], other], DEMO_H5)
