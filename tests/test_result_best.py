"""The best Pareto member of a count: the one picker reports and exports share."""

from __future__ import annotations

import numpy as np

from hapsmodel.results.result import Result


def _result(counts: list[int], peb_m: list[float], cv: list[float]) -> Result:
    k = len(counts)
    return Result(
        "toy", "completed", np.zeros((k, 3, 3)), np.array(counts), np.array(peb_m)[:, None],
        np.array(cv),
    )  # fmt: skip


def test_best_index_prefers_feasible_members_and_can_fall_back() -> None:
    r = _result([2, 2, 2, 3, 3, 4], [5.0, 3.0, 4.0, 7.0, 6.0, 2.0], [0, 1, 0, 2, 3, 0])
    assert r.best_index(2) == 2  # 3.0 is lower but infeasible
    assert r.best_index(3) is None  # no feasible 3-HAPS member
    assert r.best_index(3, feasible_only=False) == 4  # the lowest of the infeasible ones
    assert r.best_index(2, feasible_only=False) == 2  # feasible ones still come first
    assert r.best_index(5) is None and r.best_index(5, feasible_only=False) is None
    assert r.best_by_count() == {2: 4.0, 4: 2.0}


def test_ties_take_the_first_member() -> None:
    r = _result([1, 1, 1], [4.0, 2.0, 2.0], [0, 0, 0])
    assert r.best_index(1) == 1
