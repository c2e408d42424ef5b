"""The solver registry: solvers by name, with what each can do and what it needs installed.

A solver module registers its class with the :func:`register` decorator; the CLI, the
comparison matrix and the tests ask the registry (:func:`available_solvers`,
:func:`solver_info`) instead of naming solvers.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, fields
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.base import Solver, SolverOptions

__all__ = [
    "SolverInfo",
    "available_solvers",
    "make_options",
    "register",
    "solver_info",
]


@dataclass(frozen=True)
class SolverInfo:
    """A registered solver and its capabilities.

    Attributes
    ----------
    name : str
    cls : type of Solver
    population_based : bool
        Starts from the run's shared first population and takes ``pop_size``.
    accepts_warm_start : bool
        Warm-start configurations may seed that population.
    handles_user_constraints : bool
        Respects the problem's user CasADi constraints.
    requires : tuple of str
        Optional packages the solver imports.
    extra : str
        The hapsmodel extra that installs them (``pip install "hapsmodel[EXTRA]"``; "" for
        none).
    seed_matters : bool
        Its result depends on the seed (False: a deterministic search, run once per seed
        axis of a comparison).
    """

    name: str
    cls: type[Solver]
    population_based: bool
    accepts_warm_start: bool
    handles_user_constraints: bool
    requires: tuple[str, ...]
    seed_matters: bool = True
    extra: str = ""

    @property
    def option_names(self) -> tuple[str, ...]:
        """The options the solver takes."""
        return tuple(f.name for f in fields(self.cls.Options))

    def is_installed(self) -> bool:
        """Whether every optional package it needs can be imported."""
        return all(importlib.util.find_spec(package) is not None for package in self.requires)


_REGISTRY: dict[str, SolverInfo] = {}


def register(cls: type[Solver]) -> type[Solver]:
    """Class decorator adding a solver to the registry under ``cls.name``."""
    _REGISTRY[cls.name] = SolverInfo(
        name=cls.name,
        cls=cls,
        population_based=cls.population_based,
        accepts_warm_start=cls.accepts_warm_start,
        handles_user_constraints=cls.handles_user_constraints,
        requires=tuple(cls.requires),
        seed_matters=cls.seed_matters,
        extra=cls.extra,
    )
    return cls


def available_solvers(include_missing: bool = False) -> list[SolverInfo]:
    """The registered solvers whose packages are installed (all with ``include_missing``),
    sorted by name."""
    infos = sorted(_REGISTRY.values(), key=lambda info: info.name)
    return [info for info in infos if include_missing or info.is_installed()]


def solver_info(name: str) -> SolverInfo:
    """The registered solver ``name``, installed.

    Raises
    ------
    InvalidInputError
        For an unknown name (listing the valid ones) or a solver whose packages are missing
        (naming them).
    """
    if name not in _REGISTRY:
        names = ", ".join(info.name for info in available_solvers(include_missing=True))
        raise InvalidInputError(f"unknown solver {name!r}; choose one of {names}")
    info = _REGISTRY[name]
    if not info.is_installed():
        missing = [p for p in info.requires if importlib.util.find_spec(p) is None]
        extra = f'"hapsmodel[{info.extra}]"' if info.extra else " ".join(missing)
        how = f"pip install {extra}"
        raise InvalidInputError(
            f"solver {name!r} needs the package(s) {', '.join(missing)}, which are not "
            f"installed; install them with `{how}`"
        )
    return info


def make_options(name: str, **options: Any) -> SolverOptions:
    """The solver's frozen options from keyword arguments (unknown keys are refused)."""
    info = solver_info(name)
    unknown = sorted(set(options) - set(info.option_names))
    if unknown:
        raise InvalidInputError(
            f"unknown option(s) {', '.join(unknown)} for solver {name!r}; valid: "
            f"{', '.join(sorted(info.option_names))}"
        )
    return info.cls.Options(**options)
