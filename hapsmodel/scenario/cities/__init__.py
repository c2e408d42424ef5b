"""Cities: building footprints and heights in a local ENU frame, and the loaders that read them.

* :class:`City` (:mod:`hapsmodel.scenario.cities.core`) - footprints, bases, heights and streets,
  and the prism mesh the skyline is traced on;
* :func:`load_geojson` (:mod:`hapsmodel.scenario.cities.geojson`) - a GeoJSON FeatureCollection of
  (Multi)Polygons with a height property (NYC building footprints, PLATEAU LOD1 exports, ...);
* :func:`load_osm` (:mod:`hapsmodel.scenario.cities.osm`) - an OpenStreetMap ``.osm`` / ``.osm.pbf``
  extract (buildings and highways);
* :func:`synthetic_city` (:mod:`hapsmodel.scenario.cities.synthetic`) - a seeded downtown grid from
  a :class:`SyntheticPreset`;
* :func:`load_structures` (:mod:`hapsmodel.scenario.cities.structure_sources`) - the city's
  :class:`Structures` (viaducts, bridges, decks): 3D surfaces from a GeoJSON file
  (:func:`load_structure_geojson`) and triangle-mesh files (:func:`load_mesh_file`, each a
  :class:`MeshEntry`).

Each loader module registers itself as a city source of the build spec when it is imported
(:mod:`hapsmodel.scenario.cities.registry`); importing this package imports all of them, so
:func:`city_loaders` lists every source. A ``buildings`` file is read by the loader that claims
its suffix (:func:`loader_for_file`), so a new file format is a new module that registers its
suffixes plus one import here.
"""

from hapsmodel.scenario.cities.core import City
from hapsmodel.scenario.cities.geojson import load_geojson
from hapsmodel.scenario.cities.mesh_entries import MeshEntry
from hapsmodel.scenario.cities.mesh_files import load_mesh_file
from hapsmodel.scenario.cities.osm import load_osm, parse_osm_height
from hapsmodel.scenario.cities.registry import (
    CITY_FILE_FIELD,
    CityLoader,
    CityOptions,
    city_loaders,
    loader_for_file,
)
from hapsmodel.scenario.cities.structure_geojson import load_structure_geojson
from hapsmodel.scenario.cities.structure_sources import load_structures
from hapsmodel.scenario.cities.structures import Structures
from hapsmodel.scenario.cities.synthetic import (
    SYNTHETIC_PRESETS,
    SyntheticPreset,
    synthetic_city,
    synthetic_preset,
)

__all__ = [
    "CITY_FILE_FIELD",
    "SYNTHETIC_PRESETS",
    "City",
    "CityLoader",
    "CityOptions",
    "MeshEntry",
    "Structures",
    "SyntheticPreset",
    "city_loaders",
    "load_geojson",
    "load_mesh_file",
    "load_osm",
    "load_structure_geojson",
    "load_structures",
    "loader_for_file",
    "parse_osm_height",
    "synthetic_city",
    "synthetic_preset",
]
