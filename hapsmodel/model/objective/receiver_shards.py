"""The average PEB of a population with the ROI receivers split into shards on an executor.

For city-scale regions of interest (tens of thousands of receivers and more) one objective
call is split by receiver: the receivers are cut into consecutive shards of a fixed size
(:data:`DEFAULT_SHARD_RECEIVERS` unless given), every shard's satellite FIM terms and receiver
geometry are scattered to the workers once, and each task returns, for the whole population,
the sum of the PEB over its shard's receiver-snapshots. The sums are added in shard order and
divided by the number of receiver-snapshots, so the result depends on the shard size but not
on the backend or the worker count (tested bit for bit). It differs from the one-call kernel
of :func:`hapsmodel.model.objective.kernel.population_objective` only by the order of the additions
(last bits, about 1e-15 relative).

Each worker holds every shard once it has run one task (about 800 bytes per receiver with 10
snapshots), and each task receives only the population's positions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from hapsmodel.executor import Executor, Shared
from hapsmodel.gnss.peb import SatelliteFim
from hapsmodel.model.objective.data import ObjectiveData
from hapsmodel.validation import whole_number

__all__ = ["DEFAULT_SHARD_RECEIVERS", "ReceiverShards"]

DEFAULT_SHARD_RECEIVERS = 20_000
"""Receivers per shard: large enough that a task's compute (a population of 100 at 10
snapshots: about 1 s) dwarfs its scheduling cost."""


class ReceiverShards:
    """The objective of a problem, evaluated shard by shard on an executor.

    Parameters
    ----------
    data : ObjectiveData
        The problem's objective inputs (satellite terms of the ROI receivers, the receivers,
        the HAPS weights and mask).
    executor : Executor
        Where the shards run (scattered to it once, here).
    shard_receivers : int
        Receivers per shard (the last shard takes the rest).
    """

    def __init__(
        self,
        data: ObjectiveData,
        executor: Executor,
        shard_receivers: int = DEFAULT_SHARD_RECEIVERS,
    ) -> None:
        n_receivers = data.receivers.n
        self.shard_receivers = whole_number("shard_receivers", shard_receivers, 1)
        self.bounds = np.append(np.arange(0, n_receivers, self.shard_receivers), n_receivers)
        self.n_cells = data.satellites.n_snapshots * n_receivers
        shards = [_cut(data, lo, hi) for lo, hi in self.spans]
        self.executor = executor
        self._shared: Shared = executor.scatter(shards)

    @property
    def spans(self) -> list[tuple[int, int]]:
        """``(first, stop)`` receiver index of every shard."""
        return [(int(a), int(b)) for a, b in zip(self.bounds[:-1], self.bounds[1:], strict=True)]

    def avg_peb(
        self, positions_ecef_m: NDArray[np.float64], counts: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Average PEB (metres) of every individual (positions (P, H, 3), counts (P,))."""
        pos = np.ascontiguousarray(positions_ecef_m, float)
        cnt = np.ascontiguousarray(counts, np.int64)
        items = [(index, pos, cnt) for index in range(len(self.spans))]
        total = np.zeros(len(cnt))
        for part in self.executor.map(_shard_sum, items, self._shared):
            total += part
        return total / self.n_cells


def _cut(data: ObjectiveData, lo: int, hi: int) -> ObjectiveData:
    """The shard of receivers ``lo:hi`` as contiguous arrays."""
    return dataclasses.replace(
        data,
        satellites=SatelliteFim(data.satellites.terms[:, :, lo:hi]),
        receivers=data.receivers.subset(slice(lo, hi)),
    )


def _shard_sum(
    item: tuple[int, NDArray[np.float64], NDArray[np.int64]], shards: list[ObjectiveData]
) -> NDArray[np.float64]:
    """Sum of the PEB over one shard's receiver-snapshots for every individual (a task)."""
    index, positions, counts = item
    shard = shards[index]
    mean = shard.average_peb(positions, counts)
    return mean * (shard.satellites.n_snapshots * shard.receivers.n)
