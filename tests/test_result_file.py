"""result.h5: one Result type written and read back, its layout, the checkpoint state codec,
and the reader's checks (:mod:`hapsmodel.results.result`, :mod:`hapsmodel.files.result_file`).

The runs are made by the test-only toy solvers of ``_toy_solver.py`` (demo scenario,
population 8, a few generations).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from _toy_solver import TOY_NAME, TOY_WIDE_NAME, registered

from hapsmodel import PlacementProblem, Result, Scenario, read_results, run
from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.hdf5 import file_sha256
from hapsmodel.files.result_file import RESULT_SCHEMA_VERSION, read_states
from hapsmodel.results.result import write_results
from hapsmodel.solvers.search import HapsSearchProblem

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"
TOYS = [TOY_NAME, TOY_WIDE_NAME]
SMALL = {"generations": 3, "pop_size": 8, "seed": 4}


@pytest.fixture(autouse=True)
def toys() -> Iterator[None]:
    """The toy solvers are registered during each test only."""
    with registered():
        yield


@pytest.fixture(scope="module")
def problem() -> PlacementProblem:
    return PlacementProblem(Scenario.load(DEMO_H5))


def without_runtime(history: list[dict[str, Any]]) -> str:
    """A history as canonical text without the wall times (NaN compares equal as text)."""
    return json.dumps([{k: v for k, v in e.items() if k != "runtime_s"} for e in history])


def assert_same_result(a: Result, b: Result) -> None:
    """Bit-identical Pareto sets, decoded positions, violations, elite, counters, history."""
    for name in ("X", "counts", "F", "CV"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name
    assert list(a.positions) == list(b.positions) and list(a.violations) == list(b.violations)
    for key in a.positions:
        assert np.array_equal(a.positions[key], b.positions[key], equal_nan=True), key
    for key in a.violations:
        assert np.array_equal(a.violations[key], b.violations[key]), key
    assert a.elite == b.elite
    for name in ("X", "counts", "F", "CV"):
        x, y = getattr(a.population, name), getattr(b.population, name)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), name
    assert (a.generation, a.n_evaluations, a.status) == (b.generation, b.n_evaluations, b.status)
    assert without_runtime(a.history) == without_runtime(b.history)
    assert [e["generation"] for e in a.history] == list(range(1, a.generation + 1))


# --------------------------------------------------------------------------- round trip


def test_round_trip_gives_equal_results(tmp_path: Path, problem: PlacementProblem) -> None:
    results = run(problem, TOYS, SMALL)
    path = tmp_path / "r.h5"
    write_results(path, results, DEMO_H5, problem)
    back = read_results(path)
    with h5py.File(path, "r") as f:
        assert f.attrs["kind"] == "hapsmodel-result"
        assert f.attrs["schema_version"] == RESULT_SCHEMA_VERSION
    assert back.status == "completed" and back.solvers == TOYS
    assert (back.seed, back.generation, back.generations) == (4, 3, 3)
    assert (back.scenario_file, back.scenario_sha256) == ("demo.h5", file_sha256(DEMO_H5))
    assert back.settings.n_max == 8 and back.settings.threshold_m == 18.0
    for name in TOYS:
        a, b = results[name], back.results[name]
        assert isinstance(b, Result)
        assert_same_result(a, b)
        assert json.dumps(a.history) == json.dumps(b.history)  # runtime_s too, exactly
        assert (a.options, a.versions) == (b.options, b.versions)
        assert (a.wall_time_s, a.solver) == (b.wall_time_s, b.solver)
        assert not back.has_state[name]


def test_save_and_load_one_result(tmp_path: Path, problem: PlacementProblem) -> None:
    result = run(problem, [TOY_NAME], SMALL)[TOY_NAME]
    path = tmp_path / "one.h5"
    result.save(path, problem, DEMO_H5)
    assert_same_result(Result.load(path), result)
    assert_same_result(Result.load(path, TOY_NAME), result)
    with pytest.raises(DataFileError, match="holds no solver 'nsga3'; it holds toy-random"):
        Result.load(path, "nsga3")


def test_positions_and_violations_are_decoded_once(problem: PlacementProblem) -> None:
    result = run(problem, [TOY_NAME], SMALL)[TOY_NAME]
    ecef = HapsSearchProblem(problem).positions(result.X, result.counts)
    assert set(result.violations) == {c.name for c in problem.constraints}
    for k, n in enumerate(result.counts):
        described = problem.describe(ecef[k, :n])
        for key in ("az_deg", "el_deg", "alt_m", "ecef_m"):
            np.testing.assert_array_equal(result.positions[key][k, :n], described[key])
            assert np.isnan(result.positions[key][k, n:]).all()
        assert np.all(result.positions["el_deg"][k, :n] >= 10.0 - 1e-9)
        alt_m = result.positions["alt_m"][k, :n]
        assert np.all((alt_m > 18e3 - 1e-3) & (alt_m < 22e3 + 1e-3))
        config = result.configuration(k)
        assert config.violations == problem.violations(ecef[k, :n])
        assert config.feasible == problem.is_feasible(ecef[k, :n]) == (result.CV[k] <= 0)
        assert config.avg_peb_m == result.F[k, 0] and config.count == n
    chosen = problem.elite(result.F[:, 0], result.counts, result.CV <= 0)
    assert result.elite == chosen
    assert len(result.pareto) == len(result.counts)
    best = result.best_by_count()
    assert best == {
        int(n): float(result.F[result.counts == n, 0].min()) for n in set(result.counts.tolist())
    }


def test_layout_matches_the_documented_schema(tmp_path: Path, problem: PlacementProblem) -> None:
    results = run(problem, [TOY_NAME], SMALL)
    path = tmp_path / "r.h5"
    write_results(path, results, DEMO_H5, problem, {TOY_NAME: {"a": np.arange(3)}})
    k = results[TOY_NAME].counts.size
    i = results[TOY_NAME].elite.index
    with h5py.File(path, "r") as f:
        assert set(f.attrs) >= {
            "kind", "schema_version", "solvers", "options", "seed", "scenario_file",
            "scenario_sha256", "versions", "hapsmodel_version", "status", "problem",
        }  # fmt: skip
        assert json.loads(f.attrs["solvers"]) == [TOY_NAME]
        assert json.loads(f.attrs["options"])[TOY_NAME]["pop_size"] == 8
        assert json.loads(f.attrs["versions"])["numpy"] == np.__version__
        g = f[TOY_NAME]
        assert set(g) == {"pareto", "elite", "population", "history", "state"}
        assert set(g["population"]) == {"count", "avg_peb_m", "violation", "chart"}
        assert set(g.attrs) >= {"wall_time_s", "n_evaluations", "generation", "status"}
        shapes = {key: g["pareto"][key].shape for key in g["pareto"] if key != "violations"}
        assert shapes == {
            "count": (k,), "avg_peb_m": (k,), "violation": (k,), "chart": (k, 8, 3),
            "az_deg": (k, 8), "el_deg": (k, 8), "alt_m": (k, 8), "ecef_m": (k, 8, 3),
        }  # fmt: skip
        assert set(g["pareto/violations"]) == {"elevation_mask", "altitude_band"}
        assert g["pareto/violations/altitude_band"].shape == (k,)
        assert g["pareto/avg_peb_m"].attrs["units"] == "m"
        assert g["pareto/az_deg"].attrs["units"] == "deg"
        h = g["history"]
        assert h["best_peb_by_count_m"].shape == (3, 8)
        for key in ("generation", "n_evals", "runtime_s", "elite_count", "elite_gdop"):
            assert h[key].shape == (3,)
        assert list(h["generation"][()]) == [1, 2, 3] and h["runtime_s"].attrs["units"] == "s"
        elite = g["elite"]
        assert set(elite.attrs) == {"index", "count", "avg_peb_m", "meets_threshold", "feasible"}
        n = results[TOY_NAME].counts[i]
        assert elite.attrs["index"] == i and elite["ecef_m"].shape == (n, 3)


def test_the_whole_final_population_is_kept_and_stored(
    tmp_path: Path, problem: PlacementProblem
) -> None:
    last: dict[str, Any] = {}
    results = run(
        problem, ["asdnsga2", "mopso"], SMALL, on_checkpoint=lambda c: last.update(c=c)
    )
    path = tmp_path / "r.h5"
    write_results(path, results, DEMO_H5, problem)
    for name, result in results.items():
        state, population = last["c"].states[name], result.population
        for key in ("X", "counts", "F", "CV"):  # the solver's own final arrays
            assert np.array_equal(getattr(population, key), state[key], equal_nan=True), key
        assert len(population.counts) == 8 and len(result.counts) <= 8
        if name == "asdnsga2":  # its Pareto set is the population's first front (MOPSO's the
            pareto = {tuple(f) for f in result.F}  # archive of everything seen)
            assert pareto <= {tuple(f) for f in population.F}
        assert_same_result(read_results(path).results[name], result)
    with h5py.File(path, "a") as f:  # a file written before the population was kept
        del f["asdnsga2/population"]
    assert read_results(path).results["asdnsga2"].population is None


# --------------------------------------------------------------------------- state codec


def test_state_codec_round_trips_every_kind_of_item(
    tmp_path: Path, problem: PlacementProblem
) -> None:
    results = run(problem, [TOY_NAME], SMALL)
    pcg = np.random.default_rng(11)
    pcg.random(5)
    mt = np.random.Generator(np.random.MT19937(3))
    state = {
        "X": np.linspace(0, 1, 12).reshape(2, 2, 3),
        "nan_padded": np.array([[1.0, np.nan], [np.inf, -0.0]]),
        "ints": np.arange(5, dtype=np.int32),
        "mask": np.array([True, False]),
        "names": np.array(["a", "bc"]),
        "empty": np.zeros((0, 3)),
        "zero_d": np.array(2.5),
        "rng": pcg,
        "mt": mt,
        "rng_dict": np.random.default_rng(5).bit_generator.state,
        "count": 7,
        "huge": 2**80,
        "ratio": 0.1,
        "flag": True,
        "label": "x",
        "nothing": None,
        "np_float": np.float32(1.5),
        "np_int": np.int64(-3),
        "pair": (1, "b"),
        "history": [{"best_by_count": {1: float("nan"), 2: 3.0}, "n": 1}],
        "archive": {"X": np.ones((2, 3)), "size": 2, "inner": {"F": np.zeros(2)}},
    }
    path = tmp_path / "r.h5"
    write_results(path, results, DEMO_H5, problem, {TOY_NAME: state})
    back = read_states(path)[TOY_NAME]
    assert list(back) == list(state)
    for key in ("X", "nan_padded", "ints", "mask", "names", "empty", "zero_d"):
        assert back[key].dtype == state[key].dtype and back[key].shape == state[key].shape
        assert np.array_equal(back[key], state[key], equal_nan=key != "names")
    for key in ("rng", "mt"):
        assert isinstance(back[key], np.random.Generator)
        assert repr(back[key].bit_generator.state) == repr(state[key].bit_generator.state)
        np.testing.assert_array_equal(back[key].random(4), state[key].random(4))
    assert back["rng_dict"] == state["rng_dict"]
    for key in ("count", "huge", "ratio", "flag", "label", "nothing", "pair"):
        assert back[key] == state[key] and type(back[key]) is type(state[key])
    assert back["np_float"] == 1.5 and back["np_float"].dtype == np.float32
    assert back["np_int"] == -3 and back["np_int"].dtype == np.int64
    entry = back["history"][0]
    assert list(entry["best_by_count"]) == [1, 2] and math.isnan(entry["best_by_count"][1])
    assert back["archive"]["size"] == 2 and back["archive"]["inner"]["F"].shape == (2,)
    with h5py.File(path, "r") as f:  # arrays are datasets, scalars attributes, rng JSON text
        g = f[f"{TOY_NAME}/state"]
        assert isinstance(g["X"], h5py.Dataset) and isinstance(g["archive/inner/F"], h5py.Dataset)
        assert g.attrs["count"] == 7 and json.loads(g.attrs["rng"])["bit_generator"] == "PCG64"


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ({"f": lambda: 0}, "cannot store"),
        ({"o": np.array([object()], dtype=object)}, "dtype object"),
        ({"": 1}, "state keys"),
        ({"a/b": 1}, "state keys"),
        ({"hapsmodel_encoding": 1}, "state keys"),
    ],
)
def test_unstorable_state_is_refused_and_nothing_is_written(
    tmp_path: Path, problem: PlacementProblem, state: dict[str, Any], message: str
) -> None:
    results = run(problem, [TOY_NAME], {**SMALL, "generations": 1})
    path = tmp_path / "r.h5"
    with pytest.raises(InvalidInputError, match=message):
        write_results(path, results, DEMO_H5, problem, {TOY_NAME: state})
    assert list(tmp_path.iterdir()) == []


def test_write_refuses_results_that_do_not_fit(tmp_path: Path, problem: PlacementProblem) -> None:
    result = run(problem, [TOY_NAME], {**SMALL, "generations": 1})[TOY_NAME]
    bad = Result(**{**result.__dict__, "X": result.X[:, :3]})
    with pytest.raises(InvalidInputError, match="does not fit the problem"):
        write_results(tmp_path / "r.h5", {TOY_NAME: bad}, DEMO_H5, problem)
    with pytest.raises(InvalidInputError, match="status must be one of"):
        Result(**{**result.__dict__, "status": "done"})
    with pytest.raises(InvalidInputError, match="is the scenario file"):
        write_results(DEMO_H5, {TOY_NAME: result}, DEMO_H5, problem)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- read errors


@pytest.fixture(scope="module")
def result_file(tmp_path_factory: pytest.TempPathFactory, problem: PlacementProblem) -> Path:
    path = tmp_path_factory.mktemp("result") / "r.h5"
    with registered():
        results = run(problem, [TOY_NAME], {**SMALL, "generations": 2})
    write_results(path, results, DEMO_H5, problem)
    return path


def _copy_with(tmp_path: Path, source: Path, edit: Any) -> Path:
    path = tmp_path / "edited.h5"
    path.write_bytes(source.read_bytes())
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def test_read_errors_name_the_file_and_the_fix(tmp_path: Path, result_file: Path) -> None:
    with pytest.raises(DataFileError, match=r"does not exist.*hapsmodel solve"):
        read_results(tmp_path / "missing.h5")
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    with pytest.raises(DataFileError, match="not an HDF5 file"):
        read_results(text)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(result_file.read_bytes()[: result_file.stat().st_size // 2])
    with pytest.raises(DataFileError, match="truncated or corrupted"):
        read_results(truncated)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    with pytest.raises(DataFileError, match="not a hapsmodel result file"):
        read_results(foreign)
    with pytest.raises(DataFileError, match="'hapsmodel-scenario' file, not a result file"):
        read_results(DEMO_H5)


def test_unknown_schema_version_is_rejected(tmp_path: Path, result_file: Path) -> None:
    newer = _copy_with(tmp_path, result_file, lambda f: f.attrs.modify("schema_version", 99))
    with pytest.raises(
        DataFileError, match=r"schema version 99.*reads result schema version\(s\) 2 only; upgrade"
    ):
        read_results(newer)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda f: f.__delitem__(f"{TOY_NAME}/pareto/count"), "pareto/count is missing"),
        (lambda f: f.__delitem__(f"{TOY_NAME}/elite"), "elite is missing"),
        (lambda f: f.attrs.__delitem__("options"), "`options` of / is missing"),
        (lambda f: f.attrs.modify("solvers", "[oops"), "not valid JSON"),
        (lambda f: f.attrs.modify("status", "done"), "`status` is 'done'"),
    ],
)
def test_damaged_content_is_one_clear_error(
    tmp_path: Path, result_file: Path, edit: Any, message: str
) -> None:
    with pytest.raises(DataFileError, match=message):
        read_results(_copy_with(tmp_path, result_file, edit))


def test_read_state_without_a_checkpoint(result_file: Path) -> None:
    with pytest.raises(DataFileError, match="holds no checkpoint of solver 'toy-random'"):
        read_states(result_file)
    with pytest.raises(DataFileError, match="holds no solver 'nsga3'; it holds toy-random"):
        read_states(result_file, ["nsga3"])


def _edit_record(edit: Any) -> Any:
    """An h5py edit of a result file's recorded problem (the root attribute ``problem``)."""
    from hapsmodel.files import statecodec

    def apply(f: h5py.File) -> None:
        record = statecodec.loads(f.attrs["problem"], "problem")
        edit(record)
        f.attrs["problem"] = statecodec.dumps(record, "problem")

    return apply


def test_a_file_from_before_the_typed_settings_reads_as_it_was_made(
    tmp_path: Path, result_file: Path, problem: PlacementProblem
) -> None:
    """Older files recorded the snapshot indices as ``snapshots`` and had no availability rule,
    objective or clock: ProblemSettings.from_dict gives what they were made with."""

    def to_old(record: dict[str, Any]) -> None:
        record["snapshots"] = record.pop("snapshot_indices")
        for key in ("haps_availability", "objective", "haps_clock"):
            del record[key]

    old = read_results(_copy_with(tmp_path, result_file, _edit_record(to_old)))
    indices = tuple(int(i) for i in problem.snapshot_indices)
    assert old.settings.snapshots == old.snapshot_indices == indices
    assert (old.settings.haps_availability, old.settings.haps_clock) == ("receiver", "gps")
    assert old.settings.objective.is_method
    again = old.make_problem(problem.scenario)
    assert np.array_equal(again.snapshot_indices, problem.snapshot_indices)
    assert again.haps_availability == "receiver"  # the rule those files were made under


def test_recorded_snapshots_that_the_rule_does_not_give_are_refused(
    tmp_path: Path, result_file: Path, problem: PlacementProblem
) -> None:
    def shifted(record: dict[str, Any]) -> None:
        record["snapshot_indices"] = [i + 1 for i in record["snapshot_indices"]]

    run = read_results(_copy_with(tmp_path, result_file, _edit_record(shifted)))
    with pytest.raises(DataFileError, match=r"recorded snapshots .* are not the ones the scenario"):
        run.make_problem(problem.scenario)

    def unknown_objective(record: dict[str, Any]) -> None:
        record["objective"] = {"metric": "sideways"}

    with pytest.raises(DataFileError, match=r"problem settings are unusable.*metric"):
        read_results(_copy_with(tmp_path, result_file, _edit_record(unknown_objective)))


def test_a_record_without_snapshot_indices_is_refused(tmp_path: Path, result_file: Path) -> None:
    def no_indices(record: dict[str, Any]) -> None:
        del record["snapshot_indices"]  # and "snapshots" holds the rule, not indices

    with pytest.raises(DataFileError, match=r"names no snapshot indices .*'worst'"):
        read_results(_copy_with(tmp_path, result_file, _edit_record(no_indices)))
