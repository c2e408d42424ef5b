"""KML 2.2 export for Google Earth: a Document with shared Styles and Folders.

One Folder per exported configuration holds a ``HAPS`` Folder (Points at
``altitudeMode`` ``absolute`` with ``extrude``, a line down to the ground) and a
``Receivers`` Folder (Points ``clampToGround``, icon colour by PEB in
:data:`N_COLOR_STEPS` steps of :mod:`hapsmodel.exports.colors`, styles ``peb00``...); a last
Folder holds the region center. Coordinates are ``lon,lat,alt`` at full float precision,
``alt`` the WGS 84 ellipsoidal height in metres (Google Earth reads ``absolute`` as above
mean sea level: the tens of metres between the two are not visible at 20 km). Every Placemark
carries the record of :mod:`hapsmodel.exports.records` as ExtendedData.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

from hapsmodel.exports.colors import HAPS_RGBA, PebColors, kml_color
from hapsmodel.exports.plan import ExportedConfiguration, ExportPlan
from hapsmodel.exports.records import center_record, haps_records, receiver_records

__all__ = ["KML_NAMESPACE", "N_COLOR_STEPS", "kml_text"]

KML_NAMESPACE = "http://www.opengis.net/kml/2.2"
N_COLOR_STEPS = 32
_ICON = "http://maps.google.com/mapfiles/kml/shapes/shaded_dot.png"


def _sub(parent: ET.Element, tag: str, text: Any = None) -> ET.Element:
    element = ET.SubElement(parent, tag)
    if text is not None:
        element.text = str(text)
    return element


def _style(document: ET.Element, style_id: str, color: str, scale: float) -> None:
    style = _sub(document, "Style")
    style.set("id", style_id)
    icon_style = _sub(style, "IconStyle")
    _sub(icon_style, "color", color)
    _sub(icon_style, "scale", scale)
    _sub(_sub(icon_style, "Icon"), "href", _ICON)
    _sub(_sub(style, "LineStyle"), "color", color)


def _styles(document: ET.Element, colors: PebColors) -> None:
    _style(document, "haps", kml_color(HAPS_RGBA), 1.2)
    _style(document, "center", kml_color((0.0, 0.0, 0.0, 1.0)), 1.0)
    _style(document, "peb_none", kml_color(colors.rgba(None)), 0.5)
    span = colors.vmax_m - colors.vmin_m
    for step in range(N_COLOR_STEPS):
        peb_m = colors.vmin_m + span * step / (N_COLOR_STEPS - 1)
        _style(document, f"peb{step:02d}", kml_color(colors.rgba(peb_m)), 0.5)


def _style_of(colors: PebColors, peb_m: float | None) -> str:
    if peb_m is None:
        return "#peb_none"
    span = colors.vmax_m - colors.vmin_m
    t = 0.0 if span <= 0 else min(max((peb_m - colors.vmin_m) / span, 0.0), 1.0)
    return f"#peb{round(t * (N_COLOR_STEPS - 1)):02d}"


def _placemark(
    folder: ET.Element, name: str, style: str, record: dict[str, Any], altitude_mode: str
) -> None:
    mark = _sub(folder, "Placemark")
    _sub(mark, "name", name)
    _sub(mark, "styleUrl", style)
    data = _sub(mark, "ExtendedData")
    for key, value in record.items():
        field = _sub(data, "Data")
        field.set("name", key)
        _sub(field, "value", "" if value is None else value)
    point = _sub(mark, "Point")
    if altitude_mode == "absolute":
        _sub(point, "extrude", 1)
    _sub(point, "altitudeMode", altitude_mode)
    _sub(point, "coordinates", f"{record['lon_deg']!r},{record['lat_deg']!r},{record['alt_m']!r}")


def _configuration_folder(
    document: ET.Element, plan: ExportPlan, config: ExportedConfiguration, colors: PebColors
) -> None:
    folder = _sub(document, "Folder")
    elite = " (elite)" if config.elite else ""
    member = config.configuration
    _sub(folder, "name", f"{plan.solver}: {member.count} HAPS{elite}, {member.avg_peb_m:.3f} m")
    haps = _sub(folder, "Folder")
    _sub(haps, "name", "HAPS")
    for rec in haps_records(plan, config):
        _placemark(haps, f"HAPS {rec['haps_index'] + 1}", "#haps", rec, "absolute")
    receivers = _sub(folder, "Folder")
    _sub(receivers, "name", "Receivers (colour: PEB with these HAPS)")
    for rec in receiver_records(plan, config):
        style = _style_of(colors, rec["peb_m"])
        _placemark(receivers, rec["receiver_id"], style, rec, "clampToGround")


def kml_text(plan: ExportPlan) -> str:
    """The KML document as text (see the module notes)."""
    colors = PebColors.of(plan)
    root = ET.Element("kml", xmlns=KML_NAMESPACE)
    document = _sub(root, "Document")
    _sub(document, "name", f"{plan.result_file} ({plan.solver})")
    _sub(
        document,
        "description",
        f"hapsmodel export of {plan.result_file}, scenario {plan.scenario_file}; receiver "
        f"colours {colors.vmin_m:.2f} m (green) to {colors.vmax_m:.2f} m (red); altitudes: "
        "WGS 84 ellipsoidal height, metres",
    )
    _styles(document, colors)
    for config in plan.configurations:
        _configuration_folder(document, plan, config, colors)
    center = _sub(document, "Folder")
    _sub(center, "name", "Region center")
    _placemark(center, "region center", "#center", center_record(plan), "clampToGround")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
