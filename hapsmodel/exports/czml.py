"""CZML export for Cesium: a JSON array of packets.

The first packet is the document (``"id": "document"``, ``"version": "1.0"``). Each exported
configuration is a parent packet (``config/<member_index>``) whose children are its HAPS -
``position.cartographicDegrees`` ``[lon_deg, lat_deg, alt_m]``, a point and a label - and its
ROI receivers, points coloured by PEB (``rgba`` 0..255, see :mod:`hapsmodel.exports.colors`)
clamped to the ground; a last packet is the region center. Heights are WGS 84 ellipsoidal
heights in metres, as Cesium reads them. Each packet's ``properties`` hold its record of
:mod:`hapsmodel.exports.records`.
"""

from __future__ import annotations

import json
from typing import Any

from hapsmodel.exports.colors import HAPS_RGBA, PebColors, rgba_255
from hapsmodel.exports.plan import ExportedConfiguration, ExportPlan
from hapsmodel.exports.records import center_record, haps_records, receiver_records

__all__ = ["czml_packets", "czml_text"]


def _point_packet(
    packet_id: str, name: str, record: dict[str, Any], point: dict[str, Any]
) -> dict[str, Any]:
    position = [record["lon_deg"], record["lat_deg"], record["alt_m"]]
    return {
        "id": packet_id,
        "name": name,
        "position": {"cartographicDegrees": position},
        "point": point,
        "properties": record,
    }


def _configuration_packets(
    plan: ExportPlan, config: ExportedConfiguration, colors: PebColors
) -> list[dict[str, Any]]:
    parent = f"config/{config.member_index}"
    elite = " (elite)" if config.elite else ""
    packets: list[dict[str, Any]] = [
        {"id": parent, "name": f"{plan.solver}: {config.configuration.count} HAPS{elite}"}
    ]
    haps_point = {"pixelSize": 12, "color": {"rgba": rgba_255(HAPS_RGBA)}}
    for rec in haps_records(plan, config):
        name = f"HAPS {rec['haps_index'] + 1}"
        packet = _point_packet(f"{parent}/haps/{rec['haps_index']}", name, rec, haps_point)
        packet["label"] = {"text": name, "pixelOffset": {"cartesian2": [0, -18]}}
        packets.append(packet | {"parent": parent})
    for rec in receiver_records(plan, config):
        point = {
            "pixelSize": 6,
            "color": {"rgba": rgba_255(colors.rgba(rec["peb_m"]))},
            "heightReference": "CLAMP_TO_GROUND",
        }
        packet_id = f"{parent}/receiver/{rec['receiver_id']}"
        packet = _point_packet(packet_id, rec["receiver_id"], rec, point)
        packets.append(packet | {"parent": parent})
    return packets


def czml_packets(plan: ExportPlan) -> list[dict[str, Any]]:
    """The CZML packets (see the module notes)."""
    colors = PebColors.of(plan)
    packets: list[dict[str, Any]] = [
        {
            "id": "document",
            "name": f"{plan.result_file} ({plan.solver})",
            "version": "1.0",
            "description": (
                f"hapsmodel export of {plan.result_file}, scenario {plan.scenario_file}; "
                f"receiver colours {colors.vmin_m:.2f} m (green) to {colors.vmax_m:.2f} m "
                "(red); heights: WGS 84 ellipsoidal, metres"
            ),
        }
    ]
    for config in plan.configurations:
        packets.extend(_configuration_packets(plan, config, colors))
    center = {"pixelSize": 10, "color": {"rgba": [0, 0, 0, 255]}}
    packets.append(_point_packet("center", "region center", center_record(plan), center))
    return packets


def czml_text(plan: ExportPlan) -> str:
    """The CZML document as JSON text (no NaN or Infinity: those are null)."""
    return json.dumps(czml_packets(plan), allow_nan=False, separators=(",", ":")) + "\n"
