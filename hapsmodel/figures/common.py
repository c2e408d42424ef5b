"""What every figure shares: a new Agg-only Figure, the colour of each solver, PNG bytes.

Figures are built on :class:`matplotlib.figure.Figure` directly, never through
``matplotlib.pyplot``: no global state, no display, safe to make from several threads.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["PNG_DPI", "colour", "new_figure", "no_data", "png_bytes", "polar_sky"]

PNG_DPI = 110
"""Resolution of the report's PNGs (a 9 x 5 in figure is 990 x 550 pixels)."""

_PALETTE = (
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
    "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f",
)  # fmt: skip


def new_figure(width_in: float = 9.0, height_in: float = 5.0) -> Figure:
    """A new Figure with an Agg canvas and constrained layout."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def colour(index: int) -> str:
    """The colour of the ``index``-th solver (cycling through ten)."""
    return _PALETTE[index % len(_PALETTE)]


def png_bytes(fig: Figure, dpi: int = PNG_DPI) -> bytes:
    """The figure as PNG bytes (white background)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, facecolor="white")
    return buffer.getvalue()


def no_data(ax: Axes, text: str) -> None:
    """Say in an empty panel why it is empty."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def polar_sky(
    ax: Axes, mask_deg: float | None = None, rings_deg: Sequence[float] = (30, 60)
) -> None:
    """Make a polar Axes a skyplot: north up, azimuth clockwise, zenith at the centre (radius
    = 90 deg - elevation), the elevation mask drawn as a dashed circle."""
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_rlim(0, 90)
    ax.set_rticks([90 - r for r in rings_deg])
    ax.set_yticklabels([f"{r:g}°" for r in rings_deg], fontsize=7, color="0.4")
    ax.set_xticks(np.radians(np.arange(0, 360, 45)))
    ax.set_xticklabels(["N", "NE", "E", "SE", "S", "SW", "W", "NW"], fontsize=8)
    if mask_deg is not None:
        theta = np.linspace(0, 2 * np.pi, 181)
        ax.plot(theta, np.full_like(theta, 90 - mask_deg), "k--", lw=0.8, label="mask")
