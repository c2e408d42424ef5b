"""Orbits: epoch grids, TLE parsing (``hapsmodel.gnss.tle``), SGP4 positions (vs raw sgp4), GPS
slots.

The Earth rotation used to check the module is an independent IAU-82 GMST (Vallado,
*Fundamentals of Astrodynamics and Applications*, eq. 3-47) evaluated with UT1 = UTC;
|UT1 - UTC| < 0.9 s moves a GPS satellite by < 1.8 km in ECEF and by < 0.004 deg in angle
(about 0.1 s, < 200 m, in November 2025).
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from sgp4.api import Satrec

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.gnss import orbits, tle
from hapsmodel.gnss.geodesy import azimuth_elevation, ecef_to_lla, lla_to_ecef

START = "2025-11-21T00:00Z"
START_UNIX_S = 1763683200.0  # 2025-11-21T00:00:00Z
EPOCH_1993_UNIX_S = 741484800.0  # 1993-07-01T00:00:00Z, the SPS slot-table epoch
SIDEREAL_DAY_S = 86164.0905

# First element set of the real CelesTrak file (kept here so the parser tests run anywhere).
NAME = "GPS BIIR-2  (PRN 13)"
LINE1 = "1 24876U 97035A   25324.79512598  .00000016  00000+0  00000+0 0  9998"
LINE2 = "2 24876  55.8845 106.7273 0096552  57.0235 303.8733  2.00563519207770"

# SPS Performance Standard (2001) Table 3-1: argument of latitude (deg) at the epoch.
SLOT_TABLE_DEG = {
    "A": (268.126, 161.786, 11.676, 41.806),
    "B": (80.956, 173.336, 309.976, 204.376),
    "C": (111.876, 11.796, 339.666, 241.556),
    "D": (135.226, 265.446, 35.156, 167.356),
    "E": (197.046, 302.596, 66.066, 333.686),
    "F": (238.886, 345.226, 105.206, 135.346),
}


# --- independent reference helpers --------------------------------------------------------


def gmst82_rad(unix_s: np.ndarray) -> np.ndarray:
    """IAU-82 Greenwich mean sidereal time (radians) with UT1 taken equal to UTC."""
    t_ut1 = (np.asarray(unix_s, float) / 86400.0 + 2440587.5 - 2451545.0) / 36525.0
    gmst_s = (
        67310.54841
        + (876600.0 * 3600.0 + 8640184.812866) * t_ut1
        + 0.093104 * t_ut1**2
        - 6.2e-6 * t_ut1**3
    )
    return np.radians((gmst_s % 86400.0) / 240.0)


def rot_z(xyz: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) by +angle about z (frame rotation: inertial -> Earth-fixed)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y = xyz[..., 0], xyz[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y, xyz[..., 2]], axis=-1)


def to_inertial(ecef_m: np.ndarray, unix_s: np.ndarray) -> np.ndarray:
    """ECEF (E, S, 3) -> mean-of-date inertial, undoing the Earth rotation by IAU-82 GMST."""
    return rot_z(ecef_m, -gmst82_rad(unix_s)[:, None])


def checksum(line68: str) -> str:
    return str(sum(int(c) if c.isdigit() else c == "-" for c in line68) % 10)


def with_checksum(line: str) -> str:
    return line[:68] + checksum(line[:68])


def read_3le(path: Path) -> list[tuple[str, str, str]]:
    lines = [line.rstrip() for line in path.read_text().splitlines() if line.strip()]
    return [(lines[k].strip(), lines[k + 1], lines[k + 2]) for k in range(0, len(lines), 3)]


def orbit_elements_deg(r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inclination, RAAN and argument of latitude at r1 from two nearby inertial positions."""
    h = np.cross(r1, r2)
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    inc = np.degrees(np.arccos(h[..., 2]))
    node = np.stack([-h[..., 1], h[..., 0], np.zeros_like(h[..., 0])], axis=-1)
    node /= np.linalg.norm(node, axis=-1, keepdims=True)
    raan = np.degrees(np.arctan2(node[..., 1], node[..., 0])) % 360.0
    arg_lat = np.degrees(
        np.arctan2(np.einsum("...i,...i", np.cross(node, r1), h), np.einsum("...i,...i", node, r1))
    )
    return inc, raan, arg_lat % 360.0


def angle_diff_deg(a: np.ndarray, b: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) - b + 180.0) % 360.0 - 180.0


# --- epochs ---------------------------------------------------------------------------


def test_epoch_grid_default_is_one_day_every_15_minutes() -> None:
    epochs = orbits.epoch_grid(START)
    assert epochs.shape == (97,)
    assert epochs[0] == START_UNIX_S
    np.testing.assert_array_equal(np.diff(epochs), 900.0)
    assert epochs[-1] - epochs[0] == 86400.0


def test_epoch_grid_step_and_count() -> None:
    epochs = orbits.epoch_grid(START, step_s=30.5, count=3)
    np.testing.assert_array_equal(epochs, START_UNIX_S + np.array([0.0, 30.5, 61.0]))


@pytest.mark.parametrize(
    "start",
    [
        "2025-11-21T00:00Z",
        "2025-11-21T00:00:00+00:00",
        "2025-11-21T01:30:00+01:30",
        "2025-11-20T19:00:00-05:00",
        "2025-11-21 00:00",
        "2025-11-21",
        " 2025-11-21T00:00:00.000Z ",
        datetime(2025, 11, 21),
        datetime(2025, 11, 21, tzinfo=UTC),
        datetime(2025, 11, 21, 9, tzinfo=timezone(timedelta(hours=9))),
    ],
)
def test_start_variants_parse_equal(start: datetime | str) -> None:
    assert orbits.parse_utc(start) == datetime(2025, 11, 21, tzinfo=UTC)
    assert orbits.parse_utc(start).utcoffset() == timedelta(0)
    assert orbits.epoch_grid(start, count=1)[0] == START_UNIX_S


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"start": "21/11/2025 00:00"}, "ISO-8601"),
        ({"start": "2025-13-01T00:00Z"}, "ISO-8601"),
        ({"start": ""}, "ISO-8601"),
        ({"start": 1763683200.0}, "ISO-8601"),
        ({"start": START, "step_s": 0.0}, "step_s"),
        ({"start": START, "step_s": -900.0}, "step_s"),
        ({"start": START, "step_s": float("nan")}, "step_s"),
        ({"start": START, "step_s": "900"}, "step_s"),
        ({"start": START, "count": 0}, "count"),
        ({"start": START, "count": 2.5}, "count"),
        ({"start": START, "count": True}, "count"),
    ],
)
def test_epoch_grid_rejects_bad_input(kwargs: dict, words: str) -> None:
    with pytest.raises(InvalidInputError, match=words):
        orbits.epoch_grid(**kwargs)


# --- OrbitSet -------------------------------------------------------------------------


def test_orbit_set_validates_shapes_and_is_read_only() -> None:
    orbit = orbits.OrbitSet(("a", "b"), [0.0, 1.0, 2.0], np.ones((3, 2, 3)))
    assert orbit.ecef_m.dtype == np.float64
    with pytest.raises(ValueError, match="read-only"):
        orbit.ecef_m[0, 0, 0] = 5.0
    with pytest.raises(InvalidInputError, match=r"\(3, 2, 3\)"):
        orbits.OrbitSet(("a", "b"), [0.0, 1.0, 2.0], np.ones((3, 3, 3)))
    with pytest.raises(InvalidInputError, match="1-D"):
        orbits.OrbitSet(("a",), [[0.0]], np.ones((1, 1, 3)))


# --- TLE parsing ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def gps_tle(shared_data: Path) -> Path:
    path = shared_data / "gps-orbits" / "gps-ops_2025-11-21.txt"
    if not path.is_file():
        pytest.skip(f"real TLE file {path} is absent")
    return path


def test_load_real_tle_file(gps_tle: Path) -> None:
    records = tle.load_tle_file(gps_tle)
    assert len(records) == 32
    assert records[0] == (NAME.strip(), LINE1, LINE2)
    assert all(len(l1) == 69 and len(l2) == 69 for _, l1, l2 in records)
    assert all(name.startswith("GPS ") and name == name.strip() for name, _, _ in records)
    assert len({l1[2:7] for _, l1, _ in records}) == 32


def test_two_line_format_is_named_by_catalogue_number(tmp_path: Path) -> None:
    second = (
        "1 26360U 00025A   25325.32273346 -.00000082  00000+0  00000+0 0  9990",
        "2 26360  55.0328  27.7044 0038628 239.8927 233.5364  2.00569640187108",
    )
    path = tmp_path / "two.tle"
    path.write_text("\n".join([LINE1, LINE2, "", *second]) + "\n")
    assert tle.load_tle_file(path) == [("NORAD 24876", LINE1, LINE2), ("NORAD 26360", *second)]


def _write_bad(tmp_path: Path, line_no: int, new_line: str) -> Path:
    """A 6-line file of two copies of the record with line ``line_no`` (1-based) replaced."""
    lines = [NAME, LINE1, LINE2, NAME, LINE1, LINE2]
    lines[line_no - 1] = new_line
    path = tmp_path / "bad.tle"
    path.write_text("\r\n".join(lines) + "\r\n")
    return path


@pytest.mark.parametrize(
    ("line_no", "new_line", "words"),
    [
        (5, LINE1[:68] + "7", "checksum"),
        (6, LINE2[:9] + "6" + LINE2[10:], "checksum"),
        (6, LINE2[:30] + LINE2[31:], "68 characters"),
        (5, LINE1 + "0", "70 characters"),
        (5, with_checksum("3" + LINE1[1:]), "must start with '1 '"),
        (6, with_checksum("1" + LINE2[1:]), "must start with '2 '"),
        (3, NAME, "must start with '2 '"),
        (6, with_checksum(LINE2[:2] + "24877" + LINE2[7:]), "'24877' differs from '24876'"),
        (6, with_checksum(LINE2[:10] + "x" + LINE2[11:]), "unparsable inclination"),
        (5, with_checksum(LINE1[:20] + "3x" + LINE1[22:]), "unparsable epoch"),
        (6, with_checksum(LINE2[:28] + "a" + LINE2[29:]), "unparsable eccentricity"),
        (5, with_checksum(LINE1[:55] + "." + LINE1[56:]), "unparsable B"),
        (5, with_checksum(LINE1[:2] + "2487?" + LINE1[7:]), "catalogue number"),
    ],
)
def test_malformed_tle_line_names_file_and_line(
    tmp_path: Path, line_no: int, new_line: str, words: str
) -> None:
    path = _write_bad(tmp_path, line_no, new_line)
    with pytest.raises(DataFileError, match=f"line {line_no}: ") as info:
        tle.load_tle_file(path)
    assert words in str(info.value)
    assert str(path) in str(info.value)


def test_bad_prefix_in_two_line_file_is_reported_at_its_line(tmp_path: Path) -> None:
    path = tmp_path / "two.tle"
    path.write_text("\n".join([LINE1, LINE2, with_checksum("3" + LINE1[1:]), LINE2]))
    with pytest.raises(DataFileError, match="line 3: expected a name or TLE line 1"):
        tle.load_tle_file(path)


def test_truncated_tle_file(tmp_path: Path) -> None:
    path = tmp_path / "short.tle"
    path.write_text("\n".join([NAME, LINE1, LINE2, NAME, LINE1]) + "\n")
    with pytest.raises(DataFileError, match=r"line 5: the file ends .* starts on line 4"):
        tle.load_tle_file(path)


def test_missing_and_empty_tle_files(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="not found; pass the path of a CelesTrak"):
        tle.load_tle_file(tmp_path / "nope.txt")
    empty = tmp_path / "empty.txt"
    empty.write_text("\n  \n")
    with pytest.raises(DataFileError, match="empty"):
        tle.load_tle_file(empty)
    with pytest.raises(DataFileError, match="not found"):
        orbits.tle_positions(tmp_path / "nope.txt", [START_UNIX_S])


def test_propagation_error_names_the_satellite(tmp_path: Path) -> None:
    # A low orbit with an enormous drag term: SGP4 gives up within weeks.
    line1 = with_checksum("1 99999U 25001A   25324.50000000  .00016717  00000-0  10270-1 0  9990")
    line2 = with_checksum("2 99999  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391563530")
    path = tmp_path / "decay.tle"
    path.write_text(f"DOOMED SAT\n{line1}\n{line2}\n")
    epochs = START_UNIX_S + 86400.0 * np.array([0.0, 1.0, 100.0])
    with pytest.raises(DataFileError, match="satellite 'DOOMED SAT' to epoch index 2"):
        orbits.tle_positions(path, epochs)


# --- TLE positions --------------------------------------------------------------------


def sgp4_ecef_m(line1: str, line2: str, unix_s: np.ndarray) -> np.ndarray:
    """Raw sgp4 TEME output turned into ECEF by IAU-82 GMST (polar motion neglected)."""
    sat = Satrec.twoline2rv(line1, line2)
    days, seconds = np.divmod(unix_s, 86400.0)
    err, r_km, _ = sat.sgp4_array(2440587.5 + days, seconds / 86400.0)
    assert not err.any()
    return rot_z(r_km * 1e3, gmst82_rad(unix_s))


def test_tle_positions_match_raw_sgp4(gps_tle: Path) -> None:
    epochs = orbits.epoch_grid(START)
    orbit = orbits.tle_positions(gps_tle, epochs)
    records = read_3le(gps_tle)
    assert orbit.ecef_m.shape == (97, 32, 3)
    assert orbit.names == tuple(name for name, _, _ in records)
    np.testing.assert_array_equal(orbit.epochs_unix_s, epochs)
    reference = np.stack([sgp4_ecef_m(l1, l2, epochs) for _, l1, l2 in records], axis=1)
    error_m = np.linalg.norm(orbit.ecef_m - reference, axis=-1)
    assert error_m.max() < 1000.0


def test_tle_orbit_radii_are_gps_like(gps_tle: Path) -> None:
    orbit = orbits.tle_positions(gps_tle, orbits.epoch_grid(START))
    radius_km = np.linalg.norm(orbit.ecef_m, axis=-1) / 1e3
    # PRN 07 (e = 0.0202) reaches 27,090 km at apogee, so the band is 26,000..27,100 km.
    assert radius_km.min() > 26000.0
    assert radius_km.max() < 27100.0
    assert abs(radius_km.mean() - 26560.0) < 100.0
    # Each satellite stays within its own perigee..apogee, a (1 -+ e), with a from the mean
    # motion by Kepler's third law (WGS-72 mu as in SGP4; 30 km covers J2 short-period terms).
    records = read_3le(gps_tle)
    ecc = np.array([float("0." + l2[26:33]) for _, _, l2 in records])
    n_rad_s = np.array([float(l2[52:63]) for _, _, l2 in records]) * 2 * np.pi / 86400.0
    a_km = (398600.8 / n_rad_s**2) ** (1 / 3)
    assert np.all(radius_km.min(axis=0) > a_km * (1 - ecc) - 30.0)
    assert np.all(radius_km.max(axis=0) < a_km * (1 + ecc) + 30.0)


# --- nominal constellation ------------------------------------------------------------


@pytest.fixture(scope="module")
def nominal_day() -> orbits.OrbitSet:
    return orbits.nominal_gps_positions(orbits.epoch_grid(START))


def test_nominal_names_and_radii(nominal_day: orbits.OrbitSet) -> None:
    assert nominal_day.names == tuple(f"{p}{k}" for p in "ABCDEF" for k in range(1, 5))
    assert nominal_day.ecef_m.shape == (97, 24, 3)
    radius_m = np.linalg.norm(nominal_day.ecef_m, axis=-1)
    np.testing.assert_allclose(radius_m, 26_559_700.0, rtol=0, atol=1.0)


def test_nominal_inclination(nominal_day: orbits.OrbitSet) -> None:
    epochs = nominal_day.epochs_unix_s
    later = orbits.nominal_gps_positions(epochs + 60.0)
    inc_deg, _, _ = orbit_elements_deg(
        to_inertial(nominal_day.ecef_m, epochs), to_inertial(later.ecef_m, epochs + 60.0)
    )
    # The plane through r(t) and r(t + 60 s) is tilted by up to |RAAN rate| / mean motion
    # (0.003 deg) from the mean 55 deg plane, because the node regresses meanwhile.
    np.testing.assert_allclose(inc_deg, 55.0, atol=0.005)
    assert np.ptp(inc_deg) > 1e-4  # the node drift is really there
    lat_deg, _, _ = ecef_to_lla(nominal_day.ecef_m)
    assert abs(np.abs(lat_deg).max() - 55.0) < 0.5


def test_nominal_slots_at_the_1993_epoch() -> None:
    epochs = np.array([EPOCH_1993_UNIX_S, EPOCH_1993_UNIX_S + 60.0])
    orbit = orbits.nominal_gps_positions(epochs)
    inertial = to_inertial(orbit.ecef_m, epochs)
    inc_deg, raan_deg, arg_lat_deg = orbit_elements_deg(inertial[0], inertial[1])
    assert orbit.names[0] == "A1"
    assert abs(angle_diff_deg(arg_lat_deg[0], 268.126)) < 0.005
    expected_u = np.array([u for plane in "ABCDEF" for u in SLOT_TABLE_DEG[plane]])
    expected_raan = np.repeat(272.847 + 60.0 * np.arange(6), 4) % 360.0
    np.testing.assert_allclose(angle_diff_deg(arg_lat_deg, expected_u), 0.0, atol=0.005)
    np.testing.assert_allclose(angle_diff_deg(raan_deg, expected_raan), 0.0, atol=0.005)
    np.testing.assert_allclose(inc_deg, 55.0, atol=0.005)


def test_nominal_rates_keplerian_motion_and_node_drift() -> None:
    ten_days_s = 864000.0  # no leap second between 1993-07-01 and 1993-07-11
    epochs = EPOCH_1993_UNIX_S + np.array([0.0, 60.0, ten_days_s, ten_days_s + 60.0])
    inertial = to_inertial(orbits.nominal_gps_positions(epochs).ecef_m, epochs)
    _, raan0, u0 = orbit_elements_deg(inertial[0], inertial[1])
    _, raan1, u1 = orbit_elements_deg(inertial[2], inertial[3])
    mean_motion_deg_s = np.degrees(np.sqrt(3.986005e14 / 26_559_700.0**3))
    np.testing.assert_allclose(angle_diff_deg(raan1, raan0), -4.4874e-7 * ten_days_s, atol=0.002)
    # u is measured from the (moving) node, so it advances at the mean motion alone.
    np.testing.assert_allclose(
        angle_diff_deg(u1, u0), angle_diff_deg(mean_motion_deg_s * ten_days_s, 0.0), atol=0.002
    )


def test_nominal_propagation_from_1993_to_2025_counts_leap_seconds() -> None:
    epochs = START_UNIX_S + np.array([0.0, 60.0])
    inertial = to_inertial(orbits.nominal_gps_positions(epochs).ecef_m, epochs)
    _, raan_deg, arg_lat_deg = orbit_elements_deg(inertial[0], inertial[1])
    elapsed_s = START_UNIX_S - EPOCH_1993_UNIX_S + 9.0  # TAI-UTC went from 28 s to 37 s
    mean_motion_deg_s = np.degrees(np.sqrt(3.986005e14 / 26_559_700.0**3))
    expected_u = 268.126 + mean_motion_deg_s * elapsed_s
    expected_raan = 272.847 - 4.4874e-7 * elapsed_s
    assert abs(angle_diff_deg(arg_lat_deg[0], expected_u)) < 0.005
    assert abs(angle_diff_deg(raan_deg[0], expected_raan)) < 0.005


def test_nominal_coverage_over_a_day(nominal_day: orbits.OrbitSet) -> None:
    lat, lon = np.meshgrid(np.arange(-80.0, 81.0, 10.0), np.arange(0.0, 360.0, 30.0))
    receivers = lla_to_ecef(lat.ravel(), lon.ravel(), 0.0)
    _, el_deg = azimuth_elevation(receivers[:, None, None, :], nominal_day.ecef_m[None])
    assert el_deg.shape == (204, 97, 24)
    assert (el_deg > 5.0).sum(axis=-1).min() >= 4
    assert 6.5 <= (el_deg > 10.0).sum(axis=-1).mean() <= 8.5


def test_nominal_ground_track_repeats_after_a_sidereal_day() -> None:
    epochs = START_UNIX_S + np.array([0.0, SIDEREAL_DAY_S, 86400.0])
    ecef_m = orbits.nominal_gps_positions(epochs).ecef_m
    sidereal_shift_km = np.linalg.norm(ecef_m[1] - ecef_m[0], axis=-1) / 1e3
    solar_shift_km = np.linalg.norm(ecef_m[2] - ecef_m[0], axis=-1) / 1e3
    assert sidereal_shift_km.max() < 50.0
    assert solar_shift_km.min() > 500.0


def test_nominal_rejects_bad_epochs() -> None:
    with pytest.raises(InvalidInputError, match="1-D"):
        orbits.nominal_gps_positions([[START_UNIX_S]])
    with pytest.raises(InvalidInputError, match="finite"):
        orbits.nominal_gps_positions([START_UNIX_S, np.nan])
    with pytest.raises(InvalidInputError, match="non-empty"):
        orbits.tle_positions("unused.txt", [])
