"""The compiled row pass of the higher-order corrections (``correction=2, 3, 4``).

The compiled counterpart of :class:`~sparse_meshfree.correction.HighOrder`: per
row, the monomial basis ``P(d_ij)`` of :mod:`sparse_meshfree.polynomials` up to
the largest degree needed, one kernel-weighted moment matrix
``M_i = sum_j b_j W_ij P(d_ij) P(d_ij)^T`` (``d_ij = x_j - x_i``), and from its
leading blocks the small symmetric systems of the interpolation (RKPM of degree
``p``, the constant included), of the gradient and of the Laplacian (GMLS in
difference form, the constant excluded). A system that is singular or whose
condition number exceeds ``max_condition`` is retried at the next lower degree
(a smaller leading block of the same moments); below degree 1 (values,
gradients) or 2 (Laplacian) the row uses the paper's Shepard kernel (Eqs. 4-8).
Outputs follow :mod:`sparse_meshfree._compiled.corrections` (``vals = b_j W^R_ij``,
``grads = b_j grad_i W^R_ij``, Laplacian pair weights with 0 on the self pair).
"""

from __future__ import annotations

import numba
import numpy as np

from .corrections import shepard_gradients, shepard_values
from .linalg import solve_symmetric
from .metric import axis_factor, hoop
from .pairs import dot, shepard_sums, total
from .rows import row_pairs, row_scratch, shepard_laplacian, write_row

__all__ = ["high_order_rows", "polynomial_moments"]


@numba.njit(cache=True, nogil=True)
def polynomial_moments(cnt, n, ne, sep, l, omega, table, moment_of, ext, wb, moments, mom):
    """The monomials of degree ``<= 2 q`` per pair (``ext``, ``(>= ne, >= cnt)``; its first
    ``n`` rows are the basis ``P(d_ij)``), ``omega_j P`` (``wb``), their ``ne`` distinct
    moments and the moment matrix ``M = sum_j omega_j P P^T`` (``mom``, ``(>= n, >= n)``),
    from :func:`~sparse_meshfree.polynomials.basis_table` of degree ``2 q`` and
    :func:`~sparse_meshfree.polynomials.moment_index`."""
    inv_l = 1.0 / l
    for p in range(cnt):
        ext[0, p] = 1.0
    for u in range(1, ne):
        par, ax = table[u, 0], table[u, 1]
        for p in range(cnt):
            ext[u, p] = ext[par, p] * (-sep[ax, p] * inv_l)
    for e in range(ne):
        moments[e] = dot(omega, ext[e], cnt)
    for u in range(n):
        for p in range(cnt):
            wb[u, p] = omega[p] * ext[u, p]
        for v in range(n):
            mom[u, v] = moments[moment_of[u, v]]


@numba.njit(cache=True, nogil=True)
def _combine(cnt, lo, n, wb, coef, col, scale, out):
    """``out_p = scale sum_{u = lo}^{n - 1} wb[u, p] coef[u - lo, col]``."""
    for p in range(cnt):
        out[p] = 0.0
    for u in range(lo, n):
        cu = coef[u - lo, col] * scale
        for p in range(cnt):
            out[p] += cu * wb[u, p]


@numba.njit(cache=True, nogil=True)
def _values(cnt, degree, sizes, mom, wb, max_cond, exact, rhs, coef, c, wk, vals):
    """RKPM values of the highest usable degree ``<= degree``;
    ``(condition at degree, reached)``."""
    first = np.nan
    for q in range(degree, 0, -1):
        n = sizes[q]
        for u in range(n):
            rhs[u, 0] = 0.0
        rhs[0, 0] = 1.0
        cond, good = solve_symmetric(mom, n, rhs, coef, 1, max_cond, exact, c, wk)
        if q == degree:
            first = cond
        if good:
            _combine(cnt, 0, n, wb, coef, 0, 1.0, vals)
            return first, q
    return first, 0


@numba.njit(cache=True, nogil=True)
def _difference_system(n, mom, sub):
    """``sub = mom[1:n, 1:n]``: the moments without the constant (difference form)."""
    for u in range(1, n):
        for v in range(1, n):
            sub[u - 1, v - 1] = mom[u, v]


@numba.njit(cache=True, nogil=True)
def _gradients(cnt, d, sp, degree, sizes, sub, wb, l, max_cond, exact, rhs, coef, c, wk,
               grads):
    """GMLS gradient weights ``b_j grad_i W^R_ij`` of the highest usable degree ``<= degree``
    (the self pair ``-sum_{j != i}``); ``(condition at degree, reached)``."""
    first = np.nan
    for q in range(degree, 0, -1):
        n = sizes[q]
        for u in range(n - 1):
            for a in range(d):
                rhs[u, a] = 1.0 if u == a else 0.0  # monomials 1..d are d_a / l
        cond, good = solve_symmetric(sub, n - 1, rhs, coef, d, max_cond, exact, c, wk)
        if q == degree:
            first = cond
        if good:
            for a in range(d):
                _combine(cnt, 1, n, wb, coef, a, 1.0 / l, grads[a])
                grads[a, sp] = 0.0
                grads[a, sp] = -total(grads[a], cnt)
            return first, q
    return first, 0


@numba.njit(cache=True, nogil=True)
def _laplacian(cnt, sp, degree, sizes, table, sub, wb, l, hoop_l, axis_f, max_cond, exact,
               rhs, coef, c, wk, lap):
    """GMLS Laplacian pair weights of the highest usable degree ``<= degree`` (``>= 2``),
    targets ``t = [l m_i, 2 (I_k)]`` as the least-squares Laplacian of ``correction=1``;
    ``(condition at degree, reached)``."""
    first = np.nan
    for q in range(degree, 1, -1):
        n = sizes[q]
        for u in range(1, n):
            t = 0.0
            if table[u, 2] == 0:
                t = hoop_l
            sq = table[u, 3]
            if sq >= 0:
                t = 2.0 * axis_f if sq == 0 else 2.0
            rhs[u - 1, 0] = t
        cond, good = solve_symmetric(sub, n - 1, rhs, coef, 1, max_cond, exact, c, wk)
        if q == degree:
            first = cond
        if good:
            _combine(cnt, 1, n, wb, coef, 0, 1.0 / (l * l), lap)
            lap[sp] = 0.0
            return first, q
    return first, 0


@numba.njit(cache=True, nogil=True)
def high_order_rows(r0, r1, indptr, indices, self_pos, targets, xb, fp, ip, outs, fill, table,
                    moment_of, sizes, degrees, cond, ok, reached):
    """Rows ``[r0, r1)`` of the requested operators for ``correction=p >= 2``.

    As :func:`~sparse_meshfree._compiled.rows.first_order_rows`, with the basis
    ``table`` (up to twice the largest degree), ``moment_of``
    (:func:`~sparse_meshfree.polynomials.moment_index`) and ``sizes`` (``sizes[q]``:
    monomials of degree ``<= q``),
    ``degrees = (p, Laplacian degree)``, and per row and system (interpolation,
    gradient, Laplacian) ``cond`` (of the requested degree's system), ``ok``
    (the requested degree was reached) and ``reached`` (the degree used;
    0: the paper's Shepard scheme).
    """
    nnz = indices.shape[0]
    l, cut2, max_cond = fp[0], fp[3], fp[4]
    d, k, exact, maxc = ip[0], ip[3], ip[5] != 0, ip[6]
    values = outs[0].shape[0] > 0 or ip[7] != 0
    laplacian = outs[4].shape[0] > 0 or ip[9] != 0
    gradients = (outs[1].shape[0] > 0 or outs[2].shape[0] > 0 or outs[3].shape[0] > 0
                 or ip[8] != 0)
    p_deg, l_deg = degrees[0], degrees[1]
    top = max(p_deg if (values or gradients) else 0, l_deg if laplacian else 0)
    nb = sizes[top]
    ne = sizes[2 * top]
    sep, r2, bv, w, f, vals, lap, tmp, rj, grads, grad_s, cols, where = \
        row_scratch(maxc, d, indices)
    omega = np.empty(maxc)
    ext, wb, moments = np.empty((ne, maxc)), np.empty((nb, maxc)), np.empty(ne)
    mom, sub, wk = np.empty((nb, nb)), np.empty((nb, nb)), np.empty((nb, nb))
    c = np.empty((nb + 2, nb))
    rhs, coef = np.zeros((nb, d)), np.zeros((nb, d))
    bad = 0
    for r in range(r0, r1):
        p0, cnt, sp, _, ri, axis = row_pairs(r, indptr, indices, self_pos, targets, xb, fp, ip,
                                             fill, cols, where, sep, r2, bv, w, f, rj)
        for p in range(cnt):
            omega[p] = bv[p] * w[p]
        polynomial_moments(cnt, nb, ne, sep, l, omega, table, moment_of, ext, wb, moments, mom)
        if gradients or laplacian:
            _difference_system(nb, mom, sub)
        inv_s = 0.0  # the Shepard sums, computed for the first fallback of the row
        if values:
            cv, q = _values(cnt, p_deg, sizes, mom, wb, max_cond, exact, rhs, coef, c, wk, vals)
            cond[0, r], ok[0, r], reached[0, r] = cv, q == p_deg, q
            if q == 0:
                inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp)
                shepard_values(cnt, bv, w, inv_s, vals)
        if gradients:
            cg, q = _gradients(cnt, d, sp, p_deg, sizes, sub, wb, l, max_cond, exact, rhs, coef,
                               c, wk, grads)
            cond[1, r], ok[1, r], reached[1, r] = cg, q == p_deg, q
            if q == 0:
                if inv_s == 0.0:
                    inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp)
                shepard_gradients(cnt, d, sep, bv, w, f, inv_s, grad_s, True, grads)
        if laplacian:
            cl, q = _laplacian(cnt, sp, l_deg, sizes, table, sub, wb, l, l * hoop(k, ri, axis),
                               axis_factor(k, axis), max_cond, exact, rhs, coef, c, wk, lap)
            cond[2, r], ok[2, r], reached[2, r] = cl, q == l_deg, q
            if q == 0:
                inv_s = shepard_laplacian(cnt, d, k, ri, axis, sep, r2, bv, w, f, inv_s, grad_s,
                                          cut2, rj, tmp, lap)
                lap[sp] = 0.0
        bad |= write_row(outs, nnz, p0, cnt, sp, d, k, True, ri, axis, rj, vals, grads, lap,
                         tmp)
    return bad
