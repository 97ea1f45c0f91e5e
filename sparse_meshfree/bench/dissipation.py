"""What a new lambda costs: ``Operators.dissipation(lam)`` against a full assembly.

A full assembly is what a fresh dissipation matrix costs without the
parameterised product: neighbour search, kernel and correction values, the
Brookshaw pieces and the lambda product. A new lambda reuses the pieces: one
pass over the nonzeros, into fresh memory (``dissipation(lam)``) or into an
earlier result (``dissipation(lam, out=D)``). Fresh memory has a cost of its
own, the first touch of its pages, which is measured separately in the same
run (``np.empty`` + one write of an array of the entries' size), and so is the
memory floor of a pass over the entries: one ``numpy.add`` of two arrays of
the entries' size into a third.
"""

from __future__ import annotations

import gc

import numpy as np

from .. import Operators
from ._util import median_time, unit_lattice

__all__ = ["SIZES", "run"]

#: Cells per axis of the 3D lattices.
SIZES = {"small": [20], "full": [40, 100]}


def run(preset: str = "small", *, delta: float = 1.5, progress=None):
    """Rows per size: full, new-lambda and in-place times, the memory floor, ratios.

    Returns
    -------
    list of dict
    """
    rows = []
    warm = Operators.from_particles(unit_lattice(3, 6, delta), delta=delta)
    warm.dissipation(1.0)  # compile / load the loops outside the timings
    for cells in SIZES[preset]:
        p = unit_lattice(3, cells, delta)
        rng = np.random.default_rng(0)
        lam1, lam2 = rng.uniform(1, 2, p.n), rng.uniform(1, 2, p.n)
        big = cells >= 80
        collect = gc.collect if cells >= 30 else None
        if progress:
            progress(f"dissipation: {cells}^3")
        holder = {}

        def full(holder=holder, p=p, lam1=lam1):
            holder.clear()
            holder["ops"] = Operators.from_particles(p, delta=delta)
            holder["d"] = holder["ops"].dissipation(lam1)

        t_full = median_time(full, 3, setup=collect)
        ops, d = holder["ops"], holder["d"]
        reps = 5 if big else 7
        t_new = median_time(lambda ops=ops, lam2=lam2: ops.dissipation(lam2), reps,
                            setup=collect)
        t_out = median_time(lambda ops=ops, d=d, lam2=lam2: ops.dissipation(lam2, out=d), reps)

        def touch(n=d.nnz, dt=d.data.dtype):
            np.empty(n, dtype=dt).fill(0.0)

        t_touch = median_time(touch, reps, setup=collect)
        a, b = d.data.copy(), ops.laplacian().data
        t_add = median_time(lambda a=a, b=b, c=d.data: np.add(a, b, out=c), reps)
        del a
        ops.dissipation(lam2, out=d)  # d was overwritten by the add
        nnz = d.nnz
        rows.append({"cells": cells, "N": p.n, "nnz": nnz, "full": t_full, "new": t_new,
                     "in_place": t_out, "first_touch": t_touch,
                     "touch_per_gib": t_touch / (d.data.nbytes / 2**30), "add": t_add,
                     "ns_new": t_new / nnz * 1e9, "ns_in_place": t_out / nnz * 1e9,
                     "ratio_new": t_full / t_new, "ratio_in_place": t_full / t_out,
                     "in_place_over_add": t_out / t_add})
        del ops, d, holder
        gc.collect()
    return rows
