"""HAPS with a clock of their own, and a receiver whose clock-keeping system is absent."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import hapsmodel as hm
from hapsmodel.cli import main
from hapsmodel.gnss import peb
from hapsmodel.results.result import read_results
from hapsmodel.scenario.snapshots import reduced_terms

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"


@pytest.fixture(scope="module")
def small(demo: hm.Scenario) -> hm.Scenario:
    """The demo with 8 ROI receivers, so the np.linalg.inv reference stays quick."""
    roi = np.zeros(demo.n_receivers, bool)
    roi[np.flatnonzero(demo.roi)[::50][:8]] = True
    return dataclasses.replace(demo, roi=roi)


def _configs(problem: hm.PlacementProblem) -> list[np.ndarray]:
    return [
        np.zeros((0, 3)),
        problem.haps_at([30], [70], [20e3]),
        problem.haps_at([0, 120, 240], [50, 50, 50], [20e3] * 3),
        problem.haps_at([10, 100, 190, 280], [15, 60, 35, 80], [18e3, 19e3, 21e3, 22e3]),
    ]


def test_own_clock_matches_the_full_fim_with_one_more_clock(small) -> None:
    own = hm.PlacementProblem(small, haps_clock="own")
    configs = _configs(own)
    np.testing.assert_allclose(own.avg_peb(configs), own.avg_peb_reference(configs), rtol=1e-9)


def test_own_clock_physics(small) -> None:
    shared = hm.PlacementProblem(small)
    own = hm.PlacementProblem(small, haps_clock="own")
    configs = _configs(own)
    mine, theirs = own.avg_peb(configs), shared.avg_peb(configs)
    # the satellites alone do not care whose clock the absent HAPS keep
    assert mine[0] == pytest.approx(theirs[0], rel=1e-12)
    # one HAPS with its own clock only fixes its own clock: no position information
    assert mine[1] == pytest.approx(mine[0], rel=1e-12) and theirs[1] < theirs[0]
    # a shared time scale is information: more HAPS help, but less than on GPS time
    assert np.all(theirs[2:] < mine[2:]) and np.all(mine[2:] < mine[0])


def test_a_missing_reference_system_leaves_the_other_clocks_to_fix_the_position() -> None:
    rng = np.random.default_rng(3)
    unit = rng.normal(size=(6, 12, 3))
    unit /= np.linalg.norm(unit, axis=-1, keepdims=True)
    weights = rng.uniform(0.2, 1.0, (6, 12))
    index = np.repeat([0, 1, 2], 4)  # gps, galileo, beidou
    weights[:3, :4] = 0.0  # no GPS satellite at the first three receivers
    terms = reduced_terms(unit, weights, index, reference=0)
    assert np.all(terms[9, :3] == 0.0)  # the GPS clock is unobserved there
    fast = peb.population_peb(
        peb.SatelliteFim(terms[:, None, :]), np.zeros((1, 0, 6, 3)), np.zeros((1, 0, 6)),
        per_receiver=True,
    )[1][0, 0]  # fmt: skip
    expected = [peb.fim_reference_multi(unit[r], weights[r], index, 3) for r in range(6)]
    np.testing.assert_allclose(fast, expected, rtol=1e-9)
    assert np.all(np.isfinite(fast))
    # with one system, no source at all is still singular
    nothing = peb.SatelliteFim(np.zeros((10, 1, 2)))
    empty = np.zeros((1, 0, 2, 3)), np.zeros((1, 0, 2))
    assert peb.population_peb(nothing, *empty)[0] == np.inf


def test_the_clock_is_recorded_and_kept_on_resume(
    tmp_path: Path, demo: hm.Scenario, capsys: pytest.CaptureFixture[str]
) -> None:
    settings = json.loads(json.dumps(hm.PlacementProblem(demo, haps_clock="own").record()))
    assert hm.ProblemSettings.from_dict(settings).haps_clock == "own"
    del settings["haps_clock"]  # a file from before the option: GPS time, as the method
    assert hm.ProblemSettings.from_dict(settings).haps_clock == "gps"
    out = tmp_path / "own.h5"
    run = ["solve", str(DEMO), "--solver", "asdnsga2", "--generations", "2", "--pop-size", "8"]
    with pytest.raises(SystemExit) as done:
        main([*run, "--n-max", "3", "--haps-clock", "own", "-o", str(out)])
    assert done.value.code == 0
    assert "HAPS clock own" in capsys.readouterr().out
    assert read_results(out).settings.haps_clock == "own"
    with pytest.raises(SystemExit) as refused:
        main(["solve", str(DEMO), "--resume", str(out), "--haps-clock", "gps"])
    assert refused.value.code == 2
    assert "--haps-clock gps differs from the run being resumed (own)" in capsys.readouterr().err
    with pytest.raises(hm.InvalidInputError, match="haps_clock"):
        hm.PlacementProblem(demo, haps_clock="utc")
