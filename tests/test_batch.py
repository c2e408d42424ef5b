"""Batches of independent solver runs: each job's result equals a direct run, bit for bit, in
this process, on 2 local processes and on a 2-worker Dask LocalCluster; bad jobs are refused
before any work."""

from __future__ import annotations

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import HapsmodelError
from hapsmodel.executor import make_executor
from hapsmodel.solvers.batch import RunJob, run_batch
from hapsmodel.solvers.run import run

SMALL = {"generations": 3, "pop_size": 12}
JOBS = [
    RunJob("asdnsga2", {**SMALL, "seed": 0}, n_haps=(1, 3)),
    RunJob("asdnsga2", {**SMALL, "seed": 1}, n_haps=(1, 3)),
    RunJob("mopso", {**SMALL, "seed": 0}, n_haps=(1, 3), threshold_m=25.0),
    RunJob("greedy", {"az_step_deg": 45.0, "el_step_deg": 20.0}, n_haps=(1, 2)),
]


def _same(a: hm.Result, b: hm.Result) -> None:
    for key in ("X", "counts", "F", "CV"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key
    assert a.solver == b.solver and a.n_evaluations == b.n_evaluations


@pytest.fixture(scope="module")
def direct(demo) -> list[hm.Result]:
    return [run(job.problem(demo), [job.solver], {job.solver: job.options})[job.solver]
            for job in JOBS]  # fmt: skip


def test_a_batch_in_this_process_equals_direct_runs(demo, direct) -> None:
    seen: list[int] = []
    results = run_batch(demo, JOBS, on_done=lambda i, _: seen.append(i))
    assert seen == [0, 1, 2, 3]
    for result, expected in zip(results, direct, strict=True):
        _same(result, expected)
    assert not np.array_equal(results[0].F, results[1].F)  # the seeds matter
    assert results[2].elite is not None


@pytest.mark.parametrize("backend", [{"workers": 2, "backend": "processes"}, {"workers": 2}])
def test_a_batch_is_identical_on_every_backend(demo, direct, backend) -> None:
    with make_executor(**backend) as executor:
        results = run_batch(demo, JOBS, executor)
    for result, expected in zip(results, direct, strict=True):
        _same(result, expected)


def test_bad_jobs_are_refused_before_any_work(demo) -> None:
    ran: list[int] = []
    for bad in (RunJob("nosuch"), RunJob("asdnsga2", {"popsize": 10}),
                RunJob("asdnsga2", n_haps=(3, 1)), RunJob("mopso", errors="nosuch")):  # fmt: skip
        with pytest.raises(HapsmodelError):
            run_batch(demo, [JOBS[0], bad], on_done=lambda i, _: ran.append(i))
    assert ran == []
