"""Benchmark: the SDP relaxation on Wall Street at its default settings, count by count.

Builds the Wall Street scenario (``../shared/data``) and runs the ``sdp`` solver with its
defaults (15 deg x 10 deg x 4 km grid: 384 candidates; 40 representative receivers x 10
snapshots: 400 LMI blocks; Clarabel): the time to build the reduced design and compile the
program (once), then per count the conic solve, the rounding and polish, the relaxed optimum
(mean squared PEB on the reduced data) and the rounded configuration's true average PEB, and
the total against the goal (<= 60 s for all counts). For reference it prints, from the same
run, the time of one evaluation of the exact objective (a population of 100).

Run from the repository root: ``python -m benchmarks.bench_sdp`` (``--solver SCS`` for the
alternative conic solver).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks._shared_data import shared_data
from hapsmodel import PlacementProblem
from hapsmodel.scenario.build import build_scenario
from hapsmodel.scenario.spec import load_spec
from hapsmodel.solvers.sdp import Sdp, SdpOptions
from hapsmodel.solvers.search import HapsSearchProblem

SPEC = Path(__file__).resolve().parents[1] / "scenarios" / "wallstreet.toml"
GOAL_S = 60.0


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="CLARABEL", help="conic solver (CLARABEL or SCS)")
    parser.add_argument("--receivers", type=int, default=40, help="representative receivers")
    args = parser.parse_args()
    shared_data()
    prob = PlacementProblem(build_scenario(load_spec(SPEC)))
    solver = Sdp(
        HapsSearchProblem(prob), SdpOptions(conic_solver=args.solver, receivers=args.receivers)
    )
    solver.initialize()
    t0 = time.perf_counter()
    data, _ = solver.design
    compile_s = time.perf_counter() - t0
    print(
        f"Wall Street: {len(solver.candidates_m)} candidates, {len(data.cell_weight)} "
        f"receiver-snapshot blocks, {args.solver}; design + compile {compile_s:.1f} s"
    )
    total = compile_s
    while not solver.finished:
        t0 = time.perf_counter()
        solver.step()
        step_s = time.perf_counter() - t0
        total += step_s
        notes = solver.step_notes()
        relaxed, rounded = notes["relaxed_mean_sq_peb_m2"], notes["rounded_mean_sq_peb_m2"]
        print(
            f"N = {int(solver.counts[-1])}: conic solve {notes['sdp_solve_s']:.1f} s, step "
            f"{step_s:.1f} s; relaxed {relaxed:.1f} m^2, rounded {rounded:.1f} m^2 (reduced "
            f"data); true average PEB {solver.F[-1, 0]:.3f} m"
        )
    population = [solver.candidates_m[:k] for k in np.resize(np.arange(1, 9), 100)]
    prob.avg_peb(population)
    t0 = time.perf_counter()
    prob.avg_peb(population)
    evaluate_s = time.perf_counter() - t0
    print(f"total {total:.1f} s for every count (goal <= {GOAL_S:.0f} s); one exact evaluation "
          f"of 100 configurations: {evaluate_s * 1e3:.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
