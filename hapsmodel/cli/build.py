"""``hapsmodel build``: a scenario file from a TOML spec and/or options."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import click
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from hapsmodel.cli.common import (
    check_not_input,
    check_output,
    check_writable_folder,
    echo_summary,
    executor_from_options,
    executor_options,
    stderr_console,
    verbosity_options,
)
from hapsmodel.exceptions import HapsmodelError, InvalidInputError
from hapsmodel.executor import Executor
from hapsmodel.files.lock import exclusive_lock
from hapsmodel.gnss.systems import SYSTEMS, check_systems
from hapsmodel.results.summaries import format_scenario_summary, scenario_summary
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.cities import MeshEntry, city_loaders
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.scenario.spec import BuildSpec, load_spec

__all__ = ["build"]


def _parse_center(
    _ctx: click.Context, _param: click.Parameter, value: str | None
) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lat_deg, lon_deg = (float(part) for part in value.split(","))
    except ValueError:
        raise click.BadParameter(
            f"{value!r} is not LAT,LON in degrees, e.g. 40.706,-74.009"
        ) from None
    if not -90.0 <= lat_deg <= 90.0:
        raise click.BadParameter(f"latitude {lat_deg} is outside [-90, 90]; give LAT,LON")
    return lat_deg, lon_deg


def _parse_systems(
    _ctx: click.Context, _param: click.Parameter, value: str | None
) -> tuple[str, ...] | None:
    if value is None:
        return None
    try:
        return check_systems(value.split(","), f"--systems {value}", "--systems gps,galileo")
    except InvalidInputError as err:
        raise click.BadParameter(str(err)) from None


_BUILD_OPTIONS = [
    click.option("--name", help="Scenario name recorded in the file."),
    click.option(
        "--buildings",
        type=click.Path(dir_okay=False),
        help="City file (footprints with heights), read by the loader of its suffix.",
    ),
    click.option("--height-field", help="Feature property holding the building height."),
    click.option("--height-unit", type=click.Choice(["m", "ft"]), help="Unit of the heights."),
    click.option("--base-field", help="Feature property holding the ground elevation."),
    click.option("--base-unit", type=click.Choice(["m", "ft"]), help="Unit of the base field."),
    click.option("--osm", type=click.Path(dir_okay=False), help="OpenStreetMap .osm/.osm.pbf."),
    click.option("--synthetic", metavar="PRESET", help="Synthetic city preset."),
    click.option(
        "--center",
        callback=_parse_center,
        metavar="LAT,LON",
        help="Center of a synthetic city and of the receiver extent.",
    ),
    click.option("--seed", type=int, help="Seed of the synthetic city."),
    click.option("--city-extent-m", type=float, help="Side of a synthetic city (m)."),
    click.option(
        "--structures",
        type=click.Path(dir_okay=False),
        help="GeoJSON of 3D surfaces (viaducts, bridges, decks) in lon/lat with z in the "
        "buildings' vertical datum.",
    ),
    click.option(
        "--mesh",
        "meshes",
        multiple=True,
        type=click.Path(dir_okay=False),
        help="Triangle mesh (OBJ, PLY, STL, glTF/GLB, OFF) in ENU metres of the city frame, "
        "z up; repeatable. A geo-referenced origin, y-up axis, scale or split per part: in "
        "the spec file's [city] meshes.",
    ),
    click.option(
        "--receivers",
        type=click.Choice(["grid", "osm", "sites"]),
        help="Street receivers: open-space grid, OSM street nodes, or a sites CSV.",
    ),
    click.option("--grid-spacing-m", type=float, help="Grid receiver spacing (default 5 m)."),
    click.option(
        "--receiver-extent-m",
        type=float,
        help="Only place receivers in a square of this side around --center.",
    ),
    click.option("--antenna-height-m", type=float, help="Antenna above ground (default 1.5)."),
    click.option(
        "--skyline-sub-azimuths",
        type=int,
        help="Directions traced per 1-degree mask bin (default 10; 1 = the method's one per "
        "degree).",
    ),
    click.option("--sites", type=click.Path(dir_okay=False), help="CSV of receiver sites."),
    click.option(
        "--tle",
        type=click.Path(dir_okay=False),
        help="TLE file (systems told from the satellite names).",
    ),
    click.option(
        "--tle-system",
        type=click.Choice(["auto", *SYSTEMS]),
        help="System of the TLE file's satellites: auto (from their names, the default) or "
        "one system for the whole file.",
    ),
    click.option(
        "--nominal-gps",
        is_flag=True,
        default=None,
        help="Use the nominal constellations (24-slot GPS, Walker 24/3/1 for the others).",
    ),
    click.option(
        "--systems",
        callback=_parse_systems,
        metavar="LIST",
        help=f"GNSS systems, comma-separated among {','.join(SYSTEMS)} (default gps).",
    ),
    click.option("--start", metavar="ISO8601", help="First epoch (UTC)."),
    click.option("--errors", metavar="PRESET", help="Error-model preset (default baseline)."),
    click.option("--skyline-threshold-deg", type=float, help="ROI threshold (default 50)."),
    click.option("--worst", "n_worst", type=int, help="Snapshots kept (default 10)."),
]


def _with_build_options(fn):  # type: ignore[no-untyped-def]
    for option in reversed(_BUILD_OPTIONS):
        fn = option(fn)
    return fn


_SETTINGS_OPTIONS = ("skyline_threshold_deg", "n_worst")


def _spec_from(spec_file: str | None, options: dict[str, Any]) -> BuildSpec:
    """The spec file's values (or the defaults), overridden by the options that were given,
    validated as a whole."""
    spec = load_spec(spec_file, validate=False) if spec_file else BuildSpec()
    given = {k: v for k, v in options.items() if v is not None and v != ()}
    settings = {k: given.pop(k) for k in _SETTINGS_OPTIONS if k in given}
    if settings:
        given["settings"] = replace(spec.settings, **settings)
    for name in ("buildings", "osm", "sites", "tle", "structures"):
        if name in given:
            given[name] = str(Path(given[name]).resolve())
    if "meshes" in given:
        given["meshes"] = tuple(MeshEntry(str(Path(path).resolve())) for path in given["meshes"])
    reset: dict[str, Any] = {}
    city_fields = {loader.spec_field for loader in city_loaders()}
    if city_fields & set(given):  # a city source on the command line replaces the spec's city
        reset.update(dict.fromkeys(city_fields), structures=None, meshes=())
    if {"tle", "nominal_gps"} & set(given):  # an orbit source on the command line
        reset.update(tle=None, nominal_gps=False)
    return replace(spec, **{**reset, **given}).validate()


def _check_files(
    spec_file: str | None, spec: BuildSpec, output: Path, checkpoint: Path, overwrite: bool
) -> None:
    """Before any work: neither the output nor the mask checkpoint is an input, the output may
    be (over)written, the inputs exist."""
    meshes = tuple(entry.path for entry in spec.meshes)
    inputs = (spec_file, spec.buildings, spec.osm, spec.sites, spec.tle, spec.structures, *meshes)
    check_output(output, inputs, overwrite)
    check_not_input(checkpoint, inputs, role="mask checkpoint")
    spec.check_files()
    check_writable_folder(output)


def _build_with_progress(spec: BuildSpec, checkpoint: Path, executor: Executor) -> Scenario:
    """Build with a progress bar on stderr that a failed build leaves no trace of."""
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, transient=False, console=stderr_console()) as bar:
        tasks: dict[str, Any] = {}

        def progress(stage: str, advance: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.advance(tasks[stage], advance)

        try:
            return build_scenario(spec, progress, checkpoint, executor)
        except HapsmodelError:
            bar.live.transient = True  # erased on a terminal, the error line alone remains
            bar.console.quiet = not bar.console.is_terminal  # and never printed to a file
            raise
        except KeyboardInterrupt:
            bar.stop()
            if checkpoint.exists():
                click.echo(
                    f"interrupted: finished skyline masks are kept in {checkpoint}; run "
                    "the same command again to resume",
                    err=True,
                )
            raise


def _run_build(
    spec_file: str | None,
    output: Path,
    overwrite: bool,
    options: dict,
    executor_args: tuple[int | None, str | None],
    as_json: bool = False,
) -> None:
    """Check everything, start the executor, build, write atomically, print the summary."""
    spec = _spec_from(spec_file, dict(options))
    if spec.name == BuildSpec().name:  # no name given: call it after the output file
        spec = replace(spec, name=output.stem)
    checkpoint = output.with_name(output.name + ".masks-partial.npz")
    _check_files(spec_file, spec, output, checkpoint, overwrite)
    with (
        exclusive_lock(output),  # one build per output: its checkpoint is not shared
        executor_from_options(*executor_args) as executor,
    ):
        scenario = _build_with_progress(spec, checkpoint, executor)
        scenario.save(output)
    click.echo(f"wrote {output}", err=as_json)
    echo_summary(scenario_summary(scenario), as_json, format_scenario_summary)


@click.command()
@click.argument("spec_file", required=False, type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="Scenario file to write (.h5).",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
@_with_build_options
@executor_options
@verbosity_options
def build(
    spec_file: str | None,
    output: str,
    overwrite: bool,
    as_json: bool,
    workers: int | None,
    scheduler: str | None,
    **options: object,
) -> None:
    """Build a scenario file from a TOML SPEC_FILE and/or options (options win).

    --structures and --mesh add overhead structures to the city; --mesh replaces the spec
    file's meshes, and a city source option (--buildings, --osm, --synthetic) replaces the
    spec file's city with its structures and meshes.

    --workers / --scheduler spread the skyline-mask ray tracing over a Dask cluster; the file
    is the same as without them.
    """
    _run_build(spec_file, Path(output), overwrite, options, (workers, scheduler), as_json)
