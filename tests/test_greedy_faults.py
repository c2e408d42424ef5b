"""``hapsmodel solve --solver greedy`` killed with SIGKILL inside a step, then resumed.

The run saves after every chunk (``--checkpoint-every-s 0``), so a kill at a random moment
after the first checkpoint usually lands inside a step; resuming must end identical to an
uninterrupted run (Pareto set, evaluations, history without wall times).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_solve_faults import _kill_at, _leftovers, _same_run, _solve

from hapsmodel.results.result import read_results

RUN = ["--solver", "greedy", "--grid-az-deg", "2", "--grid-el-deg", "2", "--grid-alt-km", "1"]
RUN += ["--grid-chunk", "2000", "--n-max", "5", "--checkpoint-every-s", "0"]
CANDIDATES = 180 * 40 * 5  # azimuths x elevations 10..88 x altitudes 18..22 km


@pytest.mark.parametrize(
    "moments",
    [pytest.param(1, id="1-kill"), pytest.param(12, id="12-kills", marks=pytest.mark.slow)],
)
def test_greedy_killed_inside_a_step_resumes_identical(tmp_path: Path, moments: int) -> None:
    straight = tmp_path / "straight.h5"
    assert _solve([*RUN, "-o", str(straight)], None).returncode == 0
    expected = read_results(straight)
    inside = 0
    for k, delay_s in enumerate(np.random.default_rng(17).uniform(0.2, 2.5, moments)):
        folder = tmp_path / f"kill{k}"
        folder.mkdir()
        out = folder / "run.h5"
        if _kill_at(out, None, float(delay_s), RUN) == 0:
            again = _solve([*RUN, "-o", str(out), "--overwrite"], None)
        else:
            partial = read_results(out).checkpoint().states["greedy"]["partial"]
            inside += int(0 < partial[0] < CANDIDATES)
            again = _solve(["--resume", str(out)], None)
        assert again.returncode == 0, again.stderr
        _same_run(read_results(out), expected)
        assert _leftovers(folder) == []
    assert inside >= 1  # at least one kill landed inside a step
