"""Tests of the curvature-aware conical candidate grid (hapsmodel.model.grid)."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.constraints.constraint_set import ConstraintSet
from hapsmodel.model.grid import CandidateGrid, GridChunk
from hapsmodel.model.region import Region

WALL_STREET_LLA = (40.7066, -74.0105, 8.4)
N_DEFAULT = 14_400_000
ALT_TOL_M = 1e-3
ANGLE_TOL_DEG = 1e-6


@pytest.fixture(scope="module")
def default_grid() -> CandidateGrid:
    return CandidateGrid(WALL_STREET_LLA)


def coarse_grid(center_lla: tuple[float, float, float] = WALL_STREET_LLA) -> CandidateGrid:
    return CandidateGrid(center_lla, az_step_deg=1.0, el_step_deg=1.0, alt_step_m=2000.0)


def assert_feasible(
    grid: CandidateGrid,
    ecef_m: np.ndarray,
    az_deg: np.ndarray,
    el_deg: np.ndarray,
    alt_m: np.ndarray,
) -> None:
    """Geodetic altitude within 1 mm of nominal and in range; az/el within 1e-6 deg."""
    _, _, h_m = geodesy.ecef_to_lla(ecef_m)
    assert np.max(np.abs(h_m - alt_m)) < ALT_TOL_M
    assert h_m.min() >= grid.alt_min_m - ALT_TOL_M
    assert h_m.max() <= grid.alt_max_m + ALT_TOL_M
    center_ecef_m = geodesy.lla_to_ecef(*grid.center_lla)
    seen_az_deg, seen_el_deg = geodesy.azimuth_elevation(center_ecef_m, ecef_m)
    assert seen_el_deg.min() >= grid.el_min_deg - 1e-9
    assert np.max(np.abs(seen_el_deg - el_deg)) < ANGLE_TOL_DEG
    az_error_deg = (seen_az_deg - az_deg + 180.0) % 360.0 - 180.0  # 359.9999999 vs 0
    assert np.max(np.abs(az_error_deg)) < ANGLE_TOL_DEG


# ------------------------------------------------------------------------------ axes


def test_default_grid_size_shape_and_axis_ends(default_grid: CandidateGrid) -> None:
    assert len(default_grid) == N_DEFAULT
    assert default_grid.shape == (3600, 800, 5)
    az_deg, el_deg, alt_m = default_grid.axes()
    assert (az_deg[0], az_deg[-1]) == (0.0, 359.9)
    assert (el_deg[0], el_deg[-1]) == (10.0, 89.9)
    assert (alt_m[0], alt_m[-1]) == (18000.0, 22000.0)


def test_default_axes_are_exact_decimals(default_grid: CandidateGrid) -> None:
    az_deg, el_deg, alt_m = default_grid.axes()
    # k / 10 with integer k is the double nearest to the decimal value: no float drift.
    np.testing.assert_array_equal(az_deg, np.arange(3600) / 10.0)
    np.testing.assert_array_equal(el_deg, np.arange(100, 900) / 10.0)
    np.testing.assert_array_equal(el_deg, np.round(el_deg, 10))
    np.testing.assert_array_equal(alt_m, [18000.0, 19000.0, 20000.0, 21000.0, 22000.0])
    assert el_deg[41] == 14.1  # 10.0 + 0.1 * 41 is 14.100000000000001


def test_axes_are_read_only(default_grid: CandidateGrid) -> None:
    el_deg = default_grid.axes()[1]
    with pytest.raises(ValueError, match="read-only"):
        el_deg[0] = 0.0


def test_coarse_grid_has_360_by_80_by_3_points() -> None:
    grid = coarse_grid()
    assert grid.shape == (360, 80, 3)
    assert len(grid) == 360 * 80 * 3
    az_deg, el_deg, alt_m = grid.axes()
    np.testing.assert_array_equal(az_deg, np.arange(360.0))
    np.testing.assert_array_equal(el_deg, np.arange(10.0, 90.0))
    np.testing.assert_array_equal(alt_m, [18000.0, 20000.0, 22000.0])


def test_axis_never_passes_its_end_when_the_range_is_not_a_whole_number_of_steps() -> None:
    grid = CandidateGrid(
        WALL_STREET_LLA, az_step_deg=7.0, el_step_deg=0.7, alt_step_m=1500.0, el_max_deg=90.0
    )
    az_deg, el_deg, alt_m = grid.axes()
    assert (az_deg.size, az_deg[-1]) == (52, 357.0)  # 51 * 7 = 357 < 360 <= 52 * 7
    assert (el_deg.size, el_deg[-1]) == (115, 89.8)  # 80 / 0.7 = 114.3 steps
    np.testing.assert_array_equal(alt_m, [18000.0, 19500.0, 21000.0])


def test_single_value_axes() -> None:
    grid = CandidateGrid(
        WALL_STREET_LLA, az_step_deg=400.0, el_min_deg=45.0, el_max_deg=45.0, alt_max_m=18000.0
    )
    assert grid.shape == (1, 1, 1)
    ecef_m = grid.position([0])
    assert_feasible(grid, ecef_m, np.array([0.0]), np.array([45.0]), np.array([18000.0]))


def test_grid_of_a_region_spans_its_cone_and_band() -> None:
    region = Region(WALL_STREET_LLA, 15.0, 19e3, 21e3)
    grid = CandidateGrid.for_region(region, az_step_deg=10.0, el_step_deg=5.0)
    assert grid == CandidateGrid(
        WALL_STREET_LLA,
        az_step_deg=10.0,
        el_step_deg=5.0,
        el_min_deg=15.0,
        alt_min_m=19e3,
        alt_max_m=21e3,
    )
    _, el_deg, alt_m = grid.axes()
    assert (el_deg[0], el_deg[-1]) == (15.0, 85.0)
    np.testing.assert_array_equal(alt_m, [19e3, 20e3, 21e3])
    assert ConstraintSet(region).is_feasible(grid.materialize(workers=1)[:, None]).all()
    with pytest.raises(InvalidInputError, match=r"CandidateGrid\.for_region needs a"):
        CandidateGrid.for_region(WALL_STREET_LLA)  # type: ignore[arg-type]


# -------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"az_step_deg": 0.0}, "az_step_deg = 0.0 must be > 0"),
        ({"el_step_deg": -0.1}, "el_step_deg = -0.1 must be > 0"),
        ({"alt_step_m": 0.0}, "alt_step_m = 0.0 must be > 0"),
        ({"el_min_deg": -1.0}, "el_min_deg = -1.0 must be >= 0"),
        ({"el_max_deg": 90.5}, "el_max_deg = 90.5 must be <= 90"),
        ({"el_min_deg": 50.0, "el_max_deg": 40.0}, "el_min_deg = 50.0 exceeds el_max_deg"),
        ({"alt_min_m": 23000.0}, "alt_min_m = 23000.0 exceeds alt_max_m"),
        ({"alt_min_m": 5.0, "alt_max_m": 6.0}, "must exceed the center altitude 8.4 m"),
        ({"az_step_deg": float("nan")}, "az_step_deg must be finite"),
        ({"el_max_deg": "high"}, "el_max_deg must be a number"),
        ({"center_lla": (91.0, -74.0, 8.4)}, r"latitude 91.0 deg is outside \[-90, 90\]"),
        ({"center_lla": (-90.5, 0.0, 0.0)}, r"latitude -90.5 deg is outside \[-90, 90\]"),
        ({"center_lla": (40.7, -74.0)}, "center_lla must be 3 finite numbers"),
        ({"center_lla": (40.7, float("inf"), 0.0)}, "center_lla must be 3 finite numbers"),
    ],
)
def test_invalid_options_raise_a_clear_error(options: dict, message: str) -> None:
    kwargs = {"center_lla": WALL_STREET_LLA, **options}
    with pytest.raises(InvalidInputError, match=message):
        CandidateGrid(**kwargs)


def test_boundary_options_are_accepted() -> None:
    grid = CandidateGrid(
        (-90.0, 0.0, 0.0), el_min_deg=0.0, el_max_deg=90.0, el_step_deg=10.0, az_step_deg=90.0
    )
    assert grid.shape == (4, 10, 5)


@pytest.mark.parametrize(
    ("indices", "message"),
    [
        ([N_DEFAULT], f"candidate index {N_DEFAULT} is outside 0 .. {N_DEFAULT - 1}"),
        ([3, -1], "candidate index -1 is outside"),
        ([1.0], "candidate indices must be integers, got dtype float64"),
    ],
)
def test_bad_indices_raise_a_clear_error(
    default_grid: CandidateGrid, indices: list, message: str
) -> None:
    with pytest.raises(InvalidInputError, match=message):
        default_grid.position(indices)


@pytest.mark.parametrize("chunk_size", [0, -5, 2.5, True])
def test_bad_chunk_size_raises(default_grid: CandidateGrid, chunk_size: object) -> None:
    with pytest.raises(InvalidInputError, match="chunk_size must be a positive integer"):
        next(default_grid.chunks(chunk_size))  # type: ignore[arg-type]


def test_grid_is_frozen(default_grid: CandidateGrid) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        default_grid.el_min_deg = 5.0  # type: ignore[misc]


# ---------------------------------------------------------------------------- indexing


def test_flat_order_is_altitude_fastest_then_elevation_then_azimuth(
    default_grid: CandidateGrid,
) -> None:
    az_deg, el_deg, alt_m = default_grid.index_to_az_el_alt([0, 1, 4, 5, 3999, 4000, N_DEFAULT - 1])
    np.testing.assert_array_equal(az_deg, [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 359.9])
    np.testing.assert_array_equal(el_deg, [10.0, 10.0, 10.0, 10.1, 89.9, 10.0, 89.9])
    np.testing.assert_array_equal(
        alt_m, [18000.0, 19000.0, 22000.0, 18000.0, 22000.0, 18000.0, 22000.0]
    )
    index = (1234 * 800 + 567) * 5 + 3
    az_deg, el_deg, alt_m = default_grid.index_to_az_el_alt(index)
    assert (az_deg, el_deg, alt_m) == (123.4, 66.7, 21000.0)


def test_position_keeps_the_shape_of_the_indices(default_grid: CandidateGrid) -> None:
    indices = np.arange(12).reshape(3, 4)
    assert default_grid.position(indices).shape == (3, 4, 3)
    assert default_grid.index_to_az_el_alt(indices)[0].shape == (3, 4)
    assert default_grid.position(np.array([], dtype=int)).shape == (0, 3)


def test_position_lies_on_its_ray_at_its_altitude_by_pyproj(default_grid: CandidateGrid) -> None:
    """Independent of hapsmodel.gnss.geodesy: the ENU rotation written out here and pyproj's
    ellipsoidal height."""
    pyproj = pytest.importorskip("pyproj")
    indices = np.random.default_rng(7).integers(0, N_DEFAULT, 20_000)
    az_deg, el_deg, alt_m = default_grid.index_to_az_el_alt(indices)
    ecef_m = default_grid.position(indices)
    to_lla = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    lon0, lat0, h0 = WALL_STREET_LLA[1], WALL_STREET_LLA[0], WALL_STREET_LLA[2]
    center = np.array(
        pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True).transform(
            lon0, lat0, h0
        )
    )
    phi, lam = np.radians(lat0), np.radians(lon0)
    east = np.array([-np.sin(lam), np.cos(lam), 0.0])
    north = np.array([-np.sin(phi) * np.cos(lam), -np.sin(phi) * np.sin(lam), np.cos(phi)])
    up = np.array([np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)])
    az, el = np.radians(az_deg), np.radians(el_deg)
    ray = (
        np.outer(np.sin(az) * np.cos(el), east)
        + np.outer(np.cos(az) * np.cos(el), north)
        + np.outer(np.sin(el), up)
    )
    offset = ecef_m - center
    along = np.einsum("ij,ij->i", offset, ray)
    assert np.max(np.linalg.norm(offset - along[:, None] * ray, axis=1)) < 1e-6
    assert np.all(along > 0)
    _, _, h_m = to_lla.transform(ecef_m[:, 0], ecef_m[:, 1], ecef_m[:, 2])
    assert np.max(np.abs(h_m - alt_m)) < 1e-5  # pyproj's own inverse is good to a few um


def test_random_sample_of_200k_default_candidates_is_feasible(
    default_grid: CandidateGrid,
) -> None:
    indices = np.random.default_rng(2024).integers(0, N_DEFAULT, 200_000)
    az_deg, el_deg, alt_m = default_grid.index_to_az_el_alt(indices)
    assert_feasible(default_grid, default_grid.position(indices), az_deg, el_deg, alt_m)


@pytest.mark.parametrize(
    "center_lla",
    [(0.0, 0.0, 0.0), (-33.87, 151.21, 50.0), (89.9, 10.0, 2800.0), (-90.0, 0.0, 0.0)],
)
def test_coarse_grid_is_feasible_everywhere_on_earth(
    center_lla: tuple[float, float, float],
) -> None:
    grid = coarse_grid(center_lla)
    indices = np.arange(len(grid))
    az_deg, el_deg, alt_m = grid.index_to_az_el_alt(indices)
    assert_feasible(grid, grid.position(indices), az_deg, el_deg, alt_m)


# ------------------------------------------------------------------------------ chunks


def test_chunks_tile_the_grid_and_agree_with_position() -> None:
    grid = coarse_grid()
    chunk_size = 7777  # not a multiple of n_alt = 3: chunks split rays
    chunks = list(grid.chunks(chunk_size, workers=2))
    assert [c.start for c in chunks] == list(range(0, len(grid), chunk_size))
    assert [len(c) for c in chunks] == [chunk_size] * 11 + [len(grid) - 11 * chunk_size]
    assert chunks[-1].stop == len(grid) == 86_400
    for chunk in chunks:
        assert isinstance(chunk, GridChunk)
        indices = np.arange(chunk.start, chunk.stop)
        az_deg, el_deg, alt_m = grid.index_to_az_el_alt(indices)
        np.testing.assert_array_equal(chunk.az_deg, az_deg)
        np.testing.assert_array_equal(chunk.el_deg, el_deg)
        np.testing.assert_array_equal(chunk.alt_m, alt_m)
        assert chunk.ecef_m.shape == (len(chunk), 3)
        np.testing.assert_allclose(chunk.ecef_m, grid.position(indices), rtol=0, atol=1e-6)


def test_threaded_and_serial_chunks_are_identical() -> None:
    grid = coarse_grid()
    serial = list(grid.chunks(10_000, workers=1))
    threaded = list(grid.chunks(10_000, workers=3))
    assert len(serial) == len(threaded) == 9
    for a, b in zip(serial, threaded, strict=True):
        assert a.start == b.start
        np.testing.assert_array_equal(a.ecef_m, b.ecef_m)


def test_materialize_equals_the_chunks() -> None:
    grid = coarse_grid()
    everything_m = grid.materialize(chunk_size=5000)
    assert everything_m.shape == (86_400, 3)
    stacked_m = np.concatenate([c.ecef_m for c in grid.chunks(9000)])
    np.testing.assert_array_equal(everything_m, stacked_m)


def test_a_closed_chunk_generator_stops_its_threads(default_grid: CandidateGrid) -> None:
    chunks = default_grid.chunks(1000, workers=2)
    first = next(chunks)
    chunks.close()
    assert (first.start, len(first)) == (0, 1000)
    assert not [t for t in threading.enumerate() if t.name.startswith("hapsmodel-grid")]


def test_every_default_candidate_is_feasible(default_grid: CandidateGrid) -> None:
    """All 14.4 M candidates at Wall Street: altitude to 1 mm, az/el to 1e-6 deg."""
    sample = np.sort(np.random.default_rng(11).integers(0, N_DEFAULT, 1000))
    sample_m = default_grid.position(sample)
    starts, lengths = [], []
    for chunk in default_grid.chunks():
        starts.append(chunk.start)
        lengths.append(len(chunk))
        assert_feasible(default_grid, chunk.ecef_m, chunk.az_deg, chunk.el_deg, chunk.alt_m)
        inside = (sample >= chunk.start) & (sample < chunk.stop)
        np.testing.assert_allclose(
            chunk.ecef_m[sample[inside] - chunk.start], sample_m[inside], rtol=0, atol=1e-6
        )
    assert len(starts) == 58  # ceil(14.4 M / 250 k)
    assert starts == list(np.cumsum([0, *lengths[:-1]]))
    assert lengths == [250_000] * 57 + [150_000]
    assert sum(lengths) == N_DEFAULT
