"""The cell list's trimmed runs against whole columns of cells, in one process.

The fill of the cell list scans, for each target, the runs of cells its class reaches
(where the target lies in its cell: ``CellList.runs``, 4 classes an axis) instead of each
column of cells to its full reach from the target's cell (``col_off +- col_reach``, what
the fill scanned before). This script times both on the same compiled code, the second by
handing the passes a ``runs`` table that lists every column to its full reach, in
alternating rounds (each variant first in every other round): the search's fill pass
alone (``SearchPlan.fill`` into the same arrays) and the first Laplacian with the search
fused into its pass (``Operators(...).laplacian()``, a fresh CSR each call). Both variants
must give the same pattern and the same matrix (checked). It prints the medians and the
median of the rounds' ratios (trimmed / whole columns), with ``SPARSE_MESHFREE_THREADS``
threads.

Each Laplacian writes a fresh 660 MB CSR (at 512k), whose first touch made the second
call of a round the slower one whichever variant it was (ratios 0.7 and 1.3-1.6 in
turn). ``--reuse-memory`` runs the script again with glibc keeping freed memory in the
process (as ``bench_reused_memory.py`` does), so that only the computation differs.

Run:  python benchmarks/bench_cell_runs.py [--cells 80] [--rounds 8] [--only fill|laplacian]
      [--reuse-memory]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import numpy as np

import sparse_meshfree as sm
from sparse_meshfree._compiled import search
from sparse_meshfree._compiled.pairs import pack
from sparse_meshfree.bench._util import rerun_keeping_freed_memory
from sparse_meshfree.bench._worker import _cloud

DELTA = 1.5



def whole_columns(arrays):
    """``arrays`` (``CellArrays``) with every class scanning every column to its reach."""
    runs = np.empty_like(arrays.runs)
    runs[..., 0], runs[..., 1] = 1, 0
    k = len(arrays.col_off)
    runs[:, :k, 0] = arrays.col_off - arrays.col_reach
    runs[:, :k, 1] = arrays.col_off + arrays.col_reach
    return arrays._replace(runs=runs)


def _in_turn(variants: dict, k: int) -> list:
    """The variants of round ``k``: each goes first in every other round."""
    items = list(variants.items())
    return items if k % 2 == 0 else items[::-1]


def time_fill(pts, vol, h, rounds):
    """``{"trimmed": [...], "whole columns": [...]}`` seconds of the fill pass."""
    radius = 2 * DELTA * h
    plan = search.plan_search(pack(pts, vol), pts.shape[1], np.arange(len(pts)),
                              radius * radius, spacing=h)
    variants = {"trimmed": plan.arrays, "whole columns": whole_columns(plan.arrays)}
    plan.fill()
    reference = plan.indices.copy()
    out = {k: [] for k in variants}
    for k in range(rounds):
        for name, arrays in _in_turn(variants, k):
            plan.arrays, plan.filled = arrays, False
            t = time.perf_counter()
            plan.fill()
            out[name].append(time.perf_counter() - t)
            assert np.array_equal(plan.indices, reference), name
    return out


def time_laplacian(pts, vol, h, rounds):
    """``{"trimmed": [...], "whole columns": [...]}`` seconds of the first Laplacian."""
    own = search._cell_arrays
    variants = {"trimmed": own, "whole columns": lambda cells: whole_columns(own(cells))}
    out = {k: [] for k in variants}
    reference = None
    try:
        for k in range(rounds):
            for name, make in _in_turn(variants, k):
                search._cell_arrays = make
                t = time.perf_counter()
                lap = sm.Operators(pts, vol, h=h, delta=DELTA).laplacian()
                out[name].append(time.perf_counter() - t)
                if reference is None:
                    reference = lap
                else:
                    assert (lap != reference).nnz == 0, name
                del lap
    finally:
        search._cell_arrays = own
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=80)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--only", choices=["fill", "laplacian"])
    ap.add_argument("--reuse-memory", action="store_true",
                    help="glibc keeps freed memory (no first touch after the first round)")
    a = ap.parse_args(argv)
    if a.reuse_memory:
        rc = rerun_keeping_freed_memory(__file__, argv)
        if rc is not None:
            return rc
    pts, vol, h = _cloud(a.cells, 0.3)
    warm_pts, warm_vol, warm_h = _cloud(8, 0.3)
    sm.Operators(warm_pts, warm_vol, h=warm_h, delta=DELTA).laplacian()  # compile / load
    time_fill(warm_pts, warm_vol, warm_h, 1)
    print(f"{a.cells}^3 jittered cloud (0.3), N={len(pts):,}, delta={DELTA}, "
          f"{sm.jit.threads()} threads, {a.rounds} alternating rounds")
    for key, what, timer in (("fill", "fill pass", time_fill),
                             ("laplacian", "Laplacian, search fused", time_laplacian)):
        if a.only not in (None, key):
            continue
        t = timer(pts, vol, h, a.rounds)
        ratios = [x / y for x, y in zip(t["trimmed"], t["whole columns"], strict=True)]
        print(f"  {what:26s} trimmed {statistics.median(t['trimmed']):.3f} s, whole columns "
              f"{statistics.median(t['whole columns']):.3f} s; ratio median "
              f"{statistics.median(ratios):.2f} (rounds "
              f"{', '.join(f'{r:.2f}' for r in ratios)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
