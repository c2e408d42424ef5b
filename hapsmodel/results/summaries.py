"""Summaries of scenarios, configurations and result files: plain values and text tables.

Each ``*_summary`` / ``*_report`` function returns JSON-able values (what ``--json`` prints)
and each ``format_*`` function the text the commands print, so ``hapsmodel info``,
``evaluate``, ``solve`` and reports share one source for every figure.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import numpy as np

from hapsmodel.display import latitude_text, longitude_text
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.model.day import day_comparison
from hapsmodel.model.objective.robust import Drift, ObjectiveSpec
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.model.problem_settings import ProblemSettings
from hapsmodel.results.plan import recommended_plan
from hapsmodel.results.result import Result, ResultFile
from hapsmodel.scenario.scenario import Scenario

__all__ = [
    "evaluation_report",
    "format_evaluation",
    "format_plan",
    "format_result_summary",
    "format_scenario_summary",
    "plan_headline",
    "result_summary",
    "scenario_summary",
]


def _utc(unix_s: float) -> str:
    return datetime.fromtimestamp(float(unix_s), UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _finite_stats(values: np.ndarray) -> dict[str, float]:
    return {
        "mean_m": float(np.mean(values)),
        "min_m": float(np.min(values)),
        "max_m": float(np.max(values)),
    }


def scenario_summary(scn: Scenario) -> dict[str, Any]:
    """The figures ``hapsmodel info`` reports for a scenario, as plain JSON-able values."""
    mean_skyline = scn.skyline_el_deg.mean(axis=1)
    worst = scn.worst_epochs
    return {
        "kind": "scenario",
        "name": scn.metadata.get("name", ""),
        "receivers": scn.n_receivers,
        "receiver_ids": {"first": scn.receiver_ids[0], "last": scn.receiver_ids[-1]},
        "roi_receivers": int(scn.roi.sum()),
        "mean_skyline_el_deg": {
            "all": float(mean_skyline.mean()),
            "roi": float(mean_skyline[scn.roi].mean()),
        },
        "center_lla": [float(x) for x in scn.center_lla],
        "satellites": len(scn.sat_names),
        "satellite_systems": {
            system: scn.sat_systems.count(system)
            for system in dict.fromkeys(scn.sat_systems)
        },
        "orbit_source": scn.metadata.get("orbit_source", ""),
        "epochs": {
            "count": int(scn.epochs_unix_s.size),
            "start_utc": _utc(scn.epochs_unix_s[0]),
            "step_s": float(np.diff(scn.epochs_unix_s[:2])[0])
            if scn.epochs_unix_s.size > 1
            else 0.0,
        },
        "worst_epochs": [
            {
                "index": int(i),
                "utc": _utc(scn.epochs_unix_s[i]),
                "sat_only_peb_m": float(scn.sat_only_peb_m[i]),
            }
            for i in worst
        ],
        "sat_only_peb_m": {
            "day": _finite_stats(scn.sat_only_peb_m),
            "worst": _finite_stats(scn.sat_only_peb_m[worst]),
            "per_epoch_m": [float(x) for x in scn.sat_only_peb_m],
        },
        "city": {
            "source": scn.city.source,
            "buildings": int(scn.city.building_top_m.size),
            "triangles": int(scn.city.faces.shape[0]),
            "report": scn.metadata.get("city_report", ""),
            "structures": _structure_summary(scn),
        },
        "errors": scn.errors.name,
        "settings": dict(scn.settings.__dict__),
    }


def _structure_summary(scn: Scenario) -> dict[str, int]:
    """Structures (viaducts, decks, meshes) and the receivers whose sky they reach."""
    meta = scn.metadata
    return {
        "count": len(scn.city.structure_names),
        "triangles": int(scn.city.structure_triangles_enu_m.shape[0]),
        "receivers_with_structures_in_sky": int(meta.get("receivers_with_structures_in_sky", 0)),
        "receivers_under_structures": int(meta.get("receivers_under_structures", 0)),
        "receivers_dropped_inside_structures": int(
            meta.get("receivers_dropped_inside_structures", 0)
        ),
    }


def _structure_line(s: dict[str, int]) -> list[str]:
    if not s["count"]:
        return []
    return [
        f"structures    {s['count']} ({s['triangles']} triangles); receivers: "
        f"{s['receivers_with_structures_in_sky']} with one in their sky (setting the mask in "
        f"some bin), {s['receivers_under_structures']} under one (no open sky), "
        f"{s['receivers_dropped_inside_structures']} dropped inside one"
    ]


def _by_system(counts: dict[str, int]) -> str:
    """``": gps 24, galileo 24"`` for several systems, nothing for one."""
    if len(counts) < 2:
        return ""
    return ": " + ", ".join(f"{system} {count}" for system, count in counts.items())


def format_scenario_summary(s: dict[str, Any]) -> str:
    """The text ``hapsmodel info`` prints for a :func:`scenario_summary`."""
    lat, lon, h = s["center_lla"]
    day, worst = s["sat_only_peb_m"]["day"], s["sat_only_peb_m"]["worst"]
    lines = [
        f"scenario      {s['name']}",
        f"city          {s['city']['source']}: {s['city']['buildings']} buildings, "
        f"{s['city']['triangles']} triangles",
        f"city report   {s['city']['report']}",
        *_structure_line(s["city"]["structures"]),
        f"receivers     {s['receivers']} street receivers, {s['roi_receivers']} in the ROI "
        f"(mean skyline > {s['settings']['skyline_threshold_deg']:g} deg), ids "
        f"{s['receiver_ids']['first']} to {s['receiver_ids']['last']}",
        f"mean skyline  {s['mean_skyline_el_deg']['all']:.1f} deg all, "
        f"{s['mean_skyline_el_deg']['roi']:.1f} deg ROI",
        f"center        {latitude_text(lat)}, {longitude_text(lon)}, {h:.1f} m",
        f"satellites    {s['satellites']}{_by_system(s['satellite_systems'])} "
        f"({s['orbit_source']})",
        f"epochs        {s['epochs']['count']} from {s['epochs']['start_utc']} every "
        f"{s['epochs']['step_s']:g} s",
        f"errors        {s['errors']}",
        f"sat-only PEB  day mean {day['mean_m']:.3f} m (min {day['min_m']:.3f}, max "
        f"{day['max_m']:.3f}); worst-{len(s['worst_epochs'])} mean {worst['mean_m']:.3f} m",
        "worst epochs  "
        + ", ".join(
            f"#{w['index']} {w['utc'][11:16]} {w['sat_only_peb_m']:.2f} m"
            for w in s["worst_epochs"]
        ),
    ]
    return "\n".join(lines)




def evaluation_report(
    scenario: Scenario,
    haps: list[tuple[float, float, float]],
    settings: ProblemSettings | None = None,
    drift: Drift | None = None,
) -> dict[str, Any]:
    """What ``hapsmodel evaluate`` reports, as plain JSON-able values.

    Parameters
    ----------
    scenario : Scenario
    haps : list of (az_deg, el_deg, alt_m)
        HAPS seen from the region centre; empty for the satellites alone.
    settings : ProblemSettings, optional
        The problem's settings (default the method's, with the scenario's error model); its
        objective's value is reported too.
    drift : Drift, optional
        Also report the expected and worst average PEB under this drift.
    """
    problem = PlacementProblem(scenario, settings)
    if not np.all(np.isfinite(np.asarray(haps, float))):
        raise InvalidInputError(
            "every HAPS needs finite AZ_DEG,EL_DEG,ALT_M numbers, e.g. 120,45,20000"
        )
    haps = [(float(a) % 360.0, float(e), float(h)) for a, e, h in haps]
    if haps:
        az_deg, el_deg, alt_m = (np.array(col) for col in zip(*haps, strict=True))
        config = problem.haps_at(az_deg, el_deg, alt_m)
    else:
        config = np.zeros((0, 3))
    problem.as_population([config], allow_empty=True)
    day = day_comparison(problem, config)
    violations = problem.violations(config)
    return {
        "avg_peb_m": float(problem.avg_peb([config])[0]),
        "sat_only_avg_peb_m": float(problem.avg_peb([np.zeros((0, 3))])[0]),
        "day": day.haps.to_dict(),
        "sat_only": day.sat_only.to_dict(),
        "reduction_percent": day.reduction_percent,
        "gdop": float(problem.gdop([config])[0]),
        "violations": violations,
        "violation_units": {c.name: c.units for c in problem.constraints},
        "feasible": bool(all(v == 0.0 for v in violations.values())),
        "haps": [{"az_deg": a, "el_deg": e, "alt_m": h} for a, e, h in haps],
        "errors": problem.errors.name,
        "haps_clock": problem.haps_clock,
        "snapshots": [int(i) for i in problem.snapshot_indices],
        "hint": _altitude_hint(haps, violations),
        "beyond": problem.robustness(config, drift),
    }


def _beyond_lines(b: dict[str, Any]) -> list[str]:
    """HPEB/VPEB, one HAPS down, drift and the chosen objective, as report lines."""
    lines = [f"HPEB / VPEB    {b['hpeb_m']:.3f} m / {b['vpeb_m']:.3f} m (averages)"]
    if b["n_minus_1"] is not None:
        n1 = b["n_minus_1"]
        lines.append(
            f"one HAPS down  worst {n1['worst_m']:.3f} m, mean {n1['mean_m']:.3f} m (average PEB)"
        )
    if b["drift"] is not None:
        d = b["drift"]
        lines.append(
            f"drift          {d['radius_m']:g} m, +-{d['vertical_m']:g} m: expected "
            f"{d['expected_m']:.3f} m, worst {d['worst_m']:.3f} m (average PEB, {d['rule']})"
        )
    spec = ObjectiveSpec.from_dict(b["objective"])
    if not spec.is_method:
        lines.append(f"objective      {spec.describe()}: {b['objective_m']:.3f} m")
    return lines


def elite_robustness(problem: PlacementProblem, run: ResultFile) -> dict[str, dict[str, Any]]:
    """For every solver's elite: HPEB/VPEB, the average PEB with one HAPS down and the value
    of the problem's objective (:meth:`PlacementProblem.robustness`)."""
    return {
        name: problem.robustness(result.configuration(result.elite.index).ecef_m)
        for name, result in run.results.items()
        if result.elite is not None
    }


def elite_robustness_lines(beyond: dict[str, dict[str, Any]]) -> list[str]:
    """:func:`elite_robustness` as the lines ``solve`` prints."""
    lines = []
    for name, figures in beyond.items():
        lines.append(f"elite {name}, beyond the method:")
        lines += [f"  {line}" for line in _beyond_lines(figures)]
    return lines


def _altitude_hint(haps: list[tuple[float, float, float]], violations: dict[str, float]) -> str:
    """A hint when altitudes outside the band look like kilometres, not metres."""
    low = [h for _, _, h in haps if 0.0 < h < 1000.0]
    if not low or violations.get("altitude_band", 0.0) == 0.0:
        return ""
    return (
        f"altitudes are in metres: {low[0]:g} m looks like kilometres (did you mean "
        f"{low[0] * 1e3:g}?)"
    )


def format_evaluation(r: dict[str, Any]) -> str:
    """The text ``hapsmodel evaluate`` prints for an :func:`evaluation_report`."""
    day, sat = r["day"], r["sat_only"]
    red = r["reduction_percent"]
    who = f"{len(r['haps'])} HAPS" if r["haps"] else "satellites only"
    lines = [
        f"configuration  {who} ({r['errors']} errors)",
        *(
            f"  HAPS {i + 1}: az {h['az_deg']:.2f} deg, el {h['el_deg']:.2f} deg, "
            f"alt {h['alt_m']:.1f} m"
            for i, h in enumerate(r["haps"])
        ),
        f"avg PEB        {r['avg_peb_m']:.3f} m over {len(r['snapshots'])} worst snapshots "
        f"(satellites only {r['sat_only_avg_peb_m']:.3f} m)",
        f"GDOP           {r['gdop']:.3f}",
        f"day ({len(day['per_epoch_m'])} epochs) mean {day['mean_m']:.3f} m, STD "
        f"{day['std_m']:.3f} m, RMS {day['rms_m']:.3f} m, CV {day['cv']:.3f}",
        f"satellite-only mean {sat['mean_m']:.3f} m, STD {sat['std_m']:.3f} m, RMS "
        f"{sat['rms_m']:.3f} m, CV {sat['cv']:.3f}",
        f"reduction      mean {red['mean_m']:.1f} %, STD {red['std_m']:.1f} %, RMS "
        f"{red['rms_m']:.1f} %",
    ]
    lines += _beyond_lines(r["beyond"])
    if r["hint"]:
        lines.append(f"hint           {r['hint']}")
    broken = {k: v for k, v in r["violations"].items() if v > 0.0}
    lines.append(
        "constraints    all satisfied"
        if not broken
        else "constraints    VIOLATED: "
        + ", ".join(f"{k} by {v:.6g} {r['violation_units'][k]}".rstrip() for k, v in broken.items())
    )
    return "\n".join(lines)




def _best_per_count(result: Result, n_max: int) -> list[float | None]:
    best = result.best_by_count()
    return [best.get(n) for n in range(1, n_max + 1)]


def _elite_summary(result: Result) -> dict[str, Any] | None:
    if result.elite is None:
        return None
    best = result.configuration(result.elite.index)
    return {
        "count": best.count,
        "avg_peb_m": best.avg_peb_m,
        "meets_threshold": result.elite.meets_threshold,
        "feasible": result.elite.feasible,
        "haps": [
            {"az_deg": float(a), "el_deg": float(e), "alt_m": float(h)}
            for a, e, h in zip(best.az_deg, best.el_deg, best.alt_m, strict=True)
        ],
        "violated": {k: v for k, v in best.violations.items() if v > 0.0},
    }


def result_summary(run: ResultFile) -> dict[str, Any]:
    """The figures ``hapsmodel info`` reports for a result file (plain JSON-able values)."""
    settings = run.settings
    n_max = int(settings.n_max)  # type: ignore[arg-type]
    names = run.solvers
    plan = recommended_plan(run)
    first = run.results[names[0]].options
    runs = {
        name: {
            "status": r.status,
            "generation": r.generation,
            "n_evaluations": r.n_evaluations,
            "wall_time_s": r.wall_time_s,
            "pareto_size": int(r.counts.size),
            "resumable": bool(run.has_state[name]),
        }
        for name, r in run.results.items()
    }
    return {
        "kind": "result",
        "plan": None if plan is None else plan.to_dict(),
        "file": run.path,
        "status": run.status,
        "scenario": {"file": run.scenario_file, "sha256": run.scenario_sha256},
        "solvers": list(names),
        "generation": run.generation,
        "generations": run.generations,
        "seed": run.seed,
        "pop_size": first.get("pop_size"),
        "checkpoint_every": run.checkpoint_every,
        "problem": {
            "n_min": settings.n_min,
            "n_max": n_max,
            "threshold_m": settings.threshold_m,
            "errors": settings.errors_name,
            "snapshots": len(run.snapshot_indices),
            "haps_availability": settings.haps_availability,
            "snapshots_reselected": run.snapshots_reselected,
            "objective": settings.objective.describe(),
            "haps_clock": settings.haps_clock,
        },
        "runs": runs,
        "pareto_best_peb_m": {n: _best_per_count(r, n_max) for n, r in run.results.items()},
        "elites": {name: _elite_summary(r) for name, r in run.results.items()},
    }


_MAX_FULL_TABLE_ROWS = 16


def _table_rows(s: dict[str, Any]) -> list[int]:
    """Row indices (count - 1) of the Pareto table: every count up to n_max when that is
    short, else only the counts some front holds."""
    n_max = int(s["problem"]["n_max"])
    if n_max <= _MAX_FULL_TABLE_ROWS:
        return list(range(n_max))
    best = s["pareto_best_peb_m"].values()
    return [i for i in range(n_max) if any(column[i] is not None for column in best)]


def _value_name(problem: dict[str, Any], method_name: str) -> str:
    """What the run's values are: the average PEB (``method_name``), or the objective."""
    return method_name if problem["objective"].startswith("the method's") else "objective"


def plan_headline(plan: dict[str, Any]) -> str:
    """A plan (``Plan.to_dict()``) in one sentence: how many HAPS, from which solver, its value
    against the satellites alone's, and whether it meets tau."""
    what = _value_name({"objective": plan["objective"]}, "average PEB")
    alone, cut = plan["satellites_alone_m"], plan["reduction_percent"]
    if alone is None:
        against = " (the satellites alone: not recorded in this file)"
    elif cut is None:
        against = f" against {alone:.3f} m for the satellites alone"
    else:
        against = f" against {alone:.3f} m for the satellites alone ({cut:.1f} % lower)"
    if plan["meets_threshold"]:
        verdict = f"meets tau {plan['threshold_m']:g} m"
    elif plan["feasible"]:
        verdict = f"FLAGGED: no member reaches tau {plan['threshold_m']:g} m, the lowest shown"
    else:
        verdict = "NO FEASIBLE member: the lowest shown violates a constraint"
    member = "" if plan["index"] is None else f", Pareto member {plan['index']}"
    return (
        f"{plan['count']} HAPS ({plan['solver']}{member}): {what} {plan['objective_m']:.3f} m"
        f"{against}; {verdict}"
    )


def format_plan(plan: dict[str, Any]) -> list[str]:
    """The recommended plan (:func:`hapsmodel.results.plan.recommended_plan`'s ``to_dict``)
    as the lines a planner reads first: how many HAPS, against the satellites alone, and
    where each one flies."""
    lines = [
        f"PLAN          {plan_headline(plan)}",
        f"  {'HAPS':>4}  {'latitude':>12}  {'longitude':>13}  {'alt (m)':>8}  "
        f"{'from centre':>11}  {'bearing':>7}  {'az (deg)':>8}  {'el (deg)':>8}",
    ]
    for k, h in enumerate(plan["haps"]):
        far = "-" if h["distance_m"] is None else f"{h['distance_m'] / 1e3:.2f} km"
        bearing = "-" if h["bearing_deg"] is None else f"{h['bearing_deg']:.1f}"
        lines.append(
            f"  {k + 1:>4}  {h['lat']:>12}  {h['lon']:>13}  {h['alt_m']:>8.1f}  {far:>11}  "
            f"{bearing:>7}  {h['az_deg']:>8.2f}  {h['el_deg']:>8.2f}"
        )
    return lines


def format_result_summary(s: dict[str, Any]) -> str:
    """The text ``hapsmodel info`` and ``hapsmodel solve`` print for a :func:`result_summary`."""
    p, names, tau = s["problem"], s["solvers"], s["problem"]["threshold_m"]
    width = max(10, *(len(n) + 2 for n in names))
    lines = [*format_plan(s["plan"]), ""] if s["plan"] else []
    lines += [
        f"result        {s['file']}: {s['status']}, step {s['generation']} of "
        f"{s['generations']}",
        f"scenario      {s['scenario']['file']} (sha256 {s['scenario']['sha256'][:16]}...)",
        f"problem       {p['n_min']}..{p['n_max']} HAPS, tau {tau:g} m, {p['errors']} errors, "
        f"{p['snapshots']} snapshots"
        f"{' (worst re-selected under these errors)' if p['snapshots_reselected'] else ''}, "
        f"HAPS available by the {p['haps_availability']} rule, HAPS clock {p['haps_clock']}",
        f"objective     {p['objective']}",
        f"run           seed {s['seed']}, population {s['pop_size'] or '-'}, checkpoint every "
        f"{s['checkpoint_every']} steps",
    ]
    if s["status"] != "completed":
        lines.append(f"resume        hapsmodel solve {s['scenario']['file']} --resume {s['file']}")
    lines.append("")
    lines.append(f"{'solver':<{width}}steps  evaluations  wall time  Pareto set       status")
    for name in names:
        r = s["runs"][name]
        lines.append(
            f"{name:<{width}}{r['generation']:>5}  {r['n_evaluations']:>11}  "
            f"{r['wall_time_s']:>7.2f} s  {r['pareto_size']:>3} configurations  {r['status']}"
        )
    lines += [
        "",
        f"best {_value_name(p, 'average PEB')} (m) per HAPS count on each Pareto front (* = <= "
        f"tau {tau:g} m)",
    ]
    lines.append("HAPS" + "".join(f"{name:>{width}}" for name in names))
    for i in _table_rows(s):
        cells = []
        for name in names:
            peb_m = s["pareto_best_peb_m"][name][i]
            cells.append("- " if peb_m is None else f"{peb_m:.3f}{'*' if peb_m <= tau else ' '}")
        lines.append((f"{i + 1:>4}" + "".join(f"{c:>{width}}" for c in cells)).rstrip())
    for name in names:
        e = s["elites"][name]
        lines.append("")
        if e is None:
            lines.append(f"elite {name}: none (empty Pareto set)")
            continue
        if e["meets_threshold"]:
            verdict = f"meets tau {tau:g} m"
        elif e["feasible"]:
            verdict = f"FLAGGED: no configuration reaches tau {tau:g} m, lowest PEB shown"
        else:
            broken = ", ".join(f"{k} by {v:.6g}" for k, v in e["violated"].items())
            verdict = f"NO FEASIBLE configuration found (violates {broken}), lowest PEB shown"
        value = f"{_value_name(p, 'avg PEB')} {e['avg_peb_m']:.3f} m"
        lines.append(f"elite {name}: {e['count']} HAPS, {value}, {verdict}")
        lines += [
            f"  HAPS {k + 1}: az {h['az_deg']:7.2f} deg, el {h['el_deg']:6.2f} deg, alt "
            f"{h['alt_m']:8.1f} m"
            for k, h in enumerate(e["haps"])
        ]
    return "\n".join(lines)
