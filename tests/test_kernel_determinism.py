"""The objective's value never depends on which code path LLVM takes at run time.

LLVM guards each vectorized loop with run-time overlap checks of its arrays' addresses and
falls back to a scalar copy of the loop when they fail. The two copies give the same bits
only if the compiler may not reassociate the loop's sums; a kernel that allowed it returned,
for the same population, one of two values depending on where its scratch arrays happened to
lie in the heap (a resumed toy run diverged in a full test session, never alone). This
compares the values in this process with those of a build whose loops are never vectorized
(``NUMBA_LOOP_VECTORIZE=0``, its own cache): every value must agree bit for bit.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import hapsmodel as hm
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.search import HapsSearchProblem

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"

_VALUES = """
import sys
import numpy as np
import hapsmodel as hm
from hapsmodel.scenario.scenario import Scenario
from hapsmodel.solvers.first_population import initial_population
from hapsmodel.solvers.search import HapsSearchProblem

problem = hm.PlacementProblem(Scenario.load(sys.argv[1]))
search = HapsSearchProblem(problem)
X, counts = initial_population(search, 24, 4)
F, _ = search.evaluate(X, counts)
configurations = [problem.haps_at([0.0, 150.0, 260.0][:n], [70.0, 25.0, 12.0][:n],
                                  [20e3, 19e3, 21e3][:n]) for n in (1, 2, 3)]
_, each = problem.avg_peb(configurations, per_receiver=True)
np.save(sys.argv[2], np.concatenate([F[:, 0], np.ravel(each)]))
"""


def _values(problem: hm.PlacementProblem) -> np.ndarray:
    """The subprocess's values, computed here."""
    search = HapsSearchProblem(problem)
    X, counts = initial_population(search, 24, 4)
    F, _ = search.evaluate(X, counts)
    configurations = [problem.haps_at([0.0, 150.0, 260.0][:n], [70.0, 25.0, 12.0][:n],
                                      [20e3, 19e3, 21e3][:n]) for n in (1, 2, 3)]  # fmt: skip
    _, each = problem.avg_peb(configurations, per_receiver=True)
    return np.concatenate([F[:, 0], np.ravel(each)])


def test_scalar_and_vectorized_builds_give_the_same_bits(tmp_path: Path) -> None:
    here = _values(hm.PlacementProblem(Scenario.load(DEMO_H5)))
    script = tmp_path / "values.py"
    script.write_text(_VALUES)
    env = os.environ | {"NUMBA_LOOP_VECTORIZE": "0", "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    out = subprocess.run(
        [sys.executable, str(script), str(DEMO_H5), str(tmp_path / "scalar.npy")],
        env=env, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    scalar = np.load(tmp_path / "scalar.npy")
    assert np.isfinite(here).all() and here.size == 24 + 3 * 10 * 414  # means, per receiver
    np.testing.assert_array_equal(here, scalar)
