"""Load a city from an OpenStreetMap ``.osm`` / ``.osm.pbf`` extract (pyosmium).

Registered as the ``osm`` city source: the ``osm`` key of a spec's ``[city]`` section
(``--osm FILE.osm.pbf``).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Polygon

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.scenario.cities.core import City
from hapsmodel.scenario.cities.features import parse_number, sorted_counts
from hapsmodel.scenario.cities.frame import (
    check_lonlat_bounds,
    check_origin,
    default_origin,
    enu_polygons,
    lonlat_to_en,
)
from hapsmodel.scenario.cities.registry import CityLoader, CityOptions, register_city_loader

__all__ = ["load_osm", "parse_osm_height"]

_HEIGHT_RE = re.compile(
    r"^\s*(?P<value>[0-9]+(?:[.,][0-9]+)?)\s*(?P<unit>m|meters?|metres?|ft|feet|foot|')?\s*$",
    re.IGNORECASE,
)
_FEET_INCHES_RE = re.compile(r"^\s*(?P<feet>[0-9]+)\s*'\s*(?P<inches>[0-9]+(?:\.[0-9]+)?)\s*\"\s*$")


def parse_osm_height(text: str) -> float | None:
    """An OSM ``height`` value in metres (``"12"``, ``"12 m"``, ``"40ft"``, ``"12'6\\""``).

    Returns None when the text is not a positive length.
    """
    match = _FEET_INCHES_RE.match(text)
    if match:
        return (float(match["feet"]) + float(match["inches"]) / 12.0) * 0.3048
    match = _HEIGHT_RE.match(text)
    if not match:
        return None
    value = float(match["value"].replace(",", "."))
    unit = (match["unit"] or "m").lower()
    metres = value * (0.3048 if unit in ("ft", "feet", "foot", "'") else 1.0)
    return metres if metres > 0.0 else None


def _osm_height(
    tags: Mapping[str, str], storey_height_m: float, default_height_m: float
) -> tuple[float, str]:
    """Height (metres) of an OSM building and the rule that gave it."""
    note = ""
    if "height" in tags:
        height_m = parse_osm_height(tags["height"])
        if height_m is not None:
            return height_m, "height from height tag"
        note = " (height tag unparsable)"
    levels = parse_number(tags.get("building:levels"))
    if levels is not None and levels > 0.0:
        return levels * storey_height_m, "height from building:levels" + note
    return default_height_m, "height from default" + note


def _line_runs(nodes: Any) -> list[NDArray[np.float64]]:
    """Runs of >= 2 consecutive nodes with known locations, as (n, 2) lon/lat arrays."""
    runs, current = [], []
    for node in nodes:
        if node.location.valid():
            current.append((node.lon, node.lat))
            continue
        if len(current) >= 2:
            runs.append(np.array(current))
        current = []
    if len(current) >= 2:
        runs.append(np.array(current))
    return runs


def _area_polygons(area: Any) -> list[Polygon] | None:
    """The lon/lat polygons of an osmium Area, or None when its rings are broken."""
    polygons = []
    for outer in area.outer_rings():
        shell = [(n.lon, n.lat) for n in outer]
        holes = [[(n.lon, n.lat) for n in inner] for inner in area.inner_rings(outer)]
        if len(shell) < 4:
            return None
        polygons.append(Polygon(shell, [h for h in holes if len(h) >= 4]))
    return polygons or None


@dataclass
class _OsmScan:
    """What one pass over an OSM file collected (lon/lat)."""

    polygons: list[Polygon] = field(default_factory=list)
    heights_m: list[float] = field(default_factory=list)
    streets: list[NDArray[np.float64]] = field(default_factory=list)
    building_ids: set[tuple[str, int]] = field(default_factory=set)
    assembled_ids: set[tuple[str, int]] = field(default_factory=set)
    skipped: Counter[str] = field(default_factory=Counter)
    notes: Counter[str] = field(default_factory=Counter)


def _is_building(tags: Any) -> bool:
    return "building" in tags and tags["building"] != "no"


def _scan_area(area: Any, scan: _OsmScan, storey_height_m: float, default_height_m: float) -> None:
    key = ("way" if area.from_way() else "relation", area.orig_id())
    scan.assembled_ids.add(key)
    polygons = _area_polygons(area)
    if polygons is None:
        scan.skipped["broken ring"] += 1
        return
    tags = {tag.k: tag.v for tag in area.tags}
    height_m, rule = _osm_height(tags, storey_height_m, default_height_m)
    scan.notes[rule] += len(polygons)
    scan.polygons.extend(polygons)
    scan.heights_m.extend([height_m] * len(polygons))


def _scan_osm(path: Path, storey_height_m: float, default_height_m: float) -> _OsmScan:
    try:
        import osmium
    except ImportError:
        raise InvalidInputError(
            'reading OSM files needs pyosmium; install it with `pip install "hapsmodel[osm]"`'
        ) from None
    scan = _OsmScan()
    processor = (
        osmium.FileProcessor(str(path))
        .with_areas()
        .with_filter(osmium.filter.KeyFilter("building", "highway"))
    )
    for obj in processor:
        if obj.is_area():
            if _is_building(obj.tags):
                _scan_area(obj, scan, storey_height_m, default_height_m)
        elif obj.is_way():
            if _is_building(obj.tags) and obj.is_closed():
                scan.building_ids.add(("way", obj.id))
            if "highway" in obj.tags:
                scan.streets.extend(_line_runs(obj.nodes))
        elif obj.is_relation() and _is_building(obj.tags):
            if obj.tags.get("type") == "multipolygon":
                scan.building_ids.add(("relation", obj.id))
    missing = len(scan.building_ids - scan.assembled_ids)
    if missing:
        scan.skipped["incomplete geometry (nodes or members outside the extract)"] += missing
    return scan


def _check_osm_path(path: Path) -> None:
    if not path.exists():
        raise DataFileError(f"OSM file {path} does not exist; check the path")
    if not path.is_file() or path.stat().st_size == 0:
        raise DataFileError(f"OSM file {path} is empty or not a file; download the extract again")
    name = path.name.lower()
    if not (name.endswith((".osm", ".pbf", ".osm.bz2", ".osm.gz", ".o5m"))):
        raise DataFileError(
            f"{path} does not look like an OSM file; use a .osm or .osm.pbf extract"
        )


def load_osm(
    path: str | Path,
    storey_height_m: float = 3.0,
    default_height_m: float = 10.0,
    origin_lla: Sequence[float] | None = None,
) -> City:
    """Read buildings and streets from an OpenStreetMap ``.osm`` or ``.osm.pbf`` extract.

    Buildings are closed ways and multipolygon relations tagged ``building`` (except
    ``building=no``). The height of each comes from its ``height`` tag (``"12"``, ``"12 m"``,
    ``"40ft"``), else ``building:levels`` x ``storey_height_m``, else ``default_height_m``;
    :attr:`City.notes` counts how many buildings used each rule. Buildings whose nodes or
    member ways lie outside the extract cannot be assembled and are counted in
    :attr:`City.skipped`. Every ``highway`` way becomes a street centre line (split where its
    nodes leave the extract). OSM carries no ground elevation, so every base is 0.

    Parameters
    ----------
    path : str or Path
        The extract (read only).
    storey_height_m, default_height_m : float
        Height of one storey, and of a building with neither tag (metres).
    origin_lla : (lat_deg, lon_deg, alt_m), optional
        ENU origin; default the centre of the buildings' lon/lat bounding box at 0 m.

    Returns
    -------
    City
    """
    path = Path(path)
    if not (storey_height_m > 0.0 and default_height_m > 0.0):
        raise InvalidInputError(
            f"storey_height_m ({storey_height_m}) and default_height_m ({default_height_m}) "
            "must be > 0 m"
        )
    _check_osm_path(path)
    try:
        scan = _scan_osm(path, storey_height_m, default_height_m)
    except RuntimeError as exc:
        raise DataFileError(
            f"cannot read OSM file {path} ({exc}); is it a valid extract?"
        ) from None
    if not scan.polygons:
        raise DataFileError(
            f"no buildings in {path} (skipped: {dict(scan.skipped) or 'none'}); use an extract "
            "that contains ways tagged building=*"
        )
    return _city_from_osm(scan, path, origin_lla)


def _city_from_osm(scan: _OsmScan, path: Path, origin_lla: Sequence[float] | None) -> City:
    geometries = np.asarray(scan.polygons, dtype=object)
    lonlat_bounds = shapely.total_bounds(geometries)
    check_lonlat_bounds(lonlat_bounds, path)
    origin = check_origin(origin_lla or default_origin(lonlat_bounds, 0.0))
    parts = enu_polygons(scan.polygons, origin, scan.notes)
    footprints, height_m = [], []
    for polygons, height in zip(parts, scan.heights_m, strict=True):
        if not polygons:
            scan.skipped["invalid or degenerate geometry"] += 1
        footprints.extend(polygons)
        height_m.extend([height] * len(polygons))
    streets = tuple(LineString(lonlat_to_en(run, origin)) for run in scan.streets)
    return City(
        origin,
        tuple(footprints),
        np.zeros(len(footprints)),
        np.array(height_m),
        streets,
        path.name,
        sorted_counts(scan.skipped),
        sorted_counts(scan.notes),
    )


def _load_spec_options(path: str, _options: CityOptions) -> City:
    """:func:`load_osm` of the spec's ``osm`` (or ``buildings``) extract, default heights."""
    return load_osm(path)


register_city_loader(
    CityLoader(
        name="osm",
        description="OpenStreetMap buildings and streets",
        spec_field="osm",
        option="--osm FILE.osm.pbf",
        load=_load_spec_options,
        suffixes=(".osm", ".pbf", ".osm.pbf"),
    )
)
