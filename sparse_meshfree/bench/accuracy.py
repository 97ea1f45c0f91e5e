"""Accuracy against cost: error, time and memory over h, delta, kernel and correction.

On the paper's 3D set-up (unit cube, cell-centred lattice with full-support
ghost layers carrying exact values, test functions of Eqs. 48-53) every
operator is assembled for each combination of the parameters and applied
once. Its error is the mean absolute error over the in-domain particles
(Eq. 36; over the components too for vectors), its cost the neighbour search
plus its assembly plus one evaluation (for the dissipation: the Laplacian, the
lambda product and one evaluation), its memory the bytes of its matrix and of
the pattern. findiff's finite-difference matrices of accuracy order 2, 4 and 6
on the same lattice are the peer baseline (interpolation has none).

``corrections`` is a list: any order in
:data:`~sparse_meshfree.correction.CORRECTIONS` can be added (e.g. ``1`` once
first-order RKPM is available).
"""

from __future__ import annotations

import gc
import logging
import time
import warnings

import numpy as np
from scipy import sparse

from .. import Operators
from ..memory import MemoryBudgetError
from ..registry import OPERATOR_NAMES, get_operator
from ._util import median_time, unit_lattice
from .functions import exact, fields

__all__ = ["OPERATORS", "PRESETS", "findiff_rows", "pareto", "run"]

#: Every operator, in the paper's order.
OPERATORS = OPERATOR_NAMES

PRESETS = {
    "small": {"cells": [8, 12], "delta": [1.5, 2.0], "kernel": ["cubic_spline", "wendland_c2"],
              "correction": [0, None], "acc": [2, 4]},
    "full": {"cells": [10, 14, 20, 28], "delta": [1.2, 1.5, 2.0, 2.5],
             "kernel": ["cubic_spline", "quintic_spline", "wendland_c2"],
             "correction": [0, None], "acc": [2, 4, 6]},
}


def _error(approx, want) -> float:
    return float(np.mean(np.abs(np.asarray(approx) - want)))


def _apply(name, mat, fl):
    """Our operator ``name``'s matrix applied to its field of the test problem (3D)."""
    spec = get_operator(name)
    field = fl["V"] if spec.input_rank else fl["phi"] if spec.parameter else fl["f"]
    return spec.apply(mat, field, 3)


def _ours(p, cells, delta, kernel, correction, budget):
    """Rows of one parameter combination (every operator)."""
    fl = fields(np.asarray(p.points))
    ops = Operators.from_particles(p, delta=delta, kernel=kernel, correction=correction,
                                   memory_budget=budget)
    inside = ops.targets
    want = exact(np.asarray(p.points)[inside])
    t = time.perf_counter()
    pat = ops.pattern
    t_search = time.perf_counter() - t
    base = {"method": "meshfree", "cells": cells, "h": 1.0 / cells, "delta": delta,
            "kernel": kernel, "correction": "none" if correction is None else correction,
            "per_row": pat.nnz / ops.n_targets}
    rows = []
    t_piece = {}  # assembly seconds of each operator, for those assembled from its matrix
    for name in OPERATOR_NAMES:
        spec = get_operator(name)
        o = Operators.from_particles(p, delta=delta, kernel=kernel, correction=correction,
                                     memory_budget=budget, pattern=pat)
        try:
            t = time.perf_counter()
            if spec.parameter is not None:  # the dissipation: a product of its piece's matrix
                piece = o.assemble(spec.piece)[spec.piece]
                t_piece_here = time.perf_counter() - t
                t = time.perf_counter()
                mat = getattr(o, name)(fl[spec.parameter], allow_negative=True)  # Eq. 44's sin
                t_asm = t_piece.get(spec.piece, t_piece_here) + time.perf_counter() - t
                nbytes = mat.data.nbytes + piece.data.nbytes
            else:
                mat = o.assemble(name)[name]
                t_asm = time.perf_counter() - t
                nbytes = mat.data.nbytes + (0 if mat.indices is pat.indices else
                                            mat.indices.nbytes + mat.indptr.nbytes)
                t_piece[name] = t_asm
        except MemoryBudgetError:
            rows.append({**base, "operator": name, "note": "over budget"})
            continue
        t_eval = median_time(lambda mat=mat, name=name: _apply(name, mat, fl), 3)
        err = _error(_apply(name, mat, fl), want[name])
        rows.append({**base, "operator": name, "error": err, "search": t_search,
                     "assemble": t_asm, "evaluate": t_eval,
                     "seconds": t_search + t_asm + t_eval, "bytes": nbytes + pat.nbytes})
        del mat, o
    del ops, pat
    gc.collect()
    return rows


def findiff_rows(p, cells, acc_list) -> list:
    """findiff's FD matrices of each accuracy order on the same lattice (with its ghosts)."""
    try:
        import findiff
    except ImportError:  # the report says so (bench/report.py)
        logging.getLogger(__name__).warning(
            "findiff is not installed: the finite-difference baseline is left out "
            "(pip install '.[bench]')")
        return []
    pts = np.asarray(p.points)
    h = 1.0 / cells
    shape = tuple(len(np.unique(pts[:, a])) for a in range(3))
    inside = np.flatnonzero(p.interior)
    fl = fields(pts)
    want = exact(pts[inside])
    rows = []
    for acc in acc_list:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            t0 = time.perf_counter()
            d1 = [findiff.Diff(a, h, acc=acc).matrix(shape).tocsr() for a in range(3)]
            t_d1 = time.perf_counter() - t0
            t0 = time.perf_counter()
            d2 = [(findiff.Diff(a, h, acc=acc) ** 2).matrix(shape).tocsr() for a in range(3)]
            t_d2 = time.perf_counter() - t0
        r1 = [d[inside] for d in d1]
        build = _findiff_builders(d1, d2, r1, inside, sparse.diags(fl["lam"]))
        t_base = {"laplacian": t_d2}
        for name, make in build.items():
            t0 = time.perf_counter()
            mat = make()
            t_asm = t_base.get(name, t_d1) + time.perf_counter() - t0
            t_eval = median_time(lambda mat=mat, name=name: _apply(name, mat, fl), 3)
            err = _error(_apply(name, mat, fl), want[name])
            rows.append({"method": "findiff", "cells": cells, "h": h, "delta": None,
                         "kernel": f"FD acc={acc}", "correction": "-", "operator": name,
                         "per_row": mat.nnz / mat.shape[0], "error": err, "search": 0.0,
                         "assemble": t_asm, "evaluate": t_eval, "seconds": t_asm + t_eval,
                         "bytes": mat.data.nbytes + mat.indices.nbytes + mat.indptr.nbytes})
    return rows


def _findiff_builders(d1, d2, r1, inside, lam):
    """Builders of each operator's FD matrix from the per-axis derivative matrices."""
    z = sparse.csr_matrix(r1[0].shape)
    return {
        "gradient": lambda: sparse.vstack(r1, format="csr"),
        "divergence": lambda: sparse.hstack(r1, format="csr"),
        "curl": lambda: sparse.bmat([[z, -r1[2], r1[1]], [r1[2], z, -r1[0]],
                                     [-r1[1], r1[0], z]], format="csr"),
        "laplacian": lambda: (d2[0][inside] + d2[1][inside] + d2[2][inside]).tocsr(),
        "dissipation": lambda: sum(r1[a] @ lam @ d1[a] for a in range(3)).tocsr(),
    }


def pareto(rows, cost="seconds") -> list:
    """The rows no other row beats in both ``cost`` and error (per operator), cheapest first."""
    out = []
    for name in OPERATORS:
        pts = sorted((r for r in rows if r["operator"] == name and r.get("error") is not None),
                     key=lambda r: (r[cost], r["error"]))
        best = np.inf
        for r in pts:
            if r["error"] < best:
                out.append(r)
                best = r["error"]
    return out


def run(preset: str = "small", *, corrections=None, memory_budget="3 GiB", progress=None):
    """Every row of the study (meshfree and findiff).

    Parameters
    ----------
    preset : {"small", "full"}
        The parameter grid (:data:`PRESETS`).
    corrections : list, optional
        Correction orders (default: the preset's, ``[0, None]``).
    memory_budget : str or int, optional
        Combinations over it are reported and skipped.

    Returns
    -------
    list of dict
    """
    grid = PRESETS[preset]
    corrections = grid["correction"] if corrections is None else list(corrections)
    rows = []
    for cells in grid["cells"]:
        for kernel in grid["kernel"]:
            for delta in grid["delta"]:
                p = unit_lattice(3, cells, delta, kernel)
                for correction in corrections:
                    if progress:
                        progress(f"accuracy: {cells}^3 {kernel} delta={delta} "
                                 f"correction={correction}")
                    try:
                        rows += _ours(p, cells, delta, kernel, correction, memory_budget)
                    except MemoryBudgetError:
                        rows.append({"method": "meshfree", "cells": cells, "delta": delta,
                                     "kernel": kernel, "correction": correction,
                                     "operator": "all", "note": "over budget"})
        if progress:
            progress(f"accuracy: {cells}^3 findiff")
        rows += findiff_rows(unit_lattice(3, cells, 1.5), cells, grid["acc"])
    return rows


def plot(rows, path, cost="seconds"):
    """Error against cost per operator, Pareto front drawn, findiff in black."""
    import matplotlib.ticker
    from matplotlib.lines import Line2D

    from ..plotting import figure, save

    fig = figure(13, 7.5, layout="tight")
    axes = fig.subplots(2, 3)
    colours = {"cubic_spline": "tab:blue", "quintic_spline": "tab:green",
               "wendland_c2": "tab:orange"}
    markers = {0: "o", "none": "x", 1: "s"}
    front = pareto(rows, cost)
    for ax, name in zip(axes.ravel(), OPERATORS, strict=True):
        mine = [r for r in rows if r["operator"] == name and r.get("error") is not None]
        for r in mine:
            if r["method"] == "findiff":
                ax.scatter(r[cost], r["error"], c="k", marker="+", s=40)
            else:
                ax.scatter(r[cost], r["error"], c=colours.get(r["kernel"], "grey"),
                           marker=markers.get(r["correction"], "^"), s=18, alpha=0.7)
        f = [r for r in front if r["operator"] == name]
        if f:
            ax.step([r[cost] for r in f], [r["error"] for r in f], where="post", c="red",
                    lw=1, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(name)
        ax.set_xlabel("search + assembly + 1 evaluation [s]" if cost == "seconds"
                      else "matrix + pattern memory [bytes]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("mean absolute error")
    axes[1][0].set_ylabel("mean absolute error")
    handles = [Line2D([], [], c=c, marker="o", ls="", label=k) for k, c in colours.items()]
    handles += [Line2D([], [], c="grey", marker=m, ls="", label=f"correction {k}")
                for k, m in markers.items()]
    handles += [Line2D([], [], c="k", marker="+", ls="", label="findiff (acc 2/4/6)"),
                Line2D([], [], c="red", label="Pareto front")]
    fig.legend(handles=handles, loc="lower center", ncol=8, fontsize=8)
    fig.get_layout_engine().set(rect=(0, 0.05, 1, 1))
    save(fig, path, dpi=100)
