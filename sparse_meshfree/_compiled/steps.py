"""The row steps of the paper's kernels and of ``correction=1``, for the row pass.

A correction supplies one row step to the skeleton of
:mod:`~sparse_meshfree._compiled.rows`: ``step(r, row, prm, tables, work)``
writes the row's corrected values ``row.vals``, gradients ``row.grads`` and
Laplacian weights ``row.lap`` (those the pass asks for), and ``make_work(prm,
tables)`` allocates its scratch once per chunk of rows. ``tables`` is the
correction's own named tuple: what it reads (index tables) and what it records
per row (condition numbers, usable rows).

* The paper (Eqs. 4-9; :class:`~sparse_meshfree.correction.NoCorrection` and
  :class:`~sparse_meshfree.correction.Shepard`): :func:`paper_step`,
  :data:`PaperTables`.
* ``correction=1`` (:class:`~sparse_meshfree.correction.FirstOrder`):
  :func:`first_order_step`, :data:`FirstOrderTables`; ill-conditioned rows fall back
  to the Shepard value or gradient and to Eq. 8.

The higher orders' step is :mod:`~sparse_meshfree._compiled.high_order`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .cache import compiled
from .corrections import (
    brookshaw_weights,
    first_order_gradients,
    first_order_values,
    raw_gradients,
    raw_values,
    shepard_gradients,
    shepard_values,
)
from .laplacians import least_squares, paper_weights, renormalised, shepard_laplacian
from .metric import axis_factor, hoop
from .pairs import shepard_sums

__all__ = ["FirstOrderTables", "FirstOrderWork", "PaperTables", "first_order_step",
           "first_order_work", "paper_step", "paper_work"]

#: The paper's kernels: ``shepard`` (Shepard's correction, else the raw kernel).
PaperTables = namedtuple("PaperTables", ["shepard"])

#: ``correction=1``: the least-squares Laplacian's tables ``mono, moment_of, first``
#: (:func:`~sparse_meshfree._compiled.laplacians.least_squares_tables`) and per row and
#: system (interpolation, gradient, Laplacian) ``cond`` and ``ok``, ``(3, M)``, and the
#: symmetric ``solve`` (:func:`~sparse_meshfree._compiled.linalg.symmetric_solver`: the
#: main pass's certifies only, and a row it leaves undecided goes to the fallback pass).
FirstOrderTables = namedtuple("FirstOrderTables", ["mono", "moment_of", "first", "cond", "ok",
                                                   "solve"])

#: ``correction=1``'s scratch of one thread.
FirstOrderWork = namedtuple("FirstOrderWork", ["kappa", "gt", "basis", "kbasis", "a", "c",
                                               "wk", "lu", "rhs", "coef", "moments", "piv",
                                               "eps", "eye"])

#: Largest small system: the 3D least-squares Laplacian (3 + 6 unknowns).
_N = 9

#: What a pass computes, bound into each pass's copy of the step by
#: :func:`~sparse_meshfree._compiled.rows.row_pass` as compile-time constants, so that the
#: branches a pass does not take are not compiled: the corrected values, gradients and
#: Laplacian weights (:data:`~sparse_meshfree._compiled.structures.SYSTEMS`), the
#: consistent Laplacian of ``correction=1`` (False: least squares, True: renormalised), and
#: ``FALLBACK``: the step may fall back to the paper's Shepard kernel (the fallback pass);
#: else a row that needs it returns False, and the fallback pass computes it again.
VALUES = GRADIENTS = LAPLACIAN = True
RENORMALISED = False
FALLBACK = True


@compiled(inline="always")
def paper_work(prm, tables):
    """The paper's kernels need no scratch beyond the row's."""
    return 0


@compiled(inline="always")
def paper_step(r, row, prm, tables, work):
    """Raw kernel or Shepard (Eqs. 4-9): values, gradients and the Eq. 8 weights."""
    cnt, d, sep, bv, w, f, grad_s, tmp = (row.cnt, prm.dim, row.sep, row.bv, row.w, row.f,
                                          row.grad_s, row.tmp)
    shepard = tables.shepard
    inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp) if shepard else 0.0
    if VALUES:
        if shepard:
            shepard_values(cnt, bv, w, inv_s, row.vals)
        else:
            raw_values(cnt, bv, w, row.vals)
    if GRADIENTS:
        if shepard:
            shepard_gradients(cnt, d, sep, bv, w, f, inv_s, grad_s, np.True_, row.grads)
        else:
            raw_gradients(cnt, d, sep, bv, f, row.grads)
    if LAPLACIAN:
        brookshaw_weights(0 if shepard else -1, cnt, d, sep, row.r2, bv, w, f, inv_s, grad_s,
                          row.cut2, tmp)
        paper_weights(cnt, prm.metric_exponent, d, row.ri, row.axis, sep, row.r2, row.rj, tmp,
                      row.lap)
        row.lap[row.sp] = 0.0
    return True


@compiled(inline="always")
def first_order_work(prm, tables):
    """``correction=1``'s :data:`FirstOrderWork` for rows of at most ``prm.max_count`` pairs."""
    maxc, d = prm.max_count, prm.dim
    eye = np.zeros((d, d))  # not np.eye: one more numba helper to compile
    for e in range(d):
        eye[e, e] = 1.0
    return FirstOrderWork(np.empty(maxc), np.empty((d, maxc)), np.zeros((_N, maxc)),
                          np.zeros((_N, maxc)), np.empty((_N, _N)), np.empty((_N + 2, _N)),
                          np.empty((_N, _N)), np.empty((_N, _N)), np.zeros((_N, d)),
                          np.zeros((_N, d)), np.empty(tables.first.shape[0]),
                          np.empty(_N, dtype=np.int64), np.empty(d), eye)


@compiled(inline="always")
def first_order_step(r, row, prm, tables, work):
    """``correction=1``: linear RKPM values, Bonet-Lok gradients, the consistent Laplacian;
    each system's condition and usability recorded in ``tables.cond[:, r]``, ``tables.ok``.
    Returns False when a system is unusable and the pass does not fall back (``FALLBACK``)."""
    cnt, d, k, sep, bv, w, f = (row.cnt, prm.dim, prm.metric_exponent, row.sep, row.bv,
                                row.w, row.f)
    cond, ok = tables.cond, tables.ok
    inv_s = 0.0  # the Shepard sums, computed for the first fallback of the row
    if VALUES:
        cv, good = first_order_values(row, prm, tables, work)
        cond[0, r], ok[0, r] = cv, good
        if not good:
            if not FALLBACK:
                return False
            inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, row.grad_s, row.tmp)
            shepard_values(cnt, bv, w, inv_s, row.vals)
    grad_ok = True
    if GRADIENTS:
        cg, grad_ok = first_order_gradients(row, prm, tables, work)
        cond[1, r], ok[1, r] = cg, grad_ok
        if not grad_ok:
            if not FALLBACK:
                return False
            if inv_s == 0.0:
                inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, row.grad_s, row.tmp)
            shepard_gradients(cnt, d, sep, bv, w, f, inv_s, row.grad_s, np.True_, row.grads)
            shepard_gradients(cnt, d, sep, bv, w, f, inv_s, row.grad_s, np.False_, work.gt)
    if LAPLACIAN:
        if not RENORMALISED:
            cl, good = least_squares(row, prm, tables, work,
                                     row.l * hoop(k, row.ri, row.axis),
                                     axis_factor(k, row.axis))
        else:
            cl, good = renormalised(row, prm, tables, work, hoop(k, row.ri, row.axis),
                                    axis_factor(k, row.axis))
            good = good and grad_ok
        cond[2, r], ok[2, r] = cl, good
        if not good:
            if not FALLBACK:
                return False
            inv_s = shepard_laplacian(row, prm, inv_s)
        row.lap[row.sp] = 0.0
    return True
