"""Where ``hapsmodel.solvers`` comes from when hapsmodel is imported from a source checkout.

The design card keeps the solvers in the top-level folder ``solvers/`` and installs them as
``hapsmodel.solvers`` (``package-dir`` in ``pyproject.toml``): an installed package holds them
inside, and an editable install maps them with setuptools' import finder. Python started in the
repository root (``python -m benchmarks.bench_peb``, the docs examples) imports the source
folder ``hapsmodel/`` itself, even when the package is installed, and that folder has no
``solvers`` inside; :func:`map_source_solvers` then loads the checkout's ``solvers/`` as
``hapsmodel.solvers`` - the same files an editable install maps.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

__all__ = ["map_source_solvers"]


def map_source_solvers(package_dir: Path) -> None:
    """Load ``package_dir/../solvers`` as ``hapsmodel.solvers`` if nothing else provides it."""
    if "hapsmodel.solvers" in sys.modules or importlib.util.find_spec("hapsmodel.solvers"):
        return
    source = package_dir.parent / "solvers"
    spec = importlib.util.spec_from_file_location(
        "hapsmodel.solvers", source / "__init__.py", submodule_search_locations=[str(source)]
    )
    if spec is None or spec.loader is None or not (source / "__init__.py").is_file():
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules["hapsmodel.solvers"] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules["hapsmodel.solvers"]
        raise
