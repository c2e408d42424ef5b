"""The console entry point: version, help, and exit code 2 for user errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import hapsmodel

REPO = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hapsmodel", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_version_and_help() -> None:
    out = _run("--version")
    assert out.returncode == 0
    assert out.stdout.strip() == f"hapsmodel, version {hapsmodel.__version__}"
    assert hapsmodel.__version__ != "0+unknown"  # the package is installed, metadata found
    help_out = _run("--help")
    assert help_out.returncode == 0 and "High-Altitude Platform Stations" in help_out.stdout


def test_unknown_option_exits_2_without_traceback() -> None:
    out = _run("--no-such-option")
    assert out.returncode == 2
    assert "No such option" in out.stderr and "Traceback" not in out.stderr


def test_solvers_package_is_the_top_level_folder_or_the_installed_copy() -> None:
    """``hapsmodel.solvers`` is the checkout's ``solvers/`` (editable install, or Python run
    in the checkout) or the ``solvers`` inside an installed ``hapsmodel`` - never anything
    else, wherever the repository lives and whatever its folder is called."""
    import hapsmodel.solvers as solvers

    found = Path(solvers.__file__).resolve()
    package = Path(hapsmodel.__file__).resolve().parent
    assert found in {REPO / "solvers" / "__init__.py", package / "solvers" / "__init__.py"}
    assert found.is_file()


def test_source_checkout_maps_solvers_without_an_editable_install() -> None:
    """Run in the repository root with the editable finder removed - as after a plain
    ``pip install .``, where the source folder shadows the installed package - the checkout's
    ``solvers/`` is still ``hapsmodel.solvers`` and every solver registers."""
    code = (
        "import sys\n"
        "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]\n"
        "import hapsmodel, hapsmodel.solvers as s\n"
        "print(s.__file__)\n"
        "print(' '.join(i.name for i in hapsmodel.available_solvers()))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    path, names = out.stdout.splitlines()
    assert Path(path).resolve() == REPO / "solvers" / "__init__.py"
    assert {"asdnsga2", "nsga3", "mopso"} <= set(names.split())
