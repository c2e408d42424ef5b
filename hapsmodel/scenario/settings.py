"""The problem settings a scenario records (the method's defaults)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Settings"]


@dataclass(frozen=True)
class Settings:
    """Problem settings recorded with a scenario (the method's defaults)."""

    elevation_mask_deg: float = 10.0
    skyline_threshold_deg: float = 50.0
    alt_min_m: float = 18_000.0
    alt_max_m: float = 22_000.0
    n_min: int = 1
    n_max: int = 8
    peb_threshold_m: float = 18.0
    n_worst: int = 10
