"""Receiver colours by PEB: one matplotlib colormap over the export's PEB range.

Low PEB is green, high PEB red (``RdYlGn_r``); the scale runs from the lowest to the highest
finite per-receiver PEB of the export, with and without HAPS, so every configuration and the
satellites alone share it. A receiver without a finite PEB is grey.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib as mpl
import numpy as np
from matplotlib.colors import to_hex

from hapsmodel.exports.plan import ExportPlan

__all__ = ["COLORMAP", "HAPS_RGBA", "NO_VALUE_RGBA", "PebColors", "kml_color", "rgba_255"]

COLORMAP = "RdYlGn_r"
HAPS_RGBA = (0.12, 0.47, 0.71, 1.0)
"""The HAPS markers' colour (matplotlib's tab:blue)."""
NO_VALUE_RGBA = (0.5, 0.5, 0.5, 1.0)


@dataclass(frozen=True)
class PebColors:
    """The colour scale of one export.

    Attributes
    ----------
    vmin_m, vmax_m : float
        PEB at the scale's ends.
    """

    vmin_m: float
    vmax_m: float

    @classmethod
    def of(cls, plan: ExportPlan) -> PebColors:
        """The scale over the plan's PEB range."""
        return cls(*plan.peb_range_m())

    def rgba(self, peb_m: float | None) -> tuple[float, float, float, float]:
        """RGBA in [0, 1] of a PEB (grey for None)."""
        if peb_m is None:
            return NO_VALUE_RGBA
        span = self.vmax_m - self.vmin_m
        t = 0.5 if span <= 0 else float(np.clip((peb_m - self.vmin_m) / span, 0.0, 1.0))
        r, g, b, a = mpl.colormaps[COLORMAP](t)
        return (float(r), float(g), float(b), float(a))

    def hex(self, peb_m: float | None) -> str:
        """``#rrggbb`` of a PEB (the simple-style ``marker-color``)."""
        return to_hex(self.rgba(peb_m))

    def legend(self) -> dict[str, float | str]:
        """The scale as plain values (recorded in the exports)."""
        return {"colormap": COLORMAP, "vmin_m": self.vmin_m, "vmax_m": self.vmax_m}


def rgba_255(rgba: tuple[float, float, float, float]) -> list[int]:
    """RGBA as four integers 0..255 (CZML's ``rgba``)."""
    return [round(255 * c) for c in rgba]


def kml_color(rgba: tuple[float, float, float, float]) -> str:
    """RGBA as KML's ``aabbggrr`` hex."""
    r, g, b, a = rgba_255(rgba)
    return f"{a:02x}{b:02x}{g:02x}{r:02x}"
