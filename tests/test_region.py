"""The Region value: validation, the centre's ECEF, value semantics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.region import Region

WALL_STREET = (40.7066, -74.0105, 10.0)


def test_fields_are_floats_and_the_centre_a_tuple() -> None:
    region = Region(np.array(WALL_STREET), 12, 17000, 21000)
    assert region.center_lla == WALL_STREET and isinstance(region.center_lla, tuple)
    assert all(isinstance(v, float) for v in region.center_lla)
    assert (region.elevation_mask_deg, region.alt_min_m, region.alt_max_m) == (12.0, 17e3, 21e3)
    assert all(
        type(v) is float for v in (region.elevation_mask_deg, region.alt_min_m, region.alt_max_m)
    )
    assert Region(WALL_STREET) == Region(WALL_STREET, 10.0, 18e3, 22e3)  # the defaults


def test_center_ecef_is_the_geodesy_transform_and_read_only() -> None:
    region = Region(WALL_STREET)
    np.testing.assert_array_equal(region.center_ecef_m, geodesy.lla_to_ecef(*WALL_STREET))
    assert region.center_ecef_m is region.center_ecef_m  # computed once
    with pytest.raises(ValueError, match="read-only"):
        region.center_ecef_m[0] = 0.0


def test_value_semantics() -> None:
    region = Region(WALL_STREET, 12.0)
    same = Region(list(WALL_STREET), 12)
    _ = region.center_ecef_m  # a cached centre takes no part in equality or hashing
    assert region == same and hash(region) == hash(same)
    assert len({region, same, Region(WALL_STREET)}) == 2
    assert region != Region(WALL_STREET, 12.0, alt_max_m=23e3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        region.alt_min_m = 0.0  # type: ignore[misc]
    moved = dataclasses.replace(region, center_lla=(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(moved.center_ecef_m, geodesy.lla_to_ecef(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ((WALL_STREET, 90.0), r"elevation_mask_deg = 90.0 is outside \[0, 90\)"),
        ((WALL_STREET, -1.0), r"elevation_mask_deg = -1.0 is outside \[0, 90\)"),
        ((WALL_STREET, float("nan")), r"elevation_mask_deg = nan is outside"),
        ((WALL_STREET, "ten"), "elevation_mask_deg must be a number, got 'ten'"),
        ((WALL_STREET, 10.0, 22e3, 18e3), "need alt_min_m < alt_max_m"),
        ((WALL_STREET, 10.0, 18e3, 18e3), r"altitude band \[18000.0, 18000.0\] m is empty"),
        ((WALL_STREET, 10.0, 18e3, float("inf")), "is empty"),
        ((WALL_STREET, 10.0, 5.0, 6.0), "alt_min_m = 5.0 m must exceed the centre's altitude 10.0"),
        (((40.7, -74.0), 10.0), "center_lla must be 3 finite numbers"),
        (((40.7, float("nan"), 0.0), 10.0), "center_lla must be 3 finite numbers"),
        ((None, 10.0), "center_lla must be 3 finite numbers"),
        (((95.0, 0.0, 0.0), 10.0), r"latitude 95\.0 deg is outside \[-90, 90\]"),
    ],
)
def test_invalid_regions_raise_naming_the_problem(arguments: tuple, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        Region(*arguments)
