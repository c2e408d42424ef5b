"""The structures of a build: the spec's ``structures`` GeoJSON and ``meshes`` files, merged.

:func:`load_structures` reads the ``[city]`` values ``structures`` (one GeoJSON file of 3D
surfaces, :mod:`hapsmodel.scenario.cities.structure_geojson`) and ``meshes`` (mesh files,
:mod:`hapsmodel.scenario.cities.mesh_files`) into one
:class:`~hapsmodel.scenario.cities.structures.Structures` in the city's ENU frame: the GeoJSON's
structures first, then each mesh file's, in order.
"""

from __future__ import annotations

from collections.abc import Sequence

from hapsmodel.scenario.cities.mesh_files import load_mesh_file
from hapsmodel.scenario.cities.registry import CityOptions
from hapsmodel.scenario.cities.structure_geojson import load_structure_geojson
from hapsmodel.scenario.cities.structures import Structures

__all__ = ["load_structures"]


def load_structures(options: CityOptions, origin_lla: Sequence[float]) -> Structures:
    """The structures the ``[city]`` options name, in the frame of ``origin_lla``.

    Parameters
    ----------
    options : CityOptions
        The spec's ``[city]`` values (:meth:`BuildSpec.city_options
        <hapsmodel.scenario.spec.BuildSpec.city_options>`); reads ``structures`` (a path or None)
        and ``meshes`` (a tuple of :class:`~hapsmodel.scenario.cities.mesh_entries.MeshEntry`),
        either may be absent.
    origin_lla : (lat_deg, lon_deg, alt_m)
        The city's ENU origin (``City.origin_lla``).

    Returns
    -------
    Structures
        :meth:`Structures.empty` when neither key names a file.
    """
    structures = Structures.empty()
    if options.get("structures"):
        structures = structures.merged(load_structure_geojson(options["structures"], origin_lla))
    for entry in options.get("meshes") or ():
        structures = structures.merged(load_mesh_file(entry, origin_lla))
    return structures
