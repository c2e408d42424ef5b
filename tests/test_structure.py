"""The package's structure: no import cycles, the CLI on top, no private attribute read across
modules, at most about ten modules at the top of the package.

Imports are read from the source's syntax tree - module-level and function-local alike - so a
cycle hidden inside a function body fails here as well; imports under ``if TYPE_CHECKING``
(type hints only, never run) are left out. ``solvers/`` is the package ``hapsmodel.solvers``.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"hapsmodel": REPO / "hapsmodel", "hapsmodel.solvers": REPO / "solvers"}
MAX_TOP_LEVEL_MODULES = 10
"""Modules directly in ``hapsmodel/`` besides ``__init__`` and ``__main__``: the layers live in
subpackages (docs/architecture.md)."""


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
    tree = ast.parse(path.read_text(), str(path))
    hints_only = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If)
        and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
        for inner in ast.walk(node)
    }
    for node in ast.walk(tree):
        if id(node) in hints_only:
            continue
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
    assert {"hapsmodel.model.problem", "hapsmodel.solvers.run", "hapsmodel.cli.solve_run"} <= set(
        MODULES
    )
    assert "hapsmodel.model.problem" in GRAPH["hapsmodel.solvers.search"]
    assert "hapsmodel.solvers.run" in GRAPH["hapsmodel.cli.solve_run"]


def test_the_cycle_finder_finds_cycles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_no_import_cycles() -> None:
    assert _cycles(GRAPH) == []


def test_the_top_of_the_package_holds_few_modules() -> None:
    top = [
        p.stem for p in ROOTS["hapsmodel"].glob("*.py") if p.stem not in ("__init__", "__main__")
    ]
    assert len(top) <= MAX_TOP_LEVEL_MODULES, sorted(top)


def _defined_names(tree: ast.AST) -> set[str]:
    """Every name a module defines: functions, classes, assigned names and attributes."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr in ("_set", "__setattr__"):  # object.__setattr__(self, "_x", v)
                names.update(
                    arg.value
                    for arg in node.args[:2]
                    if isinstance(arg, ast.Constant) and isinstance(arg.value, str)
                )
    return names


def private_reads(source: str) -> list[str]:
    """The ``x._name`` reads of a module where ``_name`` is not defined in that module (and
    ``x`` is not ``self``, ``cls`` or ``super()``), and ``from m import _name`` of another
    module's private name: a private attribute read across modules."""
    tree = ast.parse(source)
    own = _defined_names(tree)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module not in (None, "__future__"):
            ours = node.module.startswith("hapsmodel") and ".solvers._" not in node.module
            out += [
                f"from {node.module} import {a.name}"
                for a in node.names
                if ours and a.name.startswith("_") and not a.name.startswith("__")
                and not node.module.startswith("hapsmodel._")
            ]  # fmt: skip
        if not isinstance(node, ast.Attribute) or node.attr.startswith("__"):
            continue
        if not node.attr.startswith("_") or node.attr in own:
            continue
        base = node.value
        if isinstance(base, ast.Name) and base.id in ("self", "cls"):
            continue
        if isinstance(base, ast.Call) and getattr(base.func, "id", "") == "super":
            continue
        out.append(f"line {node.lineno}: {ast.unparse(node)}")
    return out


def test_the_private_read_finder_finds_them() -> None:
    source = (
        "from hapsmodel.model.problem import _x\nclass A:\n    _own = 1\n\n"
        "def f(p, a):\n    return p._sat, a._own\n"
    )
    assert private_reads(source) == ["from hapsmodel.model.problem import _x", "line 6: p._sat"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_reads_another_modules_private_attributes(module: str) -> None:
    assert private_reads(MODULES[module].read_text()) == []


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
