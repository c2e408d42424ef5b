"""Short ``repr`` and ``_repr_html_`` of the values a notebook shows: what a planner asks first,
never the arrays."""

from __future__ import annotations

from pathlib import Path

import hapsmodel as hm

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"


def test_reprs_are_one_short_line_and_html_a_table(tmp_path: Path) -> None:
    scenario = hm.Scenario.load(DEMO_H5)
    problem = hm.PlacementProblem(scenario, n_max=3)
    result = hm.solve(problem, "asdnsga2", generations=1, pop_size=8, seed=1)
    result.save(tmp_path / "r.h5", problem, DEMO_H5)
    run = hm.read_results(tmp_path / "r.h5")
    for value, start in ((scenario, "Scenario('demo', 2397 receivers, 414 in the ROI"),
                         (problem, "PlacementProblem('demo', 1..3 HAPS, tau 18 m"),
                         (result, "Result('asdnsga2', completed, "),
                         (run, "ResultFile(")):  # fmt: skip
        text = repr(value)
        assert text.startswith(start) and "\n" not in text and len(text) < 400, text
        page = value._repr_html_()
        assert page.startswith("<table>") and page.count("<tr>") >= 3 and "array" not in page
    assert "40.706363 N 74.009383 W" in repr(scenario)
    assert f"elite {result.elite.count} HAPS" in repr(result)
