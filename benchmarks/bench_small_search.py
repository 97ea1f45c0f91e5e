"""Where ``search="auto"`` switches from scipy's k-d tree to the compiled search.

For small problems ``"auto"`` takes the k-d tree
(:data:`~sparse_meshfree.neighbours.KDTREE_PAIRS`). This measures why, as a script meets
it: each cell of the table is a fresh process with a filled compile cache that runs
:func:`~sparse_meshfree.find_neighbours` twice on a uniform random cloud (support
``3 h``, ``h = N^(-1/d)``): the first compiled search loads its machine code from the
cache, the second is its speed alone; the k-d tree has nothing to load. Medians over
``--repeat`` rounds; the last column is what ``"auto"`` picks.

Run:  python benchmarks/bench_small_search.py [--repeat 3] [--sizes 2:400 2:8000 3:3000]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import json, sys, time
import numpy as np
import sparse_meshfree as sm
from sparse_meshfree.neighbours import search_method
d, n, method = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
x = np.random.default_rng(0).uniform(0.0, 1.0, (n, d))
radius, tg = 3.0 * n ** (-1.0 / d), np.arange(n)
t0 = time.perf_counter()
p = sm.find_neighbours(x, tg, radius, method=method)
t1 = time.perf_counter()
sm.find_neighbours(x, tg, radius, method=method)
t2 = time.perf_counter()
auto = "k-d tree" if search_method(x, n, radius) == "kdtree" else "compiled"
print(json.dumps({"first": t1 - t0, "second": t2 - t1, "pairs": p.nnz, "auto": auto}))
'''


def _run(*args: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", WORKER, *args], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", nargs="+", default=["2:400", "2:4000", "2:8000", "2:16000",
                                                   "3:1000", "3:3000", "3:8000"],
                    help="dim:points of each cloud")
    args = ap.parse_args(argv)
    sizes = []
    for item in args.sizes:
        try:
            d, n = (int(v) for v in item.split(":"))
        except ValueError:
            ap.error(f"--sizes: each size is dim:points, got {item!r}")
        if d not in (1, 2, 3) or n < 2:
            ap.error(f"--sizes: dim in 1-3 and at least 2 points, got {item!r}")
        sizes.append((d, n))
    _run("2", "100", "cells")  # fill the compile cache (not measured)
    rows = []
    for d, n in sizes:
        cells, kd = [], []
        for _ in range(args.repeat):
            cells.append(_run(str(d), str(n), "cells"))
            kd.append(_run(str(d), str(n), "kdtree"))
        med = {k: statistics.median(r[k] for r in cells) for k in ("first", "second")}
        tree = statistics.median(r["first"] for r in kd)
        rows.append(f"| {d}D, {n} | {cells[0]['pairs']} | {1e3 * med['first']:.0f} | "
                    f"{1e3 * med['second']:.1f} | {1e3 * tree:.1f} | {cells[0]['auto']} |")
        print(rows[-1], file=sys.stderr, flush=True)
    print("| cloud | pairs | compiled search, first call in a process [ms] | its second call "
          "[ms] | k-d tree [ms] | auto picks |\n|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
