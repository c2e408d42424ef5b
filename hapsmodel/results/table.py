"""A solver's Pareto set as a pandas DataFrame (``Result.to_dataframe``), for notebooks.

One row per Pareto member and HAPS, members in stored order and HAPS 0-based within each;
columns :data:`COLUMNS`. pandas is optional (``pip install "hapsmodel[dataframe]"``) and
imported only here, when a table is asked for.
"""

from __future__ import annotations

import importlib
from typing import Any

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.gnss.geodesy import ecef_to_lla

__all__ = ["COLUMNS", "pareto_rows", "result_dataframe"]

COLUMNS = (
    "solver",
    "member_index",
    "count",
    "avg_peb_m",
    "feasible",
    "elite",
    "haps_index",
    "az_deg",
    "el_deg",
    "alt_m",
    "lat_deg",
    "lon_deg",
    "ecef_x_m",
    "ecef_y_m",
    "ecef_z_m",
)


def pareto_rows(result: Any) -> dict[str, list[Any]]:
    """The table's columns (:data:`COLUMNS`) as lists, one entry per member and HAPS.

    ``result`` is a :class:`~hapsmodel.results.result.Result` of a HAPS placement problem.

    Raises
    ------
    InvalidInputError
        If the result holds no HAPS positions.
    """
    if not result.positions:
        raise InvalidInputError(
            f"the result of {result.solver!r} holds no HAPS positions (it is not a placement "
            "problem's): there is no table of HAPS to make"
        )
    columns: dict[str, list[Any]] = {name: [] for name in COLUMNS}
    elite = -1 if result.elite is None else int(result.elite.index)
    for i, n in enumerate(int(c) for c in result.counts):
        ecef_m = result.positions["ecef_m"][i, :n]
        lat_deg, lon_deg, _ = ecef_to_lla(ecef_m)
        member = {
            "solver": result.solver,
            "member_index": i,
            "count": n,
            "avg_peb_m": float(result.F[i, 0]),
            "feasible": bool(result.feasible[i]),
            "elite": i == elite,
        }
        for k in range(n):
            row = member | {
                "haps_index": k,
                "az_deg": float(result.positions["az_deg"][i, k]),
                "el_deg": float(result.positions["el_deg"][i, k]),
                "alt_m": float(result.positions["alt_m"][i, k]),
                "lat_deg": float(lat_deg[k]),
                "lon_deg": float(lon_deg[k]),
                "ecef_x_m": float(ecef_m[k, 0]),
                "ecef_y_m": float(ecef_m[k, 1]),
                "ecef_z_m": float(ecef_m[k, 2]),
            }
            for name in COLUMNS:
                columns[name].append(row[name])
    return columns


def result_dataframe(result: Any) -> Any:
    """``result``'s Pareto set as a :class:`pandas.DataFrame` (see the module notes).

    Raises
    ------
    InvalidInputError
        If pandas is not installed, or the result holds no HAPS positions.
    """
    try:
        pandas = importlib.import_module("pandas")
    except ImportError:
        raise InvalidInputError(
            'Result.to_dataframe needs pandas: pip install "hapsmodel[dataframe]"'
        ) from None
    return pandas.DataFrame(pareto_rows(result), columns=list(COLUMNS))
