"""Greedy-Add beside the metaheuristics on Wall Street (real NYC buildings and TLEs).

The method reports that its metaheuristics match or beat Greedy-Add at every HAPS count.
Here greedy runs on a coarse grid (2 deg x 2 deg x 1 km) and the three metaheuristics at
their defaults (population 100 x 200 generations, one seed); the test prints the table of
best average PEB per count and asserts only the robust claim: for every count 2..6 the best
of the three metaheuristics is no worse than greedy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.spec import load_spec
from hapsmodel.solvers.run import run

REPO = Path(__file__).resolve().parents[1]
META = ["asdnsga2", "nsga3", "mopso"]


def _best_by_count(result: hm.Result) -> dict[int, float]:
    out: dict[int, float] = {}
    for (peb_m, _), n, cv in zip(result.F, result.counts, result.CV, strict=True):
        if cv <= 0:
            out[int(n)] = min(out.get(int(n), np.inf), float(peb_m))
    return out


@pytest.mark.slow
def test_metaheuristics_are_no_worse_than_greedy_at_every_count(shared_data: Path) -> None:
    prob = hm.PlacementProblem(build_scenario(load_spec(REPO / "scenarios" / "wallstreet.toml")))
    meta = run(prob, META, {"seed": 0})
    greedy = hm.solve(prob, "greedy", az_step_deg=2.0, el_step_deg=2.0, alt_step_m=1000.0)
    table = {name: _best_by_count(r) for name, r in {**meta, "greedy": greedy}.items()}
    print("\nbest average PEB (m) per HAPS count, Wall Street")
    print("HAPS " + "".join(f"{name:>10}" for name in table))
    for n in range(1, 9):
        print(f"{n:>4} " + "".join(f"{table[name].get(n, np.nan):10.3f}" for name in table))
    for n in range(2, 7):
        best_meta = min(table[name].get(n, np.inf) for name in META)
        assert best_meta <= table["greedy"][n], n
