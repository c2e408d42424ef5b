"""Objectives beyond the method's: horizontal/vertical bounds, epoch percentiles, HAPS outages
and station-keeping drift, composed over one population evaluation.

An :class:`ObjectiveSpec` says what a configuration's value is. The method's objective - the
3D PEB averaged over the ROI receivers and the worst snapshots - is the default, evaluated by
the same kernel as before. Otherwise the value is built in three layers, innermost first:

1. **metric**: the 3D, horizontal or vertical bound of every receiver, averaged over the ROI
   at each of the problem's snapshots
   (:func:`hapsmodel.model.objective.epoch_values.snapshot_means`);
2. **epochs**: the mean over those snapshots, or a percentile of them (``"p95"``: the 95th,
   linear interpolation as ``numpy.percentile``);
3. **outage** and **drift**: the configuration is replaced by variants and their values are
   combined. ``"n-1-worst"`` / ``"n-1-mean"``: the worst or the mean over the configurations
   with one HAPS removed (a single HAPS removed leaves the satellites alone).
   :class:`Drift`: every HAPS displaced within a horizontal disk of ``radius_m`` and a
   vertical band of ``+- vertical_m`` (in its own local frame), the ``"expected"`` value (a
   quadrature, or the mean of seeded samples) or the ``"worst"`` over the same points. With
   both, drift is applied to each outage variant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss import geodesy
from hapsmodel.model.objective.data import ObjectiveData
from hapsmodel.model.objective.epoch_values import METRICS
from hapsmodel.validation import one_of, real_number, whole_number

__all__ = ["OUTAGES", "Drift", "ObjectiveSpec", "objective_values", "with_statistic"]

_METRIC_WORDS = {"3d": "3d", "peb": "3d", "horizontal": "horizontal", "hpeb": "horizontal",
                 "vertical": "vertical", "vpeb": "vertical"}  # fmt: skip

OUTAGES = ("none", "n-1-worst", "n-1-mean")
"""Outage rules: none, the worst or the mean over the configurations missing one HAPS."""


@dataclass(frozen=True)
class Drift:
    """Station-keeping drift of every HAPS: a horizontal disk and a vertical band.

    Attributes
    ----------
    radius_m : float
        Radius of the horizontal disk each HAPS may drift within (>= 0).
    vertical_m : float
        Half-width of the vertical band (>= 0): the altitude varies by up to this much.
    statistic : {"expected", "worst"}
        The mean (displacements uniform over the disk and band) or the maximum over the
        evaluated displacements.
    rule : {"quadrature", "samples"}
        ``quadrature``: one common displacement for all HAPS (they drift with the same wind),
        on a product rule - Gauss-Legendre in the squared radius (uniform over the disk),
        ``angles`` equally spaced azimuths, Gauss-Legendre over the band - with
        ``radial`` x ``angles`` x ``levels`` points. ``samples``: ``samples`` seeded draws,
        each HAPS displaced independently.
    radial, angles, levels, samples, seed : int
        Sizes of the rule and the generator seed of the samples.
    """

    radius_m: float
    vertical_m: float = 0.0
    statistic: str = "expected"
    rule: str = "quadrature"
    radial: int = 2
    angles: int = 6
    levels: int = 2
    samples: int = 64
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("radius_m", "vertical_m"):
            value = real_number(name, getattr(self, name))
            if value < 0:
                raise InvalidInputError(f"drift {name} must be >= 0 metres, got {value}")
            object.__setattr__(self, name, value)
        one_of("drift statistic", self.statistic, ("expected", "worst"))
        one_of("drift rule", self.rule, ("quadrature", "samples"))
        for name in ("radial", "angles", "levels", "samples"):
            object.__setattr__(self, name, whole_number(f"drift {name}", getattr(self, name), 1))
        object.__setattr__(self, "seed", whole_number("drift seed", self.seed, 0))

    def displacements_enu_m(self, n_haps: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Displacements (Q, n_haps, 3) in each HAPS's ENU frame, and their weights (Q,)."""
        if self.rule == "samples":
            rng = np.random.default_rng(self.seed)
            shape = (self.samples, n_haps)
            radius = self.radius_m * np.sqrt(rng.random(shape))
            azimuth = 2.0 * np.pi * rng.random(shape)
            up = self.vertical_m * (2.0 * rng.random(shape) - 1.0)
            offsets = np.stack([radius * np.sin(azimuth), radius * np.cos(azimuth), up], -1)
            return offsets, np.full(self.samples, 1.0 / self.samples)
        x, wx = np.polynomial.legendre.leggauss(self.radial)  # squared radius on [-1, 1]
        radius = self.radius_m * np.sqrt(0.5 * (x + 1.0))
        azimuth = 2.0 * np.pi * np.arange(self.angles) / self.angles
        z, wz = np.polynomial.legendre.leggauss(self.levels)
        r, a, h = np.meshgrid(radius, azimuth, self.vertical_m * z, indexing="ij")
        weights = np.einsum("i,j,k->ijk", 0.5 * wx, np.full(self.angles, 1 / self.angles), 0.5 * wz)
        offsets = np.stack([r * np.sin(a), r * np.cos(a), h], -1).reshape(-1, 1, 3)
        return np.broadcast_to(offsets, (len(offsets), n_haps, 3)), weights.ravel()


@dataclass(frozen=True)
class ObjectiveSpec:
    """What a configuration's objective value is (see the module docstring).

    Attributes
    ----------
    metric : {"3d", "horizontal", "vertical"}
    epochs : str
        ``"mean"`` over the problem's snapshots, or ``"pNN"`` (e.g. ``"p95"``), a percentile.
    outage : {"none", "n-1-worst", "n-1-mean"}
    drift : Drift, optional
    """

    metric: str = "3d"
    epochs: str = "mean"
    outage: str = "none"
    drift: Drift | None = None

    def __post_init__(self) -> None:
        one_of("objective metric", self.metric, METRICS)
        one_of("objective outage", self.outage, OUTAGES)
        if self.drift is not None and not isinstance(self.drift, Drift):
            raise InvalidInputError(f"drift must be a hapsmodel Drift, got {self.drift!r}")
        self.percentile()  # checks the epochs statistic

    @property
    def is_method(self) -> bool:
        """Whether this is the method's objective (3D PEB, mean, no outage, no drift)."""
        return self == ObjectiveSpec()

    def percentile(self) -> float | None:
        """The percentile of ``epochs`` (None for the mean)."""
        if self.epochs == "mean":
            return None
        text = self.epochs[1:] if self.epochs.startswith("p") else ""
        try:
            value = float(text)
        except ValueError:
            value = -1.0
        if not 0.0 <= value <= 100.0:
            raise InvalidInputError(
                f"objective epochs must be 'mean' or 'pNN' with NN in 0..100 (e.g. 'p95'), "
                f"got {self.epochs!r}"
            )
        return value

    def describe(self) -> str:
        """The objective in words: the method's, or its metric, epoch statistic, outage, drift."""
        if self.is_method:
            return "the method's (average 3D PEB)"
        words = [{"3d": "3D PEB", "horizontal": "HPEB", "vertical": "VPEB"}[self.metric]]
        words.append(f"{self.epochs} over snapshots")
        if self.outage != "none":
            words.append(self.outage)
        if self.drift is not None:
            d = self.drift
            words.append(f"drift {d.radius_m:g} m / +-{d.vertical_m:g} m ({d.statistic}, {d.rule})")
        return ", ".join(words)

    def words(self) -> str:
        """The spec as the words :meth:`parse` reads back (``peb`` for the method's), e.g.
        ``hpeb,p95,n-1-worst``; a drift's rule and sizes other than the defaults are not
        words: they show as ``drift=...`` with the radius, band and statistic only."""
        metric = {"3d": "peb", "horizontal": "hpeb", "vertical": "vpeb"}[self.metric]
        words = [metric] + [w for w in (self.epochs, self.outage) if w not in ("mean", "none")]
        if self.drift is not None:
            d = self.drift
            words.append(f"drift={d.radius_m:g}:{d.vertical_m:g}:{d.statistic}")
        return ",".join(words)

    def to_dict(self) -> dict[str, Any]:
        """Plain values, for result files and JSON."""
        drift = None if self.drift is None else dict(self.drift.__dict__)
        return {"metric": self.metric, "epochs": self.epochs, "outage": self.outage, "drift": drift}

    @classmethod
    def parse(cls, text: str) -> ObjectiveSpec:
        """The spec of a command-line text: comma-separated words, any order.

        ``peb`` / ``3d``, ``hpeb`` / ``horizontal``, ``vpeb`` / ``vertical`` (the metric);
        ``mean`` or ``pNN`` (over the snapshots); ``n-1-worst`` or ``n-1-mean``;
        ``drift=RADIUS_M[:VERTICAL_M[:expected|worst]]``. E.g. ``hpeb,p95,n-1-worst`` or
        ``peb,drift=2000:500:worst``. An empty text is the method's objective.
        """
        values: dict[str, Any] = {}
        for word in (w.strip().lower() for w in text.split(",") if w.strip()):
            key, value = _word(word)
            if key in values:
                raise InvalidInputError(
                    f"objective {text!r} gives the {key} twice; give one metric, one epoch "
                    "statistic, one outage rule and one drift at most"
                )
            values[key] = value
        return cls(**values)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ObjectiveSpec:
        """The spec :meth:`to_dict` wrote."""
        drift = values.get("drift")
        return cls(
            values.get("metric", "3d"),
            values.get("epochs", "mean"),
            values.get("outage", "none"),
            None if drift is None else Drift(**drift),
        )


def _word(word: str) -> tuple[str, Any]:
    """The ObjectiveSpec field and value of one word of :meth:`ObjectiveSpec.parse`."""
    if word in _METRIC_WORDS:
        return "metric", _METRIC_WORDS[word]
    if word == "mean" or (word.startswith("p") and word[1:].replace(".", "", 1).isdigit()):
        return "epochs", word
    if word in OUTAGES:
        return "outage", word
    if word.startswith("drift="):
        parts = word.removeprefix("drift=").split(":")
        try:
            sizes = [float(x) for x in parts[:2]]
        except ValueError:
            sizes = []
        if not 1 <= len(parts) <= 3 or len(sizes) != min(len(parts), 2):
            raise InvalidInputError(
                f"objective word {word!r} is not drift=RADIUS_M[:VERTICAL_M[:expected|worst]], "
                "e.g. drift=2000:500:worst"
            )
        statistic = parts[2] if len(parts) == 3 else "expected"
        return "drift", Drift(*sizes, statistic=statistic)
    raise InvalidInputError(
        f"unknown objective word {word!r}; use peb|hpeb|vpeb, mean|pNN, n-1-worst|n-1-mean "
        "and drift=RADIUS_M[:VERTICAL_M[:expected|worst]], comma-separated (e.g. hpeb,p95)"
    )


def _epoch_values(
    data: ObjectiveData, spec: ObjectiveSpec, pos: NDArray, counts: NDArray
) -> NDArray:
    """Each configuration's value under the spec's metric and epoch statistic, (P,)."""
    per_snapshot = data.snapshot_means(pos, counts, spec.metric)
    q = spec.percentile()
    if q is None:
        return per_snapshot.mean(axis=1)
    return np.percentile(per_snapshot, q, axis=1)


def _drifted(data: ObjectiveData, spec: ObjectiveSpec, pos: NDArray, counts: NDArray) -> NDArray:
    drift = spec.drift
    if drift is None:
        return _epoch_values(data, spec, pos, counts)
    offsets_enu, weights = drift.displacements_enu_m(pos.shape[1])
    # rows past a configuration's count are padding, never read: any frame will do there
    padding = np.arange(pos.shape[1])[None, :] >= counts[:, None]
    framed = np.where(padding[..., None], data.center_ecef_m, pos)
    lat_deg, lon_deg, _ = geodesy.ecef_to_lla(framed.reshape(-1, 3))
    rotation = geodesy.enu_rotation(lat_deg, lon_deg).reshape(*pos.shape[:2], 3, 3)
    # (Q, P, H, 3): each HAPS moved in its own east/north/up frame
    moved = framed[None] + np.einsum("phji,qhj->qphi", rotation, offsets_enu)
    n_q, n_p = moved.shape[:2]
    flat = moved.reshape(n_q * n_p, *pos.shape[1:])
    values = _epoch_values(data, spec, flat, np.tile(counts, n_q))
    values = values.reshape(n_q, n_p)
    return weights @ values if drift.statistic == "expected" else values.max(axis=0)


def _without_one(pos: NDArray, counts: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Every configuration with one HAPS removed: positions, counts and the owner of each."""
    rows, owners, kept = [], [], []
    for p, n in enumerate(counts):
        for h in range(max(int(n), 1)):
            keep = [k for k in range(int(n)) if k != h]
            row = np.zeros_like(pos[p])
            row[: len(keep)] = pos[p, keep]
            rows.append(row)
            owners.append(p)
            kept.append(len(keep))
    return np.asarray(rows), np.asarray(kept, np.int64), np.asarray(owners, np.int64)


def objective_values(
    data: ObjectiveData, spec: ObjectiveSpec, pos: NDArray, counts: NDArray
) -> NDArray:
    """The objective ``spec`` of every configuration.

    Parameters
    ----------
    data : ObjectiveData
        The problem's objective inputs (its snapshots, receivers and HAPS rule).
    spec : ObjectiveSpec
    pos : ndarray (P, H, 3)
        HAPS positions, ECEF metres (rows past ``counts[p]`` unused).
    counts : ndarray (P,) int

    Returns
    -------
    ndarray (P,)
        Metres; +inf where some receiver's FIM is singular.
    """
    if spec.outage == "none":
        return _drifted(data, spec, pos, counts)
    variants, kept, owner = _without_one(pos, counts)
    values = _drifted(data, spec, variants, kept)
    out = np.empty(len(counts))
    for p in range(len(counts)):
        mine = values[owner == p]
        out[p] = mine.max() if spec.outage == "n-1-worst" else mine.mean()
    return out


def with_statistic(drift: Drift, statistic: str) -> Drift:
    """The same drift with another statistic (``"expected"`` or ``"worst"``)."""
    return Drift(**(dict(drift.__dict__) | {"statistic": statistic}))
