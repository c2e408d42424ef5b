"""A short seeded ``hapsmodel solve`` of the demo scenario, pinned.

The Pareto sets below (``hapsmodel solve scenarios/demo.h5 --generations 6 --pop-size 16
--seed 4``) were pinned again when the method's rules replaced three readings of ours: HAPS
availability referenced to the region centre, first populations uniform over the cone by sky
area, and MOPSO's archive keeping every count from its first front (the earlier pins, from
commit 2f9cdce, are in its history); a restructure, a speed-up or a new platform must
reproduce them. Counts, evaluation
numbers and the elite are integers and compared exactly; average PEBs and chart coordinates
are floats, compared to 1e-9 relative (they are bit-identical on the machine that pinned
them; other CPUs or library builds may round differently in the last digits).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _problems import zdt1

from hapsmodel.cli import main
from hapsmodel.result import read_results

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"

PINNED = {
    "asdnsga2": (
        [1, 2, 3, 4, 5, 6, 8],
        [
            43.8803261987, 29.3264137804, 26.6869401197, 23.1412583411, 19.2579221687,
            17.9939108561, 16.2672466108,
        ],
        6,
        16.006535053866553,
    ),
    "nsga3": (
        [1, 3, 4, 5, 7, 8],
        [43.140500386, 27.4538321797, 20.527557056, 19.8817349531, 18.7004697727, 15.3793710171],
        8,
        11.312812867388244,
    ),
    "mopso": (
        [1, 2, 3, 4, 5, 8],
        [44.9679716964, 40.0196204661, 29.4129991931, 24.9279491073, 17.8165590399, 15.7977870974],
        5,
        11.661562292035224,
    ),
}  # fmt: skip


def test_seeded_demo_solve_reproduces_the_pinned_pareto_sets(tmp_path: Path) -> None:
    out = tmp_path / "pinned.h5"
    args = ["solve", str(DEMO_H5), "--generations", "6", "--pop-size", "16", "--seed", "4"]
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "-o", str(out)])
    assert exit_info.value.code == 0
    run = read_results(out)
    assert run.solvers == list(PINNED)
    for name, (counts, peb_m, elite_count, chart_sum) in PINNED.items():
        result = run.results[name]
        order = np.argsort(result.counts)
        assert result.counts[order].tolist() == counts
        np.testing.assert_allclose(result.F[order, 0], peb_m, rtol=1e-9)
        assert result.n_evaluations == 16 * 7 and result.status == "completed"
        assert result.elite.n_haps == elite_count and result.elite.meets_threshold
        np.testing.assert_allclose(np.nansum(result.X), chart_sum, rtol=1e-9)


ZDT1_PINNED = {
    "asdnsga2": (40, 23.759699259609988, 15.97463729111869, 22.566387181511192),
    "nsga3": (39, 21.12155276997302, 13.643669491348506, 23.294569396873353),
    "mopso": (40, 17.55303685974244, 16.388243846682492, 17.615152613802284),
}
"""Seeded 12-variable ZDT1 runs (population 40, 25 generations, seed 7) written by the code
before the solvers' sorting and operators were compiled (commit dbc8335): Pareto-set size and
the sums of the decision variables and of each objective."""


def test_seeded_zdt1_runs_reproduce_the_pinned_fronts() -> None:
    from hapsmodel.solvers.run import run
    from hapsmodel.solvers.search import ContinuousProblem

    problem = ContinuousProblem(zdt1, np.zeros(12), np.ones(12))
    results = run(problem, list(ZDT1_PINNED), {"seed": 7, "generations": 25, "pop_size": 40})
    for name, (size, x_sum, f1_sum, f2_sum) in ZDT1_PINNED.items():
        result = results[name]
        assert len(result.F) == size, name
        np.testing.assert_allclose(np.sum(result.X[:, 0, :]), x_sum, rtol=1e-12)
        np.testing.assert_allclose(result.F.sum(axis=0), [f1_sum, f2_sum], rtol=1e-12)
