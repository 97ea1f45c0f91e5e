"""First-call compile time of each correction on an empty cache, beside a fixed Python loop.

Each measurement is its own fresh process: the loop ``for i in range(30_000_000): s += i``
in a function (the machine's speed, the reference of the target: compile <= 5x the loop;
see :data:`LOOP`), then for each correction a process with an empty ``NUMBA_CACHE_DIR``
that imports the package and assembles its first Laplacian on a small 2D cloud
(compiling everything that call needs), then the same with the filled cache (loading).
Loop and compiles alternate, so both see the same load; the table gives medians over
``--repeat`` rounds and the ratio, and the functions whose compile dominates (exclusive
seconds, from numba's compile events), with the package's functions that the first call
compiled for more than one signature (a literal constant or an array's writability
makes a signature of its own: ``CONTRIBUTING.md``, "Compiled code").

The cloud is small (400 points, about 11k pairs), so ``search="auto"`` finds its pairs
with scipy's k-d tree (:data:`~sparse_meshfree.neighbours.KDTREE_PAIRS`) and compiles no
search. ``--search cells`` measures the first call of a problem large enough for the
compiled search (the cell list, filled in the row pass), which compiles the search too.

Run:  python benchmarks/bench_compile.py [--repeat 3] [--corrections 0 1 3] [--top 5] [--stored]
      [--search auto|cells|lattice|kdtree] [--json out]

``--against DIR`` compares this checkout with another one (``DIR``: its root, e.g. a
``git worktree`` of an older commit) instead: each round starts both first calls at the
same moment, each on its own empty cache, so that both see the same load (on a shared
machine the speed of the compile moves by 20 % or more between minutes, and two runs side
by side differ by far less). It prints this checkout's time over the other's, per round
and the median; the loop is not run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The reference: the issue's loop, in a function (local variables). At module level (as it
#: was run here before 2026-12-20) ``s`` and ``i`` are globals, and the loop took 4.4-4.7 s
#: against 1.8-2.0 s in a function, in the same minute: the issue's "about 1.3 s quiet"
#: is the function's, and the module-level loop flattered every ratio by about 2.4x.
LOOP = ("import time\n\ndef loop():\n    t = time.perf_counter()\n    s = 0\n"
        "    for i in range(30_000_000):\n        s += i\n    return time.perf_counter() - t\n\n"
        "print(loop())")

WORKER = r'''
import json, sys, time
from numba.core import event

class Exclusive(event.Listener):
    def __init__(self):
        self.stack, self.seconds, self.count = [], {}, {}
    def on_start(self, ev):
        fn = ev.data["dispatcher"].py_func
        name = fn.__qualname__
        if fn.__module__.startswith("sparse_meshfree"):  # one event per signature compiled
            self.count[name] = self.count.get(name, 0) + 1
        self.stack.append([name, time.perf_counter(), 0.0])
    def on_end(self, ev):
        name, t0, child = self.stack.pop()
        d = time.perf_counter() - t0
        self.seconds[name] = self.seconds.get(name, 0.0) + d - child
        if self.stack:
            self.stack[-1][2] += d

rec = Exclusive()
event.register("numba:compile", rec)
corr, search = int(sys.argv[1]), sys.argv[2]
stored = sys.argv[3:] == ["stored"]
t0 = time.perf_counter()
import numpy as np
import sparse_meshfree as sm
from sparse_meshfree.jit import compile_seconds
t1 = time.perf_counter()
rng = np.random.default_rng(0)
x = rng.uniform(0.0, 1.0, (400, 2))
delta = sm.correction.get_correction(corr).recommended_delta(2) if corr >= 2 else 1.5
ops = sm.Operators(x, 1 / 400, h=0.05, delta=delta, correction=corr, search=search)
if stored:
    ops.pattern  # the search's own fill pass: the row pass then reads a stored pattern
ops.laplacian()
t2 = time.perf_counter()
top = sorted(rec.seconds.items(), key=lambda kv: -kv[1])
print(json.dumps({"import": t1 - t0, "first laplacian": t2 - t1, "total": t2 - t0,
                  "compile seconds": compile_seconds(), "top": top,
                  "again": {k: n for k, n in rec.count.items() if n > 1}}))
'''


def _run(code: str, *args: str, env: dict | None = None) -> str:
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def measure(corrections, repeat: int, stored: bool = False, search: str = "auto") -> dict:
    """``{correction: {"loop": [...], "first": [...], "cached": [...], "top": [...]}}``."""
    results = {c: {"loop": [], "first": [], "cached": [], "top": None, "again": None}
               for c in corrections}
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    for k in range(repeat):
        for c in corrections:
            with tempfile.TemporaryDirectory(prefix="sm-compile-") as cache:
                run_env = dict(env, NUMBA_CACHE_DIR=cache)
                loop = float(_run(LOOP))
                how = ["stored"] if stored else []
                first = json.loads(_run(WORKER, str(c), search, *how, env=run_env))
                cached = json.loads(_run(WORKER, str(c), search, *how, env=run_env))
            results[c]["loop"].append(loop)
            results[c]["first"].append(first["total"])
            results[c]["cached"].append(cached["total"])
            results[c]["top"] = first["top"]
            results[c]["again"] = first["again"]
            print(f"round {k + 1}/{repeat} correction={c}: loop {loop:.2f} s, first call "
                  f"{first['total']:.1f} s ({first['total'] / loop:.1f}x), cached "
                  f"{cached['total']:.2f} s", file=sys.stderr, flush=True)
    return results


def paired(other: Path, corrections, repeat: int, search: str = "auto") -> dict:
    """``{correction: [(this, other), ...]}``: first calls of this checkout and of ``other``
    started together, each in a fresh process on its own empty cache."""
    results = {c: [] for c in corrections}
    for k in range(repeat):
        for c in corrections:
            with tempfile.TemporaryDirectory(prefix="sm-compile-") as a, \
                    tempfile.TemporaryDirectory(prefix="sm-compile-") as b:
                runs = [subprocess.Popen(
                    [sys.executable, "-c", WORKER, str(c), search], cwd=root, text=True,
                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                    env=dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(root),
                             NUMBA_CACHE_DIR=cache))
                    for root, cache in ((ROOT, a), (other, b))]
                outs = [run.communicate()[0] for run in runs]
                if any(run.returncode for run in runs):
                    raise RuntimeError(f"a first call failed (correction={c})")
                this, that = (json.loads(out.strip().splitlines()[-1])["total"] for out in outs)
            results[c].append((this, that))
            print(f"round {k + 1}/{repeat} correction={c}: this {this:.1f} s, other {that:.1f} s "
                  f"({this / that:.2f})", file=sys.stderr, flush=True)
    return results


def paired_table(results: dict, other: Path) -> str:
    """Markdown: per correction the ratio this / other in each round and their median."""
    lines = [f"| correction | this / {other} per round | median |", "|---|---|---|"]
    for c, pairs in results.items():
        ratios = [a / b for a, b in pairs]
        lines.append(f"| {c} | {', '.join(f'{r:.2f}' for r in ratios)} | "
                     f"{statistics.median(ratios):.2f} |")
    return "\n".join(lines)


def table(results: dict, top: int = 5) -> str:
    """Markdown: medians, ratio to the loop, the target, and the ``top`` compiles that
    dominate (all of them, and their sum, with ``top=0``)."""
    lines = ["| correction | loop 3e7 additions [s] | first call, empty cache [s] | ratio "
             "(target <= 5) | later runs (cache) [s] |", "|---|---|---|---|---|"]
    for c, r in results.items():
        loop, first = statistics.median(r["loop"]), statistics.median(r["first"])
        lines.append(f"| {c} | {loop:.2f} | {first:.1f} | {first / loop:.1f} | "
                     f"{statistics.median(r['cached']):.2f} |")
    lines += ["", "Compiles that dominate the first call (exclusive seconds, last round):", ""]
    for c, r in results.items():
        shown = r["top"][:top] if top else r["top"]
        listed = ", ".join(f"{name} {sec:.2f}" for name, sec in shown)
        again = ", ".join(f"{name} {n}x" for name, n in sorted(r["again"].items())) or "none"
        lines.append(f"- correction {c}: {listed} (sum of these {sum(s for _, s in shown):.1f} "
                     f"s, of all {len(r['top'])} functions {sum(s for _, s in r['top']):.1f} s; "
                     f"the package's compiled for more than one signature: {again})")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--corrections", type=int, nargs="+", default=[0, 1, 3])
    ap.add_argument("--json", help="write the raw figures here")
    ap.add_argument("--top", type=int, default=5,
                    help="compiles listed per correction (0: all of them)")
    ap.add_argument("--stored", action="store_true",
                    help="the first call assembles from a stored pattern (the search's own "
                         "fill pass first) instead of filling it in the row pass")
    ap.add_argument("--search", default="auto", choices=["auto", "cells", "lattice", "kdtree"],
                    help="the first call's neighbour search (auto: the k-d tree on this "
                         "small cloud; cells: the compiled search, as a large problem)")
    ap.add_argument("--against", type=Path,
                    help="root of another checkout: first calls side by side with it")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.against is not None:
        if not (args.against / "sparse_meshfree" / "__init__.py").is_file():
            ap.error(f"--against: {args.against} is not the root of a checkout of this "
                     "repository (no sparse_meshfree/__init__.py)")
        results = paired(args.against.resolve(), args.corrections, args.repeat, args.search)
        print(paired_table(results, args.against))
        print(f"\n({time.perf_counter() - t0:.0f} s)")
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=1))
        return 0
    results = measure(args.corrections, args.repeat, args.stored, args.search)
    print(table(results, args.top))
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
