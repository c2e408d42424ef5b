"""``solve --dry-run`` and ``compare --dry-run``: the checked plan, and nothing run or written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hapsmodel.cli import main
from hapsmodel.scenario.scenario import Scenario

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"


def _run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_solve_dry_run_prints_the_budgets_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, "solve", DEMO_H5, "--pop-size", "20", "--generations", "7",
                          "--dry-run")  # fmt: skip
    assert code == 0, err
    roi = int(Scenario.load(DEMO_H5).roi.sum())
    assert f"{roi} ROI receivers x 10 snapshots, 1..8 HAPS, tau 18 m" in out
    for name in ("asdnsga2", "nsga3", "mopso"):  # 20 x (7 + 1) evaluations each
        assert re.search(rf"^{name} +20 x \(7 \+ 1\) = 160 evaluations; seed 0", out, re.M)
    assert f"{tmp_path / 'demo_result.h5'} (new run" in out
    assert list(tmp_path.iterdir()) == []  # no result, checkpoint or lock file


def test_solve_dry_run_still_refuses_bad_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _run(capsys, "solve", DEMO_H5, "--pop-size", "7", "--dry-run",
                        "-o", tmp_path / "r.h5")  # fmt: skip
    assert code == 2 and "pop_size must be an even number >= 4, got 7" in err
    assert list(tmp_path.iterdir()) == []


def test_compare_dry_run_counts_the_cells_left_and_touches_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "cmp"
    small = ["--solver", "asdnsga2,mopso", "--generations", "1", "--pop-size", "8", "-o", folder]
    assert _run(capsys, "compare", DEMO_H5, *small, "--seeds", "1")[0] == 0
    before = _files(folder)
    code, out, err = _run(capsys, "compare", DEMO_H5, *small, "--seeds", "3", "--dth", "0.3,0.7",
                          "--dry-run")  # fmt: skip
    assert code == 0, err
    # asdnsga2: 3 seeds x 2 thresholds; mopso (no dth): 3 seeds; the seed-0 mopso cell is done
    assert "cells         9: 1 finished (skipped), 8 to run" in out
    assert re.search(r"asdnsga2 +6 cells, each 8 x \(1 \+ 1\) = 16 evaluations; seeds 0, 1, 2; "
                     r"generations=1; pop_size=8; d_dec_th in 0.3, 0.7; d_obj_th in 0.3, 0.7$",
                     out, re.M)  # fmt: skip
    mopso = r"mopso +2 cells, each 8 x \(1 \+ 1\) = 16 evaluations; seeds 1, 2; gen"
    assert re.search(mopso, out)
    assert _files(folder) == before
    assert not (tmp_path / "new").exists()
    _run(capsys, "compare", DEMO_H5, *small[:-1], tmp_path / "new", "--dry-run")
    assert not (tmp_path / "new").exists()
