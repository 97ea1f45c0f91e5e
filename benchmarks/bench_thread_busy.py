"""How long the threads of a 512k Laplacian work and how long they wait for each other.

Wraps every parallel call of the assembly and of the search (``run_rows``) so that each
group of rows records the seconds its thread spent in it, then assembles the Laplacian of
the 3D 30 %-jittered cloud ``--repeat`` times in one process (the first call is printed but
left out of the summary: it pays the first touch of its memory). For each call it prints
the wall time inside the parallel calls, the busy seconds of each thread, and the idle
share ``1 - busy / (threads x wall)``: the time a thread waited at the end of a parallel
call for the others. Run it with the allocator keeping freed memory
(``bench_reused_memory.py``'s settings) to take the first touch out of later calls.

``--checkout DIR`` measures another checkout (e.g. a ``git worktree`` of an older commit)
with the same script.

Run:  MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=70368744177664 \\
      python benchmarks/bench_thread_busy.py [--cells 80] [--repeat 4] [--checkout DIR]
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import sys
import threading
import time


def measure(cells: int, repeat: int) -> list[dict]:
    """Per call: ``{"total", "parallel", "busy": [per thread], "idle"}`` (seconds, share)."""
    import sparse_meshfree as sm
    import sparse_meshfree._compiled.search as search
    import sparse_meshfree.assembly as assembly
    from sparse_meshfree._compiled import _threads
    from sparse_meshfree.bench._worker import _cloud

    pts, vol, h = _cloud(cells, 0.3)
    warm = _cloud(8, 0.3)
    sm.Operators(warm[0], warm[1], h=warm[2], delta=1.5).laplacian()  # compile or load
    busy, walls = [], []
    real = _threads.run_rows

    def run_rows(fn, bounds, *args, **kw):
        def timed(*a):
            t = time.perf_counter()
            out = fn(*a)
            busy.append((threading.get_ident(), time.perf_counter() - t))
            return out

        t = time.perf_counter()
        out = real(timed, bounds, *args, **kw)
        walls.append(time.perf_counter() - t)
        return out

    assembly.run_rows = search.run_rows = run_rows
    nt = _threads.threads()
    calls = []
    for _ in range(repeat):
        busy.clear()
        walls.clear()
        gc.collect()
        t = time.perf_counter()
        lap = sm.Operators(pts, vol, h=h, delta=1.5).laplacian()
        total = time.perf_counter() - t
        per = {}
        for tid, d in busy:
            per[tid] = per.get(tid, 0.0) + d
        parallel = sum(walls)
        calls.append({"total": total, "parallel": parallel, "calls": len(walls),
                      "busy": sorted(per.values()),
                      "idle": 1.0 - sum(per.values()) / (nt * parallel)})
        del lap
    return calls


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=80)
    parser.add_argument("--repeat", type=int, default=4)
    parser.add_argument("--checkout", help="root of the checkout to measure (default: this)")
    args = parser.parse_args(argv)
    root = args.checkout or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sys.path.insert(0, os.path.abspath(root))
    calls = measure(args.cells, args.repeat)
    for k, c in enumerate(calls):
        busy = ", ".join(f"{b:.2f}" for b in c["busy"])
        print(f"call {k + 1}{' (first touch)' if k == 0 else ''}: {c['total']:.2f} s, in "
              f"{c['calls']} parallel calls {c['parallel']:.2f} s, busy per thread {busy} s, "
              f"idle {100 * c['idle']:.1f} %")
    later = [c["idle"] for c in calls[1:]] or [calls[0]["idle"]]
    print(f"idle share of the threads, median of the later calls: "
          f"{100 * statistics.median(later):.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
