"""Several GNSS systems: one clock per system reduced to the 10 FIM terms, nominal Walker
constellations, TLE system tags, the scenario's /satellites/system, the spec key and option."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from hapsmodel.exceptions import DataFileError, ErrorModelError, InvalidInputError
from hapsmodel.gnss import geodesy, orbits, peb
from hapsmodel.gnss.constellations import WALKER_CONSTELLATIONS, nominal_positions
from hapsmodel.gnss.ranging import (
    ErrorPreset,
    GaussianError,
    GaussianMixtureError,
    SystemErrors,
    preset,
)
from hapsmodel.gnss.systems import SYSTEMS, reference_system, system_of_name
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.results.summaries import format_scenario_summary, scenario_summary
from hapsmodel.scenario.build import _of_systems
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.snapshots import reduced_terms, satellite_fim, satellite_only_peb_per_epoch
from hapsmodel.scenario.spec import BuildSpec, load_spec

START = "2025-11-21T00:00Z"
WALL_STREET = (40.7063, -74.0093, 10.0)


def _random_sources(rng: np.random.Generator, shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """Unit vectors of the upper hemisphere and weights (about 30 % unavailable)."""
    u = rng.normal(size=(*shape, 3))
    u[..., 2] = np.abs(u[..., 2])
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    w = rng.uniform(1e-3, 1e-2, size=shape) * (rng.random(shape) > 0.3)
    return u, w


# ----------------------------------------------------------------------------- the reduction


@pytest.mark.parametrize("n_systems", [1, 2, 3, 4])
def test_reduced_terms_give_the_full_multi_clock_peb(n_systems: int) -> None:
    """Kernel PEB of the reduced terms plus HAPS (sharing clock 0) = the full (3 + k) FIM
    inverted by numpy, to 1e-9, with the last system absent at some receivers."""
    rng = np.random.default_rng(n_systems)
    n_t, n_r, n_s, n_h = 3, 40, 24, 3
    u, w = _random_sources(rng, (n_t, n_r, n_s))
    system = np.arange(n_s) % n_systems
    if n_systems > 1:
        w[:, : n_r // 2, system == n_systems - 1] = 0.0  # no satellite of that system there
    sat = peb.SatelliteFim(reduced_terms(u, w, system, reference=0))
    hu, hw = _random_sources(rng, (1, n_h, n_r))
    mean, each = peb.population_peb(sat, hu, hw, per_receiver=True)
    units = np.concatenate([u, np.broadcast_to(np.swapaxes(hu[0], 0, 1), (n_t, n_r, n_h, 3))], -2)
    weights = np.concatenate([w, np.broadcast_to(hw[0].T, (n_t, n_r, n_h))], -1)
    index = np.r_[system, np.zeros(n_h, int)]
    expected = peb.fim_reference_multi(units, weights, index, n_systems)
    assert np.all(np.isfinite(expected))
    np.testing.assert_allclose(each[0], expected, rtol=1e-9)
    np.testing.assert_allclose(mean[0], expected.mean(), rtol=1e-9)
    # satellites alone: the same, where the reference system has satellites
    alone = peb.fim_reference_multi(u, w, system, n_systems)
    _, sat_only = peb.population_peb(sat, np.zeros((1, 0, n_r, 3)), np.zeros((1, 0, n_r)), True)
    np.testing.assert_allclose(sat_only[0], alone, rtol=1e-9)


def test_reference_system_without_satellites_is_carried_by_the_haps() -> None:
    """No GPS satellite at a receiver: its clock is the HAPS' alone, still exact."""
    rng = np.random.default_rng(7)
    u, w = _random_sources(rng, (2, 10, 16))
    system = np.r_[np.zeros(8, int), np.ones(8, int)]
    w[..., :8] = 0.0  # no GPS satellite available anywhere
    terms = reduced_terms(u, w, system, reference=0)
    assert np.all(terms[6:] == 0.0)
    hu, hw = _random_sources(rng, (1, 4, 10))
    hw[:] = rng.uniform(1e-3, 1e-2, size=hw.shape)
    _, each = peb.population_peb(peb.SatelliteFim(terms), hu, hw, per_receiver=True)
    units = np.concatenate([u, np.broadcast_to(np.swapaxes(hu[0], 0, 1), (2, 10, 4, 3))], -2)
    weights = np.concatenate([w, np.broadcast_to(hw[0].T, (2, 10, 4))], -1)
    expected = peb.fim_reference_multi(units, weights, np.r_[system, np.zeros(4, int)], 2)
    np.testing.assert_allclose(each[0], expected, rtol=1e-9)


def test_one_clock_is_todays_terms_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    u, w = _random_sources(rng, (5, 7, 20))
    assert np.array_equal(reduced_terms(u, w, np.zeros(20, int)), peb.fim_terms(u, w))
    # a single system other than GPS is one clock too (it is its own reference)
    assert np.array_equal(reduced_terms(u, w, np.full(20, 2), reference=2), peb.fim_terms(u, w))
    np.testing.assert_allclose(
        peb.fim_reference_multi(u, w, np.zeros(20, int), 1), peb.peb_reference(u, w), rtol=1e-12
    )


def test_gps_only_scenario_reproduces_the_stored_sat_only_peb(demo: Scenario) -> None:
    """As the build computes it (the file was written before systems existed)."""
    assert demo.sat_systems == ("gps",) * 24
    roi, psi = demo.roi, demo.errors.information_weights()
    args = (demo.receivers_ecef_m[roi], demo.skyline_el_deg[roi], demo.sat_ecef_m, psi)
    tagged = satellite_fim(*args, demo.settings.elevation_mask_deg, systems=demo.sat_systems)
    assert np.array_equal(satellite_only_peb_per_epoch(tagged), demo.sat_only_peb_m)
    assert np.array_equal(tagged.terms, satellite_fim(*args).terms)


def _with_galileo(demo: Scenario) -> Scenario:
    galileo = WALKER_CONSTELLATIONS["galileo"].positions(demo.epochs_unix_s)
    return dataclasses.replace(
        demo,
        sat_ecef_m=np.concatenate([demo.sat_ecef_m, galileo.ecef_m], axis=1),
        sat_names=demo.sat_names + galileo.names,
        sat_systems=demo.sat_systems + galileo.systems,
    )


def test_problem_with_galileo_matches_the_full_fim_reference(demo: Scenario) -> None:
    scn = _with_galileo(demo)
    prob = PlacementProblem(scn, snapshots=[int(demo.worst_epochs[0])])
    configuration = prob.haps_at([0.0, 120.0, 240.0], [40.0, 50.0, 60.0], [20e3, 20e3, 20e3])
    fast = prob.avg_peb([configuration, configuration[:0]])
    reference = prob.avg_peb_reference([configuration, configuration[:0]])
    np.testing.assert_allclose(fast, reference, rtol=1e-9)
    gps_only = PlacementProblem(demo, snapshots=prob.snapshot_indices).avg_peb(configuration)
    assert fast[0] < gps_only[0]  # more satellites, a smaller bound


def test_per_system_information_weights() -> None:
    """Galileo weighted like GPS gives the default; weighted 4x, its terms change."""
    ep = orbits.epoch_grid(START, 900.0, 3)
    sky = nominal_positions(("gps", "galileo"), ep)
    rx = geodesy.lla_to_ecef(*WALL_STREET)[None, :]
    mask = np.full((1, 360), 5.0)
    psi = preset("baseline").information_weights()
    args = (rx, mask, sky.ecef_m, psi)
    base = satellite_fim(*args, systems=sky.systems).terms
    same = {"galileo": (psi.sat_los, psi.sat_nlos)}
    assert np.array_equal(satellite_fim(*args, systems=sky.systems, system_psi=same).terms, base)
    heavy = {"galileo": (4 * psi.sat_los, 4 * psi.sat_nlos)}
    assert not np.allclose(satellite_fim(*args, systems=sky.systems, system_psi=heavy).terms, base)


# ----------------------------------------------------------------------------- constellations


def _inertial(orbit: orbits.OrbitSet) -> np.ndarray:
    """Positions in the GMST-rotated (inertial) frame the nominal models are built in."""
    gmst = np.radians(15.0 * np.asarray(orbits.skyfield_time(orbit.epochs_unix_s).gmst))
    c, s = np.cos(gmst)[:, None], np.sin(gmst)[:, None]
    x, y, z = np.moveaxis(orbit.ecef_m, -1, 0)
    return np.stack([c * x - s * y, s * x + c * y, z], axis=-1)


def _elements(orbit: orbits.OrbitSet, raan_rate_rad_s: float) -> dict[str, np.ndarray]:
    """a, i, RAAN, argument of latitude (at the first epoch) and mean motion per satellite,
    the second epoch's position turned back by the nodal regression over the step."""
    dt_s = orbit.epochs_unix_s[1] - orbit.epochs_unix_s[0]
    r = _inertial(orbit)
    c, s = np.cos(-raan_rate_rad_s * dt_s), np.sin(-raan_rate_rad_s * dt_s)
    r[1] = np.stack(
        [c * r[1, :, 0] - s * r[1, :, 1], s * r[1, :, 0] + c * r[1, :, 1], r[1, :, 2]], -1
    )
    normal = np.cross(r[0], r[1])
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    node = np.cross([0.0, 0.0, 1.0], normal)
    node /= np.linalg.norm(node, axis=-1, keepdims=True)
    side = np.cross(normal, node)

    def arg_lat(k: int) -> np.ndarray:
        return np.arctan2(np.sum(r[k] * side, -1), np.sum(r[k] * node, -1))

    return {
        "a_m": np.linalg.norm(orbit.ecef_m, axis=-1),
        "inc_deg": np.degrees(np.arccos(normal[:, 2])),
        "raan_deg": np.degrees(np.arctan2(node[:, 1], node[:, 0])) % 360.0,
        "u_deg": np.degrees(arg_lat(0)) % 360.0,
        "n_rad_s": ((arg_lat(1) - arg_lat(0)) % (2 * np.pi)) / dt_s,
    }


PUBLISHED = {  # a (m), inclination (deg), period (s), period tolerance (s)
    "galileo": (29_600_318.0, 56.0, 14 * 3600 + 4 * 60 + 45, 5.0),
    "beidou": (27_906_000.0, 55.0, 12 * 3600 + 53 * 60, 60.0),
    "glonass": (25_508_000.0, 64.8, 11 * 3600 + 15 * 60 + 44, 2.0),
}


@pytest.mark.parametrize("system", sorted(PUBLISHED))
def test_walker_elements_recovered_from_ecef(system: str) -> None:
    a_m, inc_deg, period_s, tol_s = PUBLISHED[system]
    walker = WALKER_CONSTELLATIONS[system]
    orbit = walker.positions(orbits.epoch_grid(START, 60.0, 2))
    assert orbit.ecef_m.shape == (2, 24, 3) and orbit.systems == (system,) * 24
    # J2 nodal regression -1.5 n J2 (R_e / a)^2 cos i: a few hundredths of a degree per day
    assert -0.04 < np.degrees(walker.raan_rate_rad_s) * 86400.0 < -0.02
    el = _elements(orbit, walker.raan_rate_rad_s)
    np.testing.assert_allclose(el["a_m"], a_m, rtol=1e-12)
    np.testing.assert_allclose(el["inc_deg"], inc_deg, atol=1e-9)
    assert abs(2 * np.pi / el["n_rad_s"].mean() - period_s) < tol_s
    # 3 planes 120 deg apart, 8 satellites each, 45 deg apart, 15 deg Walker phase (f = 1)
    raan = el["raan_deg"].reshape(3, 8)
    np.testing.assert_allclose(raan - raan[:, :1], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.diff(raan[:, 0]) % 360.0, [120.0, 120.0], atol=1e-9)
    u = el["u_deg"].reshape(3, 8)
    np.testing.assert_allclose(np.diff(u, axis=1) % 360.0, 45.0, atol=1e-9)
    np.testing.assert_allclose((u[1:, 0] - u[:-1, 0]) % 360.0, [15.0, 15.0], atol=1e-9)


def test_nominal_gps_is_unchanged_and_systems_concatenate() -> None:
    ep = orbits.epoch_grid(START, 900.0, 4)
    gps = orbits.nominal_gps_positions(ep)
    assert np.array_equal(nominal_positions(("gps",), ep).ecef_m, gps.ecef_m)
    both = nominal_positions(("gps", "beidou"), ep)
    assert both.systems == ("gps",) * 24 + ("beidou",) * 24
    assert both.names[24] == "C01" and np.array_equal(both.ecef_m[:, :24], gps.ecef_m)


def test_visible_satellites_at_wall_street_over_a_day() -> None:
    """Satellites above 10 deg at Wall Street, 97 epochs: about 7 of each system (the usual
    6 to 10 in the open); measured min/mean/max GPS 4/6.69/8, Galileo 6/6.94/9, BeiDou MEO
    5/6.79/9, GLONASS 5/6.88/9."""
    sky = nominal_positions(SYSTEMS, orbits.epoch_grid(START, 900.0, 97))
    rx = geodesy.lla_to_ecef(*WALL_STREET)[None, :]
    _, el_deg = geodesy.azimuth_elevation(rx, sky.ecef_m)
    tags = np.array(sky.systems)
    measured = {}
    for system in SYSTEMS:
        count = (el_deg[:, tags == system] >= 10.0).sum(axis=-1)
        measured[system] = (int(count.min()), round(float(count.mean()), 2), int(count.max()))
    assert measured == {
        "gps": (4, 6.69, 8),
        "galileo": (6, 6.94, 9),
        "beidou": (5, 6.79, 9),
        "glonass": (5, 6.88, 9),
    }
    assert all(6.0 <= mean <= 10.0 for _, mean, _ in measured.values())


# ----------------------------------------------------------------------------- TLE tags


@pytest.mark.parametrize(
    ("name", "system"),
    [
        ("GPS BIIR-2  (PRN 13)", "gps"),
        ("NAVSTAR 43 (USA 132)", "gps"),
        ("GSAT0101 (PRN E11)", "galileo"),
        ("GALILEO 5 (261)", "galileo"),
        ("BEIDOU-3 M1 (C19)", "beidou"),
        ("BEIDOU-2 IGSO-1 (C06)", "beidou"),
        ("COSMOS 2425 (GLONASS)", "glonass"),
        ("GLONASS-M 730", "glonass"),
        ("ISS (ZARYA)", None),
    ],
)
def test_system_of_name(name: str, system: str | None) -> None:
    assert system_of_name(name) == system


def _renamed_tle(shared_data: Path, tmp_path: Path, names: list[str]) -> Path:
    lines = (shared_data / "gps-orbits" / "gps-ops_2025-11-21.txt").read_text().splitlines()
    records = [lines[k : k + 3] for k in range(0, 3 * len(names), 3)]
    path = tmp_path / "mixed.txt"
    path.write_text("".join(f"{n}\n{r[1]}\n{r[2]}\n" for n, r in zip(names, records, strict=True)))
    return path


def test_tle_systems_by_name_and_build_selection(shared_data: Path, tmp_path: Path) -> None:
    names = ["GPS BIIR-2 (PRN 13)", "GSAT0101 (PRN E11)", "BEIDOU-3 M1 (C19)", "GPS BIIF-1"]
    path = _renamed_tle(shared_data, tmp_path, names)
    ep = orbits.epoch_grid(START, 900.0, 2)
    auto = orbits.tle_positions(path, ep, "auto")
    assert auto.systems == ("gps", "galileo", "beidou", "gps")
    assert orbits.tle_positions(path, ep).systems == ("gps",) * 4  # the default: all GPS
    spec = BuildSpec(synthetic="manhattan_like", tle=str(path), systems=("gps", "galileo"))
    kept = _of_systems(auto, spec)
    assert kept.names == (names[0], names[1], names[3])
    assert np.array_equal(kept.ecef_m, auto.ecef_m[:, [0, 1, 3]])
    with pytest.raises(DataFileError, match="has no glonass satellite"):
        _of_systems(auto, dataclasses.replace(spec, systems=("gps", "glonass")))
    bad = _renamed_tle(shared_data, tmp_path, ["GPS BIIR-2 (PRN 13)", "MYSTERY 1"])
    with pytest.raises(DataFileError, match=r"'MYSTERY 1'.*tle_system = \"gps\".*--tle-system"):
        orbits.tle_positions(bad, ep, "auto")
    assert orbits.tle_positions(bad, ep, "glonass").systems == ("glonass", "glonass")


def test_reference_system() -> None:
    assert reference_system(("galileo", "gps")) == "gps"
    assert reference_system(("glonass", "beidou")) == "beidou"


# ----------------------------------------------------------------------------- storage, spec


def test_schema_round_trip_and_v2_upgrade(demo: Scenario, tmp_path: Path) -> None:
    scn = _with_galileo(demo)
    scn.save(tmp_path / "multi.h5")
    back = Scenario.load(tmp_path / "multi.h5")
    assert back.sat_systems == ("gps",) * 24 + ("galileo",) * 24
    summary = scenario_summary(back)
    assert summary["satellite_systems"] == {"gps": 24, "galileo": 24}
    assert "satellites    48: gps 24, galileo 24 (" in format_scenario_summary(summary)
    assert "satellites    24 (" in format_scenario_summary(scenario_summary(demo))
    assert np.array_equal(back.sat_ecef_m, scn.sat_ecef_m)
    with h5py.File(tmp_path / "multi.h5", "r") as h5:
        assert int(h5.attrs["schema_version"]) == 3
        assert list(h5["/satellites/system"].asstr()[:3]) == ["gps"] * 3
    with h5py.File(Path(__file__).parents[1] / "scenarios" / "demo.h5", "r") as h5:
        assert int(h5.attrs["schema_version"]) == 2 and "system" not in h5["/satellites"]
    assert demo.sat_systems == ("gps",) * len(demo.sat_names)
    with h5py.File(tmp_path / "multi.h5", "r+") as h5:
        del h5["/satellites/system"]
        h5["/satellites/system"] = np.array(["gps"] * 47 + ["compass"], dtype=h5py.string_dtype())
    with pytest.raises(DataFileError, match="'compass' at index 47"):
        Scenario.load(tmp_path / "multi.h5")


def _spec_file(tmp_path: Path, orbits_lines: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(
        '[city]\nsynthetic = "manhattan_like"\ncenter = [40.7, -74.0]\n\n'
        f"[orbits]\nnominal_gps = true\n{orbits_lines}\n"
    )
    return path


def test_spec_systems_key(tmp_path: Path) -> None:
    assert BuildSpec().systems == ("gps",)
    spec = load_spec(_spec_file(tmp_path, 'systems = ["gps", "Galileo"]'))
    assert spec.systems == ("gps", "galileo")
    for value, message in [
        ('["gps", "compass"]', r"\[orbits\] systems: unknown GNSS system 'compass'"),
        ('"gps"', 'is not a list of GNSS systems; write e\\.g\\. systems = \\["gps", "galileo"\\]'),
        ('["gps", "gps"]', "repeats a system"),
        ("[]", "names no system"),
    ]:
        with pytest.raises(InvalidInputError, match=message):
            load_spec(_spec_file(tmp_path, f"systems = {value}"))
    with pytest.raises(InvalidInputError, match="tle_system in \\[orbits\\] is 'sbas'"):
        load_spec(_spec_file(tmp_path, 'tle_system = "sbas"'))


def test_cli_systems_option_refuses_a_bad_value(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "hapsmodel", "build", "--synthetic", "manhattan_like",
         "--center", "40.7,-74.0", "--nominal-gps", "--systems", "gps,compass",
         "-o", str(tmp_path / "x.h5")],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert run.returncode == 2
    assert "unknown GNSS system 'compass'" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "x.h5").exists()
    run = subprocess.run(
        [sys.executable, "-m", "hapsmodel", "build", "--synthetic", "manhattan_like",
         "--center", "40.7,-74.0", "--tle", "x.txt", "--tle-system", "sbas",
         "-o", str(tmp_path / "x.h5")],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert run.returncode == 2 and "'sbas' is not one of 'auto', 'gps'" in run.stderr


# ----------------------------------------------------------------------------- builds

TINY = BuildSpec(
    name="tiny",
    synthetic="calgary_like",
    center=(51.047, -114.066),
    seed=3,
    city_extent_m=300.0,
    grid_spacing_m=20.0,
    receiver_extent_m=300.0,
    nominal_gps=True,
    epoch_count=9,
    step_s=3600.0,
    settings=dataclasses.replace(BuildSpec().settings, skyline_threshold_deg=25.0, n_worst=3),
)


def test_build_with_nominal_galileo_and_glonass() -> None:
    from hapsmodel.scenario.build import build_scenario

    gps = build_scenario(TINY)
    assert gps.metadata["orbit_source"] == "nominal 24-slot GPS (SPS PS)"
    assert gps.sat_systems == ("gps",) * 24
    multi = build_scenario(dataclasses.replace(TINY, systems=("gps", "galileo", "glonass")))
    assert multi.metadata["orbit_source"] == (
        "nominal 24-slot GPS (SPS PS) + nominal Walker 56:24/3/1 Galileo (OS SIS ICD) + "
        "nominal 64.8:24/3/1 GLONASS (ICD 5.1)"
    )
    assert multi.sat_systems == ("gps",) * 24 + ("galileo",) * 24 + ("glonass",) * 24
    assert np.array_equal(multi.sat_ecef_m[:, :24], gps.sat_ecef_m)
    assert np.all(multi.sat_only_peb_m < gps.sat_only_peb_m)  # 72 satellites beat 24
    prob = PlacementProblem(multi)
    assert np.array_equal(
        satellite_only_peb_per_epoch(prob.day_data.satellites), multi.sat_only_peb_m
    )


def test_build_from_a_mixed_tle_file(shared_data: Path, tmp_path: Path) -> None:
    from hapsmodel.scenario.build import build_scenario

    lines = (shared_data / "gps-orbits" / "gps-ops_2025-11-21.txt").read_text().splitlines()
    names = [line.strip() for line in lines[::3]]
    names[:8] = [f"GSAT01{k:02d} (PRN E{k + 1:02d})" for k in range(8)]
    path = _renamed_tle(shared_data, tmp_path, names)
    spec = dataclasses.replace(TINY, nominal_gps=False, tle=str(path))
    gps_only = build_scenario(spec)
    assert gps_only.sat_names == tuple(names[8:])  # the Galileo satellites are left out
    both = build_scenario(dataclasses.replace(spec, systems=("galileo", "gps")))
    assert both.sat_systems == ("galileo",) * 8 + ("gps",) * (len(names) - 8)
    # never worse; equal where fewer than two of the 8 are in view (one satellite of a system
    # only fixes that system's clock)
    assert np.all(both.sat_only_peb_m <= gps_only.sat_only_peb_m * (1.0 + 1e-12))
    assert np.any(both.sat_only_peb_m < gps_only.sat_only_peb_m)
    with pytest.raises(DataFileError, match="has no beidou satellite"):
        build_scenario(dataclasses.replace(spec, systems=("gps", "beidou")))


# ----------------------------------------------------------------------------- per-system errors


def _galileo_preset(los_std_m: float = 6.0) -> ErrorPreset:
    """Baseline with Galileo LOS std 6 m (instead of 10) and a narrower NLOS mixture."""
    base = preset("baseline")
    nlos = GaussianMixtureError((15.0, 30.0, 90.0), (10.0, 15.0, 40.0), (0.5, 0.4, 0.1))
    galileo = SystemErrors("galileo", GaussianError(los_std_m), nlos)
    return dataclasses.replace(base, name="galileo_better", systems=(galileo,))


def test_per_system_presets_store_only_what_differs() -> None:
    base = preset("baseline")
    same = SystemErrors("beidou", base.sat_los, base.sat_nlos)
    assert dataclasses.replace(base, systems=(same,)) == base  # an equal entry is dropped
    assert base.to_dict() == ErrorPreset.from_dict(base.to_dict()).to_dict()
    assert not any(key.startswith(SYSTEMS) for key in base.to_dict())
    better = _galileo_preset()
    data = better.to_dict()
    assert data["galileo_sat_los_std_m"] == 6.0 and "beidou_sat_los_std_m" not in data
    assert ErrorPreset.from_dict(data) == better
    assert better.system_information_weights()["galileo"][0] == pytest.approx(1 / 36)
    assert better.information_weights() == base.information_weights()
    with pytest.raises(ErrorModelError, match="system among gps, galileo"):
        SystemErrors("compass", base.sat_los, base.sat_nlos)
    with pytest.raises(ErrorModelError, match="models of a system twice"):
        dataclasses.replace(base, systems=better.systems * 2)


def test_per_system_presets_in_the_fim_and_the_file(demo: Scenario, tmp_path: Path) -> None:
    scn = dataclasses.replace(_with_galileo(demo), errors=_galileo_preset())
    scn.save(tmp_path / "g.h5")
    with h5py.File(tmp_path / "g.h5", "r") as h5:
        attrs = h5["/errors"].attrs
        assert float(attrs["galileo_sat_los_std_m"]) == 6.0
        assert float(attrs["psi_galileo_sat_los_per_m2"]) == pytest.approx(1 / 36)
        assert "beidou_sat_los_std_m" not in attrs
    back = Scenario.load(tmp_path / "g.h5")
    assert back.errors == scn.errors
    with h5py.File(tmp_path / "g.h5", "r+") as h5:
        h5["/errors"].attrs["psi_galileo_sat_los_per_m2"] = 0.5
    with pytest.raises(DataFileError, match="psi_galileo_sat_los_per_m2"):
        Scenario.load(tmp_path / "g.h5")
    epoch = [int(demo.worst_epochs[0])]
    prob = PlacementProblem(scn, snapshots=epoch)
    configuration = prob.haps_at([0.0, 120.0, 240.0], [40.0, 50.0, 60.0], [20e3, 20e3, 20e3])
    fast = prob.avg_peb([configuration, configuration[:0]])
    reference = prob.avg_peb_reference([configuration, configuration[:0]])
    np.testing.assert_allclose(fast, reference, rtol=1e-9)
    plain = PlacementProblem(scn, errors="baseline", snapshots=epoch).avg_peb(configuration)
    assert fast[0] < plain[0]  # better Galileo ranging, a smaller bound
