"""Seeded synthetic downtown grids (``manhattan_like``, ``lujiazui_like``, ``calgary_like``).

Registered as the ``synthetic`` city source: the ``synthetic`` key of a spec's ``[city]``
section (``--synthetic PRESET``), placed at its ``center`` with its ``seed`` and ``extent_m``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Polygon

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.scenario.cities.core import City
from hapsmodel.scenario.cities.frame import check_origin
from hapsmodel.scenario.cities.registry import CityLoader, CityOptions, register_city_loader

__all__ = [
    "MAX_SEED",
    "SYNTHETIC_PRESETS",
    "SyntheticPreset",
    "synthetic_city",
    "synthetic_preset",
]

MAX_SEED = 2**63 - 1
"""Largest seed of a synthetic city (seeds are whole numbers from 0 to 2**63 - 1)."""


@dataclass(frozen=True)
class SyntheticPreset:
    """Parameters of a synthetic downtown grid (all lengths in metres).

    Blocks are rectangles ``block_east_m`` x ``block_north_m`` separated by avenues (running
    north-south) and streets (running east-west) whose widths are drawn uniformly from the
    given ranges. Each block is cut into one or two rows of lots about ``lot_width_m`` wide;
    a lot is built with probability ``lot_fill_prob`` as its rectangle shrunk by
    ``setback_m`` on every side. Heights are log-normal (median ``height_median_m``, log
    standard deviation ``height_log_sigma``) except towers, drawn with probability
    ``tower_prob`` uniformly in ``tower_height_m``.
    """

    name: str
    block_east_m: float
    block_north_m: float
    avenue_width_m: tuple[float, float]
    street_width_m: tuple[float, float]
    lot_width_m: float
    setback_m: float
    lot_fill_prob: float
    height_median_m: float
    height_log_sigma: float
    tower_prob: float
    tower_height_m: tuple[float, float]
    extent_m: float
    min_height_m: float = 6.0


_PRESETS = {
    preset.name: preset
    for preset in (
        SyntheticPreset(
            "manhattan_like",
            200.0,
            60.0,
            (28.0, 32.0),
            (12.0, 18.0),
            25.0,
            1.0,
            0.95,
            40.0,
            0.35,
            0.15,
            (100.0, 300.0),
            1000.0,
        ),
        SyntheticPreset(
            "lujiazui_like",
            250.0,
            200.0,
            (45.0, 60.0),
            (40.0, 50.0),
            70.0,
            10.0,
            0.55,
            40.0,
            0.45,
            0.35,
            (150.0, 450.0),
            1400.0,
        ),
        SyntheticPreset(
            "calgary_like",
            130.0,
            80.0,
            (25.0, 30.0),
            (25.0, 30.0),
            30.0,
            1.5,
            0.85,
            25.0,
            0.45,
            0.05,
            (150.0, 250.0),
            1000.0,
        ),
    )
}

SYNTHETIC_PRESETS: tuple[str, ...] = tuple(_PRESETS)
"""Names of the synthetic city presets."""


def synthetic_preset(name: str) -> SyntheticPreset:
    """The :class:`SyntheticPreset` called ``name`` (one of :data:`SYNTHETIC_PRESETS`)."""
    if name not in _PRESETS:
        raise InvalidInputError(
            f"unknown synthetic city preset {name!r}; choose one of {', '.join(_PRESETS)}"
        )
    return _PRESETS[name]


def _check_seed(seed: object) -> int:
    """``seed`` as an int, checked to be a whole number in ``[0, MAX_SEED]``.

    Raises
    ------
    InvalidInputError
        If it is not a whole number (booleans are not) or lies outside the range.
    """
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        if 0 <= int(seed) <= MAX_SEED:
            return int(seed)
    raise InvalidInputError(
        f"synthetic city seed {seed!r} is not a whole number from 0 to {MAX_SEED} "
        "(2**63 - 1); pass e.g. --seed 1 (seed = 1 in [city])"
    )


def _checked_extent_m(spec: SyntheticPreset, extent_m: float | None) -> float:
    """The side of the city: the preset's by default, else ``extent_m`` if one block fits."""
    extent_m = spec.extent_m if extent_m is None else float(extent_m)
    minimum_m = max(spec.block_east_m, spec.block_north_m) + 2.0 * max(
        spec.avenue_width_m[1], spec.street_width_m[1]
    )
    if not extent_m >= minimum_m:
        raise InvalidInputError(
            f"extent_m {extent_m} is too small for preset {spec.name!r}; give at least "
            f"{minimum_m:.0f} m so that one block fits between streets"
        )
    return extent_m


def _street_axis(
    rng: np.random.Generator, block_m: float, width_m: tuple[float, float], extent_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centre lines and widths of streets along one axis, alternating street / block.

    The axis starts with a street at 0 and adds blocks while the last street still ends
    within ``extent_m`` (at least one block).
    """
    centres, widths = [], []
    position_m = 0.0
    while True:
        width = float(rng.uniform(*width_m))
        centres.append(position_m + 0.5 * width)
        widths.append(width)
        position_m += width
        if len(centres) >= 2 and position_m + block_m + width_m[1] > extent_m:
            return np.array(centres), np.array(widths)
        position_m += block_m


def _lot_edges(rng: np.random.Generator, start_m: float, stop_m: float, lot_m: float) -> Any:
    """Lot boundaries from ``start_m`` to ``stop_m``, lots about ``lot_m`` wide (+-30 %)."""
    count = max(1, round((stop_m - start_m) / lot_m))
    widths = rng.uniform(0.7, 1.3, count)
    return start_m + (stop_m - start_m) * np.concatenate([[0.0], np.cumsum(widths) / widths.sum()])


def _block_lots(
    rng: np.random.Generator, west_m: float, south_m: float, preset: SyntheticPreset
) -> list[tuple[float, float, float, float]]:
    """Lot rectangles (min_e, min_n, max_e, max_n) of one block."""
    east_m, north_m = west_m + preset.block_east_m, south_m + preset.block_north_m
    rows = 2 if preset.block_north_m >= 2.0 * (2.0 * preset.setback_m + 10.0) else 1
    row_edges = np.linspace(south_m, north_m, rows + 1)
    lots = []
    for row in range(rows):
        edges = _lot_edges(rng, west_m, east_m, preset.lot_width_m)
        lots.extend(
            (float(edges[i]), float(row_edges[row]), float(edges[i + 1]), float(row_edges[row + 1]))
            for i in range(len(edges) - 1)
        )
    return lots


def _setback_box(lot: tuple[float, float, float, float], setback_m: float) -> Polygon:
    min_e, min_n, max_e, max_n = lot
    return shapely.box(min_e + setback_m, min_n + setback_m, max_e - setback_m, max_n - setback_m)


def _building_height_m(rng: np.random.Generator, preset: SyntheticPreset) -> float:
    if rng.random() < preset.tower_prob:
        return float(rng.uniform(*preset.tower_height_m))
    height = preset.height_median_m * math.exp(preset.height_log_sigma * rng.standard_normal())
    return max(height, preset.min_height_m)


def _grid_streets(
    x_centres: NDArray[np.float64], y_centres: NDArray[np.float64]
) -> tuple[LineString, ...]:
    """Street centre lines, with a vertex at every crossing."""
    avenues = [LineString([(x, y) for y in y_centres]) for x in x_centres]
    streets = [LineString([(x, y) for x in x_centres]) for y in y_centres]
    return tuple(avenues + streets)


def synthetic_city(
    preset: str,
    center_lat_deg: float,
    center_lon_deg: float,
    seed: int = 0,
    extent_m: float | None = None,
) -> City:
    """A seeded synthetic downtown: a street grid with blocks of lots and buildings.

    Parameters
    ----------
    preset : str
        One of :data:`SYNTHETIC_PRESETS` (``manhattan_like``, ``lujiazui_like``,
        ``calgary_like``); see :func:`synthetic_preset`.
    center_lat_deg, center_lon_deg : float
        Where the centre of the footprints' bounding box lies (the ENU origin, at 0 m).
    seed : int
        Random seed, from 0 to :data:`MAX_SEED`; the same seed gives identical footprints and
        heights.
    extent_m : float, optional
        Approximate side of the square area covered (default: the preset's).

    Returns
    -------
    City
        Footprints, heights (bases 0) and the street centre lines.
    """
    spec = synthetic_preset(preset)
    origin = check_origin((center_lat_deg, center_lon_deg, 0.0))
    extent_m = _checked_extent_m(spec, extent_m)
    rng = np.random.default_rng(_check_seed(seed))
    x_centres, x_widths = _street_axis(rng, spec.block_east_m, spec.avenue_width_m, extent_m)
    y_centres, y_widths = _street_axis(rng, spec.block_north_m, spec.street_width_m, extent_m)
    footprints, heights = [], []
    for i in range(len(x_centres) - 1):
        for j in range(len(y_centres) - 1):
            west_m = x_centres[i] + 0.5 * x_widths[i]
            south_m = y_centres[j] + 0.5 * y_widths[j]
            for lot in _block_lots(rng, west_m, south_m, spec):
                if rng.random() >= spec.lot_fill_prob:
                    continue
                footprints.append(_setback_box(lot, spec.setback_m))
                heights.append(_building_height_m(rng, spec))
    if not footprints:
        raise InvalidInputError(f"preset {preset!r} with seed {seed} built no lots; raise extent_m")
    min_e, min_n, max_e, max_n = shapely.total_bounds(np.asarray(footprints))
    shift = (-0.5 * (min_e + max_e), -0.5 * (min_n + max_n))
    footprints = [shapely.transform(p, lambda c: c + shift) for p in footprints]
    streets = _grid_streets(x_centres + shift[0], y_centres + shift[1])
    return City(
        origin,
        tuple(footprints),
        np.zeros(len(footprints)),
        np.array(heights),
        streets,
        f"synthetic:{preset}",
    )


def _load_spec_options(preset: str, options: CityOptions) -> City:
    """:func:`synthetic_city` of the spec's preset at its ``center``, ``seed`` and extent."""
    lat_deg, lon_deg = options["center"]
    return synthetic_city(
        preset,
        lat_deg,
        lon_deg,
        seed=options["seed"],
        extent_m=options["city_extent_m"],
    )


def _check_spec_options(preset: str, options: CityOptions) -> None:
    """Refuse an unknown preset, a bad seed or a too small extent before the city is built."""
    _checked_extent_m(synthetic_preset(preset), options["city_extent_m"])
    _check_seed(options["seed"])


register_city_loader(
    CityLoader(
        name="synthetic",
        description="seeded synthetic downtown grid",
        spec_field="synthetic",
        option="--synthetic PRESET",
        load=_load_spec_options,
        needs_center=True,
        check=_check_spec_options,
    )
)
