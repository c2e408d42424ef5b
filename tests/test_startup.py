"""Commands that need no kernel start without the numerical stack: ``import hapsmodel`` and
``hapsmodel --version`` / ``--help`` import neither numba, scipy, casadi nor matplotlib (their
times are measured by benchmarks/bench_startup.py, not asserted here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import hapsmodel as hm
from hapsmodel.cli import COMMANDS

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "scipy", "casadi", "matplotlib", "h5py", "trimesh", "skyfield")
RUN_CLI = "from hapsmodel.cli import main\ntry:\n    main({args})\nexcept SystemExit:\n    pass"
PROBE = """
import sys
{setup}
heavy = sorted(m for m in {heavy!r} if m in sys.modules)
print("HEAVY:" + ",".join(heavy))
"""


def _heavy_after(setup: str) -> str:
    code = PROBE.format(setup=setup, heavy=HEAVY)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=REPO)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1].removeprefix("HEAVY:")


@pytest.mark.parametrize(
    "setup",
    [
        "import hapsmodel",
        RUN_CLI.format(args="['--version']"),
        RUN_CLI.format(args="['--help']"),
    ],
)
def test_no_kernel_no_numerical_stack(setup: str) -> None:
    assert _heavy_after(setup) == ""


def test_every_command_is_listed_and_resolves() -> None:
    from hapsmodel.cli import cli

    for name in COMMANDS:
        command = cli.get_command(None, name)  # type: ignore[arg-type]
        assert command is not None and command.name == name
    modules = {p.stem for p in (REPO / "hapsmodel" / "cli").glob("*.py")}
    assert set(COMMANDS) <= modules


def test_every_public_name_resolves_on_first_use() -> None:
    for name in hm.__all__:
        assert getattr(hm, name) is not None, name
    assert set(hm.__all__) <= set(dir(hm))
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        _ = hm.nosuch  # type: ignore[attr-defined]


@pytest.mark.parametrize("command", ["solve", "compare", "evaluate", "info", "export", "report"])
def test_a_commands_help_needs_no_numerical_stack(command: str) -> None:
    assert _heavy_after(RUN_CLI.format(args=f"[{command!r}, '--help']")) == ""


def test_the_default_solvers_of_the_help_are_the_run_loops() -> None:
    from hapsmodel.cli.solve import DEFAULT_SOLVERS_TEXT
    from hapsmodel.solvers.run import DEFAULT_SOLVERS

    assert DEFAULT_SOLVERS_TEXT == ", ".join(DEFAULT_SOLVERS)


def test_the_export_formats_of_the_help_are_the_writers() -> None:
    from hapsmodel.cli.export import FORMAT_NAMES
    from hapsmodel.exports import FORMATS

    assert FORMAT_NAMES == tuple(FORMATS)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["solve", "nosuch.h5"], "scenario file nosuch.h5 does not exist"),
        (["evaluate", "nosuch.h5"], "scenario file nosuch.h5 does not exist"),
        (["export", "nosuch.h5"], "result file nosuch.h5 does not exist"),
    ],
)
def test_a_missing_input_is_refused_before_the_numerical_stack(args: list, message: str) -> None:
    setup = RUN_CLI.format(args=repr(args))
    assert _heavy_after(setup) == ""
    done = subprocess.run([sys.executable, "-m", "hapsmodel", *args], capture_output=True,
                          text=True, timeout=120, cwd=REPO)  # fmt: skip
    assert done.returncode == 2 and message in done.stderr


def test_the_input_texts_are_the_file_types() -> None:
    from hapsmodel.files.paths import RESULT_INPUT, SCENARIO_INPUT
    from hapsmodel.files.result_file import RESULT_FILE
    from hapsmodel.files.scenario_file import SCENARIO_FILE

    assert SCENARIO_INPUT == (SCENARIO_FILE.label, SCENARIO_FILE.remake)
    assert RESULT_INPUT == (RESULT_FILE.label, RESULT_FILE.remake)
