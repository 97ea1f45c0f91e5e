"""Compiled Laplacian pair weights of one row: Eq. 8 and the consistent schemes.

Every scheme gives the off-diagonal weights ``L_ij`` of the row (0 on the self
pair); the writer puts ``-sum_j L_ij`` on the diagonal. The formulas are those
of :mod:`sparse_meshfree.second_derivatives` (least squares, renormalised) and
of the paper's Eq. 8 with the metric factor of Eq. 11.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from ..second_derivatives import quadratic_monomials
from .cache import compiled
from .corrections import brookshaw_weights
from .linalg import solve_general
from .metric import brookshaw_factor, ratio
from .pairs import dot, shepard_sums

__all__ = ["least_squares", "least_squares_tables", "paper_weights",
           "renormalised", "shepard_laplacian"]



@cache
def least_squares_tables(dim: int) -> tuple[np.ndarray, ...]:
    """Index tables of the quadratic fit in ``dim`` coordinates.

    Returns
    -------
    mono : (Q, 2) int64 array
        ``(c, e)``, ``c <= e``, of the quadratic monomials (``Q = d (d + 1) / 2``).
    moment_of : (n, n) int64 array
        Which distinct moment ``sum_j kappa_ij d^alpha`` each entry of the ``n x n``
        normal matrix is (``n = d + Q``; entries with equal powers ``alpha`` share one).
    first : (K, 2) int64 array
        For each distinct moment, the entry ``(u, v)`` that computes it (the first
        in row-major order of the upper triangle).
    """
    mono = quadratic_monomials(dim)
    powers = [(a,) for a in range(dim)] + mono
    n = len(powers)
    moment_of = np.empty((n, n), dtype=np.int64)
    first, seen = [], {}
    for u in range(n):
        for v in range(u, n):
            alpha = tuple(sorted(powers[u] + powers[v]))
            if alpha not in seen:
                seen[alpha] = len(first)
                first.append((u, v))
            moment_of[u, v] = moment_of[v, u] = seen[alpha]
    return (np.array(mono, dtype=np.int64).reshape(-1, 2), moment_of,
            np.array(first, dtype=np.int64).reshape(-1, 2))


@compiled(python=False)
def paper_weights(cnt, k, d, ri, axis, sep, r2, rj, brook, out):
    """Eq. 8 off-diagonal entries ``-2 1Omega_ij K_ij`` from the Brookshaw weights ``brook``
    (``rj``: the neighbours' radii, radial systems)."""
    if k == 0:
        for p in range(cnt):
            out[p] = -2.0 * brook[p]
        return
    for p in range(cnt):
        e1 = sep[0, p] * sep[0, p] / r2[p] if r2[p] > 0.0 else 0.0
        rho = ratio(ri, rj[p], axis)
        out[p] = -2.0 * (brook[p] * brookshaw_factor(k, rho, e1, d, axis))


@compiled(inline="always")
def _second_targets(mono, axis_f, out, col):
    """``2 (I_k)_ce`` of each quadratic monomial (``2 (1 + k)`` radially on the axis)."""
    for u in range(mono.shape[0]):
        c, e = mono[u, 0], mono[u, 1]
        out[u, col] = 0.0 if c != e else (2.0 * axis_f if c == 0 else 2.0)


@compiled(python=False)
def least_squares(row, prm, tables, work, hoop_l, axis_f):
    """Weighted least-squares (GFD) Laplacian weights ``kappa p . A^-1 t / l^2`` into
    ``row.lap``.

    ``kappa_ij = 2 l^2 b_j (d_ij . grad_i W_ij) / max(|d_ij|^2, cut^2)``, ``p(d) =
    [d / l, d_c d_e / l^2]``, ``A_i = sum_j kappa p p^T``, ``t_i = [l m_i, 2 (I_k)]``
    (``hoop_l = l k / xi_1i``, ``axis_f`` the axis factor); ``tables`` holds the
    monomials (:func:`least_squares_tables`), ``work`` the scratch (``basis`` and
    ``kbasis`` ``(9, >= cnt)`` whose rows beyond ``n`` stay zero, ``coef`` likewise).
    Returns ``(condition, ok)``; ``row.lap`` holds the weights only where ok.
    """
    cnt, d, sep, r2, bv, f, out = row.cnt, prm.dim, row.sep, row.r2, row.bv, row.f, row.lap
    l, cut2, radial = row.l, row.cut2, prm.metric_exponent > 0
    mono, moment_of, first = tables.mono, tables.moment_of, tables.first
    basis, kbasis, kappa, moments, a, rhs, coef, c, wk = (
        work.basis, work.kbasis, work.kappa, work.moments, work.a, work.rhs, work.coef,
        work.c, work.wk)
    q = mono.shape[0]
    n = d + q
    ll2 = 2.0 * l * l
    for p in range(cnt):  # d_ij . grad_i W_ij = -F_ij |r_ij|^2
        kappa[p] = ll2 * bv[p] * (-(f[p] * r2[p]) / max(r2[p], cut2))
    inv_l = 1.0 / l
    for e in range(d):
        for p in range(cnt):
            basis[e, p] = -sep[e, p] * inv_l
    for u in range(q):
        c0, e0 = mono[u, 0], mono[u, 1]
        for p in range(cnt):
            basis[d + u, p] = basis[c0, p] * basis[e0, p]
    for u in range(n):
        for p in range(cnt):
            kbasis[u, p] = kappa[p] * basis[u, p]
    for m in range(first.shape[0]):
        moments[m] = dot(kbasis[first[m, 0]], basis[first[m, 1]], cnt)
    for u in range(n):
        for v in range(n):
            a[u, v] = moments[moment_of[u, v]]
        rhs[u, 0] = 0.0
    if radial:
        rhs[0, 0] = hoop_l
    _second_targets(mono, axis_f, rhs[d:], 0)
    cond, ok = tables.solve(a, n, rhs, coef, 1, prm.max_condition, prm.exact, c, wk)
    if ok:
        # kappa_ij (p_ij . coef) / l^2 = kbasis_ij . coef / l^2, the nine terms in one pass
        # (rows of kbasis and entries of coef beyond n are zero)
        inv_ll = 1.0 / (l * l)
        c0, c1, c2, c3, c4 = coef[0, 0], coef[1, 0], coef[2, 0], coef[3, 0], coef[4, 0]
        c5, c6, c7, c8 = coef[5, 0], coef[6, 0], coef[7, 0], coef[8, 0]
        for p in range(cnt):
            out[p] = (c0 * kbasis[0, p] + c1 * kbasis[1, p] + c2 * kbasis[2, p]
                      + c3 * kbasis[3, p] + c4 * kbasis[4, p] + c5 * kbasis[5, p]
                      + c6 * kbasis[6, p] + c7 * kbasis[7, p] + c8 * kbasis[8, p]) * inv_ll
    return cond, ok


@compiled(python=False)
def renormalised(row, prm, tables, work, hoop_i, axis_f):
    """Fatehi-Manzari renormalised Laplacian weights (see ``second_derivatives``) into
    ``row.lap``.

    ``work.gt`` is the row's corrected kernel gradient, ``row.grads = b_j gt``;
    ``hoop_i = k / xi_1i`` (0 on the axis), ``axis_f`` the axis factor.
    ``work.basis`` receives the coefficients ``F_u`` of ``B^`` per pair. Returns
    ``(condition, ok)`` of the system for ``B^``; ``row.lap`` is written only where ok.
    """
    cnt, d, sep, r2, bv, grads, tmp, out = (row.cnt, prm.dim, row.sep, row.r2, row.bv,
                                            row.grads, row.tmp, row.lap)
    cut2, radial, mono = row.cut2, prm.metric_exponent > 0, tables.mono
    gt, basis, t, a, rhs, coef, eps, lu, wk, piv = (
        work.gt, work.basis, work.kappa, work.a, work.rhs, work.coef, work.eps, work.lu,
        work.wk, work.piv)
    q = mono.shape[0]
    for p in range(cnt):
        tmp[p] = 2.0 * bv[p] / max(r2[p], cut2)
    for u in range(q):
        c0, e0 = mono[u, 0], mono[u, 1]
        for p in range(cnt):
            if c0 == e0:
                basis[u, p] = tmp[p] * ((-sep[c0, p]) * gt[c0, p])
            else:
                basis[u, p] = tmp[p] * ((-sep[c0, p]) * gt[e0, p] + (-sep[e0, p]) * gt[c0, p])
    _second_targets(mono, axis_f, rhs, 0)
    for v in range(q):
        c0, e0 = mono[v, 0], mono[v, 1]
        for p in range(cnt):
            tmp[p] = (-sep[c0, p]) * (-sep[e0, p])
            t[p] = tmp[p]
        for e in range(d):
            eps[e] = dot(grads[e], tmp, cnt)
            for p in range(cnt):
                t[p] -= (-sep[e, p]) * eps[e]
        for u in range(q):
            a[v, u] = dot(basis[u], t, cnt)
        if radial:
            rhs[v, 0] -= hoop_i * eps[0]
    cond, ok = solve_general(a, q, rhs[:, 0], coef[:, 0], prm.max_condition, prm.exact, lu, wk,
                             piv)
    if not ok:
        return cond, ok
    for p in range(cnt):
        t[p] = 0.0
    for u in range(q):
        cu = coef[u, 0]
        for p in range(cnt):
            t[p] += cu * basis[u, p]
    for e in range(d):
        eps[e] = -dot(t, sep[e], cnt)
    if radial:
        eps[0] -= hoop_i
    for p in range(cnt):
        out[p] = t[p]
    for e in range(d):
        for p in range(cnt):
            out[p] -= eps[e] * grads[e, p]
    return cond, ok


@compiled(python=False)
def shepard_laplacian(row, prm, inv_s):
    """Eq. 8 with the Shepard kernel, the fallback of the consistent Laplacians, into
    ``row.lap`` (0 on the self pair left to the caller); returns ``1 / S_i`` (computed
    when ``inv_s`` is 0, the row's Shepard sums not yet known)."""
    cnt, d, k = row.cnt, prm.dim, prm.metric_exponent
    if inv_s == 0.0:
        inv_s = 1.0 / shepard_sums(cnt, d, row.sep, row.bv, row.w, row.f, row.grad_s, row.tmp)
    brookshaw_weights(np.int64(0), cnt, d, row.sep, row.r2, row.bv, row.w, row.f, inv_s, row.grad_s,
                      row.cut2, row.tmp)
    paper_weights(cnt, k, d, row.ri, row.axis, row.sep, row.r2, row.rj, row.tmp, row.lap)
    return inv_s
