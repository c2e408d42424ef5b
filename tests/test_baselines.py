"""The library baselines (Platypus NSGA-II, NSGA-III, OMOPSO, SMPSO; pymoo NSGA-II): the
fixed-length encoding, the budget, batching, the archive, determinism, user constraints,
bit-identical resume, and on ZDT1 the same populations as the libraries run directly."""

from __future__ import annotations

import dataclasses
import importlib.util
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import platypus as pl
import pytest
from _problems import zdt1
from test_result_file import assert_same_result

import hapsmodel as hm
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.results.result import read_checkpoint, write_results
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers.baselines import FixedLengthEncoding, merge_front
from hapsmodel.solvers.first_population import PopulationOptions, initial_population
from hapsmodel.solvers.registry import available_solvers, make_options, solver_info
from hapsmodel.solvers.run import run
from hapsmodel.solvers.search import ContinuousProblem, HapsSearchProblem
from hapsmodel.solvers.shared import default_partitions
from hapsmodel.solvers.sorting import dominates_matrix

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"
HAS_PYMOO = importlib.util.find_spec("pymoo") is not None
PLATYPUS = ["platypus-nsga2", "platypus-nsga3", "platypus-omopso", "platypus-smpso"]
BASELINES = [*PLATYPUS, "pymoo-nsga2"] if HAS_PYMOO else PLATYPUS
SMALL = {"generations": 3, "pop_size": 8, "seed": 4}
ZDT_D, ZDT_POP, ZDT_GENERATIONS, ZDT_SEED = 10, 40, 50, 0
HV_FLOOR = 0.6  # ZDT1's whole front has 0.8767 with reference (1.1, 1.1); random search 0


@dataclass
class Recording(HapsSearchProblem):
    """The demo problem, remembering every batch it evaluates."""

    batches: list[tuple[np.ndarray, ...]] = field(default_factory=list)

    def evaluate(self, X: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F, CV = super().evaluate(X, counts)
        self.batches.append((X.copy(), np.asarray(counts).copy(), F.copy(), CV.copy()))
        return F, CV


@pytest.fixture(scope="module")
def prob(demo: Scenario) -> hm.PlacementProblem:
    return hm.PlacementProblem(demo, n_min=1, n_max=4)


@pytest.fixture(scope="module")
def recorded(prob: hm.PlacementProblem) -> dict[str, tuple[hm.Result, Recording]]:
    """Every baseline once on the demo problem (SMALL), with the batches it evaluated."""
    out = {}
    for name in BASELINES:
        search = Recording(prob)
        out[name] = (run(search, [name], SMALL)[name], search)
    return out


def assert_same_run(a: hm.Result, b: hm.Result) -> None:
    """:func:`assert_same_result` with the histories' ``elite_gdop`` left out: the run loop
    computes that figure from the elite (not the solver), and with two numba threads the GDOP
    kernel gave the same configuration 1.9150522842471212 and 1.9150522842471192 in one
    process depending on the tests run before (never with ``NUMBA_NUM_THREADS=1``)."""

    def without_gdop(result: hm.Result) -> hm.Result:
        history = [{k: v for k, v in e.items() if k != "elite_gdop"} for e in result.history]
        return dataclasses.replace(result, history=history)

    assert_same_result(without_gdop(a), without_gdop(b))


def _configurations(prob: hm.PlacementProblem, X: np.ndarray, counts: np.ndarray) -> list:
    positions = HapsSearchProblem(prob).positions(X, counts)
    return [positions[i, :n] for i, n in enumerate(counts)]


def _hypervolume(F: np.ndarray, ref: float = 1.1) -> float:
    """Two-objective hypervolume by rectangles (the independent reference)."""
    F = F[np.all(F < ref, axis=1)]
    F = F[np.argsort(F[:, 0], kind="stable")]
    volume, level = 0.0, ref
    for f1, f2 in F:
        if f2 < level:
            volume += (ref - f1) * (level - f2)
            level = f2
    return volume


# --------------------------------------------------------------------------- registry, encoding


def test_registered_with_the_population_options() -> None:
    infos = {info.name: info for info in available_solvers(include_missing=True)}
    for name in [*PLATYPUS, "pymoo-nsga2"]:
        info = infos[name]
        assert info.population_based and info.accepts_warm_start and info.handles_user_constraints
        assert info.cls.Options is PopulationOptions
        assert set(info.option_names) == {
            "seed", "max_evaluations", "generations", "pop_size", "p_c", "p_m", "eta_c", "eta_m"
        }  # fmt: skip
    assert infos["pymoo-nsga2"].requires == ("pymoo",)
    assert all(infos[name].requires == ("platypus",) for name in PLATYPUS)
    with pytest.raises(InvalidInputError, match="pop_size must be an even number"):
        make_options("platypus-smpso", pop_size=7)


def test_encoding_decodes_counts_and_slots(prob: hm.PlacementProblem) -> None:
    search = HapsSearchProblem(prob)
    e = FixedLengthEncoding.of(search)
    assert (e.count_genes, e.block_dim, e.n_var) == (1, 3, 13)
    np.testing.assert_array_equal(e.lower[:4], [0.5, *search.block_lower])
    np.testing.assert_array_equal(e.upper[-3:], search.block_upper)
    assert e.upper[0] == 4.5
    # nearest whole number, halves up, clipped to 1..4
    genes = np.array([0.5, 1.49, 1.5, 2.5, 3.499, 4.5])
    V = np.tile(e.lower, (len(genes), 1))
    V[:, 0] = genes
    np.testing.assert_array_equal(e.counts(V), [1, 1, 2, 3, 3, 4])
    X, counts = initial_population(search, 6, seed=2)
    V = e.encode(X, counts, np.random.default_rng(0))
    assert V.shape == (6, 13) and np.all((V >= e.lower) & (V <= e.upper))
    np.testing.assert_array_equal(V[:, 0], counts)
    back, back_counts = e.decode(V)
    np.testing.assert_array_equal(back_counts, counts)
    np.testing.assert_array_equal(back, X)  # active slots exact, inactive ones NaN
    moved = np.where(np.isnan(X), np.nan, X + 0.25)
    written = e.write_back(V, moved, counts)
    np.testing.assert_array_equal(e.decode(written)[0], moved)
    inactive = ~e.active(counts)
    np.testing.assert_array_equal(written[:, 1:].reshape(6, 4, 3)[inactive],
                                  V[:, 1:].reshape(6, 4, 3)[inactive])  # fmt: skip
    # a fixed count has no count gene, and an all-active encoding draws nothing
    fixed = FixedLengthEncoding.of(ContinuousProblem(zdt1, np.zeros(5), np.ones(5)))
    rng = np.random.default_rng(1)
    x = np.random.default_rng(2).random((3, 1, 5))
    np.testing.assert_array_equal(fixed.encode(x, np.ones(3, int), rng), x[:, 0])
    assert rng.random() == np.random.default_rng(1).random()


def test_merge_front_keeps_the_unique_constrained_first_front() -> None:
    rng = np.random.default_rng(5)
    F = np.round(rng.random((60, 2)), 1)  # coarse: many ties
    CV = np.where(rng.random(60) < 0.3, np.round(rng.random(60), 1), 0.0)
    X = np.round(rng.random((60, 1, 2)), 1)
    for a in (F, CV, X):
        a[::7] = a[1::7]  # duplicates
    counts = np.ones(60, np.int64)
    archive = (X[:0], counts[:0], F[:0], CV[:0])
    for part in (slice(0, 30), slice(30, 60), slice(0, 60)):  # the last batch: all again
        archive = merge_front(archive, (X[part], counts[part], F[part], CV[part]))
    Xf, _, Ff, CVf = archive
    undominated = np.flatnonzero(~dominates_matrix(F, CV).any(axis=0))
    expected = {(tuple(F[i]), CV[i], tuple(X[i].ravel())) for i in undominated}
    got = [(tuple(f), cv, tuple(x.ravel())) for f, cv, x in zip(Ff, CVf, Xf, strict=True)]
    assert len(got) == len(set(got)) and set(got) == expected and len(got) >= 2
    assert np.all(CVf == 0)


# --------------------------------------------------------------------------- demo runs


@pytest.mark.parametrize("name", BASELINES)
def test_budget_is_one_batch_per_generation(name: str, recorded: dict) -> None:
    result, search = recorded[name]
    pop, generations = SMALL["pop_size"], SMALL["generations"]
    assert result.status == "completed" and result.generation == generations
    assert result.n_evaluations == pop * (generations + 1)
    assert [len(batch[1]) for batch in search.batches] == [pop] * (generations + 1)


@pytest.mark.parametrize("name", BASELINES)
def test_front_is_the_pareto_set_of_every_evaluation(
    name: str, recorded: dict, prob: hm.PlacementProblem
) -> None:
    result, search = recorded[name]
    F, CV = (np.concatenate(parts) for parts in list(zip(*search.batches, strict=True))[2:])
    best = ~dominates_matrix(F, CV).any(axis=0)
    assert set(map(tuple, F[best])) == set(map(tuple, result.F))
    assert len(result.F) == len(set(map(tuple, result.F)))
    assert not dominates_matrix(result.F, result.CV).any()
    assert np.all(result.CV == 0) and np.all((result.counts >= 1) & (result.counts <= 4))
    np.testing.assert_array_equal(result.F[:, 1], result.counts)
    np.testing.assert_allclose(
        result.F[:, 0], prob.avg_peb(_configurations(prob, result.X, result.counts)), rtol=1e-12
    )
    final = result.population
    assert len(final.counts) == SMALL["pop_size"]
    assert np.all((final.counts >= 1) & (final.counts <= 4))
    np.testing.assert_allclose(
        final.F[:, 0], prob.avg_peb(_configurations(prob, final.X, final.counts)), rtol=1e-12
    )


@pytest.mark.parametrize("name", BASELINES)
def test_the_seed_decides_the_run(name: str, recorded: dict, prob: hm.PlacementProblem) -> None:
    result = recorded[name][0]
    assert_same_run(hm.solve(prob, name, **SMALL), result)
    other = hm.solve(prob, name, **{**SMALL, "seed": 5})
    assert not np.array_equal(other.population.X, result.population.X, equal_nan=True)


def test_platypus_leaves_the_global_random_state_alone(prob: hm.PlacementProblem) -> None:
    random.seed(99)
    before = random.getstate()
    together = run(prob, PLATYPUS, SMALL)
    assert random.getstate() == before
    random.random()  # a caller drawing between runs changes nothing either
    for name in PLATYPUS:
        assert_same_run(together[name], hm.solve(prob, name, **SMALL))


def test_a_user_constraint_is_respected(demo: Scenario) -> None:
    prob = hm.PlacementProblem(demo, n_min=1, n_max=4)
    center = prob.region.center_ecef_m
    prob.subject_to(lambda p: ca.norm_2(p - center) <= 60e3, name="range")
    for name, result in run(prob, BASELINES, SMALL).items():
        assert len(result.counts) and np.all(result.CV == 0), name
        ecef = result.positions["ecef_m"]
        for i, n in enumerate(result.counts):
            distance_m = np.linalg.norm(ecef[i, :n] - center, axis=1)
            assert np.all(distance_m <= 60e3 + 1e-6), (name, distance_m)
            assert prob.is_feasible(ecef[i, :n])
        assert np.all(result.violations["range"] == 0), name


def test_resume_is_bit_identical(tmp_path: Path, prob: hm.PlacementProblem) -> None:
    options = {**SMALL, "generations": 5}
    straight = run(prob, BASELINES, options)
    path, steps = tmp_path / "run.h5", []

    def save(checkpoint: hm.Checkpoint) -> None:
        write_results(path, checkpoint.results, DEMO_H5, prob, checkpoint.states,
                      status=checkpoint.status)  # fmt: skip

    stopped = run(
        prob, BASELINES, options, on_step=lambda solver, entry: steps.append(solver.name),
        should_stop=lambda: len(steps) >= 2 * len(BASELINES), on_checkpoint=save,
    )  # fmt: skip
    assert {r.generation for r in stopped.values()} == {2}
    resumed = run(prob, BASELINES, options, resume=read_checkpoint(path))
    for name in BASELINES:
        assert_same_run(resumed[name], straight[name])


@pytest.mark.parametrize("name", BASELINES)
def test_a_damaged_state_is_refused(name: str, prob: hm.PlacementProblem) -> None:
    search = HapsSearchProblem(prob)
    solver = solver_info(name).cls(search, make_options(name, **SMALL))
    X, counts = initial_population(search, SMALL["pop_size"], SMALL["seed"])
    solver.initialize(X, counts)
    state = solver.get_state()
    with pytest.raises(InvalidInputError, match="lacks library"):
        solver.set_state({k: v for k, v in state.items() if k != "library"})
    library = dict(state["library"])
    library.update({k: v[:, :5] for k, v in library.items() if k.endswith("_V")})
    with pytest.raises(InvalidInputError, match=r"library state .* is unusable"):
        solver.set_state({**state, "library": library})


# --------------------------------------------------------------------------- ZDT1


def _zdt1() -> ContinuousProblem:
    return ContinuousProblem(function=zdt1, lower=np.zeros(ZDT_D), upper=np.ones(ZDT_D))


def _platypus_directly(name: str, first: np.ndarray) -> np.ndarray:
    """Platypus run as a user would on ZDT1 (one Python function call per solution), from the
    same first population, options and seed; its final population's variables."""
    problem = pl.Problem(ZDT_D, 2, function=lambda v: zdt1(np.array([v]))[0].tolist())
    problem.types[:] = [pl.Real(0.0, 1.0)] * ZDT_D
    solutions = []
    for v in first.tolist():
        solution = pl.Solution(problem)
        solution.variables[:] = v
        solutions.append(solution)
    generator = pl.InjectedPopulation(solutions[::-1])
    variator = pl.GAOperator(pl.SBX(0.9, 20.0), pl.PM(0.1, 20.0))
    n = ZDT_POP
    if name == "platypus-nsga2":
        algorithm = pl.NSGAII(problem, n, generator=generator, variator=variator)
    elif name == "platypus-nsga3":
        partitions = default_partitions(2, n)
        algorithm = pl.NSGAIII(problem, partitions, generator=generator, variator=variator)
        algorithm.population_size = n
    elif name == "platypus-omopso":
        algorithm = pl.OMOPSO(problem, [0.01, 0.01], swarm_size=n, leader_size=n,
                              generator=generator, mutation_probability=0.1,
                              max_iterations=ZDT_GENERATIONS)  # fmt: skip
    else:
        algorithm = pl.SMPSO(problem, swarm_size=n, leader_size=n, generator=generator,
                             max_iterations=ZDT_GENERATIONS, mutate=pl.PM(0.1, 20.0))  # fmt: skip
    random.seed(ZDT_SEED)
    algorithm.run(n * (ZDT_GENERATIONS + 1))
    final = algorithm.population if hasattr(algorithm, "population") else algorithm.particles
    return np.array([s.variables[:] for s in final])


def _pymoo_directly(first: np.ndarray) -> np.ndarray:
    """pymoo's NSGA-II run with ``minimize`` from the same first population and seed."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM
    from pymoo.optimize import minimize

    class Zdt1(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=ZDT_D, n_obj=2, xl=0.0, xu=1.0)

        def _evaluate(self, x: np.ndarray, out: dict[str, Any], *args: Any, **kwargs: Any) -> None:
            out["F"] = zdt1(x)

    algorithm = NSGA2(pop_size=ZDT_POP, sampling=first, crossover=SBX(prob=0.9, eta=20.0),
                      mutation=PM(prob=1.0, prob_var=0.1, eta=20.0))  # fmt: skip
    res = minimize(Zdt1(), algorithm, ("n_gen", ZDT_GENERATIONS + 1), seed=ZDT_SEED)
    return res.pop.get("X")


@pytest.mark.parametrize("name", BASELINES)
def test_zdt1_runs_as_the_library_does(name: str) -> None:
    search = _zdt1()
    options = {"pop_size": ZDT_POP, "generations": ZDT_GENERATIONS, "seed": ZDT_SEED}
    result = run(search, [name], options)[name]
    first = initial_population(search, ZDT_POP, ZDT_SEED)[0][:, 0, :]
    library = _pymoo_directly(first) if name == "pymoo-nsga2" else _platypus_directly(name, first)
    np.testing.assert_array_equal(result.population.X[:, 0, :], library)
    hv = _hypervolume(result.F)
    assert hv >= _hypervolume(zdt1(library)) and hv >= HV_FLOOR, hv
    budget = np.random.default_rng(ZDT_SEED).random((result.n_evaluations, ZDT_D))
    assert _hypervolume(zdt1(budget)) < HV_FLOOR  # the same budget spent at random fails


@pytest.mark.slow
@pytest.mark.parametrize("name", BASELINES)
def test_zdt1_at_ten_thousand_evaluations(name: str) -> None:
    """Median hypervolume over 5 seeds of ZDT1 (30 variables) at 10,000 evaluations."""
    search = ContinuousProblem(function=zdt1, lower=np.zeros(30), upper=np.ones(30))
    values = []
    for seed in range(5):
        result = run(search, [name], {"pop_size": 100, "generations": 99, "seed": seed})[name]
        assert result.n_evaluations == 10_000
        values.append(_hypervolume(result.F))
    print(f"{name}: median HV {np.median(values):.4f} of {np.round(values, 4)}")
    assert np.median(values) >= 0.8
