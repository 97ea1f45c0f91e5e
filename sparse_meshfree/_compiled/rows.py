"""The compiled row pass: every requested operator of a range of rows, row by row.

For each target row (sequentially, in one thread) a row pass gathers the
pairs, applies the correction (solving its small systems), and calls the
writer of every requested operator (:func:`write_row`), which stores the row's
entries straight into the final CSR data arrays. There are two passes:
:func:`paper_rows` (the raw kernel and Shepard's, the paper's Eqs. 4-9) and
:func:`first_order_rows` (``correction=1``, whose fallback rows use the paper's
formulas), so that a program compiles only the one it uses. Both release the
GIL, and :func:`~sparse_meshfree._compiled._threads.run_rows` calls them on
contiguous ranges of rows on every thread; a row's entries depend only on the
row, so the result does not depend on the thread count or the ranges.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .corrections import (
    brookshaw_weights,
    first_order_gradients,
    first_order_values,
    raw_gradients,
    raw_values,
    shepard_gradients,
    shepard_values,
)
from .kernels import kernel_values
from .laplacians import least_squares, paper_weights, renormalised
from .metric import axis_factor, hoop, on_axis
from .pairs import gather, shepard_sums
from .search import STORED, fill_row
from .writers import (
    write_curl,
    write_divergence,
    write_gradient,
    write_interpolation,
    write_laplacian,
)

__all__ = ["FLOAT_PARAMS", "INT_PARAMS", "OPERATOR_SLOTS", "SCRATCH_ROWS", "first_order_rows",
           "paper_rows", "row_pairs", "row_scratch", "shepard_laplacian", "write_row"]

#: Order of the float parameters of :func:`assemble_rows`.
FLOAT_PARAMS = ("smoothing_length", "value_scale", "gradient_scale", "coincidence_squared",
                "max_condition", "axis_cut")
#: Order of the integer parameters (flags are 0/1).
INT_PARAMS = ("dim", "kernel", "correction", "metric_exponent", "laplacian_scheme", "exact",
              "max_count", "system_value", "system_gradient", "system_laplacian")
#: Order of the operator outputs (and of the columns of the ``finite`` flags).
OPERATOR_SLOTS = ("interpolation", "gradient", "curl", "divergence", "laplacian")

#: Largest small system: the 3D least-squares Laplacian (3 + 6 unknowns).
_N = 9

#: Scratch arrays of one row's length per thread, beside ``2 d`` gradient rows: separations
#: (3), distances, volumes, kernel values and factors, values, Laplacian, two temporaries,
#: neighbour radii, the fill's two index buffers, and the two bases of the small systems.
SCRATCH_ROWS = 3 + 4 + 4 + 1 + 2 + 2 * _N


@numba.njit(cache=True, nogil=True)
def row_pairs(r, indptr, indices, self_pos, targets, xb, fp, ip, fill, cols, where, sep, r2, bv,
              w, f, rj):
    """Row ``r``'s pairs and raw kernel values (filling the pattern's row first, when the
    pass fills it); returns ``(p0, count, self pair, target, xi_1 of the target, on axis)``."""
    source, arrays, cut2s, fill_indices, fill_self = fill
    xs = arrays[1]  # the cell list's sorted columns (empty for the other sources)
    k = ip[3]
    p0 = indptr[r]
    t = targets[r]
    if source == STORED:
        cnt = indptr[r + 1] - p0
        gather(p0, cnt, indices, t, xb, xs, k, sep, r2, bv, rj)
    else:
        cnt = fill_row(r, source, targets, xb, arrays, cut2s, indptr, fill_indices, fill_self,
                       cols, where)
        gather(0, cnt, where, t, xb, xs, k, sep, r2, bv, rj)
    ri = xb[t, 0]
    kernel_values(ip[1], cnt, r2, fp[0], fp[1], fp[2], w, f)
    return p0, cnt, self_pos[r] - p0, t, ri, on_axis(k, ri, fp[5])


@numba.njit(cache=True, nogil=True)
def write_row(outs, nnz, p0, cnt, sp, d, k, consistent, ri, axis, rj, vals, grads, lap, scratch):
    """Every requested operator's entries of one row; bit ``s`` of the result is set when
    operator slot ``s`` stored a non-finite entry (``outs``: the five outputs, size 0 when
    not requested)."""
    out_i, out_g, out_c, out_d, out_l = outs
    bad = 0
    if out_i.shape[0] > 0 and not math.isfinite(write_interpolation(out_i, p0, vals, cnt, sp)):
        bad |= 1
    if out_g.shape[0] > 0 and not math.isfinite(write_gradient(out_g, nnz, p0, d, grads, cnt,
                                                               sp)):
        bad |= 2
    if out_c.shape[0] > 0 and not math.isfinite(write_curl(out_c, nnz, p0, d, grads, cnt, sp)):
        bad |= 4
    if out_d.shape[0] > 0 and not math.isfinite(write_divergence(
            out_d, p0, d, grads, cnt, sp, k, consistent, ri, axis, rj, scratch)):
        bad |= 8
    if out_l.shape[0] > 0 and not math.isfinite(write_laplacian(out_l, p0, lap, cnt, sp)):
        bad |= 16
    return bad


@numba.njit(cache=True, nogil=True)
def row_scratch(maxc, d, indices):
    """One thread's scratch of a row of at most ``maxc`` pairs, shared by every row pass.

    Returns ``(sep (3, maxc), r2, bv, w, f, vals, lap, tmp, rj (maxc,) each, grads (d, maxc),
    grad_s (d,), cols, where (maxc + 1,) of indices' dtype)``: the separations, squared
    distances, volumes, kernel values and factors, the value, Laplacian and scratch rows,
    the neighbours' radii, the gradient rows, the Shepard gradient and the fill's buffers.
    """
    return (np.zeros((3, maxc)), np.empty(maxc), np.empty(maxc), np.empty(maxc),
            np.empty(maxc), np.empty(maxc), np.empty(maxc), np.empty(maxc), np.empty(maxc),
            np.empty((d, maxc)), np.zeros(d), np.empty(maxc + 1, dtype=indices.dtype),
            np.empty(maxc + 1, dtype=indices.dtype))


@numba.njit(cache=True, nogil=True)
def shepard_laplacian(cnt, d, k, ri, axis, sep, r2, bv, w, f, inv_s, grad_s, cut2, rj, tmp,
                      lap):
    """Eq. 8 with the Shepard kernel, the fallback of the consistent Laplacians, into ``lap``
    (0 on the self pair left to the caller); returns ``1 / S_i`` (computed when ``inv_s``
    is 0, the row's Shepard sums not yet known)."""
    if inv_s == 0.0:
        inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp)
    brookshaw_weights(0, cnt, d, sep, r2, bv, w, f, inv_s, grad_s, cut2, tmp)
    paper_weights(cnt, k, d, ri, axis, sep, r2, rj, tmp, lap)
    return inv_s


@numba.njit(cache=True, nogil=True)
def paper_rows(r0, r1, indptr, indices, self_pos, targets, xb, fp, ip, outs, fill):
    """Rows ``[r0, r1)`` of the requested operators, raw kernel or Shepard (Eqs. 4-9).

    ``xb`` is the ``(N, 4)`` particle array of :func:`~sparse_meshfree._compiled.pairs.pack`,
    ``fp`` and ``ip`` the parameters (:data:`FLOAT_PARAMS`, :data:`INT_PARAMS`), ``outs``
    the five outputs of :data:`OPERATOR_SLOTS` (size 0: not requested). ``fill`` is
    :meth:`~sparse_meshfree._compiled.search.SearchPlan.fill_args` of a search whose
    fill pass runs here, row by row, into its ``indices`` and ``self_positions``
    (which the pattern arguments are read-only views of), or
    :func:`~sparse_meshfree._compiled.search.no_fill` when the pattern is given.
    Returns the bit mask of :func:`write_row`, or-ed over the rows.
    """
    nnz = indices.shape[0]
    cut2 = fp[3]
    d, corr, k, maxc = ip[0], ip[2], ip[3], ip[6]
    want_v, want_l = outs[0].shape[0] > 0, outs[4].shape[0] > 0
    want_g = outs[1].shape[0] > 0 or outs[2].shape[0] > 0 or outs[3].shape[0] > 0
    sep, r2, bv, w, f, vals, lap, tmp, rj, grads, grad_s, cols, where = \
        row_scratch(maxc, d, indices)
    bad = 0
    for r in range(r0, r1):
        p0, cnt, sp, _, ri, axis = row_pairs(r, indptr, indices, self_pos, targets, xb, fp, ip,
                                             fill, cols, where, sep, r2, bv, w, f, rj)
        inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp) if corr == 0 else 0.0
        if want_v:
            if corr < 0:
                raw_values(cnt, bv, w, vals)
            else:
                shepard_values(cnt, bv, w, inv_s, vals)
        if want_g:
            if corr < 0:
                raw_gradients(cnt, d, sep, bv, f, grads)
            else:
                shepard_gradients(cnt, d, sep, bv, w, f, inv_s, grad_s, True, grads)
        if want_l:
            brookshaw_weights(corr, cnt, d, sep, r2, bv, w, f, inv_s, grad_s, cut2, tmp)
            paper_weights(cnt, k, d, ri, axis, sep, r2, rj, tmp, lap)
            lap[sp] = 0.0
        bad |= write_row(outs, nnz, p0, cnt, sp, d, k, False, ri, axis, rj, vals, grads, lap,
                         tmp)
    return bad


@numba.njit(cache=True, nogil=True)
def first_order_rows(r0, r1, indptr, indices, self_pos, targets, xb, fp, ip, outs, fill, mono,
                     moment_of, first, cond, ok):
    """Rows ``[r0, r1)`` of the requested operators for ``correction=1``.

    As :func:`paper_rows`, plus the tables of the least-squares Laplacian
    (:func:`~sparse_meshfree._compiled.laplacians.least_squares_tables`), and ``cond``,
    ``ok`` (``(3, M)``: the value, gradient and Laplacian systems of every row).
    Ill-conditioned rows fall back to the Shepard value or gradient and to Eq. 8.
    """
    nnz = indices.shape[0]
    l, cut2, max_cond = fp[0], fp[3], fp[4]
    d, k, scheme, exact, maxc = ip[0], ip[3], ip[4], ip[5] != 0, ip[6]
    values = outs[0].shape[0] > 0 or ip[7] != 0
    laplacian = outs[4].shape[0] > 0 or ip[9] != 0
    renorm = scheme == 1 and laplacian
    gradients = (outs[1].shape[0] > 0 or outs[2].shape[0] > 0 or outs[3].shape[0] > 0
                 or ip[8] != 0 or renorm)
    sep, r2, bv, w, f, vals, lap, tmp, rj, grads, grad_s, cols, where = \
        row_scratch(maxc, d, indices)
    kappa, gt = np.empty(maxc), np.empty((d, maxc))
    basis, kbasis = np.zeros((_N, maxc)), np.zeros((_N, maxc))
    a, c, wk, lu = np.empty((_N, _N)), np.empty((_N + 2, _N)), np.empty((_N, _N)), \
        np.empty((_N, _N))
    rhs, coef = np.zeros((_N, d)), np.zeros((_N, d))
    moments = np.empty(first.shape[0])
    piv = np.empty(_N, dtype=np.int64)
    eps = np.empty(d)
    eye = np.eye(d)
    bad = 0
    for r in range(r0, r1):
        p0, cnt, sp, _, ri, axis = row_pairs(r, indptr, indices, self_pos, targets, xb, fp, ip,
                                             fill, cols, where, sep, r2, bv, w, f, rj)
        inv_s = 0.0  # the Shepard sums, computed for the first fallback of the row
        if values:
            cv, good = first_order_values(cnt, d, sep, bv, w, l, max_cond, exact, basis, tmp,
                                          a, rhs, coef, c, wk, vals)
            cond[0, r], ok[0, r] = cv, good
            if not good:
                inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp)
                shepard_values(cnt, bv, w, inv_s, vals)
        grad_ok = True
        if gradients:
            cg, grad_ok = first_order_gradients(cnt, d, sp, sep, bv, f, max_cond, exact, tmp, a,
                                                eye, coef, c, wk, gt, grads)
            cond[1, r], ok[1, r] = cg, grad_ok
            if not grad_ok:
                if inv_s == 0.0:
                    inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp)
                shepard_gradients(cnt, d, sep, bv, w, f, inv_s, grad_s, True, grads)
                shepard_gradients(cnt, d, sep, bv, w, f, inv_s, grad_s, False, gt)
        if laplacian:
            if scheme == 0:
                cl, good = least_squares(
                    cnt, d, l, l * hoop(k, ri, axis), axis_factor(k, axis), k > 0, sep, r2, bv,
                    f, cut2, mono, moment_of, first, max_cond, exact, basis, kbasis, kappa,
                    moments, a, rhs, coef, c, wk, lap)
            else:
                cl, good = renormalised(
                    cnt, d, hoop(k, ri, axis), axis_factor(k, axis), k > 0, sep, r2, bv, gt,
                    grads, cut2, mono, max_cond, exact, basis, kappa, tmp, a, rhs, coef, eps, lu,
                    wk, piv, lap)
                good = good and grad_ok
            cond[2, r], ok[2, r] = cl, good
            if not good:
                inv_s = shepard_laplacian(cnt, d, k, ri, axis, sep, r2, bv, w, f, inv_s, grad_s,
                                          cut2, rj, tmp, lap)
            lap[sp] = 0.0
        bad |= write_row(outs, nnz, p0, cnt, sp, d, k, True, ri, axis, rj, vals, grads, lap,
                         tmp)
    return bad
