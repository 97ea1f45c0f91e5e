"""Issue 21's speed targets on the 512k-particle 3D jittered cloud, side by side in one run.

* the Laplacian (search included) over scipy's ``cKDTree.query_pairs`` of the same support
  (target <= 0.5);
* 2 threads over 1, against the machine's two-process ceiling measured now: two
  single-thread processes assembling the same Laplacian at once, against one alone
  (target >= 0.9x the ceiling);
* peak RSS of a process that builds the cloud and assembles the Laplacian, over the CSR
  it returns (target <= 1.3);
* with ``--before PATH`` (a checkout, e.g. ``git worktree add /tmp/ref 7f6b654``), the same
  Laplacian and peak there: the before/after table of ``docs/performance.md``.

Every figure is a median of ``--repeat`` runs in fresh processes (``sparse_meshfree/bench/
_worker.py``), the compile outside the timings.

Run:  python benchmarks/bench_speed.py [--cells 80] [--repeat 3] [--before PATH]
"""

from __future__ import annotations

import argparse
import os
import sys
import threading

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main(argv=None) -> int:
    from sparse_meshfree.bench.compiled import _worker

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, default=80, help="cells a side (80: 512k particles)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", default=None, help="a checkout to compare with")
    args = ap.parse_args(argv)
    cloud = {"task": "cloud", "cells": args.cells, "jitter": 0.3, "repeats": args.repeat,
             "corrections": [0]}
    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    say("threads 2 and 1, and query_pairs")
    after = _worker({**cloud, "kdtree": True, "threads": [2, 1]}, ROOT)
    say("two single-thread processes at once")
    both = [None, None]

    def one(k):
        both[k] = _worker({**cloud, "threads": [1]}, ROOT)

    workers = [threading.Thread(target=one, args=(k,)) for k in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    say("peak memory")
    peak = _worker({"task": "peak", "cells": args.cells, "jitter": 0.3}, ROOT)
    before = before_peak = None
    if args.before:
        say(f"before: {args.before}")
        before = _worker({**cloud, "threads": [None]}, args.before)
        before_peak = _worker({"task": "peak", "cells": args.cells, "jitter": 0.3},
                              args.before)
    t2, t1 = after["laplacian c0 t2"], after["laplacian c0 t1"]
    ceiling = 2 * t1 / max(b["laplacian c0 t1"] for b in both)
    rows = [("Laplacian (search incl.) / cKDTree.query_pairs", t2 / after["kdtree"],
             "<= 0.5", t2 / after["kdtree"] <= 0.5),
            ("2 threads / 1 thread (speed-up)", t1 / t2, "", None),
            ("two processes at once / one alone (the ceiling)", ceiling, "", None),
            ("speed-up / ceiling", t1 / t2 / ceiling, ">= 0.9", t1 / t2 / ceiling >= 0.9),
            ("peak RSS / returned CSR", peak["peak_over_csr"], "<= 1.3",
             peak["peak_over_csr"] <= 1.3)]
    pair = ", ".join(format(b["laplacian c0 t1"], ".2f") for b in both)
    print(f"3D jittered cloud, {after['N']:,} particles, {after['nnz']:,} Laplacian nonzeros; "
          f"Laplacian 2 threads {t2:.2f} s, 1 thread {t1:.2f} s, query_pairs "
          f"{after['kdtree']:.2f} s; two processes at once {pair} s\n")
    print("| target | value | threshold | met |\n|---|---|---|---|")
    for name, value, threshold, met in rows:
        print(f"| {name} | {value:.2f} | {threshold} | "
              f"{'' if met is None else ('yes' if met else '**no**')} |")
    if before:
        print("\n| measurement | before | after | ratio |\n|---|---|---|---|")
        b = before["laplacian c0 tNone"]
        print(f"| Laplacian (search incl.), all threads [s] | {b:.2f} | {t2:.2f} | "
              f"{b / t2:.2f}x |")
        print(f"| peak RSS / CSR | {before_peak['peak_over_csr']:.2f} | "
              f"{peak['peak_over_csr']:.2f} | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
