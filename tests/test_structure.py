"""The package's structure: no import cycles, no module over 500 lines, the CLI on top.

Imports are read from the source's syntax tree - module-level and function-local alike, and
those under ``if TYPE_CHECKING`` too - so a cycle hidden inside a function body fails here
as well. ``solvers/`` is the package ``hapsmodel.solvers``.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"hapsmodel": REPO / "hapsmodel", "hapsmodel.solvers": REPO / "solvers"}
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    out = {}
    for package, root in ROOTS.items():
        for path in sorted(root.rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The longest known module that ``name`` (a dotted import target) lies in."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(module: str, path: Path) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its file."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}".rstrip(".")
            targets = [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for target in targets:
            resolved = _resolve(target)
            if resolved is not None and resolved != module:
                found.add(resolved)
    return found


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_walk_sees_the_package() -> None:
    assert {"hapsmodel.problem", "hapsmodel.solvers.run", "hapsmodel.cli.solve"} <= set(MODULES)
    assert "hapsmodel.problem" in GRAPH["hapsmodel.solvers.search"]
    assert "hapsmodel.solvers.run" in GRAPH["hapsmodel.cli.solve"]


def test_the_cycle_finder_finds_cycles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_no_import_cycles() -> None:
    assert _cycles(GRAPH) == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_over_500_lines(module: str) -> None:
    lines = MODULES[module].read_text().count("\n")
    assert lines <= MAX_LINES, f"{module} has {lines} lines; split it by responsibility"


def test_library_modules_never_import_the_cli() -> None:
    top = ("hapsmodel.cli", "hapsmodel.__main__")
    offenders = {
        module: sorted(t for t in targets if t.startswith("hapsmodel.cli"))
        for module, targets in GRAPH.items()
        if not module.startswith(top)
    }
    assert {m: t for m, t in offenders.items() if t} == {}


def test_the_solver_layer_does_no_files_and_no_signals() -> None:
    for module, path in MODULES.items():
        if module.startswith("hapsmodel.solvers"):
            source = path.read_text()
            assert "import signal" not in source and "h5py" not in source, module
            assert not any(t.startswith("hapsmodel.files") for t in GRAPH[module]), module


def test_every_subpackage_is_installed() -> None:
    """A non-editable install ships exactly the packages pyproject.toml lists."""
    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    on_disk = {m for m, path in MODULES.items() if path.name == "__init__.py"}
    assert listed == on_disk
