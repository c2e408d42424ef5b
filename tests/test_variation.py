"""The whole-pool variation and its generator emulation against numpy and the per-pair path."""

from __future__ import annotations

import copy

import numba
import numpy as np
import pytest
from _problems import small_zdt1, start

import hapsmodel.solvers.variation as pool
from hapsmodel.solvers.first_population import mutation_triggers
from hapsmodel.solvers.mopso import MOPSOOptions
from hapsmodel.solvers.pool import variation_per_pair
from hapsmodel.solvers.rngstream import RawWords, choice_without_replacement, next_double
from hapsmodel.solvers.variation import variation


@numba.njit(cache=True)
def _script(words, state, ops, out_f, out_i):  # type: ignore[no-untyped-def]
    """Run draws: op (0, _, _) a double, (1, pop, size) a choice without replacement."""
    n_f = n_i = 0
    sample = np.empty(64, np.int64)
    for k in range(ops.shape[0]):
        if ops[k, 0] == 0:
            out_f[n_f] = next_double(words, state)
            n_f += 1
        else:
            choice_without_replacement(words, state, ops[k, 1], ops[k, 2], sample)
            out_i[n_i : n_i + ops[k, 2]] = sample[: ops[k, 2]]
            n_i += ops[k, 2]
    return n_f, n_i


def _ops(rng: np.random.Generator) -> np.ndarray:
    ops = []
    for _ in range(int(rng.integers(1, 25))):
        if rng.random() < 0.5:
            ops.append((0, 0, 0))
        else:
            pop = int(rng.integers(2, 40))
            ops.append((1, pop, int(rng.integers(1, pop + 1))))
    return np.array(ops, np.int64)


@pytest.mark.parametrize("buffered", [False, True])
def test_emulated_draws_equal_numpy_and_leave_the_generator_where_numpy_does(buffered):
    cases = np.random.default_rng(3)
    for _ in range(300):
        seed, ops = int(cases.integers(2**40)), _ops(cases)
        ref, emu = np.random.default_rng(seed), np.random.default_rng(seed)
        if buffered:  # a 32-bit half waiting in PCG64's buffer
            ref.integers(0, 5)
            emu.integers(0, 5)
        doubles, ints = [], []
        for op, pop, size in ops:
            if op == 0:
                doubles.append(ref.random())
            else:
                ints.extend(ref.choice(pop, size=size, replace=False).tolist())
        before = emu.bit_generator.state
        raw = RawWords.take(emu, 400)
        assert emu.bit_generator.state == before  # reading ahead does not move it
        out_f, out_i = np.empty(64), np.empty(2048, np.int64)
        n_f, n_i = _script(raw.words, raw.state, ops, out_f, out_i)
        raw.commit()
        assert not raw.overflowed
        assert out_f[:n_f].tolist() == doubles and out_i[:n_i].tolist() == ints
        assert emu.bit_generator.state == ref.bit_generator.state
        assert emu.integers(0, 2**31) == ref.integers(0, 2**31)


def test_a_budget_too_small_is_flagged():
    raw = RawWords.take(np.random.default_rng(0), 2)
    out_f, out_i = np.empty(8), np.empty(8, np.int64)
    _script(raw.words, raw.state, np.zeros((3, 3), np.int64), out_f, out_i)
    assert raw.overflowed


class _Box:
    """Blocks in a box, repaired by clipping."""

    def __init__(self, n_min: int, n_max: int, d: int) -> None:
        self.n_min, self.n_max = n_min, n_max
        self.block_lower, self.block_upper = np.full(d, -1.0), np.full(d, 2.0)

    def repair(self, X: np.ndarray, counts: np.ndarray) -> np.ndarray:
        return np.clip(X, self.block_lower, self.block_upper)


def _pool(rng: np.random.Generator, n_min: int, n_max: int, d: int, P: int):  # type: ignore[no-untyped-def]
    counts = rng.integers(n_min, n_max + 1, P)
    X = np.full((P, n_max, d), np.nan)
    for i in range(P):
        X[i, : counts[i]] = rng.uniform(-1.0, 2.0, (counts[i], d))
        if i and counts[i] == counts[i - 1] and rng.random() < 0.2:
            X[i] = X[i - 1]  # identical parents: SBX copies, BLX collapses
    K = P // 2
    pairs = rng.integers(0, P, (K, 2))
    kinds = np.where(rng.random(K) < 0.5, "sbx", "blx")
    cross = rng.random(K) < 0.9
    mut = rng.random((P, n_max + 1)) < float(rng.choice([0.1, 0.5]))
    return X, counts, pairs, kinds, cross, mut


def _both(args, eta_c, eta_m, problem, seed, alpha=0.5):  # type: ignore[no-untyped-def]
    ref, new = np.random.default_rng(seed), np.random.default_rng(seed)
    a = variation_per_pair(*args, eta_c, eta_m, problem, ref, alpha=alpha)
    b = variation(*args, eta_c, eta_m, problem, new, alpha=alpha)
    return a, b, ref, new


def _same(a, b, ref, new) -> bool:  # type: ignore[no-untyped-def]
    """Same children, and both generators continue with the same 32- and 64-bit draws."""
    return (
        np.array_equal(a[0], b[0], equal_nan=True)
        and np.array_equal(a[1], b[1])
        and ref.integers(0, 2**32, 5, dtype=np.uint32).tolist()
        == new.integers(0, 2**32, 5, dtype=np.uint32).tolist()
        and ref.random() == new.random()
    )


def test_whole_pool_variation_is_bit_identical_to_the_per_pair_path():
    cases = np.random.default_rng(5)
    for _ in range(150):
        n_min = int(cases.integers(1, 4))
        n_max = n_min + int(cases.integers(0, 6))
        d, P = int(cases.integers(1, 5)), 2 * int(cases.integers(2, 20))
        problem = _Box(n_min, n_max, d)
        args = _pool(cases, n_min, n_max, d, P)
        eta_c, eta_m = float(cases.choice([20.0, 2.0, 0.5])), float(cases.choice([20.0, 3.0]))
        alpha = float(cases.choice([0.5, 0.0, 2.0]))
        a, b, ref, new = _both(args, eta_c, eta_m, problem, int(cases.integers(2**40)), alpha)
        assert _same(a, b, ref, new), (n_min, n_max, d, P)


def test_fixed_length_30_variables_at_population_800():
    cases = np.random.default_rng(8)
    problem = _Box(1, 1, 30)
    args = _pool(cases, 1, 1, 30, 800)
    assert _same(*_both(args, 20.0, 20.0, problem, 11))


def test_every_count_rechecked_with_numpy_gives_the_same_children(monkeypatch):
    cases = np.random.default_rng(12)
    problem = _Box(1, 8, 2)
    monkeypatch.setattr(pool, "_COUNT_MARGIN", 1.0)  # every count is within 1 of an edge
    for _ in range(20):
        args = _pool(cases, 1, 8, 2, 30)
        assert _same(*_both(args, 20.0, 20.0, problem, int(cases.integers(2**40))))


def test_a_retry_after_too_small_a_budget_gives_the_same_children(monkeypatch):
    cases = np.random.default_rng(9)
    problem = _Box(1, 6, 3)
    args = _pool(cases, 1, 6, 3, 40)
    monkeypatch.setattr(pool, "_word_budget", lambda K, n_max, d: 3)
    assert _same(*_both(args, 20.0, 20.0, problem, 12))


def test_the_per_pair_path_takes_over_when_the_plan_cannot_be_used(monkeypatch):
    cases = np.random.default_rng(10)
    problem = _Box(1, 8, 3)
    args = _pool(cases, 1, 8, 3, 30)
    mt_ref = np.random.Generator(np.random.MT19937(4))
    mt_new = np.random.Generator(np.random.MT19937(4))
    a = variation_per_pair(*args, 20.0, 20.0, problem, mt_ref)
    b = variation(*args, 20.0, 20.0, problem, mt_new)  # not PCG64: no emulation
    assert _same(a, b, mt_ref, mt_new)
    monkeypatch.setattr(pool.VariationPlan, "counts_agree", lambda self, *args: False)
    assert _same(*_both(args, 20.0, 20.0, problem, 13))


def test_swarm_mutation_of_the_whole_swarm_equals_particle_by_particle():
    problem = small_zdt1()
    problem.n_max = 4  # variable-length blocks of the 5 ZDT1 variables
    options = MOPSOOptions(seed=2, pop_size=40, generations=3, p_m=0.4)
    solver = start(problem, options, "mopso")
    solver.V = np.where(np.isnan(solver.X), np.nan, _velocities(solver.X))
    twin = copy.deepcopy(solver)
    touched = solver._mutate()
    mut = mutation_triggers(2, 1, 40, 5, 0.4, group=1)  # MOPSO: one trigger per particle
    expected = twin._mutate_each(mut)
    assert mut[:, 0].any() and np.array_equal(touched, expected)
    for name in ("X", "V", "counts"):
        assert np.array_equal(getattr(solver, name), getattr(twin, name), equal_nan=True), name
    assert solver.rng.bit_generator.state == twin.rng.bit_generator.state


def _velocities(X: np.ndarray) -> np.ndarray:
    """Distinct non-zero velocities, so carried rows can be told apart."""
    return np.random.default_rng(1).normal(size=X.shape)


def test_one_mutation_trigger_per_pair_as_in_the_method() -> None:
    n, width, p_m = 4000, 9, 0.1
    mut = mutation_triggers(5, 3, n, width, p_m)
    rng = np.random.default_rng([5, 3, 2])  # the trigger stream, by hand
    pair_hit = rng.random(n // 2) < p_m
    per_variable = rng.random((n, width)) < 1.0 / width
    np.testing.assert_array_equal(mut, np.repeat(pair_hit, 2)[:, None] & per_variable)
    pairs = mut.reshape(n // 2, 2, width)
    untriggered = ~np.repeat(pair_hit, 1)
    assert not pairs[untriggered].any()  # an untriggered pair: neither child mutates
    # a triggered child mutates one variable on average, whatever its length
    assert abs(mut[np.repeat(pair_hit, 2)].sum(axis=1).mean() - 1.0) < 0.1
    old = mutation_triggers(5, 3, n, width, p_m, rule="variable")
    np.testing.assert_array_equal(old, np.random.default_rng([5, 3, 2]).random((n, width)) < p_m)
    particle = mutation_triggers(5, 3, 7, width, p_m, group=1)
    rng = np.random.default_rng([5, 3, 2])
    hit = rng.random(7) < p_m
    np.testing.assert_array_equal(particle, hit[:, None] & (rng.random((7, width)) < 1 / width))
    fixed = mutation_triggers(5, 3, 7, 2, p_m, group=1, fixed_count=True)  # one block, no count
    rng = np.random.default_rng([5, 3, 2])
    hit = rng.random(7) < p_m
    rng.random((7, 2))
    np.testing.assert_array_equal(fixed[:, 1], hit)  # a triggered particle's block mutates
    assert not fixed[:, 0].any()
