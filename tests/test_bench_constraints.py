"""Smoke run of ``benchmarks/bench_constraints.py`` (marked ``bench``; ``pytest -m bench``).

The script runs shortened from the repository root and must finish with exit code 0 (every
final Pareto member of the constrained runs feasible), printing its wall times, the ratios
against the unconstrained run of the same process and the repair-path counts. The timings
themselves are not asserted.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHORT = ["--generations", "3", "--pop-size", "12", "--repeats", "1"]


@pytest.mark.bench
def test_bench_constraints_runs_and_prints_its_figures() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.bench_constraints", *SHORT],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    for name in ("unconstrained", "pair", r"pair \+ per-HAPS"):
        assert re.search(rf"^{name} +\d+\.\d+ +\d+\.\d+x", out.stdout, re.M), out.stdout
    assert "first_order" in out.stdout and "NO" not in out.stdout
    assert out.stdout.count("yes (") == 2
