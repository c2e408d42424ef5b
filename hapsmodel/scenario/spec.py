"""What a scenario build is made of: the :class:`BuildSpec` and its TOML spec files.

A spec file has a top-level ``name`` and the sections ``[city]``, ``[receivers]``,
``[orbits]``, ``[errors]`` and ``[settings]`` (``docs/scenarios.md`` lists every key).
Relative paths in a spec file are relative to the file's own folder.

Every value is checked before any work: :func:`load_spec` refuses a value of the wrong type
naming the file, the key, what was expected and an example, and :meth:`BuildSpec.validate`
checks the types, ranges and consistency of the whole spec, the ``[settings]`` by the rules the
scenario file is written with (:mod:`hapsmodel.files.scenario_schema`). Reading the TOML text
and the ``[settings]`` table is :mod:`hapsmodel.scenario.spec_file`'s; the ``meshes`` entries are
:class:`~hapsmodel.scenario.cities.MeshEntry` values, read by
:mod:`hapsmodel.scenario.cities.mesh_entries`.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.files.hdf5 import FormatError
from hapsmodel.files.scenario_schema import check_settings as check_settings_rules
from hapsmodel.files.scenario_schema import settings_from
from hapsmodel.gnss.orbits import epoch_grid
from hapsmodel.gnss.ranging import preset
from hapsmodel.gnss.systems import DEFAULT_SYSTEMS, SYSTEMS, check_systems
from hapsmodel.scenario.cities import (
    CITY_FILE_FIELD,
    CityLoader,
    CityOptions,
    city_loaders,
    loader_for_file,
)
from hapsmodel.scenario.cities.mesh_entries import MeshEntry, check_mesh_entries, mesh_entries
from hapsmodel.scenario.scenario import Settings
from hapsmodel.scenario.spec_file import read_toml, settings_values, toml_text

__all__ = ["BuildSpec", "load_spec"]

_RECEIVER_SOURCES = ("grid", "osm", "sites")
_PATH_FIELDS = ("buildings", "osm", "sites", "tle", "structures")
_FILE_LABELS = {
    "buildings": "buildings",
    "osm": "OpenStreetMap",
    "sites": "sites",
    "tle": "TLE",
    "structures": "structures",
    "meshes": "mesh",
}

# spec-file section -> {key in the file: BuildSpec field}
_SECTIONS: dict[str, dict[str, str]] = {
    "city": {
        "buildings": "buildings",
        "height_field": "height_field",
        "height_unit": "height_unit",
        "base_field": "base_field",
        "base_unit": "base_unit",
        "osm": "osm",
        "synthetic": "synthetic",
        "center": "center",
        "seed": "seed",
        "extent_m": "city_extent_m",
        "structures": "structures",
        "meshes": "meshes",
    },
    "receivers": {
        "source": "receivers",
        "grid_spacing_m": "grid_spacing_m",
        "street_spacing_m": "street_spacing_m",
        "antenna_height_m": "antenna_height_m",
        "skyline_sub_azimuths": "skyline_sub_azimuths",
        "extent_m": "receiver_extent_m",
        "sites": "sites",
        "lat_column": "site_lat_column",
        "lon_column": "site_lon_column",
        "id_column": "site_id_column",
    },
    "orbits": {
        "tle": "tle",
        "nominal_gps": "nominal_gps",
        "systems": "systems",
        "tle_system": "tle_system",
        "start": "start",
        "step_s": "step_s",
        "count": "epoch_count",
    },
    "errors": {"preset": "errors"},
}

# BuildSpec field -> (section, key in the file)
_KEYS = {name: (section, key) for section, keys in _SECTIONS.items() for key, name in keys.items()}

# BuildSpec fields that `hapsmodel build` has an option for -> the option
_OPTIONS = {
    name: "--" + name.replace("_", "-")
    for name in (
        "name buildings height_field height_unit base_field base_unit osm synthetic center seed "
        "city_extent_m receivers grid_spacing_m receiver_extent_m antenna_height_m sites tle "
        "nominal_gps systems tle_system start errors skyline_threshold_deg skyline_sub_azimuths "
        "structures"
    ).split()
} | {"n_worst": "--worst", "meshes": "--mesh"}

# TOML examples of the keys whose default is no example (none, or false)
_EXAMPLES = {
    "buildings": '"city.geojson"',
    "base_field": '"ground_elevation"',
    "osm": '"city.osm.pbf"',
    "synthetic": '"manhattan_like"',
    "center": "[40.7063, -74.0093]",
    "city_extent_m": "600.0",
    "street_spacing_m": "10.0",
    "receiver_extent_m": "250.0",
    "sites": '"sites.csv"',
    "site_id_column": '"site_id"',
    "tle": '"gps-ops.txt"',
    "nominal_gps": "true",
    "systems": '["gps", "galileo"]',
    "tle_system": '"gps"',
    "structures": '"bridges.geojson"',
}

_SYSTEMS_TOML = 'systems = ["gps", "galileo"] in [orbits]'
_POSITIVE = ("city_extent_m", "grid_spacing_m", "street_spacing_m", "receiver_extent_m")
_MAX_EPOCHS = 100_000
_KIND_TEXT = {
    "str": "a string",
    "float": "a number",
    "int": "a whole number",
    "bool": "true or false",
    "latlon": "[latitude, longitude] in degrees",
}


@dataclass(frozen=True)
class BuildSpec:
    """Everything that defines a scenario build. Paths are absolute or relative to the cwd.

    See ``docs/scenarios.md`` for the meaning of every field and the TOML layout.
    """

    name: str = "scenario"
    # city
    buildings: str | None = None
    height_field: str = "height"
    height_unit: str = "m"
    base_field: str | None = None
    base_unit: str = "m"
    osm: str | None = None
    synthetic: str | None = None
    center: tuple[float, float] | None = None
    seed: int = 0
    city_extent_m: float | None = None
    structures: str | None = None
    meshes: tuple[MeshEntry, ...] = ()
    # receivers
    receivers: str = "grid"
    grid_spacing_m: float = 5.0
    street_spacing_m: float | None = None
    antenna_height_m: float = 1.5
    skyline_sub_azimuths: int = 10
    receiver_extent_m: float | None = None
    sites: str | None = None
    site_lat_column: str = "lat"
    site_lon_column: str = "lon"
    site_id_column: str | None = None
    # orbits
    tle: str | None = None
    nominal_gps: bool = False
    systems: tuple[str, ...] = DEFAULT_SYSTEMS
    tle_system: str = "auto"
    start: str = "2025-11-21T00:00Z"
    step_s: float = 900.0
    epoch_count: int = 97
    # errors and settings
    errors: str = "baseline"
    settings: Settings = field(default_factory=Settings)

    def city_loader(self) -> CityLoader:
        """The registered city loader of the one city source the spec names.

        A ``buildings`` file is read by the loader that claims its suffix
        (:func:`~hapsmodel.scenario.cities.loader_for_file`); ``osm`` and ``synthetic`` select their
        own loaders.

        Raises
        ------
        InvalidInputError
            If the spec names no city source, or more than one, or a ``buildings`` file whose
            suffix no loader claims.
        """
        key = self._city_key()
        if key == CITY_FILE_FIELD:
            return loader_for_file(self.buildings)
        return next(loader for loader in city_loaders() if loader.spec_field == key)

    def city_source(self) -> str:
        """The value of the one city key the spec sets: a file path or a preset name."""
        return getattr(self, self._city_key())

    def _city_key(self) -> str:
        """The one city key (the spec field of some registered loader) that the spec sets."""
        loaders = city_loaders()
        keys = dict.fromkeys(loader.spec_field for loader in loaders)
        given = [key for key in keys if getattr(self, key)]
        if len(given) != 1:
            options = _either(list(dict.fromkeys(loader.option for loader in loaders)))
            names = ", ".join(given) or "none"
            raise InvalidInputError(f"give exactly one city source: {options} (got {names})")
        return given[0]

    def city_options(self) -> CityOptions:
        """The ``[city]`` values the city loader reads, by field name."""
        return {name: getattr(self, name) for name in _SECTIONS["city"].values()}

    def validate(self) -> BuildSpec:
        """Check every value that needs no file (types, ranges, settings); returns self.

        Raises
        ------
        InvalidInputError
            Naming the value, its key and option, and the fix.
        """
        for name in self.field_names():
            if name not in ("settings", "meshes", "systems"):
                _check_type(name, getattr(self, name), f"build value {name}")
        self._check_city()
        self._check_receivers()
        self._check_orbits()
        preset(self.errors)  # raises on an unknown preset name
        _check_settings(self.settings, self.epoch_count)
        return self

    def _check_city(self) -> None:
        city_loader = self.city_loader()
        if self.center is not None:
            _check_center(self.center)
        if city_loader.needs_center and self.center is None:
            raise InvalidInputError(f"a {city_loader.name} city needs --center LAT,LON")
        for name in _POSITIVE:
            _check_positive(name, getattr(self, name))
        if city_loader.check is not None:
            city_loader.check(self.city_source(), self.city_options())
        check_mesh_entries(self.meshes, "build value meshes")

    def _check_receivers(self) -> None:
        if self.receivers not in _RECEIVER_SOURCES:
            raise InvalidInputError(
                f"unknown receiver source {self.receivers!r}; choose one of "
                f"{', '.join(_RECEIVER_SOURCES)}"
            )
        if self.receivers == "sites" and not self.sites:
            raise InvalidInputError("--receivers sites needs a sites CSV file (sites = ...)")
        if not (math.isfinite(self.antenna_height_m) and self.antenna_height_m >= 0.0):
            raise InvalidInputError(
                f"the antenna height must be a finite number >= 0 m, got "
                f"{self.antenna_height_m} ({_spelling('antenna_height_m')}); e.g. 1.5"
            )
        if self.skyline_sub_azimuths < 1:
            raise InvalidInputError(
                f"skyline_sub_azimuths must be >= 1 (directions traced per 1-degree bin), got "
                f"{self.skyline_sub_azimuths} ({_spelling('skyline_sub_azimuths')}); 1 traces "
                "one direction per degree as the method does, 10 is the default"
            )

    def _check_orbits(self) -> None:
        if (self.tle is None) == (not self.nominal_gps):
            raise InvalidInputError("give exactly one orbit source: --tle FILE or --nominal-gps")
        check_systems(self.systems, f"build value systems ({_spelling('systems')})", _SYSTEMS_TOML)
        if self.tle_system != "auto" and self.tle_system not in SYSTEMS:
            raise InvalidInputError(
                f"tle_system in [orbits] is {self.tle_system!r}; give \"auto\" (each satellite's "
                f"system from its name) or one of {', '.join(SYSTEMS)}, e.g. tle_system = \"gps\""
            )
        if self.epoch_count > _MAX_EPOCHS:
            raise InvalidInputError(
                f"{self.epoch_count} epochs is more than the {_MAX_EPOCHS} a build computes; "
                f"lower count in [orbits] (97 at step_s = 900 covers one day)"
            )
        epoch_grid(self.start, self.step_s, self.epoch_count)  # raises on a bad start/step/count

    def input_files(self) -> dict[str, str]:
        """The files the build reads, by field (``meshes[k]`` for the k-th mesh): the city file,
        the structures and mesh files, the sites CSV, the TLE file."""
        files = {}
        key = self._city_key()
        if key in _PATH_FIELDS:
            files[key] = self.city_source()
        if self.structures:
            files["structures"] = self.structures
        files |= {f"meshes[{k}]": entry.path for k, entry in enumerate(self.meshes)}
        if self.receivers == "sites" and self.sites:
            files["sites"] = self.sites
        if self.tle is not None and not self.nominal_gps:
            files["tle"] = self.tle
        return files

    def check_files(self) -> BuildSpec:
        """Check that every file the build reads exists (before any work); returns self.

        Raises
        ------
        DataFileError
            Naming the file where it is expected (resolved) and how to give another.
        """
        for key, value in self.input_files().items():
            name = key.partition("[")[0]
            path = Path(value).resolve()
            if not path.is_file():
                state = "is a directory, not a file" if path.is_dir() else "does not exist"
                raise DataFileError(
                    f"{_FILE_LABELS[name]} file {path} {state}; put the file there (docs/"
                    "scenarios.md, 'Real data', says where the shipped specs' data comes from) "
                    f"or pass another path with {_spelling(name)}"
                )
        return self

    def to_json(self) -> str:
        """The spec as JSON text (stored in the scenario's metadata for provenance)."""
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the spec's fields (the keys a spec file may set)."""
        return tuple(f.name for f in fields(cls))


_HINTS = get_type_hints(BuildSpec)


def _either(words: list[str]) -> str:
    """``"a, b or c"`` from ``["a", "b", "c"]``."""
    return f"{', '.join(words[:-1])} or {words[-1]}" if len(words) > 1 else words[0]


def _spelling(name: str) -> str:
    """How a user sets BuildSpec field ``name``: its option and its spec-file key."""
    section, key = _KEYS.get(name, ("settings", name))
    option = f"{_OPTIONS[name]} or " if name in _OPTIONS else ""
    return f"{option}{key} in [{section}]"


def _kind(name: str) -> tuple[str, bool]:
    """The value kind of BuildSpec field ``name`` (a key of ``_KIND_TEXT``), and if None is ok."""
    hint = _HINTS[name]
    args = [arg for arg in get_args(hint) if arg is not type(None)] or [hint]
    base = get_origin(args[0]) or args[0]
    kinds = {str: "str", float: "float", int: "int", bool: "bool", tuple: "latlon"}
    return kinds[base], type(None) in get_args(hint)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_kind(value: Any, kind: str) -> bool:
    """Whether ``value`` is of the value kind ``kind`` (booleans are not numbers)."""
    if kind == "latlon":
        return isinstance(value, list | tuple) and len(value) == 2 and all(map(_is_number, value))
    if kind == "int":
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if kind == "float":
        return _is_number(value)
    return isinstance(value, str if kind == "str" else bool)


def _example(name: str, key: str) -> str:
    default = BuildSpec.__dataclass_fields__[name].default
    return f"{key} = {_EXAMPLES.get(name) or toml_text(default)}"


def _check_type(name: str, value: Any, where: str, key: str | None = None) -> None:
    """Refuse a value of the wrong type for BuildSpec field ``name``, named as ``where``."""
    kind, optional = _kind(name)
    if (value is None and optional) or (value is not None and _is_kind(value, kind)):
        return
    raise InvalidInputError(
        f"{where} = {toml_text(value)} is not {_KIND_TEXT[kind]}; write e.g. "
        f"{_example(name, key or name)}"
    )


def _check_positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise InvalidInputError(
            f"{name} must be a finite number > 0 m, got {value} ({_spelling(name)}); e.g. "
            f"{_EXAMPLES.get(name) or BuildSpec.__dataclass_fields__[name].default}"
        )


def _check_center(center: tuple[float, float]) -> None:
    lat_deg, lon_deg = center
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        raise InvalidInputError(
            f"center {lat_deg}, {lon_deg} is outside latitude [-90, 90] / longitude "
            "[-180, 180]; pass --center LAT,LON with latitude first, in degrees"
        )


def _check_settings(settings: Settings, epoch_count: int) -> None:
    """The ``[settings]`` by the scenario file's rules, and no more snapshots than epochs."""
    if not isinstance(settings, Settings):
        raise InvalidInputError(f"settings must be a Settings, got {type(settings).__name__}")
    try:
        check_settings_rules(settings_from(asdict(settings)))
    except FormatError as problem:
        rule = str(problem).removeprefix("/settings ")
        raise InvalidInputError(
            f"the build settings {rule}; fix it in the spec's [settings] (--worst and "
            "--skyline-threshold-deg set n_worst and skyline_threshold_deg)"
        ) from None
    if settings.n_worst > epoch_count:
        raise InvalidInputError(
            f"{settings.n_worst} worst snapshots (--worst or n_worst in [settings]) are more "
            f"than the {epoch_count} epochs of the day; pass --worst {epoch_count} or fewer, or "
            "more epochs (count in [orbits])"
        )


def _section_values(section: str, table: Any, path: Path) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InvalidInputError(
            f"spec file {path}: {section} = {toml_text(table)} must be a section; write "
            f"[{section}] on a line of its own, followed by its keys"
        )
    if section == "settings":
        return {"settings": settings_values(table, path)}
    keys = _SECTIONS[section]
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise InvalidInputError(
            f"spec file {path}: unknown key(s) {', '.join(unknown)} in [{section}]; valid keys "
            f"are {', '.join(keys)}"
        )
    values = {}
    for key, value in table.items():
        where = f"spec file {path}: [{section}] {key}"
        if key == "meshes":
            values["meshes"] = mesh_entries(value, where, path.parent)
            continue
        if key == "systems":
            if not isinstance(value, list):
                raise InvalidInputError(
                    f"{where} = {toml_text(value)} is not a list of GNSS systems; write e.g. "
                    f"{_SYSTEMS_TOML}"
                )
            values["systems"] = check_systems(value, where, _SYSTEMS_TOML)
            continue
        _check_type(keys[key], value, where, key)
        values[keys[key]] = value
    if "center" in values:
        values["center"] = tuple(float(x) for x in values["center"])
    for name in _PATH_FIELDS:
        if values.get(name):
            values[name] = str((path.parent / values[name]).resolve())
    return values


def _unknown_section(key: str, path: Path) -> InvalidInputError:
    home = [section for section, keys in _SECTIONS.items() if key in keys]
    hint = f" ({key} belongs in [{home[0]}])" if home else ""
    return InvalidInputError(
        f"spec file {path}: unknown section or key {key!r}{hint}; the top level holds name "
        f"and the sections {', '.join([*_SECTIONS, 'settings'])}"
    )


def load_spec(path: str | Path, validate: bool = True) -> BuildSpec:
    """Read a TOML spec file into a :class:`BuildSpec`.

    Parameters
    ----------
    path : str or Path
    validate : bool
        Also run :meth:`BuildSpec.validate` (the command line validates after applying its
        options instead, so that an option can complete or correct the file).

    Raises
    ------
    DataFileError
        If the file is missing or not TOML.
    InvalidInputError
        For an unknown section or key, or a value of the wrong type (naming the file, the key,
        what was expected and an example); with ``validate``, for any value ``validate``
        refuses.
    """
    path = Path(path)
    values: dict[str, Any] = {}
    for key, table in read_toml(path).items():
        if key == "name":
            _check_type("name", table, f"spec file {path}: name")
            values["name"] = table
        elif key in _SECTIONS or key == "settings":
            values.update(_section_values(key, table, path))
        else:
            raise _unknown_section(key, path)
    spec = BuildSpec(**values)
    return spec.validate() if validate else spec
