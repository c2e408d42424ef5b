"""GeoJSON export (RFC 7946): one FeatureCollection of Point features.

Positions are ``[lon_deg, lat_deg, alt_m]`` in WGS 84 at full float precision; ``alt_m`` is
the height above the WGS 84 ellipsoid in metres (said in the ``hapsmodel`` foreign member).
Every feature's properties start with ``kind`` (``haps``, ``receiver`` or ``center``) and
carry the records of :mod:`hapsmodel.exports.records`, plus simple-style ``marker-color``
(receivers by PEB, see :mod:`hapsmodel.exports.colors`) and ``title`` for QGIS and
geojson.io.
"""

from __future__ import annotations

import json
from typing import Any

from matplotlib.colors import to_hex

from hapsmodel.exports.colors import HAPS_RGBA, PebColors
from hapsmodel.exports.plan import ExportPlan
from hapsmodel.exports.records import center_record, haps_records, receiver_records

__all__ = ["ALTITUDE_NOTE", "geojson_document", "geojson_text"]

ALTITUDE_NOTE = "third coordinate: metres above the WGS 84 ellipsoid (ellipsoidal height)"


def _feature(record: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    position = [record["lon_deg"], record["lat_deg"], record["alt_m"]]
    properties = {k: v for k, v in record.items() if k not in ("lon_deg", "lat_deg")}
    return {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": position},
        "properties": properties | extra,
    }


def geojson_document(plan: ExportPlan) -> dict[str, Any]:
    """The FeatureCollection as a dict (see the module notes)."""
    colors = PebColors.of(plan)
    haps_color = to_hex(HAPS_RGBA)
    features = []
    for config in plan.configurations:
        for rec in haps_records(plan, config):
            title = f"HAPS {rec['haps_index'] + 1} of {config.configuration.count}"
            features.append(_feature(rec, {"marker-color": haps_color, "title": title}))
        for rec in receiver_records(plan, config):
            style = {"marker-color": colors.hex(rec["peb_m"]), "marker-size": "small"}
            features.append(_feature(rec, style | {"title": rec["receiver_id"]}))
    center = {"marker-color": "#000000", "marker-symbol": "star", "title": "region center"}
    features.append(_feature(center_record(plan), center))
    return {
        "type": "FeatureCollection",
        "hapsmodel": {
            "result_file": plan.result_file,
            "solver": plan.solver,
            "scenario_file": plan.scenario_file,
            "scenario_sha256": plan.scenario_sha256,
            "threshold_m": plan.threshold_m,
            "altitude": ALTITUDE_NOTE,
            "peb_colors": colors.legend(),
        },
        "features": features,
    }


def geojson_text(plan: ExportPlan) -> str:
    """The FeatureCollection as JSON text (no NaN or Infinity: those are null)."""
    return json.dumps(geojson_document(plan), allow_nan=False, separators=(",", ":")) + "\n"
