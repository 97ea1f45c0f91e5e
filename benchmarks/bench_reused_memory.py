"""Issue 21's speed ratios without the first touch of fresh memory.

On this virtual machine the first write to a fresh page is expensive (the host backs it),
and a 512k Laplacian writes a fresh 660 MB CSR: 0.1-1.7 s of system time per call, which
moves the ``speed`` section's ratios from round to round (``bench_first_touch.py``). This
script takes that cost out, to show what the computation alone gives. It runs itself again
with glibc's allocator told to keep freed memory in the process (``MALLOC_MMAP_MAX_=0``, no
``mmap`` for large blocks, and ``MALLOC_TRIM_THRESHOLD_`` beyond any size, nothing given
back), so that after a first, fresh round every call reuses pages the process has
already touched. It then times, in one process, ``--rounds`` rounds of
``cKDTree.query_pairs`` at the support radius and the Laplacian (search included) on 2 and
1 threads, as the ``speed`` section does. It prints each call with its system seconds
(about 0 once the memory is reused), and the medians of each round's ratios.

This is a diagnostic, not the issue's measurement: a user's first assembly in a process
pays for its pages, and the ``speed`` section measures exactly that.

Run:  python benchmarks/bench_reused_memory.py [--cells 80] [--rounds 4]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sparse_meshfree.bench._util import rerun_keeping_freed_memory


def measure(cells: int, rounds: int) -> dict:
    """The worker's ``reused`` task (:func:`~sparse_meshfree.bench._worker.reused`) on 2
    and 1 threads, printing each round: ``(wall, system)`` seconds per round, the first
    (fresh) round left out."""
    from sparse_meshfree.bench._worker import reused

    return reused({"cells": cells, "jitter": 0.3, "rounds": rounds, "threads": [2, 1]},
                  say=lambda line: print(line, flush=True))


def summary(out: dict) -> str:
    """The medians of the per-round ratios."""
    two = [w for w, _ in out["laplacian rounds"]]
    one = [w for w, _ in out["laplacian t1 rounds"]]
    speedup = statistics.median(b / a for a, b in zip(two, one, strict=True))
    return (f"Laplacian (2 threads) / query_pairs: {out['ratio']:.2f} (target <= 0.5); "
            f"2 threads / 1 thread: {speedup:.2f} (compare with the ceiling of the speed "
            f"section, two processes at once / one alone)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, default=80, help="particles per axis (80: 512k)")
    ap.add_argument("--rounds", type=int, default=4)
    args = ap.parse_args(argv)
    if args.cells < 8 or args.rounds < 1:
        ap.error(f"--cells must be >= 8 and --rounds >= 1, got {args.cells} and {args.rounds}")
    rc = rerun_keeping_freed_memory(__file__, ["--cells", str(args.cells),
                                               "--rounds", str(args.rounds)])
    if rc is not None:
        return rc
    print(summary(measure(args.cells, args.rounds)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
