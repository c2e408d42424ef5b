"""Shared test fixtures: the location of the real data sets in ``../shared/data``.

Tests that use the real data skip with a reason when ``../shared/data`` is absent - unless the
environment variable ``HAPSMODEL_REQUIRE_DATA`` is set (CI sets it), in which case they fail:
a CI run must never pass with its real-data tests silently skipped.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hapsmodel.scenario.scenario import Scenario

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ``../shared/data`` folder beside the repository; skips the test when it is absent
    (fails instead when ``HAPSMODEL_REQUIRE_DATA`` is set)."""
    if not SHARED_DATA.is_dir():
        reason = f"real data folder {SHARED_DATA} is absent (clone the repo beside shared/)"
        if os.environ.get("HAPSMODEL_REQUIRE_DATA"):
            pytest.fail(f"{reason}; HAPSMODEL_REQUIRE_DATA is set, so this is an error")
        pytest.skip(reason)
    return SHARED_DATA


@pytest.fixture(scope="module")
def demo() -> Scenario:
    """The embedded default scenario, ``scenarios/demo.h5`` (test modules may override it)."""
    return Scenario.load(DEMO_H5)
