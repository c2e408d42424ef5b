"""Fisher information of a Gaussian-mixture pseudorange error, by piecewise quadrature.

For a location parameter the information of a density p is
``J = int p'(x)^2 / p(x) dx = int p(x) s(x)^2 dx`` with the score ``s = d/dx log p``. A
Gaussian mixture has no closed form, so :func:`mixture_fisher_information` integrates it with
``scipy.integrate.quad`` on segments cut at the components' means and multiples of their
standard deviations (see its docstring for the accuracy argument).
:meth:`hapsmodel.gnss.ranging.GaussianMixtureError.fisher_information` calls it.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import integrate

from hapsmodel.exceptions import ErrorModelError

__all__ = ["mixture_fisher_information"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_BREAKPOINT_STDS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 40.0)
_QUAD_EPSREL = 1e-11
_QUAD_LIMIT = 200
_ACCEPTED_REL_ERROR = 1e-8


def _fisher_integrand(
    means: NDArray[np.float64], stds: NDArray[np.float64], weights: NDArray[np.float64]
) -> Callable[[float], float]:
    """Scalar ``x -> p(x) s(x)^2``, with p and the score s formed from scaled components."""
    log_norm = np.log(weights) - np.log(stds) - _HALF_LOG_2PI
    inv_var = stds**-2

    def integrand(x: float) -> float:
        d = x - means
        log_comp = log_norm - 0.5 * d * d * inv_var
        top = log_comp.max()
        scaled = np.exp(log_comp - top)
        total = scaled.sum()
        score = -(scaled @ (d * inv_var)) / total
        return float(math.exp(top) * total * score * score)

    return integrand


def _breakpoints(means: NDArray[np.float64], stds: NDArray[np.float64]) -> NDArray[np.float64]:
    """Sorted unique ``mu_k +- n std_k`` for n in ``_BREAKPOINT_STDS``."""
    multiples = np.array(_BREAKPOINT_STDS)
    offsets = np.concatenate([-multiples[:0:-1], multiples])
    return np.unique((means[:, None] + stds[:, None] * offsets).ravel())


@lru_cache(maxsize=512)
def mixture_fisher_information(
    means_m: tuple[float, ...], stds_m: tuple[float, ...], weights: tuple[float, ...]
) -> float:
    """Fisher information of a validated mixture by piecewise adaptive quadrature, in 1/m^2.

    Components of zero weight are dropped. The line is cut at every ``mu_k +- n std_k``,
    n in {0, 1, 2, 4, 8, 16, 32, 40}, so that every segment is smooth on its own length
    whatever the ratio of the widths, and each segment is integrated with ``quad``
    (``epsrel=1e-11``; ``epsabs`` a 1e-13 share of the lower bound ``1 / variance``, so the
    segments stopped by ``epsabs`` add at most 1e-13 relative error in total).

    Outside the outermost cut points, ``|x - mu_k| >= 40 std_k`` for every k. By Jensen,
    ``p s^2 <= sum_k w_k N_k(x) ((x - mu_k) / std_k^2)^2``, whose integral beyond 40 std on
    both sides is ``sum_k w_k / std_k^2 * 2 * (40 phi(40) + Q(40)) < 1e-345 * sum_k w_k /
    std_k^2``. Relative to J (>= 1 / variance) this is below 1e-345 * variance * sum w/std^2,
    i.e. negligible unless the spread of the means exceeds ~1e150 smallest stds.

    Parameters
    ----------
    means_m, stds_m, weights : tuple of float
        The components of a mixture as checked by
        :class:`~hapsmodel.gnss.ranging.GaussianMixtureError` (finite means, stds > 0 m, weights
        >= 0 summing to 1); tuples, so that results are cached per mixture.

    Returns
    -------
    float
        J, in 1/m^2.

    Raises
    ------
    ErrorModelError
        If the quadrature's error estimate exceeds 1e-8 of the result.
    """
    w = np.array(weights)
    keep = w > 0.0
    means, stds, w = np.array(means_m)[keep], np.array(stds_m)[keep], w[keep] / w.sum()
    variance = float(w @ (stds**2 + (means - w @ means) ** 2))
    cuts = _breakpoints(means, stds)
    epsabs = 1e-13 / variance / (len(cuts) - 1)
    integrand = _fisher_integrand(means, stds, w)
    total, abserr = 0.0, 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for lo, hi in itertools.pairwise(cuts):
            value, err = integrate.quad(
                integrand, lo, hi, epsabs=epsabs, epsrel=_QUAD_EPSREL, limit=_QUAD_LIMIT
            )
            total, abserr = total + value, abserr + err
    if not abserr <= _ACCEPTED_REL_ERROR * total:
        raise ErrorModelError(
            f"Fisher information of the mixture means_m={list(means_m)}, stds_m={list(stds_m)}, "
            f"weights={list(weights)} could only be integrated to +-{abserr:.3g} of {total:.6g}; "
            "check for extreme ratios of the component widths"
        )
    return total
