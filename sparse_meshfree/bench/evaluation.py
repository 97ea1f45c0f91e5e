"""Assembled matrix against matrix-free evaluation of the same formula.

The matrix-free evaluation walks the same pattern block by block: the compiled
row pass forms one block of rows' entries, they are applied to the field and
dropped, so the whole matrix is never stored. Both share the neighbour search,
which is not counted. Assembling pays after
``k = t_assemble / (t_direct - t_spmv)`` evaluations.
"""

from __future__ import annotations

import math

import numpy as np

from .. import Operators
from ..assembly import assemble
from ..registry import get_operator
from ._util import median_time, unit_lattice

__all__ = ["SIZES", "matrix_free", "run"]

SIZES = {"small": [16], "full": [40]}
NAMES = ("interpolation", "gradient", "laplacian")


#: Pairs per block of the matrix-free evaluation (its entries are transient).
BLOCK_PAIRS = 1 << 20


def matrix_free(ops: Operators, name: str, f: np.ndarray) -> np.ndarray:
    """Apply operator ``name`` to ``f`` block of rows by block of rows, storing no matrix.

    Parameters
    ----------
    ops : Operators
    name : {"interpolation", "gradient", "laplacian"}
        A scalar-input operator.
    f : (N,) float array

    Returns
    -------
    (R*M,) float array
        Equal to ``ops.<name>() @ f`` to rounding (``R`` block rows).
    """
    spec = get_operator(name)
    if spec.input_rank != 0 or spec.writer is None:
        raise ValueError(f"matrix_free has no {name!r}")
    pat = ops.pattern
    m = ops.n_targets
    r = spec.components(ops.dim)
    out = np.empty(r * m)
    for start, stop in pat.row_blocks(BLOCK_PAIRS):
        a = assemble(pat.rows(start, stop), ops.particles.points, ops.particles.volumes,
                     ops.kernel, ops.smoothing_length, ops.correction, ops.coords, [name],
                     max_block_pairs=ops.max_block_pairs)[name]
        y = a @ f
        rows = stop - start
        for br in range(r):
            out[br * m + start:br * m + stop] = y[br * rows:(br + 1) * rows]
    return out


def run(preset: str = "small", *, delta: float = 1.5, progress=None):
    """Rows: assembly, SpMV and matrix-free times and the break-even count.

    Returns
    -------
    list of dict
    """
    rows = []
    for cells in SIZES[preset]:
        p = unit_lattice(3, cells, delta)
        pat = Operators.from_particles(p, delta=delta).pattern
        f = np.random.default_rng(0).random(p.n)
        for name in NAMES:
            if progress:
                progress(f"evaluation: {cells}^3 {name}")
            holder = {}

            def build(name=name, holder=holder, p=p, pat=pat):
                holder["ops"] = Operators.from_particles(p, delta=delta, pattern=pat)
                holder["a"] = holder["ops"].assemble(name)[name]

            t_asm = median_time(build, 3)
            ops, a = holder["ops"], holder["a"]
            t_spmv = median_time(lambda a=a, f=f: a @ f, 5, min_time=0.2)
            t_direct = median_time(lambda ops=ops, name=name, f=f: matrix_free(ops, name, f), 3)
            err = np.abs(matrix_free(ops, name, f) - a @ f).max() / np.abs(a @ f).max()
            gain = t_direct - t_spmv
            rows.append({"operator": name, "cells": cells, "nnz": a.nnz, "assemble": t_asm,
                         "spmv": t_spmv, "direct": t_direct,
                         "break_even": math.ceil(t_asm / gain) if gain > 0 else None,
                         "speedup": t_direct / t_spmv, "agreement": err})
    return rows
