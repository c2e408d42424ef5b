"""Building a scenario: city -> receivers -> skyline masks -> ROI -> orbits -> snapshots.

A :class:`~hapsmodel.scenario.spec.BuildSpec` says what to build (from CLI options or a TOML spec
file, see ``docs/scenarios.md``); :func:`build_scenario` runs the pipeline and returns a
:class:`~hapsmodel.scenario.scenario.Scenario`. Ray tracing, the long step, reports progress and can
checkpoint its masks so an interrupted build resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import tempfile
import threading
import zipfile
from collections.abc import Callable
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel._version import __version__
from hapsmodel.exceptions import DataFileError, GeometryError
from hapsmodel.executor import Executor, InProcess
from hapsmodel.files.hdf5 import remove_stale_temp_files
from hapsmodel.files.scenario_schema import generated_receiver_ids
from hapsmodel.gnss import geodesy, orbits
from hapsmodel.gnss.constellations import NOMINAL_SOURCES, nominal_positions
from hapsmodel.gnss.ranging import preset
from hapsmodel.scenario import receivers, visibility
from hapsmodel.scenario.cities import City, load_structures
from hapsmodel.scenario.scenario import CityMeshData, Scenario
from hapsmodel.scenario.snapshots import (
    satellite_fim,
    satellite_only_peb_per_epoch,
    select_worst_epochs,
)
from hapsmodel.scenario.spec import BuildSpec

__all__ = ["ProgressFn", "build_scenario", "region_center", "region_of_interest", "trace_masks"]

ProgressFn = Callable[[str, int, int], None]
"""Progress callback ``(stage, advance, total)``."""

_MASK_CHUNK = 500


def _load_city(spec: BuildSpec) -> City:
    """The city of the spec, read by the registered loader of its city source, with the
    spec's structures (``structures`` GeoJSON, ``meshes`` files) in its frame."""
    city = spec.city_loader().load(spec.city_source(), spec.city_options())
    structures = load_structures(spec.city_options(), city.origin_lla)
    return dataclasses.replace(city, structures=structures) if structures.n_triangles else city


def _receiver_bounds(spec: BuildSpec, city: City) -> tuple[float, ...] | None:
    if spec.receiver_extent_m is None:
        return None
    if spec.center is None:
        east, north = 0.0, 0.0
    else:
        ecef = geodesy.lla_to_ecef(spec.center[0], spec.center[1], city.origin_lla[2])
        east, north, _ = geodesy.ecef_to_enu(ecef, city.origin_lla)
    half = 0.5 * spec.receiver_extent_m
    return (east - half, north - half, east + half, north + half)


def _place_receivers(
    spec: BuildSpec, city: City
) -> tuple[NDArray, tuple[str, ...], dict[str, Any]]:
    """ENU positions, ids (site ids for a sites CSV, else generated) and build notes."""
    info: dict[str, Any] = {"receiver_source": spec.receivers}
    ids: tuple[str, ...] = ()
    if spec.receivers == "grid":
        enu = receivers.grid_receivers(
            city,
            spacing_m=spec.grid_spacing_m,
            antenna_height_m=spec.antenna_height_m,
            bounds=_receiver_bounds(spec, city),
        )
    elif spec.receivers == "osm":
        enu = receivers.street_receivers(
            city, spacing_m=spec.street_spacing_m, antenna_height_m=spec.antenna_height_m
        )
    else:
        sites = receivers.load_sites_csv(
            spec.sites, spec.site_lat_column, spec.site_lon_column, spec.site_id_column
        )
        enu, kept, moved_m = receivers.points_receivers(
            city, sites.lat_deg, sites.lon_deg, antenna_height_m=spec.antenna_height_m
        )
        ids = tuple(sites.ids[i] for i in kept)
        info["sites_dropped_inside_buildings"] = int(len(sites.lat_deg) - len(kept))
        info["sites_moved_out_of_buildings"] = int(np.count_nonzero(moved_m))
        info["sites_max_move_m"] = float(moved_m.max(initial=0.0))
    enu, ids = _outside_structures(city, enu, ids or generated_receiver_ids(len(enu)), info)
    if len(enu) == 0:
        raise GeometryError(
            "no street receiver could be placed outside the buildings and structures; check "
            "the receiver extent / spacing or the city source"
        )
    return enu, ids, info


def _outside_structures(
    city: City, enu: NDArray, ids: tuple[str, ...], info: dict[str, Any]
) -> tuple[NDArray, tuple[str, ...]]:
    """Drop the receivers inside a closed structure (a pillar, a ramp), counted in ``info``.

    Receivers under a structure are kept: they are the ones a building-only map misses.
    """
    if not city.structures.n_triangles:
        return enu, ids
    inside = city.structures.inside(enu)
    info["receivers_dropped_inside_structures"] = int(inside.sum())
    if inside.any():
        info["receivers_dropped_inside_structures_ids"] = ",".join(
            ids[i] for i in np.flatnonzero(inside)
        )
    kept = np.flatnonzero(~inside)
    return enu[kept], tuple(ids[i] for i in kept)


def _structure_counts(mesh: CityMeshData, rx_enu: NDArray, skyline: NDArray, sub: int) -> dict:
    """How many receivers have a structure in their sky (it sets the mask in some bin), and
    how many stand under one (it blocks the whole sky: every bin 90 deg)."""
    if not mesh.has_structures:
        return {}
    sets_mask = visibility.structure_masks(mesh, rx_enu, skyline, sub)
    return {
        "structures": len(mesh.structure_names),
        "receivers_with_structures_in_sky": int(sets_mask.any(axis=1).sum()),
        "receivers_under_structures": int((sets_mask & (skyline >= 90.0)).all(axis=1).sum()),
    }


def _mask_key(mesh: CityMeshData, rx_enu: NDArray, sub_azimuths: int) -> str:
    digest = hashlib.sha256()
    for array in (mesh.vertices_enu_m, mesh.faces, mesh.building_top_m, rx_enu):
        digest.update(np.ascontiguousarray(array).tobytes())
    if mesh.has_structures:  # keys of cities without structures unchanged
        digest.update(np.ascontiguousarray(mesh.structure_triangles_enu_m).tobytes())
    if sub_azimuths != visibility.DEFAULT_SUB_AZIMUTHS:  # keys of default builds unchanged
        digest.update(f"sub_azimuths={sub_azimuths}".encode())
    return digest.hexdigest()


def _save_checkpoint(path: Path, key: str, masks: NDArray, done: int) -> None:
    """Write the first ``done`` masks to ``path`` atomically (a temporary file, then a rename).

    Raises
    ------
    DataFileError
        If the folder refuses the write (permissions, free space).
    """
    tmp = None
    try:
        prefix = f".{path.name}.{os.getpid()}-"  # named as files.hdf5 names its temp files
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, key=np.array(key), masks=masks[:done], done=np.array(done))
        os.replace(tmp, path)
    except OSError as err:
        raise DataFileError(
            f"cannot write the skyline-mask checkpoint {path} ({err.strerror or err}); check "
            f"the free space and the write permission of {path.parent}"
        ) from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _load_checkpoint(path: Path | None, key: str, n: int) -> NDArray | None:
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            masks = np.array(data["masks"])
            if str(data["key"]) != key or int(data["done"]) != len(masks) or len(masks) > n:
                return None
            return masks
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None  # a damaged checkpoint is simply recomputed


def _resumed(checkpoint: Path | None, key: str, n: int) -> tuple[NDArray[np.float64], int]:
    """Room for ``n`` masks, the first ones filled from the checkpoint; how many those are."""
    if checkpoint is not None:
        remove_stale_temp_files(checkpoint)  # left by a checkpoint write that was killed
    masks = np.empty((n, visibility.N_AZIMUTH_BINS))
    done_masks = _load_checkpoint(checkpoint, key, n)
    done = 0 if done_masks is None else len(done_masks)
    if done:
        masks[:done] = done_masks
    return masks, done


class _CityTracer:
    """The city mesh, sent to each worker once, and its ray tracer, built there on first use
    and kept with it (an Embree scene does not pickle: only the mesh travels)."""

    def __init__(self, mesh: CityMeshData, threads: int, sub_azimuths: int = 10) -> None:
        self.mesh = mesh
        self.threads = threads
        self.sub_azimuths = sub_azimuths
        self._tracer: visibility.RayTracer | None = None
        self._lock = threading.Lock()  # a Dask worker may run several chunks at once

    def __reduce__(self) -> tuple[type, tuple[CityMeshData, int, int]]:
        return type(self), (self.mesh, self.threads, self.sub_azimuths)

    def tracer(self) -> visibility.RayTracer | None:
        """The buildings' tracer (None for a city of structures only)."""
        if not len(self.mesh.faces):
            return None
        with self._lock:
            if self._tracer is None:
                self._tracer = visibility.RayTracer(self.mesh, threads=self.threads)
            return self._tracer


def _trace_chunk(rx_enu: NDArray, city: _CityTracer) -> NDArray[np.float64]:
    """Skyline masks of one chunk of receivers (a task of :func:`trace_masks`)."""
    return visibility.skyline_masks(city.mesh, rx_enu, city.sub_azimuths, tracer=city.tracer())


def trace_masks(
    mesh: CityMeshData,
    rx_enu: NDArray,
    progress: ProgressFn | None = None,
    checkpoint: Path | None = None,
    executor: Executor | None = None,
    sub_azimuths: int = 10,
) -> NDArray[np.float64]:
    """Skyline masks of all receivers, resumable through an optional checkpoint file.

    Parameters
    ----------
    mesh : CityMeshData
    rx_enu : ndarray, shape (N, 3)
        Receivers in the mesh's ENU frame (m).
    progress : callable, optional
        ``progress(stage, advance, total)``: the receivers resumed, then each chunk traced.
    checkpoint : Path, optional
        File where the finished masks are saved after every chunk, and resumed from.
    executor : Executor, optional
        Traces the chunks of receivers not yet done (``_MASK_CHUNK`` each): the mesh is
        scattered once, each worker builds its tracer once, and the masks come back in chunk
        order, so they are those of the default, in-process trace, bit for bit.
    sub_azimuths : int
        Directions traced per 1-degree bin (see
        :func:`hapsmodel.scenario.visibility.skyline_masks`).
    """
    key = _mask_key(mesh, rx_enu, sub_azimuths)
    masks, done = _resumed(checkpoint, key, len(rx_enu))
    if progress is not None:
        progress("ray tracing skyline masks", done, len(rx_enu))
    executor = executor or InProcess()
    # alone, the tracer casts on two threads; beside other workers, each casts on one
    threads = 2 if executor.workers == 1 else 1
    city = executor.scatter(_CityTracer(mesh, threads=threads, sub_azimuths=sub_azimuths))
    starts = range(done, len(rx_enu), _MASK_CHUNK)
    chunks = (rx_enu[start : start + _MASK_CHUNK] for start in starts)
    with closing(executor.map(_trace_chunk, chunks, city)) as traced:
        for start, chunk_masks in zip(starts, traced, strict=True):
            stop = start + len(chunk_masks)
            masks[start:stop] = chunk_masks
            if checkpoint is not None and stop < len(rx_enu):
                _save_checkpoint(checkpoint, key, masks, stop)
            if progress is not None:
                progress("ray tracing skyline masks", stop - start, len(rx_enu))
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
    return masks


def region_of_interest(skyline_el_deg: NDArray, threshold_deg: float) -> NDArray[np.bool_]:
    """Receivers whose mean skyline elevation exceeds the threshold."""
    roi = skyline_el_deg.mean(axis=1) > threshold_deg
    if not roi.any():
        raise GeometryError(
            f"no receiver has a mean skyline elevation above {threshold_deg} deg (the highest "
            f"is {skyline_el_deg.mean(axis=1).max():.1f} deg); lower --skyline-threshold-deg "
            "or pick a denser part of the city"
        )
    return roi


def region_center(receivers_ecef_m: NDArray) -> NDArray[np.float64]:
    """Geodetic centroid: latitude/longitude of the mean ECEF position, mean height."""
    lat_deg, lon_deg, _ = geodesy.ecef_to_lla(receivers_ecef_m.mean(axis=0))
    _, _, h_m = geodesy.ecef_to_lla(receivers_ecef_m)
    return np.array([float(lat_deg), float(lon_deg), float(h_m.mean())])


def _orbits(spec: BuildSpec) -> tuple[orbits.OrbitSet, str]:
    """The satellites of the spec's systems and the name of their source."""
    epochs = orbits.epoch_grid(spec.start, spec.step_s, spec.epoch_count)
    if spec.nominal_gps:
        source = " + ".join(NOMINAL_SOURCES[system] for system in spec.systems)
        return nominal_positions(spec.systems, epochs), source
    orbit_set = orbits.tle_positions(spec.tle, epochs, spec.tle_system)  # checks the file first
    digest = hashlib.sha256(Path(spec.tle).read_bytes()).hexdigest()
    return _of_systems(orbit_set, spec), f"TLE {Path(spec.tle).name} sha256 {digest}"


def _of_systems(orbit_set: orbits.OrbitSet, spec: BuildSpec) -> orbits.OrbitSet:
    """The satellites of a TLE file that belong to the spec's systems (each must have one)."""
    found = set(orbit_set.systems)
    for system in spec.systems:
        if system not in found:
            raise DataFileError(
                f"TLE file {spec.tle} has no {system} satellite (it holds "
                f"{', '.join(sorted(found))}); give a TLE file with {system} satellites or drop "
                f"{system} from systems in [orbits] (--systems)"
            )
    keep = [k for k, system in enumerate(orbit_set.systems) if system in spec.systems]
    if len(keep) == len(orbit_set.names):
        return orbit_set
    return orbits.OrbitSet(
        tuple(orbit_set.names[k] for k in keep),
        orbit_set.epochs_unix_s,
        orbit_set.ecef_m[:, keep],
        tuple(orbit_set.systems[k] for k in keep),
    )


def build_scenario(
    spec: BuildSpec,
    progress: ProgressFn | None = None,
    checkpoint: Path | None = None,
    executor: Executor | None = None,
) -> Scenario:
    """Run the whole pipeline for ``spec``.

    Parameters
    ----------
    spec : BuildSpec
    progress : callable, optional
        ``progress(stage, advance, total)``, called during ray tracing and between stages.
    checkpoint : Path, optional
        File where finished skyline masks are saved as tracing goes, and resumed from.
    executor : Executor, optional
        Spreads the ray tracing over its workers (see :func:`trace_masks`); by default it
        runs in this process.
    """
    spec.validate().check_files()  # every value and input file, before any work
    errors = preset(spec.errors)
    orbit_set, orbit_source = _orbits(spec)  # fail fast on bad orbit input, before tracing
    city = _load_city(spec)
    mesh = city.mesh()
    rx_enu, rx_ids, rx_info = _place_receivers(spec, city)
    # rounded to float32 as stored in scenario.h5, so the built and the loaded scenario agree
    traced = trace_masks(mesh, rx_enu, progress, checkpoint, executor, spec.skyline_sub_azimuths)
    skyline = traced.astype(np.float32).astype(float)
    rx_lla = receivers.enu_to_lla(city, rx_enu)
    rx_ecef = geodesy.lla_to_ecef(rx_lla[:, 0], rx_lla[:, 1], rx_lla[:, 2])
    roi = region_of_interest(skyline, spec.settings.skyline_threshold_deg)
    sat_fim = satellite_fim(
        rx_ecef[roi],
        skyline[roi],
        orbit_set.ecef_m,
        errors.information_weights(),
        spec.settings.elevation_mask_deg,
        systems=orbit_set.systems,
        system_psi=errors.system_information_weights(),
    )
    sat_only = satellite_only_peb_per_epoch(sat_fim)
    metadata = {
        "name": spec.name,
        "hapsmodel_version": __version__,
        "build_spec_json": spec.to_json(),
        "city_report": city.report(),
        "orbit_source": orbit_source,
        **rx_info,
        **_structure_counts(mesh, rx_enu, traced, spec.skyline_sub_azimuths),
    }
    return Scenario(
        receivers_lla=rx_lla,
        receivers_ecef_m=rx_ecef,
        skyline_el_deg=skyline,
        roi=roi,
        center_lla=region_center(rx_ecef[roi]),
        epochs_unix_s=orbit_set.epochs_unix_s,
        worst_epochs=select_worst_epochs(sat_only, spec.settings.n_worst),
        sat_only_peb_m=sat_only,
        sat_ecef_m=orbit_set.ecef_m,
        sat_names=orbit_set.names,
        sat_systems=orbit_set.systems,
        city=mesh,
        errors=errors,
        settings=spec.settings,
        metadata=metadata,
        receiver_ids=rx_ids,
    )
