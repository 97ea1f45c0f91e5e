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

from collections import namedtuple

import numpy as np

from .cache import compiled
from .corrections import shepard_gradients, shepard_values
from .laplacians import shepard_laplacian
from .metric import axis_factor, hoop
from .pairs import dot, shepard_sums, total

#: See :data:`~sparse_meshfree._compiled.steps.VALUES` (bound per pass).
VALUES = GRADIENTS = LAPLACIAN = FALLBACK = True

__all__ = ["HighOrderTables", "HighOrderWork", "high_order_step", "high_order_work",
           "polynomial_moments"]

#: ``correction=p >= 2``: the basis ``table`` (up to twice the largest degree),
#: ``moment_of`` (:func:`~sparse_meshfree.polynomials.moment_index`), ``sizes``
#: (``sizes[q]``: monomials of degree ``<= q``), ``degrees = (p, Laplacian degree)``, and
#: per row and system (interpolation, gradient, Laplacian) ``cond``, ``ok`` and
#: ``reached``, ``(3, M)``, and the symmetric ``solve``
#: (:func:`~sparse_meshfree._compiled.linalg.symmetric_solver`; one that decides every
#: system, also in the main pass: a lower degree is tried only when the exact rule
#: rejects the higher one).
HighOrderTables = namedtuple("HighOrderTables", ["table", "moment_of", "sizes", "degrees",
                                                 "cond", "ok", "reached", "solve"])

#: One thread's scratch: ``omega``, the monomials ``ext`` and weighted basis ``wb``, the
#: distinct ``moments``, the moment matrix ``mom`` and its difference block ``sub``, the
#: solves' scratch, and the basis sizes ``nb`` and ``ne`` (degrees ``top`` and ``2 top``).
HighOrderWork = namedtuple("HighOrderWork", ["omega", "ext", "wb", "moments", "mom", "sub",
                                             "wk", "c", "rhs", "coef", "nb", "ne"])


@compiled(python=False)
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


@compiled(python=False)
def _combine(cnt, lo, n, wb, coef, col, scale, out):
    """``out_p = scale sum_{u = lo}^{n - 1} wb[u, p] coef[u - lo, col]``."""
    for p in range(cnt):
        out[p] = 0.0
    for u in range(lo, n):
        cu = coef[u - lo, col] * scale
        for p in range(cnt):
            out[p] += cu * wb[u, p]


@compiled(python=False)
def _values(row, prm, tables, work, degree):
    """RKPM values of the highest usable degree ``<= degree`` into ``row.vals``;
    ``(condition at degree, reached)``."""
    cnt, sizes, mom, wb, rhs, coef = (row.cnt, tables.sizes, work.mom, work.wb, work.rhs,
                                      work.coef)
    first = np.nan
    for q in range(degree, 0, -1):
        n = sizes[q]
        for u in range(n):
            rhs[u, 0] = 0.0
        rhs[0, 0] = 1.0
        cond, good = tables.solve(mom, n, rhs, coef, 1, prm.max_condition, prm.exact, work.c,
                                  work.wk)
        if q == degree:
            first = cond
        if good:
            _combine(cnt, np.int64(0), n, wb, coef, np.int64(0), 1.0, row.vals)
            return first, q
    return first, 0


@compiled(python=False)
def _difference_system(n, mom, sub):
    """``sub = mom[1:n, 1:n]``: the moments without the constant (difference form)."""
    for u in range(1, n):
        for v in range(1, n):
            sub[u - 1, v - 1] = mom[u, v]


@compiled(python=False)
def _even_in_r(n, table, sub):
    """Decouple the monomials odd in ``d_1`` (``table[u, 5]`` odd) from ``sub[:n - 1, :n - 1]``.

    On the axis of a radial system a field regular there is even in ``r = d_1``,
    so the Laplacian is fitted in the monomials even in ``r`` alone: the odd ones
    keep their diagonal and lose their coupling, and with their zero targets
    (``hoop = 0`` on the axis) their coefficients vanish. The one-sided support
    (``r >= 0``) holds enough particles for this basis (8 monomials of degree 4
    in r-z instead of 14)."""
    for u in range(1, n):
        if table[u, 5] % 2 == 1:
            for v in range(n - 1):
                if v != u - 1:
                    sub[u - 1, v] = 0.0
                    sub[v, u - 1] = 0.0


@compiled(python=False)
def _gradients(row, prm, tables, work, degree):
    """GMLS gradient weights ``b_j grad_i W^R_ij`` of the highest usable degree ``<= degree``
    (the self pair ``-sum_{j != i}``) into ``row.grads``; ``(condition at degree, reached)``."""
    cnt, d, sp, grads, l = row.cnt, prm.dim, row.sp, row.grads, row.l
    sizes, sub, wb, rhs, coef = tables.sizes, work.sub, work.wb, work.rhs, work.coef
    first = np.nan
    for q in range(degree, 0, -1):
        n = sizes[q]
        for u in range(n - 1):
            for a in range(d):
                rhs[u, a] = 1.0 if u == a else 0.0  # monomials 1..d are d_a / l
        cond, good = tables.solve(sub, n - 1, rhs, coef, d, prm.max_condition, prm.exact,
                                  work.c, work.wk)
        if q == degree:
            first = cond
        if good:
            for a in range(d):
                _combine(cnt, np.int64(1), n, wb, coef, a, 1.0 / l, grads[a])
                grads[a, sp] = 0.0
                grads[a, sp] = -total(grads[a], cnt)
            return first, q
    return first, 0


@compiled(python=False)
def _laplacian(row, prm, tables, work, degree, hoop_l, axis_f):
    """GMLS Laplacian pair weights of the highest usable degree ``<= degree`` (``>= 2``)
    into ``row.lap``, targets ``t = [l m_i, 2 (I_k)]`` as the least-squares Laplacian of
    ``correction=1``; ``(condition at degree, reached)``."""
    cnt, sp, lap, l = row.cnt, row.sp, row.lap, row.l
    sizes, table, sub, wb, rhs, coef = (tables.sizes, tables.table, work.sub, work.wb,
                                        work.rhs, work.coef)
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
        cond, good = tables.solve(sub, n - 1, rhs, coef, 1, prm.max_condition, prm.exact,
                                  work.c, work.wk)
        if q == degree:
            first = cond
        if good:
            _combine(cnt, np.int64(1), n, wb, coef, np.int64(0), 1.0 / (l * l), lap)
            lap[sp] = 0.0
            return first, q
    return first, 0


@compiled(inline="always")
def high_order_work(prm, tables):
    """The :data:`HighOrderWork` of rows of at most ``prm.max_count`` pairs: the monomials
    up to twice the largest degree the pass needs."""
    maxc, d = prm.max_count, prm.dim
    p_deg, l_deg = tables.degrees[0], tables.degrees[1]
    top = max(p_deg if (VALUES or GRADIENTS) else 0, l_deg if LAPLACIAN else 0)
    nb = tables.sizes[top]
    ne = tables.sizes[2 * top]
    return HighOrderWork(np.empty(maxc), np.empty((ne, maxc)), np.empty((nb, maxc)),
                         np.empty(ne), np.empty((nb, nb)), np.empty((nb, nb)),
                         np.empty((nb, nb)), np.empty((nb + 2, nb)), np.zeros((nb, d)),
                         np.zeros((nb, d)), nb, ne)


@compiled(inline="always")
def high_order_step(r, row, prm, tables, work):
    """``correction=p >= 2``: RKPM values, GMLS gradients and Laplacian of the highest
    usable degree, per row and system recording ``tables.cond`` (of the requested degree's
    system), ``tables.ok`` (the requested degree was reached) and ``tables.reached`` (the
    degree used; 0: the paper's Shepard scheme). Returns False when a system falls to
    degree 0 and the pass does not fall back (``FALLBACK``)."""
    cnt, d, k, sep, bv, w, f = (row.cnt, prm.dim, prm.metric_exponent, row.sep, row.bv,
                                row.w, row.f)
    cond, ok, reached = tables.cond, tables.ok, tables.reached
    p_deg, l_deg = tables.degrees[0], tables.degrees[1]
    omega = work.omega
    for p in range(cnt):
        omega[p] = bv[p] * w[p]
    polynomial_moments(cnt, work.nb, work.ne, sep, row.l, omega, tables.table,
                       tables.moment_of, work.ext, work.wb, work.moments, work.mom)
    if GRADIENTS or LAPLACIAN:
        _difference_system(work.nb, work.mom, work.sub)
    inv_s = 0.0  # the Shepard sums, computed for the first fallback of the row
    if VALUES:
        cv, q = _values(row, prm, tables, work, p_deg)
        cond[0, r], ok[0, r], reached[0, r] = cv, q == p_deg, q
        if q == 0:
            if not FALLBACK:
                return False
            inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, row.grad_s, row.tmp)
            shepard_values(cnt, bv, w, inv_s, row.vals)
    if GRADIENTS:
        cg, q = _gradients(row, prm, tables, work, p_deg)
        cond[1, r], ok[1, r], reached[1, r] = cg, q == p_deg, q
        if q == 0:
            if not FALLBACK:
                return False
            if inv_s == 0.0:
                inv_s = 1.0 / shepard_sums(cnt, d, sep, bv, w, f, row.grad_s, row.tmp)
            shepard_gradients(cnt, d, sep, bv, w, f, inv_s, row.grad_s, np.True_,
                              row.grads)
    if LAPLACIAN:
        if row.axis:  # the gradients above used the full basis: sub is theirs no more
            _even_in_r(work.nb, tables.table, work.sub)
        cl, q = _laplacian(row, prm, tables, work, l_deg,
                           row.l * hoop(k, row.ri, row.axis),
                           axis_factor(k, row.axis))
        cond[2, r], ok[2, r], reached[2, r] = cl, q == l_deg, q
        if q == 0:
            if not FALLBACK:
                return False
            inv_s = shepard_laplacian(row, prm, inv_s)
            row.lap[row.sp] = 0.0
    return True
