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

``--idle S`` times the first touch alone instead: a fresh array of the 512k Laplacian's
660 MB, written once (one store a 4 KiB page, one thread), then freed, ``--repeat`` times
with ``S`` seconds of sleep between, and ``--repeat`` times without. On this virtual
machine memory freed and touched again at once is cheap, and memory left idle for a few
seconds costs the first touch again, as if the host had taken it back. That is why the
``speed`` section's rounds, which free and allocate a CSR each, vary so much.

Run:  python benchmarks/bench_first_touch.py [--cells 80] [--repeat 4] [--no-huge-pages]
      python benchmarks/bench_first_touch.py --idle 4 [--repeat 4]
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


def idle_touch(idle: float, repeat: int, nbytes: int = 660_000_000) -> None:
    """Print wall and system seconds of touching a fresh ``nbytes`` array, with ``idle``
    seconds of sleep before each, then with none."""
    import numba

    @numba.njit(nogil=True)
    def touch(a):
        for i in range(0, a.shape[0], 512):
            a[i] = 1.0

    touch(np.empty(1024))
    n = nbytes // 8
    print(f"first touch of {nbytes / 1e6:.0f} MB, one thread, each array freed before the next")
    for pause in (idle, 0.0):
        for _ in range(repeat):
            time.sleep(pause)
            a = np.empty(n)
            r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
            touch(a)
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_SELF)
            print(f"after {pause:g} s idle: wall {wall:.3f} s, system "
                  f"{r1.ru_stime - r0.ru_stime:.3f} s", flush=True)
            del a


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=80)
    parser.add_argument("--repeat", type=int, default=4)
    parser.add_argument("--no-huge-pages", action="store_true")
    parser.add_argument("--idle", type=float, default=None,
                        help="time the first touch alone, with this many seconds idle first")
    args = parser.parse_args(argv)
    if args.idle is not None:
        if args.idle < 0 or args.repeat < 1:
            parser.error(f"--idle must be >= 0 and --repeat >= 1, got {args.idle} and "
                         f"{args.repeat}")
        idle_touch(args.idle, args.repeat)
        return 0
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
