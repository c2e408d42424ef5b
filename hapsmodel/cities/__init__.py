"""Cities: building footprints and heights in a local ENU frame, and the loaders that read them.

* :class:`City` (:mod:`hapsmodel.cities.core`) - footprints, bases, heights and streets, and
  the prism mesh the skyline is traced on;
* :func:`load_geojson` (:mod:`hapsmodel.cities.geojson`) - a GeoJSON FeatureCollection of
  (Multi)Polygons with a height property (NYC building footprints, PLATEAU LOD1 exports, ...);
* :func:`load_osm` (:mod:`hapsmodel.cities.osm`) - an OpenStreetMap ``.osm`` / ``.osm.pbf``
  extract (buildings and highways);
* :func:`synthetic_city` (:mod:`hapsmodel.cities.synthetic`) - a seeded downtown grid from a
  :class:`SyntheticPreset`.

Each loader module registers itself as a city source of the build spec when it is imported
(:mod:`hapsmodel.cities.registry`); importing this package imports all of them, so
:func:`city_loaders` lists every source. A new source is a new module plus one import here.
"""

from hapsmodel.cities.core import City
from hapsmodel.cities.geojson import load_geojson
from hapsmodel.cities.osm import load_osm, parse_osm_height
from hapsmodel.cities.registry import CityLoader, CityOptions, city_loaders
from hapsmodel.cities.synthetic import (
    SYNTHETIC_PRESETS,
    SyntheticPreset,
    synthetic_city,
    synthetic_preset,
)

__all__ = [
    "SYNTHETIC_PRESETS",
    "City",
    "CityLoader",
    "CityOptions",
    "SyntheticPreset",
    "city_loaders",
    "load_geojson",
    "load_osm",
    "parse_osm_height",
    "synthetic_city",
    "synthetic_preset",
]
