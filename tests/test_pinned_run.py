"""A short seeded ``hapsmodel solve`` of the demo scenario, pinned.

The Pareto sets below (``hapsmodel solve scenarios/demo.h5 --generations 6 --pop-size 16
--seed 4``) were pinned again when the method's rules replaced five readings of ours: HAPS
availability referenced to the region centre, first populations uniform over the cone by sky
area, MOPSO's archive keeping every count from its first front, the crossover type decided
by both parents and one mutation trigger per pair (the earlier pins, from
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
from hapsmodel.results.result import read_results

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"

PINNED = {
    "asdnsga2": (
        [1, 2, 3, 4, 5, 6, 7, 8],
        [
            43.5518725503, 35.9147702594, 23.7233730349, 21.5348434398, 19.4079058766,
            17.6347782476, 17.3067931536, 16.4566489632,
        ],
        6,
        21.48123764223586,
    ),
    "nsga3": (
        [1, 2, 3, 4, 5, 6, 8],
        [
            45.6948664767, 28.5751652355, 24.0186468867, 22.4635125812, 19.2300679473,
            17.3742022878, 16.5491723249,
        ],
        6,
        13.180376756715631,
    ),
    "mopso": (
        [1, 3, 4, 5, 6, 8],
        [47.8805068883, 29.7376691547, 24.6409803997, 20.7872367241, 19.4112026863, 16.146771678],
        8,
        16.93759879904894,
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
        assert result.elite.count == elite_count and result.elite.meets_threshold
        np.testing.assert_allclose(np.nansum(result.X), chart_sum, rtol=1e-9)


ZDT1_PINNED = {
    "asdnsga2": (34, 20.827903455849157, 15.379748889197375, 16.22463712300812),
    "nsga3": (37, 22.61530074376677, 15.917807661604012, 18.498551513167623),
    "mopso": (40, 18.14707641211865, 16.89900816001603, 17.252845295585914),
}
"""Seeded 12-variable ZDT1 runs (population 40, 25 generations, seed 7): Pareto-set size and
the sums of the decision variables and of each objective. Pinned again with the method's
both-parent crossover rule and one mutation trigger per pair (the earlier pins, written
before the solvers' sorting and operators were compiled, are in commit dbc8335)."""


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
