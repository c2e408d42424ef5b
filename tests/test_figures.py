"""The figure functions from Python: they return Figures whose drawn data are the inputs' (and
the problem's) numbers, the overlap rule of the skyplots, and the page converter of the report."""

from __future__ import annotations

import ast
import base64
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from hapsmodel import figures
from hapsmodel.exceptions import InvalidInputError
from hapsmodel.figures.sky import overlaps
from hapsmodel.model.day import day_statistics
from hapsmodel.model.problem import PlacementProblem
from hapsmodel.reporting.html import report_html

FIGURES_DIR = Path(__file__).resolve().parents[1] / "hapsmodel" / "figures"


def _spread(median: float, lo: float, hi: float) -> dict[str, float]:
    return {"median": median, "min": lo, "max": hi, "seeds": 3}


def _summary() -> dict:
    """A comparison summary entry of two solvers over counts 1..3 (greedy lacks count 2)."""
    metrics = ("avg_peb_m", "day_mean_reduction_pct", "day_std_reduction_pct",
               "day_rms_reduction_pct", "day_cv_reduction_pct")  # fmt: skip

    def counts(pebs: dict[int, float]) -> dict[int, dict]:
        value = {m: (lambda v, m=m: v if m == "avg_peb_m" else 100.0 - v) for m in metrics}
        return {n: {m: _spread(value[m](v), value[m](v) - 1, value[m](v) + 2) for m in metrics}
                for n, v in pebs.items()}  # fmt: skip

    return {
        "scenario": "demo", "errors": "baseline", "n_min": 1, "n_max": 3, "threshold_m": 18.0,
        "snapshots": 10, "epochs": 97, "sat_only": {"avg_peb_m": 68.9},
        "solvers": [
            {"solver": "asdnsga2", "dth": 0.5, "counts": counts({1: 41.0, 2: 27.5, 3: 22.4})},
            {"solver": "greedy", "dth": None, "counts": counts({1: 43.5, 3: 23.9})},
        ],
    }  # fmt: skip


def test_pareto_fronts_draw_the_medians_with_their_spread() -> None:
    fig = figures.pareto_fronts(_summary())
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    first, second = ax.containers[:2]
    assert np.allclose(first.lines[0].get_ydata(), [41.0, 27.5, 22.4])
    assert np.allclose(second.lines[0].get_ydata(), [43.5, 23.9])
    assert np.allclose(np.round(second.lines[0].get_xdata()), [1, 3])
    levels = sorted(line.get_ydata()[0] for line in ax.lines if list(line.get_xdata()) == [0, 1])
    assert levels == [18.0, 68.9]  # tau and the satellites alone
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["satellites alone (68.9 m)", "tau (18 m)", "asdnsga2 dth 0.5", "greedy"]


def test_reduction_bars_show_each_metric_per_count() -> None:
    fig = figures.reduction_bars(_summary())
    heights = [[round(p.get_height(), 6) for p in c] for c in fig.axes[0].containers
               if hasattr(c, "patches")]  # fmt: skip
    assert heights == [[59.0, 72.5, 77.6], [56.5, 76.1]]


def test_overlaps_are_within_the_angle_only() -> None:
    az_deg = np.array([10.0, 11.0, 200.0, 0.0])
    el_deg = np.array([30.0, 30.0, 30.0, 89.5])
    # 1 deg of azimuth at 30 deg elevation is 0.866 deg of arc; near the zenith azimuth hardly
    # matters, so HAPS 4 is 60 deg from HAPS 1 and 2
    assert overlaps(az_deg, el_deg, 2.0).tolist() == [True, True, False, False]
    assert overlaps(az_deg, el_deg, 0.8).tolist() == [False, False, False, False]
    assert overlaps(np.array([5.0]), np.array([40.0]), 2.0).tolist() == [False]


def test_skyplots_ring_overlapping_haps() -> None:
    sky = {"a": {2: ([10.0, 200.0], [30.0, 40.0])}, "b": {2: ([11.0, 90.0], [30.0, 50.0])}}
    fig = figures.configuration_skyplots(sky, [2], mask_deg=10.0)
    rings = [c for c in fig.axes[0].collections if c.get_label().startswith("overlap")]
    assert len(rings) == 1
    radius = np.sort(rings[0].get_offsets()[:, 1])
    assert np.allclose(radius, [60.0, 60.0])  # both HAPS at el 30 deg, 90 - 30


def test_history_figures_plot_the_history() -> None:
    history = [
        {"generation": g, "runtime_s": 0.5 * g, "best_by_count": {2: 30.0 - g},
         "elite_count": 2, "elite_peb_m": 30.0 - g, "elite_gdop": 2.0}
        for g in (1, 2, 3)
    ]  # fmt: skip
    line = figures.runtime_history({"s": history}).axes[0].lines[0]
    assert line.get_ydata().tolist() == [0.5, 1.0, 1.5]
    conv = figures.convergence({"s": history}, [2, 3], threshold_m=18.0)
    assert conv.axes[0].lines[0].get_ydata().tolist() == [29.0, 28.0, 27.0]
    assert np.isnan(conv.axes[1].lines[0].get_ydata()).all()  # no 3-HAPS member


def test_no_module_uses_pyplot() -> None:
    for path in FIGURES_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not [n for n in names if "pyplot" in n], path.name


def test_page_embeds_images_and_escapes_text() -> None:
    png = b"\x89PNG fake bytes"
    text = "# T <1>\n\n![a fig](a.png)\n\n| x | y |\n|---|---|\n| 1 | `c` |\n\n* **b** item\n"
    page = report_html(text, {"a.png": png})
    assert "<h1>T &lt;1&gt;</h1>" in page
    assert f'src="data:image/png;base64,{base64.b64encode(png).decode()}"' in page
    assert "<th>x</th><th>y</th>" in page and "<td><code>c</code></td>" in page
    assert "<li><strong>b</strong> item</li>" in page


def test_scenario_figures_draw_the_problems_numbers(demo) -> None:
    problem = PlacementProblem(demo, n_min=1, n_max=4)
    haps_ecef_m = problem.haps_at([0.0, 120.0, 240.0], [40.0] * 3, [20e3] * 3)
    sat_m, haps_m = figures.receiver_peb_m(problem, [np.zeros((0, 3)), haps_ecef_m])
    assert sat_m.shape == haps_m.shape == (int(demo.roi.sum()),)
    # the average of the per-receiver means is the objective
    expected = problem.avg_peb([np.zeros((0, 3)), haps_ecef_m])
    assert np.allclose([sat_m.mean(), haps_m.mean()], expected, rtol=1e-12)
    assert np.all(haps_m < sat_m)
    left, right = figures.peb_maps(demo, problem, haps_ecef_m).axes[:2]
    assert np.allclose(left.collections[0].get_array(), haps_m)
    assert np.allclose(right.collections[0].get_array(), 100 * (1 - haps_m / sat_m))
    day = figures.day_curves(problem, {"mine": haps_ecef_m}).axes[0]
    sat_day = day_statistics(problem, np.zeros((0, 3))).per_epoch_m
    assert day.lines[0].get_ydata().size == demo.epochs_unix_s.size == 97
    assert np.allclose(day.lines[0].get_ydata(), sat_day)
    marked = day.collections[0].get_offsets()[:, 1]
    assert np.allclose(marked, sat_day[problem.snapshot_indices])
    city = figures.city_map(demo).axes[0]
    assert [len(c.get_offsets()) for c in city.collections[1:3]] == [2397 - 414, 414]


def test_skyline_skyplots_draw_one_curve_per_variant_and_site() -> None:
    flat = np.zeros(360)
    raised = flat.copy()
    raised[80:120] = 40.0
    fig = figures.skyline_skyplots(
        {"A": {"buildings": flat, "with bridges": raised}, "B": {"buildings": raised}}
    )
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    curve = fig.axes[0].lines[-1]
    np.testing.assert_allclose(curve.get_ydata()[:-1], 90.0 - raised)  # radius = 90 - el
    assert curve.get_ydata()[-1] == curve.get_ydata()[0]  # the curve closes at north
    assert [line.get_label() for line in fig.axes[0].lines] == ["buildings", "with bridges"]
    with pytest.raises(InvalidInputError, match="at least one receiver"):
        figures.skyline_skyplots({})


def test_the_reduction_scale_is_fitted_to_the_data() -> None:
    """Reductions of 71..78 % spread over the whole scale (not one shade of a 0..78 % one);
    a loss somewhere gives a diverging scale centred on 0."""
    from hapsmodel.figures.maps import _reduction_colours

    gains = np.linspace(71.0, 78.0, 200)
    scale = _reduction_colours(gains)
    low, top = np.percentile(gains, (2, 98))
    assert scale["cmap"] == "Greens" and scale["norm"].vmax == top
    assert 0.0 < scale["norm"].vmin < low and scale["norm"](low) > 0.2  # light, not white
    assert np.ptp(scale["norm"](gains)) > 0.7  # the data use most of the scale
    mixed = _reduction_colours(np.linspace(-20.0, 60.0, 200))
    assert mixed["cmap"] == "RdYlGn" and mixed["norm"].vcenter == 0.0
