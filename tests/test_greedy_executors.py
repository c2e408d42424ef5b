"""Greedy-Add gives the same result in this process, on 2 local processes and on a 2-worker
Dask LocalCluster on 127.0.0.1 (candidate chunks as executor tasks), also when a step is
stopped and resumed on another backend."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.executor import make_executor
from hapsmodel.model.grid import CandidateGrid
from hapsmodel.solvers.run import run

OPTIONS = {"az_step_deg": 10.0, "el_step_deg": 5.0, "alt_step_m": 1000.0, "chunk_size": 300}
BACKENDS = {"processes": {"workers": 2, "backend": "processes"}, "dask": {"workers": 2}}


def _text(result: hm.Result) -> str:
    return json.dumps([{k: v for k, v in e.items() if k != "runtime_s"} for e in result.history])


def _same(a: hm.Result, b: hm.Result) -> None:
    for key in ("X", "counts", "F", "CV"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key
    assert _text(a) == _text(b) and a.n_evaluations == b.n_evaluations


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_greedy_is_identical_on_every_backend(demo, backend: str) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    here = run(prob, ["greedy"], OPTIONS)["greedy"]
    with make_executor(**BACKENDS[backend]) as executor:
        spread = run(prob, ["greedy"], OPTIONS, executor=executor)["greedy"]
        checkpoints: list = []
        asked = iter(range(10_000))
        stopped = run(
            prob,
            ["greedy"],
            OPTIONS,
            executor=executor,
            should_stop=lambda: next(asked) == 13,  # inside step 2 (10 chunks a step)
            on_checkpoint=checkpoints.append,
        )["greedy"]
    assert stopped.status == "interrupted" and stopped.generation == 1
    size = len(CandidateGrid.for_region(prob.region, **{k: OPTIONS[k] for k in list(OPTIONS)[:3]}))
    assert 0 < checkpoints[-1].states["greedy"]["partial"][0] < size
    _same(spread, here)
    _same(run(prob, ["greedy"], OPTIONS, resume=checkpoints[-1])["greedy"], here)
