"""The built-in constraints: a :class:`~hapsmodel.model.region.Region` as two per-HAPS constraints.

``elevation_mask`` keeps a HAPS inside the cone of elevations at least
``region.elevation_mask_deg`` seen from the centre, and ``altitude_band`` keeps its geodetic
altitude in ``[region.alt_min_m, region.alt_max_m]``; both are written with the CasADi twins
of the geodesy functions.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from hapsmodel.gnss import geodesy
from hapsmodel.model.constraints.compiled import Constraint
from hapsmodel.model.region import Region, require_region

__all__ = ["builtin_constraints"]


def builtin_constraints(region: Region) -> list[Constraint]:
    """The feasible region of one HAPS as two per-HAPS constraints.

    Parameters
    ----------
    region : Region
        The region they describe (recorded as their ``region``).

    Returns
    -------
    list of Constraint
        ``elevation_mask`` (deg): ``g = el_deg(p) - elevation_mask_deg`` with the elevation
        seen from the centre (:func:`hapsmodel.gnss.geodesy.elevation_deg_casadi`), and
        ``altitude_band`` (m): ``g = [h(p) - alt_min_m, alt_max_m - h(p)]`` with the geodetic
        altitude (:func:`hapsmodel.gnss.geodesy.geodetic_altitude_m_casadi`).
    """
    region = require_region(region, "builtin_constraints")
    p = ca.SX.sym("p", 3)
    elevation = geodesy.elevation_deg_casadi(p, region.center_ecef_m) - region.elevation_mask_deg
    alt_m = geodesy.geodetic_altitude_m_casadi(p)
    band = ca.vertcat(alt_m - region.alt_min_m, region.alt_max_m - alt_m)
    return [
        Constraint(
            "elevation_mask",
            "haps",
            ca.Function("g_elevation_mask", [p], [elevation], ["p"], ["g"]),
            np.zeros(1, bool),
            builtin=True,
            units="deg",
            region=region,
        ),
        Constraint(
            "altitude_band",
            "haps",
            ca.Function("g_altitude_band", [p], [band], ["p"], ["g"]),
            np.zeros(2, bool),
            builtin=True,
            units="m",
            region=region,
        ),
    ]
