"""What a scenario build is made of: the :class:`BuildSpec` and its TOML spec files.

A spec file has a top-level ``name`` and the sections ``[city]``, ``[receivers]``,
``[orbits]``, ``[errors]`` and ``[settings]`` (``docs/scenarios.md`` lists every key).
Relative paths in a spec file are relative to the file's own folder.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from hapsmodel.cities import CITY_FILE_FIELD, CityLoader, CityOptions, city_loaders, loader_for_file
from hapsmodel.exceptions import DataFileError, InvalidInputError
from hapsmodel.ranging import preset
from hapsmodel.scenario import Settings

__all__ = ["BuildSpec", "load_spec"]

_RECEIVER_SOURCES = ("grid", "osm", "sites")
_PATH_FIELDS = ("buildings", "osm", "sites", "tle")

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
    },
    "receivers": {
        "source": "receivers",
        "grid_spacing_m": "grid_spacing_m",
        "street_spacing_m": "street_spacing_m",
        "antenna_height_m": "antenna_height_m",
        "extent_m": "receiver_extent_m",
        "sites": "sites",
        "lat_column": "site_lat_column",
        "lon_column": "site_lon_column",
        "id_column": "site_id_column",
    },
    "orbits": {
        "tle": "tle",
        "nominal_gps": "nominal_gps",
        "start": "start",
        "step_s": "step_s",
        "count": "epoch_count",
    },
    "errors": {"preset": "errors"},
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
    # receivers
    receivers: str = "grid"
    grid_spacing_m: float = 5.0
    street_spacing_m: float | None = None
    antenna_height_m: float = 1.5
    receiver_extent_m: float | None = None
    sites: str | None = None
    site_lat_column: str = "lat"
    site_lon_column: str = "lon"
    site_id_column: str | None = None
    # orbits
    tle: str | None = None
    nominal_gps: bool = False
    start: str = "2025-11-21T00:00Z"
    step_s: float = 900.0
    epoch_count: int = 97
    # errors and settings
    errors: str = "baseline"
    settings: Settings = field(default_factory=Settings)

    def city_loader(self) -> CityLoader:
        """The registered city loader of the one city source the spec names.

        A ``buildings`` file is read by the loader that claims its suffix
        (:func:`~hapsmodel.cities.loader_for_file`); ``osm`` and ``synthetic`` select their own
        loaders.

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
        """Check options that do not need any file; returns self."""
        city_loader = self.city_loader()
        if self.center is not None and not -90.0 <= self.center[0] <= 90.0:
            raise InvalidInputError(
                f"center latitude {self.center[0]} is outside [-90, 90]; pass --center LAT,LON "
                "with latitude first, in degrees"
            )
        if city_loader.needs_center and self.center is None:
            raise InvalidInputError(f"a {city_loader.name} city needs --center LAT,LON")
        if self.receivers not in _RECEIVER_SOURCES:
            raise InvalidInputError(
                f"unknown receiver source {self.receivers!r}; choose one of "
                f"{', '.join(_RECEIVER_SOURCES)}"
            )
        if self.receivers == "sites" and not self.sites:
            raise InvalidInputError("--receivers sites needs a sites CSV file (sites = ...)")
        if (self.tle is None) == (not self.nominal_gps):
            raise InvalidInputError("give exactly one orbit source: --tle FILE or --nominal-gps")
        if self.grid_spacing_m <= 0.0:
            raise InvalidInputError(f"grid spacing must be > 0 m, got {self.grid_spacing_m}")
        preset(self.errors)  # raises on an unknown preset name
        return self

    def to_json(self) -> str:
        """The spec as JSON text (stored in the scenario's metadata for provenance)."""
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the spec's fields (the keys a spec file may set)."""
        return tuple(f.name for f in fields(cls))

    def with_options(self, **options: Any) -> BuildSpec:
        """A copy with the given (non-None) options replacing the spec's values."""
        return replace(self, **{k: v for k, v in options.items() if v is not None})


def _either(words: list[str]) -> str:
    """``"a, b or c"`` from ``["a", "b", "c"]``."""
    return f"{', '.join(words[:-1])} or {words[-1]}" if len(words) > 1 else words[0]


def _section_values(section: str, table: Any, path: Path) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InvalidInputError(f"spec file {path}: [{section}] must be a table of keys")
    if section == "settings":
        valid = {f.name for f in fields(Settings)}
        unknown = sorted(set(table) - valid)
        if unknown:
            raise InvalidInputError(
                f"spec file {path}: unknown key(s) {', '.join(unknown)} in [settings]; valid "
                f"keys are {', '.join(sorted(valid))}"
            )
        return {"settings": Settings(**table)}
    keys = _SECTIONS[section]
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise InvalidInputError(
            f"spec file {path}: unknown key(s) {', '.join(unknown)} in [{section}]; valid keys "
            f"are {', '.join(keys)}"
        )
    values = {keys[k]: v for k, v in table.items()}
    if "center" in values:
        values["center"] = tuple(float(x) for x in values["center"])
    for name in _PATH_FIELDS:
        if values.get(name):
            values[name] = str((path.parent / values[name]).resolve())
    return values


def load_spec(path: str | Path) -> BuildSpec:
    """Read a TOML spec file into a :class:`BuildSpec` (validated)."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"spec file {path} not found; pass the path of a .toml spec file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DataFileError(f"spec file {path} is not valid TOML ({exc}); fix its syntax") from None
    values: dict[str, Any] = {}
    for key, table in data.items():
        if key == "name":
            values["name"] = str(table)
        elif key in _SECTIONS or key == "settings":
            values.update(_section_values(key, table, path))
        else:
            raise InvalidInputError(
                f"spec file {path}: unknown section {key!r}; use name and the sections "
                f"{', '.join([*_SECTIONS, 'settings'])}"
            )
    try:
        spec = BuildSpec(**values)
    except TypeError as exc:
        raise InvalidInputError(f"spec file {path}: {exc}") from None
    return spec.validate()
