"""Compiled kernel corrections of one row: corrected values, gradients, Brookshaw weights.

The compiled counterparts of :mod:`sparse_meshfree.correction` (same formulas,
one row at a time). Correction ids: ``-1`` the raw kernel, ``0`` Shepard, ``1``
first order (:class:`~sparse_meshfree.correction.FirstOrder`; see
``Correction.compiled_id``). Outputs carry the
neighbour volume: ``vals = b_j W^R_ij`` (the interpolation entries) and
``grads = b_j grad_i W^R_ij`` (the gradient blocks ``G_a``). ``d`` is the
number of coordinates; ``sep`` holds ``r_ij = x_i - x_j`` (``d_ij = -r_ij``).
"""

from __future__ import annotations

from .cache import compiled
from .pairs import dot, total

__all__ = ["brookshaw_weights", "first_order_gradients", "first_order_values",
           "raw_gradients", "raw_values", "shepard_gradients", "shepard_values"]

@compiled(python=False)
def raw_values(cnt, bv, w, vals):
    """``b_j W_ij``."""
    for p in range(cnt):
        vals[p] = bv[p] * w[p]


@compiled(python=False)
def raw_gradients(cnt, d, sep, bv, f, grads):
    """``b_j grad_i W_ij = b_j F_ij r_ij``."""
    for a in range(d):
        for p in range(cnt):
            grads[a, p] = bv[p] * (f[p] * sep[a, p])


@compiled(python=False)
def shepard_values(cnt, bv, w, inv_s, vals):
    """``b_j W_ij / S_i``."""
    for p in range(cnt):
        vals[p] = bv[p] * (w[p] * inv_s)


@compiled(python=False)
def shepard_gradients(cnt, d, sep, bv, w, f, inv_s, grad_s, weighted, grads):
    """``b_j (grad_i W_ij - (W_ij / S_i) grad_i S_i) / S_i``, the exact Shepard gradient
    (without the factor ``b_j`` unless ``weighted``)."""
    for a in range(d):
        gs = grad_s[a]
        for p in range(cnt):
            g = (f[p] * sep[a, p] - (w[p] * inv_s) * gs) * inv_s
            grads[a, p] = bv[p] * g if weighted else g


@compiled(python=False)
def brookshaw_weights(corr, cnt, d, sep, r2, bv, w, f, inv_s, grad_s, cut2, out):
    """``b_j (r_ij . grad_i W^R_ij) / max(r_ij^2, cut^2)`` for the raw kernel or Shepard's.

    The pair weight of Eqs. 8-9 before the metric factor: ``b_j F'_ij`` for the
    raw kernel and ``b_j (F'_ij - W^R_ij (r_ij . grad S_i) / max(r_ij^2, cut^2)) / S_i``
    for Shepard's, with ``F' = F r^2 / max(r^2, cut^2)`` (``F`` except at
    near-coincident pairs, 0 at coincident ones; see
    :data:`~sparse_meshfree.pairs.COINCIDENCE_TOLERANCE`). ``sep`` is ``(3, >= cnt)``, its
    rows beyond ``d`` zero (the row scratch, :func:`~sparse_meshfree._compiled.pairs.gather`).
    """
    if corr < 0:
        for p in range(cnt):
            s = r2[p]
            out[p] = bv[p] * (f[p] * (s / cut2) if s < cut2 else f[p])
        return
    # one loop over the pairs, the three axes written out with no branch in it, so that
    # it vectorises (with numpy's error model, cache.ERROR_MODEL; benchmarks/
    # bench_row_steps.py against the pass per axis over ``out`` it replaced). The padded
    # axes add exact zeros (``sep``'s rows beyond ``d`` are zero, their ``g`` is 0), so
    # the sum is the axis-by-axis one, 0 + r_0 g_0 + ..., bit for bit.
    g0 = grad_s[0]
    g1 = grad_s[1] if d > 1 else 0.0
    g2 = grad_s[2] if d > 2 else 0.0
    for p in range(cnt):
        rd = 0.0
        rd += sep[0, p] * g0
        rd += sep[1, p] * g1
        rd += sep[2, p] * g2
        s = r2[p]
        near = s < cut2
        fp = f[p] * (s / cut2) if near else f[p]
        rdot = (rd / (cut2 if near else s)) * (w[p] * inv_s)
        out[p] = ((fp - rdot) * inv_s) * bv[p]


@compiled(python=False)
def first_order_values(row, prm, tables, work):
    """Linear RKPM ``b_j W_ij p(d_ij) . M_i^-1 e_0`` (``p(d) = [1, d / l]``) into ``row.vals``.

    ``work`` is the :data:`FirstOrderWork` scratch, ``tables.solve`` the symmetric solve
    (:func:`~sparse_meshfree._compiled.linalg.symmetric_solver`). Returns ``(condition, ok)`` of the
    moment matrix ``M_i = sum_j b_j W_ij p p^T``; ``vals`` is written only where ok.
    """
    cnt, d, sep, bv, w, tmp, vals = row.cnt, prm.dim, row.sep, row.bv, row.w, row.tmp, row.vals
    l, basis, m, rhs, coef, c, wk = (row.l, work.basis, work.a, work.rhs,
                                     work.coef, work.c, work.wk)
    n = d + 1
    inv_l = 1.0 / l
    for u in range(d):
        for p in range(cnt):
            basis[u, p] = -sep[u, p] * inv_l
    for p in range(cnt):
        tmp[p] = bv[p] * w[p]
    m[0, 0] = total(tmp, cnt)
    for u in range(d):
        m[0, u + 1] = m[u + 1, 0] = dot(tmp, basis[u], cnt)
    for u in range(d):
        for p in range(cnt):
            vals[p] = tmp[p] * basis[u, p]
        for v in range(u, d):
            m[u + 1, v + 1] = m[v + 1, u + 1] = dot(vals, basis[v], cnt)
    for u in range(n):
        rhs[u, 0] = 0.0
    rhs[0, 0] = 1.0
    cond, ok = tables.solve(m, n, rhs, coef, 1, prm.max_condition, prm.exact, c, wk)
    if ok:
        for p in range(cnt):
            tmp[p] = coef[0, 0]
        for u in range(d):
            cu = coef[u + 1, 0]
            for p in range(cnt):
                tmp[p] += cu * basis[u, p]
        for p in range(cnt):
            vals[p] = bv[p] * (w[p] * tmp[p])
    return cond, ok


@compiled(python=False)
def first_order_gradients(row, prm, tables, work):
    """Bonet-Lok ``grad_i W^R_ij = B_i^-1 grad_i W_ij`` in difference form, times ``b_j``.

    ``B_i = sum_j b_j grad_i W_ij (x_j - x_i)^T``; the self pair (local index
    ``sp``) gets ``-sum_{k != i} b_k B_i^-1 grad_i W_ik / b_i``. ``work.gt`` receives
    ``grad_i W^R_ij`` and ``row.grads`` ``b_j`` times it, only where the row is ok.
    Returns ``(condition, ok)`` of ``B_i``.
    """
    cnt, d, sp, sep, bv, f, tmp, grads = (row.cnt, prm.dim, row.sp, row.sep, row.bv, row.f,
                                          row.tmp, row.grads)
    b, eye, inv, c, wk, gt = work.a, work.eye, work.coef, work.c, work.wk, work.gt
    for u in range(d):
        for p in range(cnt):
            tmp[p] = -(bv[p] * (f[p] * sep[u, p]))
        for v in range(u, d):
            b[u, v] = b[v, u] = dot(tmp, sep[v], cnt)
    cond, ok = tables.solve(b, d, eye, inv, d, prm.max_condition, prm.exact, c, wk)
    if not ok:
        return cond, ok
    for u in range(d):
        for p in range(cnt):
            gt[u, p] = 0.0
        for v in range(d):
            iv = inv[u, v]
            for p in range(cnt):
                gt[u, p] += iv * (f[p] * sep[v, p])
        gt[u, sp] = 0.0
        gt[u, sp] = -dot(bv, gt[u], cnt) / bv[sp]
        for p in range(cnt):
            grads[u, p] = bv[p] * gt[u, p]
    return cond, ok
