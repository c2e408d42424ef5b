"""CSV export: one file, one row per HAPS, per ROI receiver of each exported configuration and
for the region center, told apart by the ``kind`` column.

Columns (:data:`COLUMNS`) are the records of :mod:`hapsmodel.exports.records`; a column that
does not apply to a row's kind (``receiver_id`` of a HAPS, ``az_deg`` of a receiver) and a
non-finite value are empty. Numbers are written at full float precision (Python's shortest
round-trip form).
"""

from __future__ import annotations

import csv
import io

from hapsmodel.exports.plan import ExportPlan
from hapsmodel.exports.records import center_record, haps_records, receiver_records

__all__ = ["COLUMNS", "csv_text"]

COLUMNS = (
    "kind",
    "solver",
    "member_index",
    "count",
    "elite",
    "feasible",
    "avg_peb_m",
    "haps_index",
    "receiver_id",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "az_deg",
    "el_deg",
    "peb_m",
    "sat_only_peb_m",
    "reduction_pct",
)


def csv_text(plan: ExportPlan) -> str:
    """The CSV table as text (see the module notes)."""
    rows = []
    for config in plan.configurations:
        rows.extend(haps_records(plan, config))
        rows.extend(receiver_records(plan, config))
    rows.append(center_record(plan))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, COLUMNS, restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return buffer.getvalue()
