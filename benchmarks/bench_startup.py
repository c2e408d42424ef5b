"""Benchmark: CLI start-up time and the numba compile cost of a first ``hapsmodel solve``.

Everything runs in fresh subprocesses of this interpreter, from the repository root:

* **start-up** - median wall time of ``python -m hapsmodel --version``, ``--help``,
  ``solve --help``, commands that fail on bad input (``solve nosuch.h5``, ``info nosuch.h5``),
  ``python -c "import hapsmodel"`` and, as floors, ``python -c pass`` and
  ``python -c "import numba"``; then one ``python -X importtime -m hapsmodel --version`` and
  one of ``solve nosuch.h5``, summarized per third-party package (cumulative time of its first
  import, its own modules' time, and the hapsmodel file and line that imports it);
* **cold / warm solve** - a small ``hapsmodel solve scenarios/demo.h5 --generations N
  --pop-size P`` with a fresh, empty ``NUMBA_CACHE_DIR`` in a temporary folder (cold: every
  kernel compiles) and again with the same cache (warm: kernels load from it), and their ratio;
  ``--readme`` adds the README's default solve (population 100, 200 generations) the same way;
* **``--profile``** - the cold and warm runs go through an instrumented driver that wraps
  ``numba.core.dispatcher.Dispatcher.compile``: per dispatcher the compile time (inclusive of
  the kernels and numba library helpers it pulls in, and exclusive), the LLVM share, the
  signatures it gets, whether it hit or missed the cache; the kernels with ``parallel=True``;
  and any kernel that still compiles on the warm run (a bug: its reason is guessed from the
  dispatcher - no ``cache=True``, a closure, object mode, or a signature the cold run never saw).

Run from the repository root: ``python -m benchmarks.bench_startup`` (``--profile``,
``--readme``; ``--smoke`` for a run under a minute: one start-up run, a tiny solve, profiled).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.h5"
_CHILD_FLAG = "--child-profile"
_GOAL_S = 1.0  # start-up goal of a command that needs no kernel

# --------------------------------------------------------------------------- subprocesses


def _cpu_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _checked(cmd: list[str], env: dict[str, str], code: int = 0) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + system, the child's) of one run, and its stderr."""
    cpu0, t0 = _cpu_children(), time.perf_counter()
    out = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - cpu0
    if out.returncode != code:
        sys.exit(
            f"{' '.join(cmd)} exited {out.returncode} (expected {code}):\n{out.stderr[-2000:]}"
        )
    return wall, cpu, out.stderr


def _env(cache_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(cache_dir)
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


# --------------------------------------------------------------------------- start-up


def startup(runs: int, env: dict[str, str]) -> dict[str, float]:
    """Median wall time of each start-up command over ``runs`` fresh processes."""
    py = sys.executable
    commands = [
        ("python -c pass (interpreter floor)", [py, "-c", "pass"], 0),
        ('python -c "import numba" (floor of a kernel module)', [py, "-c", "import numba"], 0),
        ('python -c "import hapsmodel"', [py, "-c", "import hapsmodel"], 0),
        ("python -m hapsmodel --version", [py, "-m", "hapsmodel", "--version"], 0),
        ("python -m hapsmodel --help", [py, "-m", "hapsmodel", "--help"], 0),
        ("python -m hapsmodel solve --help", [py, "-m", "hapsmodel", "solve", "--help"], 0),
        ("python -m hapsmodel solve nosuch.h5 (bad input)", [py, "-m", "hapsmodel", "solve",
                                                              "nosuch.h5"], 2),
        ("python -m hapsmodel info nosuch.h5 (bad input)", [py, "-m", "hapsmodel", "info",
                                                             "nosuch.h5"], 2),
    ]  # fmt: skip
    medians = {}
    print(f"start-up, median of {runs} fresh process(es) (goal < {_GOAL_S:.0f} s without kernels):")
    for label, cmd, code in commands:
        measured = [_checked(cmd, env, code)[:2] for _ in range(runs)]
        times = [wall for wall, _ in measured]
        medians[label] = statistics.median(times)
        cpu = statistics.median(c for _, c in measured)
        spread = f", min {min(times):.3f}, max {max(times):.3f}" if runs > 1 else ""
        print(f"  {label:<52} {medians[label]:7.3f} s (CPU {cpu:.3f} s{spread})")
    version = medians["python -m hapsmodel --version"]
    floor = medians["python -c pass (interpreter floor)"]
    print(f"ratio --version / interpreter floor : {version / floor:8.1f}x")
    print(f"ratio --version / goal {_GOAL_S:.0f} s          : {version / _GOAL_S:8.2f}x")
    return medians


# --------------------------------------------------------------------------- import time


def _parse_importtime(text: str) -> list[dict[str, Any]]:
    """Rows of ``-X importtime`` (post-order) with each row's parent index."""
    rows: list[dict[str, Any]] = []
    for line in text.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", line)
        if m:
            rows.append(
                {"self": int(m[1]) / 1e6, "cum": int(m[2]) / 1e6, "depth": len(m[3]),
                 "name": m[4], "parent": None}
            )  # fmt: skip
    pending: list[int] = []
    for i, row in enumerate(rows):
        while pending and rows[pending[-1]]["depth"] > row["depth"]:
            rows[pending.pop()]["parent"] = i
        pending.append(i)
    return rows


def _module_file(module: str) -> Path | None:
    """The source file of a hapsmodel module in this checkout (``solvers/`` for the solvers)."""
    parts = module.split(".")
    if parts[:2] == ["hapsmodel", "solvers"]:
        base, rest = REPO / "solvers", parts[2:]
    elif parts[0] == "hapsmodel":
        base, rest = REPO / "hapsmodel", parts[1:]
    else:
        return None
    path = base.joinpath(*rest)
    for candidate in (path.with_suffix(".py") if rest else None, path / "__init__.py"):
        if candidate is not None and candidate.is_file():
            return candidate
    return None


def _import_line(importer: str, package: str) -> str:
    path = _module_file(importer)
    if path is None:
        return importer
    pattern = re.compile(rf"^\s*(import|from)\s+{re.escape(package)}\b")
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if pattern.match(line):
            return f"{path.relative_to(REPO)}:{number}"
    return str(path.relative_to(REPO))


def import_breakdown(env: dict[str, str], top: int, argv: list[str], code: int) -> None:
    """One ``python -X importtime -m hapsmodel ARGV``, summarized."""
    *_, err = _checked([sys.executable, "-X", "importtime", "-m", "hapsmodel", *argv], env, code)
    rows = _parse_importtime(err)
    total = sum(r["self"] for r in rows)
    own: dict[str, float] = defaultdict(float)
    for r in rows:
        own[r["name"].split(".")[0]] += r["self"]
    entries: dict[str, dict[str, Any]] = {}
    for r in rows:
        package = r["name"].split(".")[0]
        parent = rows[r["parent"]]["name"] if r["parent"] is not None else None
        if package == "hapsmodel" or (parent is not None and parent.split(".")[0] == package):
            continue
        if parent is None or not parent.startswith("hapsmodel"):
            continue  # interpreter start-up, or pulled in by another third-party package
        entry = entries.setdefault(package, {"cum": 0.0, "first": (r["name"], parent)})
        entry["cum"] += r["cum"]
    print(
        f"import time (python -X importtime -m hapsmodel {' '.join(argv)}): {total:.3f} s of "
        f"module execution, {own['hapsmodel']:.3f} s in hapsmodel's own modules"
    )
    print(f"  {'package':<16}{'cumulative':>11}{'own':>8}   first imported by")
    for package, entry in sorted(entries.items(), key=lambda kv: -kv[1]["cum"])[:top]:
        module, parent = entry["first"]
        where = _import_line(parent, package)
        print(f"  {package:<16}{entry['cum']:10.3f}s{own[package]:7.3f}s   {where} ({module})")
    print("  hapsmodel modules with the largest cumulative import time:")
    ranked = sorted((r for r in rows if r["name"].startswith("hapsmodel")), key=lambda r: -r["cum"])
    for r in ranked[:top]:
        path = _module_file(r["name"])
        print(
            f"    {r['cum']:7.3f} s  {r['name']}" + (f" ({path.relative_to(REPO)})" if path else "")
        )


# --------------------------------------------------------------------------- instrumented child


def _child(out_path: str, argv: list[str]) -> None:
    """Run the CLI in this process with ``Dispatcher.compile`` wrapped; write what it saw."""
    t_start = time.perf_counter()
    from numba.core import dispatcher, sigutils

    original = dispatcher.Dispatcher.compile
    local = threading.local()
    records: list[dict[str, Any]] = []

    def compile_and_record(self: Any, sig: Any) -> Any:
        stack = local.__dict__.setdefault("stack", [])
        name = f"{self.py_func.__module__}.{self.py_func.__qualname__}"
        hits, misses = sum(self._cache_hits.values()), sum(self._cache_misses.values())
        frame = {"children": 0.0, "name": name}
        stack.append(frame)
        t0, cpu0 = time.perf_counter(), time.process_time()
        try:
            return original(self, sig)
        finally:
            seconds, cpu = time.perf_counter() - t0, time.process_time() - cpu0
            stack.pop()
            if stack:
                stack[-1]["children"] += seconds
            missed = sum(self._cache_misses.values()) > misses
            hit = sum(self._cache_hits.values()) > hits
            outcome = "miss" if missed else "hit" if hit else ""
            if outcome:
                args = sigutils.normalize_signature(sig)[0]
                overload = self.overloads.get(tuple(args))
                metadata = getattr(overload, "metadata", None) or {}
                code = self.py_func.__code__
                records.append({
                    "name": name, "sig": str(tuple(args)), "outcome": outcome,
                    "incl": seconds, "excl": seconds - frame["children"], "cpu": cpu,
                    "llvm": metadata.get("timers", {}).get("llvm_lock", 0.0),
                    "parent": stack[-1]["name"] if stack else None,
                    "root": stack[0]["name"] if stack else None,
                    "cache": type(self._cache).__name__,
                    "parallel": bool(self.targetoptions.get("parallel")),
                    "closure": bool(self.py_func.__closure__),
                    "objectmode": bool(getattr(overload, "objectmode", False)),
                    "where": f"{code.co_filename}:{code.co_firstlineno}",
                    "t": t0 - t_start,
                })  # fmt: skip

    dispatcher.Dispatcher.compile = compile_and_record
    t0 = time.perf_counter()
    import hapsmodel.cli

    import_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    code: Any = 0
    try:
        hapsmodel.cli.main(argv)
    except SystemExit as err:
        code = err.code
    main_s = time.perf_counter() - t0
    kernels = {}
    for module_name, module in list(sys.modules.items()):
        if not module_name.startswith("hapsmodel") or module is None:
            continue
        for value in list(vars(module).values()):
            if isinstance(value, dispatcher.Dispatcher) and value.py_func.__module__ == module_name:
                fn = value.py_func
                kernels[f"{module_name}.{fn.__qualname__}"] = {
                    "where": f"{fn.__code__.co_filename}:{fn.__code__.co_firstlineno}",
                    "parallel": bool(value.targetoptions.get("parallel")),
                    "inline": value.targetoptions.get("inline", "never") == "always",
                    "cache": type(value._cache).__name__,
                    "signatures": [str(s) for s in value.signatures],
                }
    Path(out_path).write_text(
        json.dumps({"records": records, "kernels": kernels, "import_s": import_s,
                    "main_s": main_s, "child_s": time.perf_counter() - t_start, "code": code}),
        encoding="utf-8",
    )  # fmt: skip


# --------------------------------------------------------------------------- cold / warm solve


def _solve(
    label: str, solve_args: list[str], tmp: Path, warm_runs: int, profile: bool
) -> dict[str, Any]:
    """Cold (fresh NUMBA_CACHE_DIR) then warm (same cache) runs of one solve."""
    cache = Path(tempfile.mkdtemp(prefix="numba_cache_", dir=tmp))
    env = _env(cache)
    output = tmp / f"{label.split()[0]}_result.h5"
    argv = ["solve", str(DEMO), *solve_args, "-o", str(output), "--overwrite"]
    if profile:
        cmd = [sys.executable, "-m", "benchmarks.bench_startup", _CHILD_FLAG]
    else:
        cmd = [sys.executable, "-m", "hapsmodel"]
    runs = []
    for i in range(1 + warm_runs):
        report = tmp / f"profile_{label.split()[0]}_{i}.json"
        full = [*cmd, str(report), "--", *argv] if profile else [*cmd, *argv]
        seconds, cpu, _ = _checked(full, env)
        runs.append((seconds, cpu, json.loads(report.read_text()) if profile else None))
    cold_s, cold_cpu, cold = runs[0]
    warm_s = statistics.median(s for s, _, _ in runs[1:])
    warm_cpu = statistics.median(c for _, c, _ in runs[1:])
    n_cached = sum(1 for _ in cache.rglob("*.nbi"))
    size_mb = sum(p.stat().st_size for p in cache.rglob("*") if p.is_file()) / 1e6
    print(f"{label}: hapsmodel {' '.join(argv[:2])} {' '.join(solve_args)}".rstrip())
    print(f"  cold (empty NUMBA_CACHE_DIR)  : {cold_s:7.2f} s (CPU {cold_cpu:.2f} s)")
    print(f"  warm (median of {warm_runs})          : {warm_s:7.2f} s (CPU {warm_cpu:.2f} s)")
    print(f"  first-run extra (cold - warm) : {cold_s - warm_s:7.2f} s")
    print(f"  cache: {n_cached} index files, {size_mb:.1f} MB")
    print(f"  cold / warm: {cold_s / warm_s:.2f}x (goal <= 2x)")
    return {"cold_s": cold_s, "warm_s": warm_s, "cold": cold, "warm": runs[-1][2]}


def _short(name: str) -> str:
    return name.removeprefix("hapsmodel.")


def _rel(where: str) -> str:
    path, _, line = where.rpartition(":")
    try:
        return f"{Path(path).resolve().relative_to(REPO)}:{line}"
    except ValueError:
        return where


def _parallel_kernels() -> list[tuple[str, str]]:
    """(module.function, file:decorator line) of every ``@numba.njit(parallel=True)`` kernel
    in ``hapsmodel/`` and ``solvers/``, read from the source (loaded or not)."""
    found = []
    for root, package in (
        (REPO / "hapsmodel", "hapsmodel"),
        (REPO / "solvers", "hapsmodel.solvers"),
    ):
        for path in sorted(root.rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            module = ".".join([package, *(parts[:-1] if parts[-1] == "__init__" else parts)])
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not isinstance(node, ast.FunctionDef):
                    continue
                for deco in node.decorator_list:
                    parallel = isinstance(deco, ast.Call) and any(
                        k.arg == "parallel" and getattr(k.value, "value", None) is True
                        for k in deco.keywords
                    )
                    if parallel:
                        where = f"{path.relative_to(REPO)}:{deco.lineno}"
                        found.append((f"{module}.{node.name}", where))
    return found


def _category(name: str) -> str:
    if name.startswith("hapsmodel"):
        return "kernels"
    words = ("unicode", "repr", "str_generic", "integer_str", "shape_context", "attr")
    return "messages" if any(w in name for w in words) else "library"


def profile_report(result: dict[str, Any], top: int) -> None:
    """The cold run broken down by dispatcher; the warm run's cache hits and misses."""
    cold, warm = result["cold"], result["warm"]
    recs = cold["records"]
    compile_s = sum(r["incl"] for r in recs if r["parent"] is None)
    compile_cpu = sum(r["cpu"] for r in recs if r["parent"] is None)
    rest = cold["main_s"] - compile_s
    print(
        f"  cold run: {result['cold_s']:.2f} s = interpreter + driver "
        f"{result['cold_s'] - cold['child_s']:.2f} s + import hapsmodel.cli "
        f"{cold['import_s']:.2f} s + numba compile {compile_s:.2f} s (CPU {compile_cpu:.2f} s) "
        f"+ the rest (scenario, solve, files) {rest:.2f} s"
    )
    load_s = sum(r["incl"] for r in warm["records"] if r["parent"] is None)
    print(
        f"  warm run: {result['warm_s']:.2f} s, import {warm['import_s']:.2f} s, cache loads "
        f"{load_s:.2f} s, the rest {warm['main_s'] - load_s:.2f} s"
    )
    roots: dict[str, dict[str, Any]] = {}
    for r in recs:
        root = r["root"] or r["name"]
        entry = roots.setdefault(
            root, {"incl": 0.0, "llvm": 0.0, "kernels": 0.0, "library": 0.0, "messages": 0.0,
                   "sigs": set(), "where": "", "parallel": False}
        )  # fmt: skip
        entry[_category(r["name"])] += r["excl"]
        if r["parent"] is None:
            entry["incl"] += r["incl"]
            entry["llvm"] += r["llvm"]
            entry["sigs"].add(r["sig"])
            entry["where"], entry["parallel"] = r["where"], r["parallel"]
    warm_load = defaultdict(float)
    for r in warm["records"]:
        if r["parent"] is None:
            warm_load[r["name"]] += r["incl"]
    print(
        f"  entry kernels (called from Python), by cold compile time; 'incl' includes the "
        f"kernels and numba helpers each pulls in ({len(roots)} entries, {compile_s:.2f} s):"
    )
    print(
        f"    {'incl s':>7} {'LLVM s':>7} {'own+callees':>11} {'numba lib':>9} {'msgs':>6} "
        f"{'sigs':>4} {'warm s':>7}  kernel"
    )
    for name, e in sorted(roots.items(), key=lambda kv: -kv[1]["incl"]):
        par = " parallel=True" if e["parallel"] else ""
        print(
            f"    {e['incl']:7.2f} {e['llvm']:7.2f} {e['kernels']:11.2f} {e['library']:9.2f} "
            f"{e['messages']:6.2f} {len(e['sigs']):4d} {warm_load.get(name, 0.0):7.3f}  "
            f"{_short(name)} ({_rel(e['where'])}){par}"
        )
    totals = {k: sum(e[k] for e in roots.values()) for k in ("kernels", "library", "messages")}
    print(
        f"    columns: own+callees = hapsmodel kernels' own typing + codegen; numba lib = numba's "
        f"overload helpers (sorting, np.empty, ...) {totals['library']:.2f} s; msgs = the "
        f"error-message helpers numba compiles for every array slice assignment (shape "
        f"context: str/int formatting, join) {totals['messages']:.2f} s; warm s = its cache load "
        f"in the warm run (the first load also starts numba's code generator)"
    )
    per_kernel: dict[str, dict[str, Any]] = {}
    for r in recs:
        if r["name"].startswith("hapsmodel"):
            k = per_kernel.setdefault(r["name"], {"excl": 0.0, "sigs": set(), "r": r})
            k["excl"] += r["excl"]
            k["sigs"].add(r["sig"])
    print(f"  hapsmodel dispatchers compiled, by own (exclusive) compile time (top {top}):")
    for name, k in sorted(per_kernel.items(), key=lambda kv: -kv[1]["excl"])[:top]:
        sigs = sorted(k["sigs"])
        shown = sigs[0] if len(sigs[0]) <= 90 else sigs[0][:87] + "..."
        print(f"    {k['excl']:6.2f} s  {len(sigs)} sig  {_short(name)}  {shown}")
    multi = {n: k for n, k in per_kernel.items() if len(k["sigs"]) > 1}
    print(
        "  dispatchers with more than one signature: "
        + (", ".join(f"{_short(n)} ({len(k['sigs'])})" for n, k in multi.items()) or "none")
    )
    lib = defaultdict(lambda: [0.0, 0])
    for r in recs:
        if not r["name"].startswith("hapsmodel"):
            lib[r["name"]][0] += r["excl"]
            lib[r["name"]][1] += 1
    worst = sorted(lib.items(), key=lambda kv: -kv[1][0])[:5]
    print(
        f"  numba library helpers compiled: {len(lib)} dispatchers, "
        f"{sum(v[0] for v in lib.values()):.2f} s own time; largest: "
        + ", ".join(f"{n.split('.')[-1] if '<locals>' not in n else n.split('.')[-3]} "
                    f"{v[0]:.2f} s" for n, v in worst)
    )  # fmt: skip
    kernels = cold["kernels"]
    parallel = _parallel_kernels()
    print(f"  kernels with parallel=True in the source ({len(parallel)}):")
    for name, where in parallel:
        e = roots.get(name)
        used = f"cold compile {e['incl']:.2f} s" if e else "not compiled by this solve"
        print(f"    {_short(name)} ({where}): {used}")
    uncached = sorted(
        n for n, k in kernels.items() if k["cache"] == "NullCache" and not k["inline"]
    )
    print(
        f"  loaded dispatchers: {len(kernels)}, {sum(k['inline'] for k in kernels.values())} "
        f"inline='always' helpers, not cached and not inlined: "
        + (", ".join(_short(n) for n in uncached) or "none")
    )
    _warm_misses(cold, warm)


def _warm_misses(cold: dict[str, Any], warm: dict[str, Any]) -> None:
    seen = {(r["name"], r["sig"]) for r in cold["records"]}
    misses = [r for r in warm["records"] if r["outcome"] == "miss" and r["parent"] is None]
    hits = sum(1 for r in warm["records"] if r["outcome"] == "hit")
    if not misses:
        print(f"  warm run: {hits} cache hits, no kernel compiled (no cache miss)")
        return
    print(f"  WARM RUN COMPILED {len(misses)} dispatcher signature(s) (a bug):")
    for r in misses:
        if r["cache"] == "NullCache":
            why = "not cached: no cache=True (or numba cannot cache it)"
        elif r["closure"]:
            why = "a closure (free variables): numba does not cache it"
        elif r["objectmode"]:
            why = "object-mode fallback"
        elif (r["name"], r["sig"]) not in seen:
            why = "a signature the cold run never compiled (argument types/layout differ)"
        else:
            why = "index stale or key changed (source stamp, CPU, numba version, globals)"
        print(f"    {r['incl']:.2f} s {_short(r['name'])} {r['sig']} ({_rel(r['where'])}): {why}")


# --------------------------------------------------------------------------- main


def main() -> None:
    """Run the benchmark and print its figures."""
    if len(sys.argv) > 2 and sys.argv[1] == _CHILD_FLAG:
        rest = sys.argv[3:]
        _child(sys.argv[2], rest[1:] if rest[:1] == ["--"] else rest)
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="fresh processes per start-up command")
    parser.add_argument("--warm-runs", type=int, default=3, help="warm solves (median)")
    parser.add_argument("--generations", type=int, default=5, help="generations of the small solve")
    parser.add_argument("--pop-size", type=int, default=20, help="population of the small solve")
    parser.add_argument("--readme", action="store_true", help="also the README's default solve")
    parser.add_argument("--profile", action="store_true", help="break the cold time down")
    parser.add_argument("--top", type=int, default=12, help="rows of the longer tables")
    parser.add_argument(
        "--smoke", action="store_true",
        help="short run: 1 start-up run, 1 warm run, --generations 2 --pop-size 4, --profile",
    )  # fmt: skip
    args = parser.parse_args()
    if args.smoke:
        args.runs, args.warm_runs, args.generations, args.pop_size = 1, 1, 2, 4
        args.profile, args.top = True, 6
    import numba

    print(
        f"python {sys.version.split()[0]}, numba {numba.__version__}, {os.cpu_count()} CPUs, "
        f"numba threads {numba.config.NUMBA_NUM_THREADS}"
    )
    print(f"load average at start: {os.getloadavg()[0]:.2f} (above ~0.5: other processes share "
          "the CPUs and the wall times below grow; the CPU times grow less)")  # fmt: skip
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as name:
        tmp = Path(name)
        env = _env(Path(tempfile.mkdtemp(prefix="numba_cache_", dir=tmp)))
        startup(args.runs, env)
        import_breakdown(env, args.top, ["--version"], 0)
        import_breakdown(env, args.top, ["solve", "nosuch.h5"], 2)
        solves = [("small solve", ["--generations", str(args.generations),
                                   "--pop-size", str(args.pop_size)])]  # fmt: skip
        if args.readme:
            solves.append(("README solve (defaults: population 100, 200 generations)", []))
        for label, solve_args in solves:
            result = _solve(label, solve_args, tmp, args.warm_runs, args.profile)
            if args.profile:
                profile_report(result, args.top)
    print(
        f"benchmark wall time: {time.perf_counter() - t_all:.1f} s; load average at the end "
        f"{os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
