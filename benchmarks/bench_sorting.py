"""Benchmark: non-dominated sorting, fronts, crowding and de-duplication at population 1600.

Times :mod:`hapsmodel.solvers.sorting` against the implementations it replaced (peeling the
dense P x P x M domination tensor, ``sorting.peeled_ranks``; kept below: one bytes key per
individual, a mask per front, the numpy crowding loop) on the same random inputs in the same
run - the merged parents and children of a population of 800, two and three objectives, 20 %
infeasible - checks that the results are identical and prints medians and ratios. Run from the
repository root: ``python -m benchmarks.bench_sorting [--size 1600] [--repeats 15]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from hapsmodel.solvers import sorting


def old_fronts(ranks: NDArray) -> list[NDArray[np.int64]]:
    """The replaced fronts: one mask per rank."""
    return [np.flatnonzero(ranks == r) for r in range(int(ranks.max()) + 1)]


def old_crowding(F: NDArray) -> NDArray[np.float64]:
    """The replaced crowding distance of one front (numpy, one pass per objective)."""
    d = np.zeros(len(F))
    if len(F) <= 2:
        return np.full(len(F), np.inf)
    for f in F.T:
        span = f.max() - f.min()
        if not span > 0.0:
            continue
        order = np.argsort(f, kind="stable")
        fs = f[order]
        d[order[1:-1]] += (fs[2:] - fs[:-2]) / span
        d[order[[0, -1]]] = np.inf
    return d


def old_unique_mask(F: NDArray, X: NDArray, counts: NDArray) -> NDArray[np.bool_]:
    """The replaced de-duplication: a set of bytes keys built per individual."""
    seen: set[bytes] = set()
    mask = np.zeros(len(counts), dtype=bool)
    for i, n in enumerate(counts):
        rows = np.round(X[i][:n], 9) + 0.0
        rows = rows[np.lexsort(rows.T[::-1])] if n else rows
        key = np.int64(n).tobytes() + (np.round(F[i], 9) + 0.0).tobytes() + rows.tobytes()
        if key not in seen:
            seen.add(key)
            mask[i] = True
    return mask


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` in milliseconds (one untimed warm-up call first)."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def report(label: str, old: Callable[[], object], new: Callable[[], object], repeats: int) -> None:
    """Print the old and new medians of one operation and their ratio."""
    old_ms, new_ms = median_ms(old, repeats), median_ms(new, repeats)
    print(f"{label:<34} old {old_ms:9.3f} ms   new {new_ms:7.3f} ms   {old_ms / new_ms:7.1f}x")


def population(size: int, n_obj: int, rng: np.random.Generator) -> tuple[NDArray, ...]:
    """Random objectives, violations (20 % infeasible, some tied) and NaN-padded blocks (up to
    8 x 3); one individual in ten repeats another with its blocks in reverse order."""
    F = rng.random((size, n_obj))
    CV = np.where(rng.random(size) < 0.2, rng.integers(1, 50, size) / 10.0, 0.0)
    counts = rng.integers(1, 9, size)
    X = rng.random((size, 8, 3))
    for src, dst in rng.integers(0, size, (size // 10, 2)):
        F[dst], counts[dst] = F[src], counts[src]
        X[dst, : counts[src]] = X[src, : counts[src]][::-1]
    X[np.arange(8) >= counts[:, None]] = np.nan
    return F, CV, X, counts


def bench_case(size: int, n_obj: int, repeats: int, rng: np.random.Generator) -> None:
    """Check and time every operation on one random population."""
    F, CV, X, counts = population(size, n_obj, rng)
    ranks = sorting.fast_non_dominated_sort(F, CV)
    members = sorting.fronts(ranks)
    uniq = sorting.unique_mask(F, X, counts)
    same = (
        np.array_equal(ranks, sorting.peeled_ranks(F, CV))
        and all(map(np.array_equal, members, old_fronts(ranks)))
        and all(
            sorting.crowding_distance(F[m]).tobytes() == old_crowding(F[m]).tobytes()
            for m in members
        )
        and np.array_equal(uniq, old_unique_mask(F, X, counts))
    )
    print(
        f"P = {size}, M = {n_obj}: {len(members)} fronts, {int((~uniq).sum())} duplicates; "
        f"results identical to the old code: {same}"
    )
    report(
        "fast_non_dominated_sort",
        lambda: sorting.peeled_ranks(F, CV),
        lambda: sorting.fast_non_dominated_sort(F, CV),
        repeats,
    )
    report("fronts", lambda: old_fronts(ranks), lambda: sorting.fronts(ranks), repeats)
    report(
        "crowding_distance (every front)",
        lambda: [old_crowding(F[m]) for m in members],
        lambda: [sorting.crowding_distance(F[m]) for m in members],
        repeats,
    )
    report(
        "unique_mask",
        lambda: old_unique_mask(F, X, counts),
        lambda: sorting.unique_mask(F, X, counts),
        repeats,
    )


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1600, help="merged population size")
    parser.add_argument("--repeats", type=int, default=15, help="timed repeats (median)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for n_obj in (2, 3):
        bench_case(args.size, n_obj, args.repeats, rng)


if __name__ == "__main__":
    main()
