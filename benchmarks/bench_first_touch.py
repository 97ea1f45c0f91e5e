"""The operating system's share of a large Laplacian: wall, user and system seconds per call.

Assembles the Laplacian of the 3D 30 %-jittered cloud (``--cells 80``: 512,000 particles,
issue 21's cloud) ``--repeat`` times in this process and prints, for each call, its wall
time, the process's user and system CPU seconds (all threads, ``getrusage``), its minor
page faults and, on Linux, the change of ``/proc/vmstat``'s huge-page faults
(``thp_fault_alloc``) and direct compactions (``compact_stall``). The system seconds are
the first touch of the returned CSR (660 MB at 512k): they vary from call to call with the
state of the machine's memory, and explain most of the spread of the ``speed`` section's
rounds (``docs/compiled-layer.md``).

``--no-huge-pages`` turns off numpy's ``madvise`` of huge pages for its large arrays first.

Run:  python benchmarks/bench_first_touch.py [--cells 80] [--repeat 4] [--no-huge-pages]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np

import sparse_meshfree as sm

VMSTAT = ("thp_fault_alloc", "compact_stall")


def _vmstat() -> dict:
    try:
        with open("/proc/vmstat") as f:
            pairs = (line.split() for line in f)
            return {k: int(v) for k, v in pairs if k in VMSTAT}
    except OSError:  # not Linux
        return {}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=80)
    parser.add_argument("--repeat", type=int, default=4)
    parser.add_argument("--no-huge-pages", action="store_true")
    args = parser.parse_args(argv)
    if args.no_huge_pages:
        core = getattr(np, "_core", None) or np.core  # numpy 2, numpy 1
        core.multiarray._set_madvise_hugepage(False)
    h = 1.0 / args.cells
    p = sm.jittered_lattice([0.0] * 3, [1.0] * 3, h, 0.3, seed=0)
    sm.Operators(p.points[:1000], p.volumes[:1000], h=h, delta=1.5).laplacian()  # load code
    threads = os.environ.get("SPARSE_MESHFREE_THREADS", "default")
    print(f"{len(p.points):,} particles, threads {threads}, numpy huge pages "
          f"{'off' if args.no_huge_pages else 'on'}")
    for _ in range(args.repeat):
        r0, v0, t0 = resource.getrusage(resource.RUSAGE_SELF), _vmstat(), time.perf_counter()
        lap = sm.Operators(p.points, p.volumes, h=h, delta=1.5).laplacian()
        wall = time.perf_counter() - t0
        r1, v1 = resource.getrusage(resource.RUSAGE_SELF), _vmstat()
        vm = ", ".join(f"{k} {v1[k] - v0[k]}" for k in v1)
        print(f"wall {wall:.2f} s, user {r1.ru_utime - r0.ru_utime:.2f} s, system "
              f"{r1.ru_stime - r0.ru_stime:.2f} s, minor faults {r1.ru_minflt - r0.ru_minflt}"
              f"{', ' + vm if vm else ''} (nnz {lap.nnz:,})", flush=True)
        del lap
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
