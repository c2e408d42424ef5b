"""Search problems: what the solvers see of a problem.

Representation
--------------
Every individual is a *variable-length list of blocks*: a count ``n`` in ``[n_min, n_max]``
and ``n`` blocks of ``block_dim`` real variables inside the box ``[block_lower,
block_upper]``, stored NaN-padded as ``X (P, n_max, block_dim)`` with ``counts (P,)``. For HAPS
placement a block is one HAPS in the search chart ``(x, y, w)`` of :mod:`hapsmodel.model.chart`
(:class:`HapsSearchProblem`); a plain fixed-length continuous problem (ZDT, DTLZ, ...) is the
special case ``n_min = n_max = 1`` with one block holding all its variables
(:class:`ContinuousProblem`), so the same solvers and operators run on both.

A :class:`SearchProblem` evaluates a population to objectives ``F (P, n_obj)`` (all
minimized) and a total constraint violation ``CV (P,)`` (0 = feasible; used by constrained
domination), repairs a population into its feasible region after every variation, and - for
the Result - decodes a Pareto set into positions and named violations and picks its elite.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.problem import Elite, PlacementProblem, Population
from hapsmodel.model.repair.first_order import first_order_projection
from hapsmodel.model.repair.projection import ipopt_projection, repair_tally
from hapsmodel.results.result import Result

_ELITES_REMEMBERED = 16  # elite GDOPs kept (a few per solver of a side-by-side run)

__all__ = [
    "ContinuousProblem",
    "HapsSearchProblem",
    "SearchProblem",
    "as_search_problem",
    "placement_of",
]


class SearchProblem:
    """What a solver needs of a problem (see the module notes).

    Subclasses set ``n_obj``, ``n_min``, ``n_max``, ``block_dim``, ``block_lower`` and
    ``block_upper`` and implement :meth:`evaluate` and :meth:`repair`; the other methods have
    defaults for problems without positions, named constraints or a decision rule.
    """

    n_obj: int
    n_min: int
    n_max: int
    block_dim: int
    block_lower: NDArray[np.float64]
    block_upper: NDArray[np.float64]

    def evaluate(self, X: NDArray, counts: NDArray) -> tuple[NDArray, NDArray]:
        """Objectives (P, n_obj) and total violation (P,) of a padded population."""
        raise NotImplementedError

    def repair(self, X: NDArray, counts: NDArray) -> NDArray:
        """The population moved into the feasible region (per block), same shape."""
        raise NotImplementedError

    def decode(
        self, X: NDArray, counts: NDArray
    ) -> tuple[dict[str, NDArray[np.float64]], dict[str, NDArray[np.float64]]]:
        """Positions and per-constraint violations of a Pareto set (none by default)."""
        return {}, {}

    def elite(self, F: NDArray, counts: NDArray, CV: NDArray) -> Elite | None:
        """The decision rule's pick from a Pareto set (none by default)."""
        return None

    def elite_details(self, X: NDArray, count: int) -> dict[str, float]:
        """Extra history figures of the elite (none by default)."""
        return {}

    def sample_blocks(self, rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray:
        """Random blocks (*shape, block_dim) for a first population: uniform in the box by
        default (one ``rng.random`` call)."""
        lo, hi = self.block_lower, self.block_upper
        return lo + (hi - lo) * rng.random((*shape, self.block_dim))

    def encode(self, configurations: Any) -> tuple[NDArray, NDArray]:
        """Warm-start configurations as blocks and counts (not supported by default)."""
        raise InvalidInputError(f"{type(self).__name__} takes no warm-start configurations")

    def warm_up(self) -> None:
        """Fill caches and compile kernels before timers start (nothing by default)."""


@dataclass
class ContinuousProblem(SearchProblem):
    """A fixed-length continuous problem ``f(x) -> objectives`` as a one-block search problem.

    Parameters
    ----------
    function : callable
        Vectorized: ``function(x (P, D)) -> F (P, n_obj)``.
    lower, upper : array_like (D,)
    n_obj : int
    """

    function: Callable[[NDArray], NDArray]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    n_obj: int = 2
    n_min: int = 1
    n_max: int = 1

    def __post_init__(self) -> None:
        self.lower = np.asarray(self.lower, float)
        self.upper = np.asarray(self.upper, float)
        if self.lower.shape != self.upper.shape or np.any(self.lower >= self.upper):
            raise InvalidInputError("bounds must be 1-D arrays with lower < upper")

    @property
    def block_dim(self) -> int:  # type: ignore[override]
        """Number of variables D."""
        return self.lower.size

    @property
    def block_lower(self) -> NDArray[np.float64]:  # type: ignore[override]
        """Lower bounds."""
        return self.lower

    @property
    def block_upper(self) -> NDArray[np.float64]:  # type: ignore[override]
        """Upper bounds."""
        return self.upper

    def evaluate(self, X: NDArray, counts: NDArray) -> tuple[NDArray, NDArray]:
        """Objectives of the single blocks; no constraints (violation 0)."""
        F = np.asarray(self.function(X[:, 0, :]), float)
        return F, np.zeros(len(F))

    def repair(self, X: NDArray, counts: NDArray) -> NDArray:
        """Clip into the box."""
        return np.clip(X, self.lower, self.upper)


@dataclass
class HapsSearchProblem(SearchProblem):
    """A :class:`~hapsmodel.model.problem.PlacementProblem` seen by the solvers.

    Blocks are HAPS in the problem's search chart; objectives are (average PEB, count); the
    violation is the problem's total constraint amount. Repair clips every HAPS into the
    chart (the built-in cone and altitude band) and, when the problem has user per-HAPS or
    pair constraints, moves the configurations still violated (see :meth:`repair`).
    """

    problem: PlacementProblem
    n_obj: int = 2
    block_dim: int = 3
    _elite_gdop: dict[bytes, float] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def n_min(self) -> int:  # type: ignore[override]
        """Smallest HAPS count."""
        return self.problem.count_bounds[0]

    @property
    def n_max(self) -> int:  # type: ignore[override]
        """Largest HAPS count."""
        return self.problem.count_bounds[1]

    @property
    def block_lower(self) -> NDArray[np.float64]:  # type: ignore[override]
        """Chart box lower bounds."""
        return self.problem.chart.bounds()[0]

    @property
    def block_upper(self) -> NDArray[np.float64]:  # type: ignore[override]
        """Chart box upper bounds."""
        return self.problem.chart.bounds()[1]

    def sample_blocks(self, rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray:
        """HAPS uniform over the feasible cone by area in the sky and uniform in altitude
        (:meth:`hapsmodel.model.chart.Chart.sample`), not a box clipped to the disk, which would
        put about a fifth of them on the cone's boundary."""
        return self.problem.chart.sample(rng.random((*shape, self.block_dim)))

    def _active(self, X: NDArray, counts: NDArray) -> NDArray[np.bool_]:
        return np.arange(X.shape[1])[None, :] < np.asarray(counts)[:, None]

    def positions(self, X: NDArray, counts: NDArray) -> NDArray[np.float64]:
        """ECEF positions (P, n_max, 3) of chart blocks, NaN-padded."""
        pos = np.full(X.shape, np.nan)
        active = self._active(X, counts)
        pos[active] = self.problem.chart.decode(X[active])
        return pos

    def evaluate(self, X: NDArray, counts: NDArray) -> tuple[NDArray, NDArray]:
        """(average PEB, count) and the total constraint violation."""
        ev = self.problem.evaluate(Population(self.positions(X, counts), counts.astype(np.int64)))
        return ev.objectives, ev.total_violation

    def repair(self, X: NDArray, counts: NDArray) -> NDArray:
        """Clip every HAPS into the chart; with user per-HAPS or pair constraints, also move
        the configurations that still violate a constraint.

        All configurations are checked at once (:meth:`ConstraintSet.is_feasible`); those
        that satisfy every constraint once clipped are returned as clipped, bit for bit.
        The others: batched first-order steps per HAPS count
        (:func:`~hapsmodel.model.repair.first_order.first_order_projection`), kept when the result -
        as clipped chart blocks, decoded again - satisfies every constraint; else IPOPT
        warm-started from the first-order result (when it settled), kept on the same
        condition; else the projection of :meth:`PlacementProblem.project` (IPOPT from the
        configuration itself, as before). So a configuration comes back feasible whenever
        ``project`` makes it so, and what stays violated is left to constrained domination.
        The paths taken are counted in :func:`~hapsmodel.model.repair.projection.repair_tally`.
        """
        out = np.array(X, float)
        active = self._active(X, counts)
        out[active] = self.problem.chart.clip(out[active])
        constraints = self.problem.constraints
        if not constraints.has_user_geometry:
            return out
        counts = np.asarray(counts, np.int64)
        positions = self.positions(out, counts)
        feasible = constraints.is_feasible(positions, counts)
        clipped = np.any(active[..., None] & (out != X), axis=(1, 2))
        tally = repair_tally(constraints)
        tally["none_needed"] += int(np.sum(feasible & ~clipped))
        tally["closed_form"] += int(np.sum(feasible & clipped))
        violated = np.flatnonzero(~feasible)
        if violated.size:
            _repair_violated(self, out, violated, positions[violated], counts[violated], tally)
        return out

    def decode(
        self, X: NDArray, counts: NDArray
    ) -> tuple[dict[str, NDArray[np.float64]], dict[str, NDArray[np.float64]]]:
        """ECEF and az/el/alt (from the region centre) positions and named violations."""
        k, n_max = X.shape[:2]
        ecef = self.positions(X, counts)
        active = self._active(X, counts)
        out = {key: np.full((k, n_max), np.nan) for key in ("az_deg", "el_deg", "alt_m")}
        out["ecef_m"] = ecef
        if active.any():
            described = self.problem.describe(ecef[active])
            for key in ("az_deg", "el_deg", "alt_m"):
                out[key][active] = described[key]
        counts = np.asarray(counts, np.int64)
        violations = self.problem.constraints.violations(ecef, counts) if k else {}
        return out, {name: np.asarray(v, float) for name, v in violations.items()}

    def elite(self, F: NDArray, counts: NDArray, CV: NDArray) -> Elite | None:
        """The problem's decision rule (fewest HAPS meeting tau) over the feasible members."""
        return self.problem.elite(F[:, 0], counts, CV <= 0) if len(F) else None

    def elite_details(self, X: NDArray, count: int) -> dict[str, float]:
        """The elite's average GDOP over the ROI and snapshots (the last few elites are
        remembered: a solver's elite often stays the same for many generations)."""
        key = np.int64(count).tobytes() + np.ascontiguousarray(X[:count], float).tobytes()
        if key not in self._elite_gdop:
            configuration = self.positions(X[None], np.array([count]))[0, :count]
            if len(self._elite_gdop) >= _ELITES_REMEMBERED:
                del self._elite_gdop[next(iter(self._elite_gdop))]
            self._elite_gdop[key] = float(self.problem.gdop([configuration])[0])
        return {"elite_gdop": self._elite_gdop[key]}

    def encode(self, configurations: Any) -> tuple[NDArray, NDArray]:
        """ECEF configurations (a Result, a Population or a list of (n, 3) arrays) as chart
        blocks (clipped into the chart) and counts."""
        if isinstance(configurations, Result):
            configurations = [c.ecef_m for c in configurations.pareto]
        pop = self.problem.as_population(_configuration_list(configurations))
        chart, ecef = self.problem.chart, pop.positions_ecef_m
        active = self._active(ecef, pop.counts)
        X = np.full((len(pop), self.n_max, 3), np.nan)
        X[:, : ecef.shape[1]][active] = chart.clip(chart.encode(ecef[active]))
        return X, pop.counts.copy()

    def warm_up(self) -> None:
        """Evaluate one configuration so caches fill and kernels compile before any timer."""
        configuration = self.problem.chart.decode(np.array([[0.0, 0.0, 0.5]]))
        self.problem.evaluate([configuration])
        self.problem.gdop([configuration])


def _repair_violated(
    search: HapsSearchProblem,
    out: NDArray,
    index: NDArray,
    child: NDArray,
    counts: NDArray,
    tally: dict[str, int],
) -> None:
    """Repair (in place) the violating configurations ``out[index]`` (decoded: ``child``)."""
    first = np.full(child.shape, np.nan)
    for n in np.unique(counts):
        group = counts == n
        first[group, :n] = first_order_projection(child[group, :n], search.problem.constraints)
    blocks, ok = _round_trip(search, first, counts)
    kept = ok[:, None] & search._active(blocks, counts)
    out[index] = np.where(kept[..., None], blocks, out[index])
    tally["first_order"] += int(ok.sum())
    for k in np.flatnonzero(~ok):
        n = counts[k]
        out[index[k], :n], path = _ipopt_repair(search, child[k, :n], first[k, :n])
        tally[path] += 1


def _round_trip(
    search: HapsSearchProblem, positions: NDArray, counts: NDArray
) -> tuple[NDArray, NDArray]:
    """Clipped chart blocks of padded configurations (K, n_max, 3) and whether each, decoded
    again, satisfies every constraint (one with a non-finite HAPS does not)."""
    chart, active = search.problem.chart, search._active(positions, counts)
    finite = np.all(np.isfinite(positions) | ~active[..., None], axis=(1, 2))
    blocks, ok = np.full(positions.shape, np.nan), np.zeros(len(positions), bool)
    used = active & finite[:, None]
    if used.any():
        blocks[used] = chart.clip(chart.encode(positions[used]))
        rows = np.flatnonzero(finite)
        decoded = search.positions(blocks[rows], counts[rows])
        ok[rows] = search.problem.constraints.is_feasible(decoded, counts[rows])
    return blocks, ok


def _ipopt_repair(search: HapsSearchProblem, child: NDArray, start: NDArray) -> tuple[NDArray, str]:
    """Blocks of one configuration after IPOPT, warm from ``start`` when it is finite, then
    (if still violated) :meth:`PlacementProblem.project`; and the repair path."""
    count = np.array([len(child)])
    if np.isfinite(start).all():
        warm, _ = ipopt_projection(child, start, search.problem.constraints)
        blocks, ok = _round_trip(search, warm[None], count)
        if ok[0]:
            return blocks[0], "ipopt"
    blocks, ok = _round_trip(search, search.problem.project(child)[None], count)
    return blocks[0], "ipopt" if ok[0] else "unrepaired"


def _configuration_list(configurations: Any) -> Sequence[ArrayLike] | Population:
    if isinstance(configurations, Population):
        return configurations
    if isinstance(configurations, np.ndarray) and configurations.ndim == 2:
        return [configurations]
    return list(configurations)


def as_search_problem(problem: Any) -> SearchProblem:
    """A PlacementProblem wrapped as :class:`HapsSearchProblem`; search problems unchanged.

    Raises
    ------
    InvalidInputError
        For anything else.
    """
    if isinstance(problem, PlacementProblem):
        return HapsSearchProblem(problem)
    if isinstance(problem, SearchProblem):
        return problem
    raise InvalidInputError(
        "solve needs a hapsmodel.PlacementProblem (or a solvers SearchProblem), got "
        f"{type(problem).__name__}"
    )


def placement_of(problem: SearchProblem, solver: str) -> PlacementProblem:
    """The placement problem behind ``problem``, for a solver that places HAPS on the
    candidate grid of a region.

    Parameters
    ----------
    problem : SearchProblem
        The solver's problem.
    solver : str
        The solver's name (for the message).

    Returns
    -------
    PlacementProblem

    Raises
    ------
    InvalidInputError
        When ``problem`` is not a :class:`HapsSearchProblem`.
    """
    if not isinstance(problem, HapsSearchProblem):
        raise InvalidInputError(
            f"{solver} places HAPS on the candidate grid of a region; give it a "
            f"PlacementProblem, not a {type(problem).__name__}"
        )
    return problem.problem
