"""Smoke runs of the benchmark scripts (marked ``bench``; run with ``pytest -m bench``).

Each script runs from the repository root with reduced settings and must finish, print its
figures and the ratio against the reference it measures in the same run. The figures
themselves are not asserted: timings belong to the benchmarks, not to tests.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

SMOKE = [
    ("bench_peb", ["--repeats", "3"], r"\d+(\.\d+)?x"),
    ("bench_evaluate", ["--repeats", "3", "--reference", "1"], r"evaluations"),
    ("bench_skyline", ["--spacing-m", "60", "--raster-receivers", "2"], r"rays/s|x"),
    ("bench_skyline", ["--city", "shibuya", "--spacing-m", "40", "--raster-receivers", "2"],
     r"with / without bridges, time per receiver\):\s+\d+\.\d+x"),
    ("bench_solve", ["--generations", "3", "--pop-size", "8"], r"selection|variation"),
    ("bench_sorting", ["--size", "200", "--repeats", "3"], r"\d+(\.\d+)?x"),
    ("bench_large_population", ["--pop-size", "40", "--evaluations", "400", "--repeats", "1"],
     r"time ratio asdnsga2 / pymoo NSGA-II: \d+\.\d+x"),
    ("bench_greedy", ["--slice", "2000", "--reference", "50"],
     r"projected exhaustive run, mixed precision .* min"),
    ("bench_shards", ["--repeats", "1"], r"speed-up \d+\.\d+x"),
    ("bench_sdp", ["--receivers", "8"], r"total \d+\.\d s for every count"),
    ("bench_startup", ["--smoke"], r"cold / warm: \d+\.\d+x"),
]  # fmt: skip


@pytest.mark.bench
@pytest.mark.parametrize(
    ("script", "args", "figure"), SMOKE, ids=[" ".join([s[0], *s[1][:2]]) for s in SMOKE]
)
def test_benchmark_script_runs_and_prints_its_figures(
    script: str, args: list[str], figure: str, shared_data: Path
) -> None:
    out = subprocess.run(
        [sys.executable, "-m", f"benchmarks.{script}", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert re.search(figure, out.stdout), out.stdout[-2000:]
