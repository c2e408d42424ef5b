"""The Scenario: everything the PEB objective needs, built once and stored in scenario.h5.

A :class:`Scenario` holds data only (no behaviour beyond derived views): the street receivers
with their skyline masks and region of interest (ROI), the region center, the epochs with the
satellite positions and the selected worst snapshots, the city mesh, the error model and the
problem settings. ``hapsmodel build`` (:mod:`hapsmodel.scenario.build`) makes one;
:meth:`Scenario.load` reads one back from HDF5 (:mod:`hapsmodel.files.scenario_file`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.display import html_table, latitude_text, longitude_text, short_repr
from hapsmodel.files.scenario_file import read_scenario_fields, write_scenario
from hapsmodel.files.scenario_schema import generated_receiver_ids
from hapsmodel.gnss.ranging import ErrorPreset
from hapsmodel.scenario.settings import Settings

__all__ = ["CityMeshData", "Scenario", "Settings"]


@dataclass(frozen=True)
class CityMeshData:
    """The city's triangle mesh in the local ENU frame of ``origin_lla``.

    Attributes
    ----------
    vertices_enu_m : ndarray (V, 3) float64
    faces : ndarray (F, 3) int64
        Vertex indices of each triangle.
    face_building : ndarray (F,) int64
        Index of the building each face belongs to.
    building_top_m : ndarray (B,) float64
        Roof height (ENU up, metres) of each building.
    origin_lla : tuple (lat_deg, lon_deg, alt_m)
        Origin of the ENU frame.
    source : str
        Where the city came from (file name, or ``synthetic:PRESET``).
    structure_triangles_enu_m : ndarray (T, 3, 3) float64
        Triangles of the structures that are not ground-standing prisms (viaducts, decks,
        meshes); none in a city of buildings only.
    triangle_structure : ndarray (T,) int64
        Index (into ``structure_names``) of the structure each of those triangles belongs to.
    structure_names : tuple of str (S,)
        Identifier of every structure.
    """

    vertices_enu_m: NDArray[np.float64]
    faces: NDArray[np.int64]
    face_building: NDArray[np.int64]
    building_top_m: NDArray[np.float64]
    origin_lla: tuple[float, float, float]
    source: str
    structure_triangles_enu_m: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 3, 3))
    )
    triangle_structure: NDArray[np.int64] = field(
        default_factory=lambda: np.zeros(0, dtype=np.int64)
    )
    structure_names: tuple[str, ...] = ()

    @property
    def has_structures(self) -> bool:
        """Whether the city holds any structure triangle."""
        return len(self.structure_triangles_enu_m) > 0


@dataclass(frozen=True)
class Scenario:
    """A built scenario (data only). Arrays are read-only once loaded.

    Attributes
    ----------
    receivers_lla : ndarray (N, 3)
        lat_deg, lon_deg, h_m of every street receiver considered.
    receivers_ecef_m : ndarray (N, 3)
    skyline_el_deg : ndarray (N, 360)
        Skyline elevation per azimuth bin; bin k is centred on azimuth k deg (clockwise from
        north) and spans [k - 0.5, k + 0.5).
    roi : ndarray (N,) bool
        Poor-visibility receivers: mean skyline elevation above the threshold.
    center_lla : ndarray (3,)
        Geodetic centroid of the ROI receivers.
    epochs_unix_s : ndarray (E,)
        UTC unix seconds of the epochs (97 over a sidereal day by default).
    worst_epochs : ndarray (K,) int
        Indices of the snapshots with the highest satellite-only average PEB over the ROI.
    sat_only_peb_m : ndarray (E,)
        Satellite-only average 3D PEB over the ROI at every epoch.
    sat_ecef_m : ndarray (E, S, 3)
    sat_names : tuple of str (S,)
    city : CityMeshData
    errors : ErrorPreset
    settings : Settings
    metadata : dict
        Build provenance (hapsmodel version, build spec, orbit source, ...): str/number values.
    receiver_ids : tuple of str (N,)
        One unique id per receiver: the site id for surveyed sites, ``rx`` and the 0-based row
        otherwise (:func:`~hapsmodel.files.scenario_schema.generated_receiver_ids`, also the
        default when none are given).
    sat_systems : tuple of str (S,)
        GNSS system of every satellite (:data:`~hapsmodel.gnss.systems.SYSTEMS`); empty (the
        default) means all ``"gps"``, as files of schema versions 1 and 2 are read.
    """

    receivers_lla: NDArray[np.float64]
    receivers_ecef_m: NDArray[np.float64]
    skyline_el_deg: NDArray[np.float64]
    roi: NDArray[np.bool_]
    center_lla: NDArray[np.float64]
    epochs_unix_s: NDArray[np.float64]
    worst_epochs: NDArray[np.int64]
    sat_only_peb_m: NDArray[np.float64]
    sat_ecef_m: NDArray[np.float64]
    sat_names: tuple[str, ...]
    city: CityMeshData
    errors: ErrorPreset
    settings: Settings = field(default_factory=Settings)
    metadata: dict[str, Any] = field(default_factory=dict)
    receiver_ids: tuple[str, ...] = ()
    sat_systems: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.receiver_ids:
            ids = generated_receiver_ids(len(self.receivers_lla))
            object.__setattr__(self, "receiver_ids", ids)
        if not self.sat_systems:
            object.__setattr__(self, "sat_systems", ("gps",) * len(self.sat_names))

    @property
    def n_receivers(self) -> int:
        """Number of street receivers N."""
        return int(self.receivers_lla.shape[0])

    def _facts(self) -> list[tuple[str, str]]:
        lat, lon, _ = self.center_lla
        systems = sorted(set(self.sat_systems))
        return [
            ("receivers", f"{self.n_receivers} receivers, {int(self.roi.sum())} in the ROI"),
            ("epochs", f"{self.epochs_unix_s.size} epochs"),
            ("satellites", f"{len(self.sat_names)} satellites ({'+'.join(systems)})"),
            ("centre", f"centre {latitude_text(lat)} {longitude_text(lon)}"),
            ("errors", f"{self.errors.name} errors"),
        ]  # fmt: skip

    def __repr__(self) -> str:
        return short_repr("Scenario", str(self.metadata.get("name", "scenario")), self._facts())

    def _repr_html_(self) -> str:
        return html_table("Scenario", str(self.metadata.get("name", "scenario")), self._facts())

    @property
    def roi_indices(self) -> NDArray[np.int64]:
        """Indices of the ROI receivers."""
        return np.flatnonzero(self.roi)

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read and validate a scenario file (see ``docs/file-formats.md``).

        Raises
        ------
        DataFileError
            With one message naming the file, the problem and the fix (see
            :func:`hapsmodel.files.scenario_file.read_scenario_fields`).
        """
        fields = read_scenario_fields(path)
        city, settings = CityMeshData(**fields["city"]), Settings(**fields["settings"])
        return cls(**fields | {"city": city, "settings": settings})

    def save(self, path: str | Path) -> None:
        """Write the scenario atomically to ``path`` (HDF5, schema v2)."""
        write_scenario(self, path)
