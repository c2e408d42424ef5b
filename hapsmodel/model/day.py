"""Day statistics of a configuration: the average PEB at every epoch and its summary.

For a configuration the average 3D PEB over the ROI is computed at all epochs of the
scenario (97 over a day by default); across epochs it is summarized by the mean, standard
deviation, root mean square and coefficient of variation (STD / mean), and compared with the
satellite-only case as reductions in percent (of the mean, STD, RMS and CV).

The STD is the sample estimator (``ddof = 1``, divisor n - 1) by default: the method's
satellite-only row (mean 32.2059 m, STD 6.0677 m, RMS 32.7667 m over 97 epochs) is consistent
only with it - with ``ddof = 0`` that mean and RMS give an STD of 6.0363 m. ``ddof = 0`` (the
population estimator) remains an option.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hapsmodel.model.problem import PlacementProblem

__all__ = ["DayComparison", "DayStatistics", "day_comparison", "day_statistics"]


@dataclass(frozen=True)
class DayStatistics:
    """Average PEB over the ROI at each epoch and its summary across epochs (metres)."""

    per_epoch_m: NDArray[np.float64]
    mean_m: float
    std_m: float
    rms_m: float
    cv: float

    @classmethod
    def from_per_epoch(cls, per_epoch_m: ArrayLike, ddof: int = 1) -> DayStatistics:
        """Summarize per-epoch average PEBs (+inf propagates to every statistic); ``ddof``:
        the STD's delta degrees of freedom (1: sample, the method's; 0: population)."""
        values = np.asarray(per_epoch_m, float)
        mean = float(values.mean())
        finite = bool(np.isfinite(values).all())
        std = float(values.std(ddof=ddof)) if finite and values.size > ddof else float("inf")
        rms = float(np.sqrt(np.mean(values**2)))
        return cls(values, mean, std, rms, std / mean if finite and mean > 0 else float("inf"))

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able values (``per_epoch_m`` as a list)."""
        out = asdict(self)
        out["per_epoch_m"] = [float(x) for x in self.per_epoch_m]
        return out


@dataclass(frozen=True)
class DayComparison:
    """A configuration's day statistics beside the satellite-only ones."""

    haps: DayStatistics
    sat_only: DayStatistics

    @property
    def reduction_percent(self) -> dict[str, float]:
        """Relative reduction of mean, STD, RMS and CV by the HAPS, percent (positive =
        better)."""
        return {
            k: 100.0 * (1.0 - getattr(self.haps, k) / getattr(self.sat_only, k))
            for k in ("mean_m", "std_m", "rms_m", "cv")
        }


def day_statistics(
    problem: PlacementProblem, configuration: ArrayLike, ddof: int = 1
) -> DayStatistics:
    """Average PEB of one configuration at every epoch of the problem's scenario.

    Parameters
    ----------
    problem : PlacementProblem
    configuration : array_like (n, 3)
        ECEF positions; n = 0 gives the satellite-only day.
    ddof : int
        The STD's delta degrees of freedom (see the module notes).
    """
    pop = problem.as_population([np.asarray(configuration, float).reshape(-1, 3)], allow_empty=True)
    _, each = problem.day_data.average_peb(pop.positions_ecef_m, pop.counts, per_receiver=True)
    return DayStatistics.from_per_epoch(each[0].mean(axis=1), ddof)


def day_comparison(
    problem: PlacementProblem, configuration: ArrayLike, ddof: int = 1
) -> DayComparison:
    """Day statistics of a configuration and of the satellites alone."""
    return DayComparison(
        day_statistics(problem, configuration, ddof),
        day_statistics(problem, np.zeros((0, 3)), ddof),
    )
