"""Search and assembly time per operator against N, in 1D, 2D and 3D.

For each lattice (the paper's set-up: cell-centred, ghost layers for a full
support, cubic spline, Shepard correction, ``delta = 1.5``) the neighbour search
is timed once and every operator is assembled alone from the same pattern, so
that each figure is that operator's own cost. ``ns/nnz`` divides by the
operator's stored entries; the growth with N shows whether the cost stays
linear (it should: every step is a pass over the pairs). The general searches
(the cell list and the k-d tree) run on the same points for comparison.
"""

from __future__ import annotations

import gc
import time

import numpy as np

from .. import Operators
from ..memory import MemoryBudgetError
from ..neighbours import find_neighbours
from ._util import median_time, unit_lattice

__all__ = ["SIZES", "growth", "plot", "run"]

#: Largest pattern searched with the (slow) k-d tree for comparison.
KDTREE_MAX_PAIRS = 2e7

#: Cells per axis for each dimension and preset.
SIZES = {
    "small": {1: [1000, 10000], 2: [32, 100], 3: [10, 20]},
    "full": {1: [1000, 10000, 100000, 1000000], 2: [32, 100, 316, 1000], 3: [10, 22, 46, 100]},
}


def _names(dim):
    out = ["interpolation", "gradient", "divergence", "laplacian"]
    return [*out, "curl"] if dim > 1 else out


def run(preset: str = "small", *, delta: float = 1.5, memory_budget="5 GiB", progress=None):
    """Rows ``{dim, cells, N, M, operator, nnz, seconds, ns_per_nnz, bytes}``.

    Parameters
    ----------
    preset : {"small", "full"}
    delta : float, optional
    memory_budget : str or int, optional
        Operators that would not fit are skipped (reported as such).
    progress : callable, optional
        ``progress(message)``.

    Returns
    -------
    list of dict
    """
    rows = []
    for dim, cell_list in SIZES[preset].items():
        for cells in cell_list:
            p = unit_lattice(dim, cells, delta)
            ops = Operators.from_particles(p, delta=delta, memory_budget=memory_budget)
            t = time.perf_counter()
            pat = ops.pattern
            t_search = time.perf_counter() - t
            base = {"dim": dim, "cells": cells, "N": p.n, "M": ops.n_targets}
            rows.append({**base, "operator": f"search ({pat.method})", "nnz": pat.nnz,
                         "seconds": t_search, "ns_per_nnz": t_search / pat.nnz * 1e9,
                         "bytes": pat.nbytes})
            # the general searches on the same points, for comparison (k-d tree: small N)
            for method in ("cells", "kdtree"):
                if method == pat.method or (method == "kdtree" and pat.nnz > KDTREE_MAX_PAIRS):
                    continue
                t = time.perf_counter()
                find_neighbours(p.points, ops.targets, ops.support_radius, method=method)
                sec = time.perf_counter() - t
                rows.append({**base, "operator": f"search ({method})", "nnz": pat.nnz,
                             "seconds": sec, "ns_per_nnz": sec / pat.nnz * 1e9,
                             "bytes": pat.nbytes})
            repeat = 3 if pat.nnz < 2e7 else 1
            for name in _names(dim):
                if progress:
                    progress(f"scaling {dim}D {cells}^{dim} {name}")
                holder = {}

                def build(name=name, holder=holder, p=p, pat=pat):
                    o = Operators.from_particles(p, delta=delta, pattern=pat,
                                                 memory_budget=memory_budget)
                    holder["m"] = o.assemble(name)[name]

                def clear(holder=holder, big=pat.nnz > 1e6):
                    holder.clear()
                    if big:  # return the last matrix's memory before the next one
                        gc.collect()

                try:
                    sec = median_time(build, repeat, setup=clear)
                except MemoryBudgetError:
                    rows.append({**base, "operator": name, "nnz": None, "seconds": None,
                                 "ns_per_nnz": None, "bytes": None, "note": "over budget"})
                    continue
                m = holder.pop("m")
                nbytes = m.data.nbytes + (0 if m.indices is pat.indices else
                                          m.indices.nbytes + m.indptr.nbytes)
                rows.append({**base, "operator": name, "nnz": m.nnz, "seconds": sec,
                             "ns_per_nnz": sec / m.nnz * 1e9, "bytes": nbytes})
                del m
            del ops, pat
            gc.collect()
    return rows


def growth(rows):
    """Fitted exponent of seconds ~ N^p per (dim, operator) over the measured sizes."""
    out = []
    keys = sorted({(r["dim"], r["operator"]) for r in rows})
    for dim, op in keys:
        pts = [(r["N"], r["seconds"]) for r in rows
               if r["dim"] == dim and r["operator"] == op and r["seconds"]]
        if len(pts) >= 2:
            n, s = np.array(pts, dtype=float).T
            big = n >= np.sort(n)[len(n) // 2]  # the larger half: past fixed overheads
            if big.sum() >= 2:
                n, s = n[big], s[big]
            out.append({"dim": dim, "operator": op,
                        "exponent": float(np.polyfit(np.log(n), np.log(s), 1)[0])})
    return out


def plot(rows, path):
    """ns per nonzero against N, one panel per dimension."""
    from ..plotting import figure, save

    dims = sorted({r["dim"] for r in rows})
    fig = figure(4.2 * len(dims), 3.6, layout="tight")
    axes = fig.subplots(1, len(dims), squeeze=False)
    for ax, dim in zip(axes[0], dims, strict=True):
        for op in dict.fromkeys(r["operator"] for r in rows if r["dim"] == dim):
            pts = [(r["N"], r["ns_per_nnz"]) for r in rows
                   if r["dim"] == dim and r["operator"] == op and r["ns_per_nnz"]]
            if pts:
                n, v = zip(*pts, strict=True)
                ax.plot(n, v, "o-", label=op)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles N")
        ax.set_title(f"{dim}D lattice, delta = 1.5")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("time per nonzero [ns]")
    axes[0][-1].legend(fontsize=7)
    save(fig, path)
