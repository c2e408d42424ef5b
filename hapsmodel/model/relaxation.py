"""The convex relaxation of HAPS placement: an A-optimal design over a candidate grid (cvxpy).

Choosing N HAPS positions out of C grid candidates is relaxed to weights ``w`` in [0, 1] with
``sum(w) = N``. Candidate c adds ``w_c psi_ck h_ck h_ck^T`` to the FIM of receiver-snapshot k
(``h = (u, 1)``, ``u`` the unit vector from the receiver, ``psi`` its LOS/NLOS information
weight, 0 below the elevation mask - the objective's rule), so every FIM is affine in ``w``,
and the mean over receiver-snapshots of the trace of the position block of ``J^-1`` - the mean
squared PEB - is convex in ``w``. Each term is an LMI (its Schur complement,
``[[J, E], [E^T, T]] >= 0``, minimizing ``trace T``), solved as one conic program by an
open-source solver from pip (Clarabel by default, SCS as the alternative). The count is a
``cvxpy.Parameter``: the program is compiled once and solved for every N.

To stay tractable the design uses a reduction, given by :class:`DesignData`:

* receivers: ``receivers`` representatives of the ROI clustered by skyline mask (k-means on
  the sines of the 360 mask bins, seeded), each the member closest to its cluster's centre and
  weighted by the cluster's size;
* snapshots: at most ``snapshots`` of the problem's snapshots, evenly spaced in its list;
* every FIM gets ``ridge`` times the identity added (1e-9 of the mean satellite FIM trace by
  default), so that a receiver-snapshot the satellites alone leave singular stays invertible.

What the relaxed optimum bounds: on the reduced data (representatives, their weights,
the snapshots kept), its value is at most the weighted mean squared PEB of every choice of N
candidates of the grid, since every such choice is a feasible ``w`` (the ridge only adds
information, lowering every value). It bounds neither the full ROI's value nor the average
PEB (the mean of the square roots) directly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.cluster.vq import kmeans2

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.objective.kernel import ReceiverSet, group_terms
from hapsmodel.validation import one_of

__all__ = [
    "CONIC_SOLVERS",
    "DesignData",
    "RelaxedDesign",
    "mean_squared_peb",
    "representatives",
]

CONIC_SOLVERS = ("CLARABEL", "SCS")


def _other(solver: str) -> str:
    return "SCS" if solver == "CLARABEL" else "CLARABEL"


_POSITION = np.eye(4)[:, :3]  # E: the position block of J^-1 is E^T J^-1 E


def representatives(
    sin_skyline: NDArray[np.float64], count: int, seed: int
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Representative receivers of a set, clustered by skyline mask.

    Parameters
    ----------
    sin_skyline : ndarray (R, 360)
        Sines of every receiver's mask bins.
    count : int
        Clusters (all receivers when ``count >= R``).
    seed : int
        Seed of the k-means initialisation.

    Returns
    -------
    indices : ndarray (M,) int
        The member closest to each non-empty cluster's centre, sorted.
    sizes : ndarray (M,)
        The size of each one's cluster.
    """
    data = np.asarray(sin_skyline, float)
    if count >= len(data):
        return np.arange(len(data)), np.ones(len(data))
    centres, labels = kmeans2(data, count, seed=seed, minit="++")
    picks, sizes = [], []
    for k in np.unique(labels):
        members = np.flatnonzero(labels == k)
        distance = np.linalg.norm(data[members] - centres[k], axis=1)
        picks.append(int(members[np.argmin(distance)]))
        sizes.append(float(len(members)))
    order = np.argsort(picks)
    return np.asarray(picks, np.int64)[order], np.asarray(sizes)[order]


@dataclass(frozen=True)
class DesignData:
    """The reduced design: K receiver-snapshot cells and C candidates.

    Attributes
    ----------
    base : ndarray (K, 4, 4)
        Satellite FIM of each cell plus the ridge.
    information : ndarray (K, 16, C)
        Column c: the flattened 4 x 4 FIM of candidate c at the cell's receiver.
    cell_weight : ndarray (K,)
        Each cell's weight (its receiver's cluster size), summing to 1.
    ridge : float
        The multiple of the identity in ``base``.
    """

    base: NDArray[np.float64]
    information: NDArray[np.float64]
    cell_weight: NDArray[np.float64]
    ridge: float

    @classmethod
    def build(
        cls,
        satellite_terms: NDArray[np.float64],
        receivers: ReceiverSet,
        sizes: NDArray[np.float64],
        candidates_ecef_m: NDArray[np.float64],
        weights: tuple[float, float, float],
        ridge_fraction: float = 1e-9,
    ) -> DesignData:
        """From the satellite terms (10, S, M) of M representatives, their ReceiverSet and
        cluster sizes, the candidates (C, 3) and the HAPS weights (psi LOS, psi NLOS, mask
        deg)."""
        sat = _matrices(np.asarray(satellite_terms, float))  # (S, M, 4, 4)
        n_s, n_m = sat.shape[:2]
        ridge = ridge_fraction * float(np.mean(np.trace(sat, axis1=2, axis2=3)))
        base = (sat + ridge * np.eye(4)).reshape(-1, 4, 4)
        per_candidate = _candidate_terms(candidates_ecef_m, receivers, weights)  # (C, 10, M)
        blocks = _matrices(np.moveaxis(per_candidate, 0, 2))  # (M, C, 4, 4)
        info = np.broadcast_to(blocks.reshape(n_m, -1, 16).transpose(0, 2, 1), (n_s, n_m, 16,
                               len(candidates_ecef_m)))  # fmt: skip
        cell = np.broadcast_to(np.asarray(sizes, float), (n_s, n_m)).ravel()
        return cls(base, np.ascontiguousarray(info.reshape(n_s * n_m, 16, -1)),
                   cell / cell.sum(), ridge)  # fmt: skip

    @property
    def n_candidates(self) -> int:
        """C."""
        return self.information.shape[2]


def mean_squared_peb(data: DesignData, w: NDArray[np.float64]) -> float:
    """The design's objective at weights ``w`` (C,): weighted mean over cells of the trace of
    the position block of ``(base + sum_c w_c A_c)^-1``, by numpy (m^2)."""
    fim = data.base + (data.information @ np.asarray(w, float)).reshape(-1, 4, 4)
    inverse = np.linalg.inv(fim)
    return float(data.cell_weight @ np.trace(inverse[:, :3, :3], axis1=1, axis2=2))


class RelaxedDesign:
    """The relaxed program of a :class:`DesignData`, compiled once, solved per count.

    Parameters
    ----------
    data : DesignData
    solver : str
        ``"CLARABEL"`` or ``"SCS"``.
    """

    def __init__(self, data: DesignData, solver: str = "CLARABEL") -> None:
        import cvxpy as cp

        one_of("conic solver", solver, CONIC_SOLVERS)
        if solver not in cp.installed_solvers():
            other = _other(solver)
            raise InvalidInputError(
                f"the conic solver {solver} is not installed; `pip install {solver.lower()}` "
                f"or choose conic_solver={other!r}"
            )
        self.data, self.solver = data, solver
        self.w = cp.Variable(data.n_candidates, nonneg=True)
        self.count = cp.Parameter(nonneg=True)
        # FIMs in 1/m^2 are 1e-5..1e-2: scaled by c to order 1 for the interior-point solver;
        # tr(E^T J^-1 E) = c tr(E^T (cJ)^-1 E)
        self.scale = 4.0 / float(np.mean(np.trace(data.base, axis1=1, axis2=2)))
        self.problem = _program(cp, data, self.scale, self.w, self.count)

    def solve(self, count: int) -> tuple[NDArray[np.float64], float, float]:
        """Weights, relaxed optimum (mean squared PEB, m^2) and seconds for ``count`` HAPS.

        Raises
        ------
        InvalidInputError
            When the conic solver fails or reports no optimum (naming it and the other one).
        """
        import cvxpy as cp

        if not 0 < count <= self.data.n_candidates:
            raise InvalidInputError(
                f"the relaxation places {count} HAPS on {self.data.n_candidates} candidates; "
                "refine the grid"
            )
        self.count.value = float(count)
        other = _other(self.solver)
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=self.solver)
        except cp.error.SolverError as error:
            raise InvalidInputError(
                f"the conic solver {self.solver} failed on the relaxation ({error}); try "
                f"conic_solver={other!r}"
            ) from None
        seconds = time.perf_counter() - t0
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.w.value is None:
            raise InvalidInputError(
                f"the conic solver {self.solver} found no optimum of the relaxation (status "
                f"{self.problem.status}); try conic_solver={other!r}"
            )
        w = np.clip(np.asarray(self.w.value, float), 0.0, 1.0)
        return w, self.scale * float(self.problem.value), seconds


def _program(cp, data: DesignData, scale: float, w, count):  # type: ignore[no-untyped-def]
    """min sum_k weight_k trace T_k  s.t.  [[c J_k(w), E], [E^T, T_k]] >= 0, 0 <= w <= 1,
    sum w = count."""
    constraints = [w <= 1.0, cp.sum(w) == count]
    objective = 0.0
    base, information = scale * data.base, scale * data.information
    for k in range(len(data.cell_weight)):
        fim = base[k] + cp.reshape(information[k] @ w, (4, 4), order="C")
        bound = cp.Variable((3, 3), symmetric=True)
        constraints.append(cp.bmat([[fim, _POSITION], [_POSITION.T, bound]]) >> 0)
        objective = objective + data.cell_weight[k] * cp.trace(bound)
    return cp.Problem(cp.Minimize(objective), constraints)


def _matrices(terms: NDArray[np.float64]) -> NDArray[np.float64]:
    """(10, A, B) FIM terms to (A, B, 4, 4) symmetric matrices (order of
    :data:`hapsmodel.gnss.peb.FIM_TERMS`: xx xy xz yy yz zz xc yc zc cc)."""
    xx, xy, xz, yy, yz, zz, xc, yc, zc, cc = terms
    rows = [[xx, xy, xz, xc], [xy, yy, yz, yc], [xz, yz, zz, zc], [xc, yc, zc, cc]]
    return np.stack([np.stack(r, -1) for r in rows], -2)


def _candidate_terms(
    candidates_ecef_m: NDArray[np.float64],
    receivers: ReceiverSet,
    weights: tuple[float, float, float],
) -> NDArray[np.float64]:
    """FIM terms (C, 10, M) of each candidate alone at each receiver (the objective's rule)."""
    cand = np.asarray(candidates_ecef_m, float).reshape(-1, 1, 3)
    return group_terms(receivers, cand, np.ones(len(cand), np.int64), *weights, fastmath=False)
