"""The objective with the ROI receivers in shards: equal to the one-call kernel to rounding,
bit-identical whatever the backend and worker count, and a solver run on it reproduces."""

from __future__ import annotations

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.executor import InProcess, make_executor
from hapsmodel.solvers.run import run

BACKENDS = {"processes": {"workers": 2, "backend": "processes"}, "dask": {"workers": 2}}


def _population(prob: hm.PlacementProblem, size: int = 40) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    configurations = []
    for n in rng.integers(0, 6, size):
        az, el = rng.uniform(0, 360, n), rng.uniform(15, 85, n)
        configurations.append(prob.haps_at(az, el, rng.uniform(18e3, 22e3, n)))
    return configurations


def test_sharded_objective_equals_the_one_call_kernel(demo) -> None:
    prob = hm.PlacementProblem(demo)
    population = _population(prob)
    whole = prob.avg_peb(population)
    n = prob.receivers.n
    for shard in (1, 7, n // 3, n, 10 * n):
        sharded = prob.with_executor(InProcess(), shard)
        assert len(sharded.shards.spans) == -(-n // shard)
        np.testing.assert_allclose(sharded.avg_peb(population), whole, rtol=1e-13)
        assert prob.shards is None  # the problem it came from is unchanged
    assert np.array_equal(sharded.with_executor(None).avg_peb(population), whole)


def test_shard_sums_add_up_to_the_per_receiver_values(demo) -> None:
    prob = hm.PlacementProblem(demo)
    population = _population(prob, 8)
    _, each = prob.avg_peb(population, per_receiver=True)  # (P, T, R) from the one-call kernel
    sharded = prob.with_executor(InProcess(), 11)
    sums = np.stack([each[:, :, lo:hi].sum(axis=(1, 2)) for lo, hi in sharded.shards.spans], 1)
    np.testing.assert_allclose(sharded.avg_peb(population), sums.sum(1) / each[0].size, rtol=1e-13)


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_shards_are_bit_identical_on_every_backend(demo, backend: str) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=5)
    population = [c for c in _population(prob) if len(c)]
    options = {"generations": 3, "pop_size": 12, "seed": 4}
    local = prob.with_executor(InProcess(), 50)
    here, run_here = local.avg_peb(population), run(local, ["asdnsga2"], options)["asdnsga2"]
    with make_executor(**BACKENDS[backend]) as executor:
        remote = prob.with_executor(executor, 50)
        there = remote.avg_peb(population)
        run_there = run(remote, ["asdnsga2"], options)["asdnsga2"]
    assert np.array_equal(here, there)
    assert np.array_equal(run_here.F, run_there.F)
    assert np.array_equal(run_here.X, run_there.X, equal_nan=True)


def test_bad_shard_sizes_are_refused(demo) -> None:
    prob = hm.PlacementProblem(demo)
    for bad in (0, -5, 2.5, True, "100"):
        with pytest.raises(InvalidInputError, match="shard_receivers"):
            prob.with_executor(InProcess(), bad)
    assert prob.shards is None
