"""Geodesy against pyproj (EPSG:4979 <-> EPSG:4978) and closed-form invariants."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pyproj
import pytest

from hapsmodel.exceptions import GeometryError, InvalidInputError
from hapsmodel.gnss import geodesy as g

TO_ECEF = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
TO_LLA = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)


def _random_lla(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lat = np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    lon = rng.uniform(-180, 180, n)
    alt = np.exp(rng.uniform(0, np.log(4.1e7), n)) - 1001.0  # -1 km .. 41,000 km, log-spread
    lat[:4] = [90.0, -90.0, 0.0, 89.99999]
    alt[:4] = [-1000.0, 4e7, 0.0, 20e3]
    return lat, lon, alt


def test_lla_to_ecef_matches_pyproj() -> None:
    lat, lon, alt = _random_lla(20000)
    x, y, z = TO_ECEF.transform(lon, lat, alt)
    np.testing.assert_allclose(g.lla_to_ecef(lat, lon, alt), np.stack([x, y, z], -1), atol=1e-6)


def test_ecef_to_lla_matches_pyproj_and_is_submillimetre() -> None:
    lat, lon, alt = _random_lla(20000, seed=1)
    ecef = np.stack(TO_ECEF.transform(lon, lat, alt), -1)
    lat2, lon2, alt2 = g.ecef_to_lla(ecef)
    plon, plat, palt = TO_LLA.transform(ecef[:, 0], ecef[:, 1], ecef[:, 2])
    np.testing.assert_allclose(alt2, palt, atol=1e-3)
    np.testing.assert_allclose(lat2, plat, atol=1e-9)
    np.testing.assert_allclose(alt2, alt, atol=1e-3)
    # the position error of the round trip is below a millimetre everywhere
    back = g.lla_to_ecef(lat2, lon2, alt2)
    assert np.max(np.linalg.norm(back - ecef, axis=-1)) < 1e-3
    keep = np.abs(lat) < 89.9  # longitude is undefined at the poles
    dlon = (lon2 - plon + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(dlon[keep])) < 1e-9


def test_enu_round_trip_and_axes() -> None:
    ref = (40.7063, -74.0093, 12.0)
    lat, lon, alt = _random_lla(500, seed=2)
    ecef = g.lla_to_ecef(lat, lon, alt)
    enu = g.ecef_to_enu(ecef, ref)
    np.testing.assert_allclose(g.enu_to_ecef(enu, ref), ecef, rtol=0, atol=1e-5)
    # a point 100 m straight up the ellipsoid normal is (0, 0, 100) in ENU
    up = g.ecef_to_enu(g.lla_to_ecef(ref[0], ref[1], ref[2] + 100.0), ref)
    np.testing.assert_allclose(up, [0.0, 0.0, 100.0], atol=1e-7)
    rot = g.enu_rotation(lat, lon)
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-14
    )


def test_azimuth_elevation_matches_pyproj_geodesic_frame() -> None:
    """Az/el from a pyproj-built ENU frame: finite differences of pyproj's own transform."""
    rng = np.random.default_rng(3)
    n = 300
    lat = rng.uniform(-85, 85, n)
    lon = rng.uniform(-180, 180, n)
    rx = np.stack(TO_ECEF.transform(lon, lat, np.zeros(n)), -1)
    # local axes from pyproj alone: north/east as finite-difference tangents, up by 1 m step
    d = 1e-6
    north = np.stack(TO_ECEF.transform(lon, lat + d, np.zeros(n)), -1) - rx
    east = np.stack(TO_ECEF.transform(lon + d, lat, np.zeros(n)), -1) - rx
    up = np.stack(TO_ECEF.transform(lon, lat, np.ones(n)), -1) - rx
    north /= np.linalg.norm(north, axis=-1, keepdims=True)
    east /= np.linalg.norm(east, axis=-1, keepdims=True)
    src = rx + rng.normal(size=(n, 3)) * 2e7
    los = src - rx
    e, nn, u = (np.sum(los * a, -1) for a in (east, north, up))
    az_ref = np.degrees(np.arctan2(e, nn)) % 360
    el_ref = np.degrees(np.arcsin(u / np.linalg.norm(los, axis=-1)))
    az, el = g.azimuth_elevation(rx, src)
    np.testing.assert_allclose(el, el_ref, atol=1e-4)
    daz = (az - az_ref + 180) % 360 - 180
    assert np.max(np.abs(daz)) < 1e-4
    assert np.all((az >= 0) & (az < 360))


def test_azimuth_of_cardinal_directions() -> None:
    ref = (35.0, 139.0, 0.0)
    rx = g.lla_to_ecef(*ref)
    for az_deg in (0.0, 90.0, 180.0, 270.0):
        a = np.radians(az_deg)
        src = g.enu_to_ecef([1000 * np.sin(a), 1000 * np.cos(a), 1000.0], ref)
        az, el = g.azimuth_elevation(rx, src)
        assert (az - az_deg + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
        assert el == pytest.approx(45.0, abs=1e-9)


@pytest.mark.parametrize(
    "ref",
    [(40.7063, -74.0093, 10.0), (51.047, -114.066, 1045.0), (-33.9, 18.4, 0.0), (78.2, 15.6, 5.0)],
)
def test_point_at_azimuth_elevation_hits_altitude_and_direction(ref: tuple) -> None:
    rng = np.random.default_rng(4)
    az = rng.uniform(0, 360, 2000)
    el = rng.uniform(0.0, 90.0, 2000)
    alt = rng.uniform(18e3, 22e3, 2000)
    el[:3] = [0.0, 90.0, 10.0]
    p = g.point_at_azimuth_elevation(ref, az, el, alt)
    _, _, h = g.ecef_to_lla(p)
    assert np.max(np.abs(h - alt)) < 1e-3
    az2, el2 = g.azimuth_elevation(g.lla_to_ecef(*ref), p)
    keep = el < 89.999  # azimuth is undefined at the zenith
    daz = (az2 - az + 180) % 360 - 180
    assert np.max(np.abs(daz[keep])) < 1e-6
    assert np.max(np.abs(el2 - el)) < 1e-6


def test_point_at_low_elevation_is_far_beyond_flat_earth() -> None:
    """At el = 10 deg, curvature makes the slant range shorter than the flat-Earth alt/sin(el)."""
    ref = (40.7063, -74.0093, 0.0)
    p = g.point_at_azimuth_elevation(ref, 0.0, 10.0, 20e3)
    rng_m = np.linalg.norm(p - g.lla_to_ecef(*ref))
    flat_m = 20e3 / np.sin(np.radians(10.0))
    assert 0.90 * flat_m < rng_m < 0.99 * flat_m


def test_casadi_twins_equal_numpy() -> None:
    rng = np.random.default_rng(5)
    ref_ecef = g.lla_to_ecef(40.7063, -74.0093, 10.0)
    p = ca.SX.sym("p", 3)
    f_el = ca.Function("el", [p], [g.elevation_deg_casadi(p, ref_ecef)])
    f_h = ca.Function("h", [p], [g.geodetic_altitude_m_casadi(p)])
    lat, lon, alt = _random_lla(300, seed=6)
    pts = g.lla_to_ecef(lat, lon, alt)
    pts[:100] = g.point_at_azimuth_elevation(
        (40.7063, -74.0093, 10.0),
        rng.uniform(0, 360, 100),
        rng.uniform(0, 90, 100),
        rng.uniform(18e3, 22e3, 100),
    )
    el_ca = np.array(f_el.map(len(pts))(pts.T)).ravel()
    h_ca = np.array(f_h.map(len(pts))(pts.T)).ravel()
    _, el_np = g.azimuth_elevation(ref_ecef, pts)
    np.testing.assert_allclose(el_ca, el_np, atol=1e-10)
    np.testing.assert_allclose(h_ca, g.ecef_to_lla(pts)[2], rtol=1e-12, atol=1e-6)


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(InvalidInputError, match=r"latitude 91.0 deg is outside \[-90, 90\]"):
        g.lla_to_ecef(91.0, 0.0, 0.0)
    with pytest.raises(InvalidInputError, match="latitude"):
        g.lla_to_ecef(np.nan, 0.0, 0.0)
    with pytest.raises(GeometryError, match="kilometres"):
        g.ecef_to_lla([6378.137, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="length 3"):
        g.ecef_to_lla([1.0, 2.0])
    with pytest.raises(GeometryError, match="elevation"):
        g.point_at_azimuth_elevation((0.0, 0.0, 0.0), 0.0, -5.0, 20e3)
    with pytest.raises(GeometryError, match="altitude"):
        g.point_at_azimuth_elevation((0.0, 0.0, 30e3), 0.0, 45.0, 20e3)
