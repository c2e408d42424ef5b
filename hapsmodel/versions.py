"""The versions of hapsmodel, Python and the libraries whose arithmetic a result depends on,
recorded in every result."""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

from hapsmodel._version import __version__

__all__ = ["versions"]

_ALWAYS = ("numpy", "numba", "casadi")
_WHEN_INSTALLED = ("cvxpy", "clarabel", "scs", "platypus-opt", "pymoo", "dask")


def versions() -> dict[str, str]:
    """Versions of hapsmodel, Python, numpy, numba and CasADi, and of the optional solver and
    cluster libraries that are installed (cvxpy and its conic solvers, Platypus, pymoo,
    Dask)."""
    out = {"hapsmodel": __version__, "python": platform.python_version()}
    out.update({name: version(name) for name in _ALWAYS})
    for name in _WHEN_INSTALLED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out
