"""Batches of independent solver runs: each job's result equals a direct run, bit for bit, in
this process, on 2 local processes and on a 2-worker Dask LocalCluster, with jobs on two
scenarios in one batch; a job that fails inside its task is captured (its error, in its place)
while the others finish; bad jobs are refused before any work."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import HapsmodelError, InvalidInputError
from hapsmodel.executor import make_executor
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.solvers.batch import JobFailure, RunJob, run_batch
from hapsmodel.solvers.run import run

SMALL = {"generations": 3, "pop_size": 12}
JOBS = [
    RunJob("asdnsga2", {**SMALL, "seed": 0}, ProblemSettings(n_min=1, n_max=3)),
    RunJob("asdnsga2", {**SMALL, "seed": 1}, ProblemSettings(n_min=1, n_max=3)),
    RunJob("mopso", {**SMALL, "seed": 0}, ProblemSettings(n_min=1, n_max=3, threshold_m=25.0)),
    RunJob("greedy", {"az_step_deg": 45.0, "el_step_deg": 20.0}, ProblemSettings(n_min=1, n_max=2)),
    RunJob("nsga3", {**SMALL, "seed": 2}, scenario=1),
]
# 2 azimuths x 1 elevation x 2 altitudes: fewer grid candidates than the 5 HAPS to place, which
# the SDP solver finds only once it runs (the options themselves are valid)
TOO_COARSE = {"coarse_az_step_deg": 180.0, "coarse_el_step_deg": 80.0}


@pytest.fixture(scope="module")
def scenarios(demo) -> list[hm.Scenario]:
    """The demo scenario and a second one: the same city with 2..4 HAPS and tau 30 m."""
    settings = dataclasses.replace(demo.settings, n_min=2, n_max=4, peb_threshold_m=30.0)
    return [demo, dataclasses.replace(demo, settings=settings)]


def _same(a: hm.Result, b: hm.Result) -> None:
    for key in ("X", "counts", "F", "CV"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key
    assert a.solver == b.solver and a.n_evaluations == b.n_evaluations


@pytest.fixture(scope="module")
def direct(scenarios) -> list[hm.Result]:
    return [run(job.problem(scenarios[job.scenario]), [job.solver], {job.solver: job.options})
            [job.solver] for job in JOBS]  # fmt: skip


def test_a_batch_in_this_process_equals_direct_runs(scenarios, direct) -> None:
    seen: list[int] = []
    results = run_batch(scenarios, JOBS, on_done=lambda i, _: seen.append(i))
    assert seen == [0, 1, 2, 3, 4]
    for result, expected in zip(results, direct, strict=True):
        _same(result, expected)
    assert not np.array_equal(results[0].F, results[1].F)  # the seeds matter
    assert results[2].elite is not None
    # the last job ran on the second scenario's problem: counts 2..4, not the demo's 1..8
    assert set(results[4].counts) <= {2, 3, 4} and results[4].counts.min() >= 2


def test_one_scenario_may_be_given_alone(demo, direct) -> None:
    results = run_batch(demo, JOBS[:2])
    for result, expected in zip(results, direct[:2], strict=True):
        _same(result, expected)


@pytest.mark.parametrize("backend", [{"workers": 2, "backend": "processes"}, {"workers": 2}])
def test_a_batch_is_identical_on_every_backend(scenarios, direct, backend) -> None:
    with make_executor(**backend) as executor:
        results = run_batch(scenarios, JOBS, executor)
    for result, expected in zip(results, direct, strict=True):
        _same(result, expected)


@pytest.mark.parametrize("backend", [None, {"workers": 2, "backend": "processes"}])
def test_a_failing_job_is_captured_and_the_others_finish(scenarios, direct, backend) -> None:
    failing = RunJob("sdp", TOO_COARSE, ProblemSettings(n_min=1, n_max=5))
    jobs = [JOBS[0], failing, JOBS[4]]
    seen: list[tuple[int, str]] = []

    def on_done(index: int, outcome: hm.Result | JobFailure) -> None:
        seen.append((index, type(outcome).__name__))

    if backend is None:
        outcomes = run_batch(scenarios, jobs, on_done=on_done, capture_errors=True)
    else:
        with make_executor(**backend) as executor:
            outcomes = run_batch(scenarios, jobs, executor, on_done, capture_errors=True)
    assert seen == [(0, "Result"), (1, "JobFailure"), (2, "Result")]
    _same(outcomes[0], direct[0])
    _same(outcomes[2], direct[4])
    failure = outcomes[1]
    assert isinstance(failure, JobFailure) and failure.error == "InvalidInputError"
    assert failure.message.startswith("4 of the 4 grid candidates")
    assert str(failure) == f"InvalidInputError: {failure.message}"
    assert "fewer than the 5 HAPS to place" in failure.message


def test_without_capture_the_first_failure_reaches_the_caller(scenarios) -> None:
    seen: list[int] = []
    jobs = [JOBS[0], RunJob("sdp", TOO_COARSE, ProblemSettings(n_min=1, n_max=5)), JOBS[1]]
    with pytest.raises(InvalidInputError, match="fewer than the 5 HAPS"):
        run_batch(scenarios, jobs, on_done=lambda i, _: seen.append(i))
    assert seen == [0]


def test_bad_jobs_are_refused_before_any_work(scenarios) -> None:
    ran: list[int] = []
    for bad in (RunJob("nosuch"), RunJob("asdnsga2", {"popsize": 10}),
                RunJob("asdnsga2", {}, ProblemSettings(n_min=9)),  # above the scenarios' n_max
                RunJob("mopso", scenario=2), RunJob("mopso", scenario=-1),
                RunJob("mopso", scenario=True)):  # fmt: skip
        with pytest.raises(HapsmodelError):
            run_batch(scenarios, [JOBS[0], bad], on_done=lambda i, _: ran.append(i))
    with pytest.raises(InvalidInputError, match=r"the batch has 2; give an index in 0\.\.1"):
        run_batch(scenarios, [RunJob("mopso", scenario=2)])
    with pytest.raises(InvalidInputError, match="at least one scenario"):
        run_batch([], [JOBS[0]])
    with pytest.raises(HapsmodelError, match="nosuch"):  # refused as the job is made
        RunJob("mopso", ProblemSettings(errors="nosuch"))
    assert ran == []


def test_an_sdp_warm_started_job_equals_the_direct_warm_started_run(demo) -> None:
    coarse = {"coarse_az_step_deg": 90.0, "coarse_el_step_deg": 30.0, "receivers": 6}
    job = RunJob("asdnsga2", {**SMALL, "seed": 2}, ProblemSettings(n_min=1, n_max=3),
                 warm_start="sdp", warm_options=coarse)  # fmt: skip
    (result,) = run_batch(demo, [job])
    prob = job.problem(demo)
    warm = run(prob, ["sdp"], {"sdp": {**coarse, "seed": 2}})["sdp"]
    direct = run(prob, ["asdnsga2"], {**SMALL, "seed": 2}, warm_start=warm)["asdnsga2"]
    _same(result, direct)
    plain = run(prob, ["asdnsga2"], {**SMALL, "seed": 2})["asdnsga2"]
    assert not np.array_equal(result.F, plain.F)  # the warm start changed the run
    for bad in (RunJob("greedy", warm_start="sdp"), RunJob("asdnsga2", warm_start="greedy"),
                RunJob("asdnsga2", warm_start="sdp", warm_options={"receivers": 0})):  # fmt: skip
        with pytest.raises(HapsmodelError):
            run_batch(demo, [bad])


def test_matrix_labels_name_the_warm_start(demo) -> None:
    from hapsmodel.solvers.matrix import plan_matrix

    plan = plan_matrix({"demo": demo}, ["asdnsga2", "asdnsga2+sdp"], 2,
                       options={"generations": 3, "receivers": 6})  # fmt: skip
    warm = [(cell, job) for cell, job in plan if cell.solver == "asdnsga2+sdp"]
    assert len(warm) == 2 and all(job.solver == "asdnsga2" for _, job in warm)
    assert all(job.warm_start == "sdp" and job.warm_options == {"receivers": 6} for _, job in warm)
    assert all(job.warm_start is None for cell, job in plan if cell.solver == "asdnsga2")
    for bad in (["greedy+sdp"], ["asdnsga2+mopso"]):
        with pytest.raises(HapsmodelError, match="warm start"):
            plan_matrix({"demo": demo}, bad, 1)


def test_cells_sharing_an_sdp_run_solve_it_once(demo, monkeypatch) -> None:
    """8 warm-started cells (2 solvers x 2 thresholds x 2 seeds) need 2 SDP runs, one per
    seed (the SDP run depends on the seed); each cell equals its own direct run."""
    from hapsmodel.solvers import sdp
    from hapsmodel.solvers.matrix import plan_matrix

    coarse = {"coarse_az_step_deg": 90.0, "coarse_el_step_deg": 30.0, "receivers": 6}
    plan = plan_matrix({"demo": demo}, ["asdnsga2+sdp", "nsga3+sdp"], 2, dths=[0.3, 0.7],
                       options={**SMALL, **coarse, "snapshots": 2},
                       settings={"n_min": [1], "n_max": [3]})  # fmt: skip
    seeds: list[int] = []
    initialize = sdp.Sdp.initialize

    def counted(self: sdp.Sdp, *args: object, **kwargs: object) -> None:
        seeds.append(self.options.seed)
        initialize(self, *args, **kwargs)

    monkeypatch.setattr(sdp.Sdp, "initialize", counted)
    results = run_batch(demo, [job for _, job in plan])
    assert len(plan) == 8 and sorted(seeds) == [0, 1]
    for index in (0, 7):  # asdnsga2 dth 0.3 seed 0, nsga3 dth 0.7 seed 1
        job = plan[index][1]
        prob = job.problem(demo)
        warm_options = {**job.warm_options, "seed": job.options["seed"]}
        warm = run(prob, ["sdp"], {"sdp": warm_options})["sdp"]
        direct = run(prob, [job.solver], {job.solver: job.options}, warm_start=warm)
        _same(results[index], direct[job.solver])


def test_one_warm_start_path_checks_and_seeds_every_caller() -> None:
    from hapsmodel.solvers.warm_start import check_warm_start, warm_start_options

    assert warm_start_options({"receivers": 6}, 4) == {"receivers": 6, "seed": 4}
    assert warm_start_options({"receivers": 6, "seed": 1}, 4)["seed"] == 4  # the run's seed
    assert warm_start_options({}, None) == {}
    check_warm_start(["asdnsga2", "mopso"], "sdp", {"receivers": 6})  # accepted
    check_warm_start(["greedy"], None)  # no warm start: nothing to check
    for solvers, start, options, message in (
        (["greedy"], "sdp", {}, r"greedy take no warm start"),
        (["asdnsga2"], "greedy", {}, r"unknown warm start 'greedy'; the one offered is sdp"),
        (["asdnsga2"], "sdp", {"popsize": 3}, r"unknown option\(s\) popsize for solver 'sdp'"),
        (["sdp"], "configurations", {}, r"sdp take no warm start"),
    ):
        with pytest.raises(InvalidInputError, match=message):
            check_warm_start(solvers, start, options)
