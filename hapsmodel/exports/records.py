"""The plain records every export format writes: one per HAPS, per ROI receiver of each
exported configuration, and the region center.

Every format carries the same property names (units in the names); a non-finite number (a
singular PEB) becomes None, which JSON writes as ``null`` and CSV as an empty cell.
"""

from __future__ import annotations

import math
from typing import Any

from hapsmodel.exports.plan import ExportedConfiguration, ExportPlan

__all__ = ["center_record", "haps_records", "number", "receiver_records"]


def number(value: Any) -> float | None:
    """``value`` as a float, None when it is not finite."""
    value = float(value)
    return value if math.isfinite(value) else None


def _member(plan: ExportPlan, config: ExportedConfiguration) -> dict[str, Any]:
    count = config.configuration.count
    return {"solver": plan.solver, "member_index": config.member_index, "count": count}


def haps_records(plan: ExportPlan, config: ExportedConfiguration) -> list[dict[str, Any]]:
    """One record per HAPS of ``config``: kind, solver, member_index, count, elite,
    feasible, avg_peb_m, haps_index (0-based), lat_deg, lon_deg, alt_m, az_deg, el_deg."""
    head = _member(plan, config) | {
        "elite": config.elite,
        "feasible": config.configuration.feasible,
        "avg_peb_m": number(config.configuration.avg_peb_m),
    }
    return [
        {"kind": "haps"}
        | head
        | {
            "haps_index": k,
            "lat_deg": float(config.lat_deg[k]),
            "lon_deg": float(config.lon_deg[k]),
            "alt_m": float(config.configuration.alt_m[k]),
            "az_deg": float(config.configuration.az_deg[k]),
            "el_deg": float(config.configuration.el_deg[k]),
        }
        for k in range(config.configuration.count)
    ]


def receiver_records(plan: ExportPlan, config: ExportedConfiguration) -> list[dict[str, Any]]:
    """One record per ROI receiver with ``config``'s HAPS: kind, solver, member_index, count,
    receiver_id, lat_deg, lon_deg, alt_m, peb_m, sat_only_peb_m, reduction_pct."""
    head = _member(plan, config)
    reduction = plan.reduction_pct(config)
    return [
        {"kind": "receiver"}
        | head
        | {
            "receiver_id": receiver_id,
            "lat_deg": float(lla[0]),
            "lon_deg": float(lla[1]),
            "alt_m": float(lla[2]),
            "peb_m": number(config.receiver_peb_m[r]),
            "sat_only_peb_m": number(plan.sat_only_peb_m[r]),
            "reduction_pct": number(reduction[r]),
        }
        for r, (receiver_id, lla) in enumerate(
            zip(plan.receiver_ids, plan.receivers_lla, strict=True)
        )
    ]


def center_record(plan: ExportPlan) -> dict[str, Any]:
    """The region center: kind, lat_deg, lon_deg, alt_m."""
    lat_deg, lon_deg, alt_m = (float(v) for v in plan.center_lla)
    return {"kind": "center", "lat_deg": lat_deg, "lon_deg": lon_deg, "alt_m": alt_m}
