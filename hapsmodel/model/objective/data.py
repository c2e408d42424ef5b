"""ObjectiveData: what the PEB kernels need of a problem, as one public frozen value.

A :class:`~hapsmodel.model.problem.PlacementProblem` computes its satellite FIM terms, receivers and
HAPS weights once and hands them to every consumer as an :class:`ObjectiveData`: the average
PEB (:meth:`ObjectiveData.average_peb`), the per-snapshot means of the objectives beyond the
method's (:meth:`ObjectiveData.snapshot_means`), the receiver shards, Greedy-Add's rank-one
candidate values and the SDP relaxation. No module reads a problem's private attributes to get
them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.gnss.peb import SatelliteFim
from hapsmodel.model.objective.epoch_values import snapshot_means
from hapsmodel.model.objective.kernel import ReceiverSet, population_objective

__all__ = ["ObjectiveData"]


@dataclass(frozen=True)
class ObjectiveData:
    """The inputs of the PEB kernels for one problem and one set of snapshots.

    Attributes
    ----------
    satellites : SatelliteFim
        Satellite FIM terms (10, T, R) of the ROI receivers at the T snapshots (one clock per
        GNSS system already reduced to the 10 terms).
    receivers : ReceiverSet
        The same R receivers as the kernels read them.
    haps_psi_los, haps_psi_nlos : float
        Information weights of a HAPS range (1/m^2), LOS and NLOS (1, 1 for GDOP).
    haps_mask_deg : float
        A HAPS below this elevation seen from a receiver is unavailable to it (-90 deg: the
        method's centre rule, where every HAPS in the cone counts).
    center_ecef_m : ndarray (3,)
        The region centre (a frame for padding rows, never an input of a value).
    """

    satellites: SatelliteFim
    receivers: ReceiverSet
    haps_psi_los: float
    haps_psi_nlos: float
    haps_mask_deg: float
    center_ecef_m: NDArray[np.float64]

    @property
    def haps_weights(self) -> tuple[float, float, float]:
        """``(psi_los, psi_nlos, haps_mask_deg)`` as the HAPS kernels take them."""
        return self.haps_psi_los, self.haps_psi_nlos, self.haps_mask_deg

    def with_satellites(self, satellites: SatelliteFim, **changes: Any) -> ObjectiveData:
        """The same receivers and HAPS rule with other satellite terms (other epochs, or unit
        weights for GDOP with ``haps_psi_los=1, haps_psi_nlos=1``)."""
        return dataclasses.replace(self, satellites=satellites, **changes)

    def average_peb(
        self,
        positions_ecef_m: NDArray[np.float64],
        counts: NDArray[np.int64],
        per_receiver: bool = False,
        gdop: bool = False,
    ) -> Any:
        """Average PEB (or GDOP) over receivers and snapshots of every configuration; with
        ``per_receiver`` also the (P, T, R) values (:func:`objective.population_objective`)."""
        return population_objective(
            self.satellites,
            self.receivers,
            positions_ecef_m,
            counts,
            *self.haps_weights,
            gdop=gdop,
            per_receiver=per_receiver,
        )

    def snapshot_means(
        self, positions_ecef_m: NDArray[np.float64], counts: NDArray[np.int64], metric: str
    ) -> NDArray[np.float64]:
        """Mean 3D/horizontal/vertical bound over the receivers at every snapshot, (P, T)."""
        return snapshot_means(
            self.satellites, self.receivers, positions_ecef_m, counts, *self.haps_weights, metric
        )
