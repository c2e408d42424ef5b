"""The core install pulls only what a solve needs; the SDP, the library baselines, OSM and Dask
come with extras, and a missing one gives one message naming the extra to install.

The missing packages are simulated in a subprocess: a ``sitecustomize`` on its path makes them
unimportable and unfindable (``importlib.util.find_spec`` gives None), as in an environment
where they were never installed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DEMO_H5 = REPO / "scenarios" / "demo.h5"
OPTIONAL = {"cvxpy", "clarabel", "platypus", "pymoo", "osmium", "dask", "distributed", "pandas"}
BLOCKER = f"""
import importlib.abc
import importlib.util
import sys

BLOCKED = {sorted(OPTIONAL)!r}
_find_spec = importlib.util.find_spec


class _Absent(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None


def _find_spec_absent(name, package=None):
    if name.split(".")[0] in BLOCKED:
        return None
    return _find_spec(name, package)


sys.meta_path.insert(0, _Absent())
importlib.util.find_spec = _find_spec_absent
"""


def test_the_core_dependencies_leave_the_optional_packages_to_extras() -> None:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    core = {d.split(">")[0].split("=")[0].split("[")[0].strip() for d in project["dependencies"]}
    assert not core & {"cvxpy", "clarabel", "platypus-opt", "pymoo", "osmium", "dask", "pandas"}
    extras = project["optional-dependencies"]
    assert {"cvxpy>=1.4", "clarabel>=0.6"} <= set(extras["sdp"])
    assert {"platypus-opt>=1.1", "pymoo>=0.6.1"} <= set(extras["baselines"])
    assert extras["osm"] == ["osmium>=3.7"] and extras["dev"][0] == "hapsmodel[all]"
    assert (REPO / "hapsmodel" / "py.typed").is_file()


@pytest.fixture(scope="module")
def lean_env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    shim = tmp_path_factory.mktemp("lean")
    (shim / "sitecustomize.py").write_text(BLOCKER)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(shim), str(REPO), env.get("PYTHONPATH", "")])
    return env


def _run(env: dict[str, str], *args: object, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *map(str, args)], env=env, cwd=cwd, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip


def test_without_the_extras_a_solve_runs_and_imports_none_of_them(
    lean_env: dict[str, str], tmp_path: Path
) -> None:
    code = (
        "import sys, hapsmodel as hm\n"
        f"blocked = {sorted(OPTIONAL)!r}\n"
        "loaded = sorted({m.split('.')[0] for m in sys.modules} & set(blocked))\n"
        "assert not loaded, loaded\n"
        "names = {i.name for i in hm.available_solvers()}\n"
        "assert {'asdnsga2', 'nsga3', 'mopso', 'greedy'} <= names, names\n"
        "assert not names & {'sdp', 'platypus-nsga2', 'pymoo-nsga2'}, names\n"
    )
    done = _run(lean_env, "-c", code)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "lean.h5"
    args = ["-m", "hapsmodel", "solve", DEMO_H5, "--generations", "2", "--pop-size", "8"]
    done = _run(lean_env, *args, "-o", out)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"wrote {out}\nPLAN ")


@pytest.mark.parametrize(
    ("args", "extra"),
    [
        (["solve", DEMO_H5, "--solver", "sdp"], "sdp"),
        (["solve", DEMO_H5, "--solver", "platypus-nsga2"], "baselines"),
        (["solve", DEMO_H5, "--solver", "pymoo-nsga2"], "baselines"),
        (["compare", DEMO_H5, "-o", "never"], "baselines"),
    ],
)
def test_a_missing_extra_is_named(
    lean_env: dict[str, str], tmp_path: Path, args: list[object], extra: str
) -> None:
    done = _run(lean_env, "-m", "hapsmodel", *args, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert f'pip install "hapsmodel[{extra}]"' in done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert not (tmp_path / "never").exists()
