"""Compiled small dense systems of one row (``n <= 9``): solves and condition numbers.

The rule is that of :func:`sparse_meshfree._small_linalg.condition_numbers`:
the condition number of a correction matrix is ``max(s_max, 1) / s_min``
(eigenvalues for the symmetric positive semi-definite ones, where a
non-positive smallest eigenvalue means singular; singular values otherwise),
``inf`` where the matrix is singular or not finite, and a row is usable when it
is at most ``max_condition``.

Computing it exactly (cyclic Jacobi, accurate for small eigenvalues) costs
more than the rest of a row, so a solve first certifies the row with a cheap
upper bound from its factorisation (``max(tr A, 1) tr A^-1`` for a symmetric
positive definite ``A``, ``max(|A|_F, 1) |A^-1|_F`` otherwise: at most ``n^2``,
resp. ``n`` times the condition number); only rows the bound cannot certify
get the exact number, so the decision is the exact rule's in every row.

The row passes call the symmetric solve through a callback
(:func:`symmetric_solver`), a first-class function argument of the correction's
tables: one compiled copy serves every pass, instead of its code being linked,
optimised and emitted again into each caller (issue 21). A pass may take the
solve that certifies only (:func:`certify_symmetric`): a row whose system the
bound cannot certify is then left to the pass that decides it
(:func:`solve_symmetric`), and a program whose rows the bound certifies never
compiles the Jacobi iterations.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from numba import types

from .cache import compiled, compiled_callback

__all__ = ["SYMMETRIC_SOLVE", "certify_symmetric", "general_condition", "lu_factor", "lu_solve",
           "solve_general", "solve_symmetric", "symmetric_condition", "symmetric_solver"]

_EPS = np.finfo(np.float64).eps


@compiled(python=False)
def _copy_finite(a, n, w):
    """Copy ``a[:n, :n]`` into ``w``; False (nothing copied) if an entry is not finite."""
    for i in range(n):
        for j in range(n):
            if not math.isfinite(a[i, j]):
                return False
    for i in range(n):
        for j in range(n):
            w[i, j] = a[i, j]
    return True


@compiled(python=False)
def symmetric_condition(a, n, w):
    """Condition number ``max(max|lam|, 1) / lam_min`` of a symmetric ``a[:n, :n]``.

    Cyclic Jacobi rotations on the scratch ``w`` (at least ``(n, n)``); ``inf``
    where ``lam_min <= 0`` or an entry is not finite.
    """
    if not _copy_finite(a, n, w):
        return np.inf
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = w[p, q]
                app, aqq = w[p, p], w[q, q]
                if apq == 0.0 or abs(apq) <= 0.5 * _EPS * math.sqrt(abs(app * aqq)):
                    continue
                rotated = True
                theta = (aqq - app) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for r in range(n):
                    if r != p and r != q:
                        arp, arq = w[r, p], w[r, q]
                        w[r, p] = w[p, r] = c * arp - s * arq
                        w[r, q] = w[q, r] = s * arp + c * arq
                w[p, p] = app - t * apq
                w[q, q] = aqq + t * apq
                w[p, q] = w[q, p] = 0.0
        if not rotated:
            break
    lo, hi = np.inf, 0.0
    for i in range(n):
        lo = min(lo, w[i, i])
        hi = max(hi, abs(w[i, i]))
    if not lo > 0.0:
        return np.inf
    return max(hi, 1.0) / lo


@compiled(python=False)
def general_condition(a, n, w):
    """Condition number ``max(s_max, 1) / s_min`` of ``a[:n, :n]`` (one-sided Jacobi SVD)."""
    if not _copy_finite(a, n, w):
        return np.inf
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = beta = gamma = 0.0
                for r in range(n):
                    alpha += w[r, p] * w[r, p]
                    beta += w[r, q] * w[r, q]
                    gamma += w[r, p] * w[r, q]
                if gamma == 0.0 or abs(gamma) <= _EPS * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = 1.0 / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                if zeta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for r in range(n):
                    up, uq = w[r, p], w[r, q]
                    w[r, p] = c * up - s * uq
                    w[r, q] = s * up + c * uq
        if not rotated:
            break
    lo, hi = np.inf, 0.0
    for j in range(n):
        s = 0.0
        for r in range(n):
            s += w[r, j] * w[r, j]
        s = math.sqrt(s)
        lo = min(lo, s)
        hi = max(hi, s)
    if not lo > 0.0:
        return np.inf
    return max(hi, 1.0) / lo


@compiled(python=False)
def _cholesky(a, n, c, inv, scale):
    """Cholesky factor of the equilibrated ``S a S`` (``S = diag(scale)``, ``scale_i =
    a_ii^-1/2``) into ``c``, the reciprocals of its diagonal into ``inv``; False unless
    positive definite. Equilibration keeps the solve accurate where the moments of
    different degrees differ in scale."""
    for j in range(n):
        if not a[j, j] > 0.0 or not math.isfinite(a[j, j]):
            return False
        scale[j] = 1.0 / math.sqrt(a[j, j])
    for j in range(n):
        s = a[j, j] * scale[j] * scale[j]
        for k in range(j):
            s -= c[j, k] * c[j, k]
        if not s > 0.0 or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        c[j, j] = d
        r = 1.0 / d
        inv[j] = r
        for i in range(j + 1, n):
            s = a[i, j] * scale[i] * scale[j]
            for k in range(j):
                s -= c[i, k] * c[j, k]
            c[i, j] = s * r
    return True


@compiled(python=False)
def _cholesky_bound(a, n, c, inv, scale, y):
    """An upper bound of the condition number of ``a`` from the factor of ``S a S``.

    ``lam_max(a) <= tr a`` and ``lam_min(a) >= lam_min(S a S) / max_i scale_i^2 >=
    1 / (tr (S a S)^-1 max_i scale_i^2)``, with ``tr (S a S)^-1 = |C^-1|_F^2``.
    """
    trace = 0.0
    big = 0.0
    for i in range(n):
        trace += a[i, i]
        big = max(big, scale[i] * scale[i])
    inv_trace = 0.0
    for k in range(n):
        for i in range(k, n):
            s = 1.0 if i == k else 0.0
            for m in range(k, i):
                s -= c[i, m] * y[m]
            y[i] = s * inv[i]
            inv_trace += y[i] * y[i]
    return max(trace, 1.0) * inv_trace * big


@compiled(python=False)
def _cholesky_solve(c, n, inv, scale, b, x, m):
    """Solve ``a x = b`` for ``m`` right-hand sides: ``x = S (S a S)^-1 S b``."""
    for r in range(m):
        for i in range(n):
            s = b[i, r] * scale[i]
            for k in range(i):
                s -= c[i, k] * x[k, r]
            x[i, r] = s * inv[i]
        for i in range(n - 1, -1, -1):
            s = x[i, r]
            for k in range(i + 1, n):
                s -= c[k, i] * x[k, r]
            x[i, r] = s * inv[i]
        for i in range(n):
            x[i, r] *= scale[i]


@compiled(inline="always")
def _factor_certify(a, n, b, x, m, max_condition, exact, c, w):
    """Factor ``a[:n, :n]`` into ``c`` and, unless ``exact``, solve it where the bound of the
    factor certifies it: 0 (not positive definite), 1 (factored, not certified) or 2
    (certified; ``x`` solved). Arguments as :func:`solve_symmetric`. Inlined: as a
    compiled function of its own it made the compiles of its callees 2-3x slower in
    paired runs, for a reason not found (issue 21)."""
    if c.shape[0] < n + 2:
        raise ValueError("solve_symmetric needs a factor scratch of n + 2 rows")
    inv, scale = c[n], c[n + 1]
    if not _cholesky(a, n, c, inv, scale):
        return 0
    if not exact and _cholesky_bound(a, n, c, inv, scale, w[0]) <= max_condition:
        _cholesky_solve(c, n, inv, scale, b, x, m)
        return 2
    return 1


@compiled(python=False)
def solve_symmetric(a, n, b, x, m, max_condition, exact, c, w):
    """Solve a symmetric positive semi-definite ``a[:n, :n] x = b`` if it is usable.

    Parameters
    ----------
    a : (>= n, >= n) float array
    n : int
    b : (>= n, >= m) float array
        ``m`` right-hand sides.
    x : (>= n, >= m) float array
        Solutions (untouched when the row is not usable).
    m : int
    max_condition : float
    exact : bool
        Compute the exact condition number even where the bound certifies the row.
    c : (>= n + 2, >= n) float array
        Scratch: the factor, then the reciprocals of its diagonal and the
        equilibration in rows ``n`` and ``n + 1``.
    w : (>= n, >= n) float array
        Scratch (the Jacobi copy); ``w[0]`` also serves as a vector.

    Returns
    -------
    condition : float
        The condition number of ``a`` (NaN where the row was certified by the bound only).
    ok : bool
    """
    state = _factor_certify(a, n, b, x, m, max_condition, exact, c, w)
    if state == 2:
        return np.nan, True
    cond = symmetric_condition(a, n, w)
    if state == 0:  # not positive definite in floating point: singular in practice
        return (cond if cond > max_condition else np.inf), False
    if cond <= max_condition:
        _cholesky_solve(c, n, c[n], c[n + 1], b, x, m)
        return cond, True
    return cond, False


@compiled(python=False)
def certify_symmetric(a, n, b, x, m, max_condition, exact, c, w):
    """:func:`solve_symmetric` where the bound certifies ``a[:n, :n]`` (``(nan, True)``, the
    same solution), else ``(nan, False)`` with ``x`` untouched: not decided, the system is
    left to :func:`solve_symmetric` (the fallback pass). Nothing is certified when
    ``exact``. Arguments as :func:`solve_symmetric`."""
    return np.nan, _factor_certify(a, n, b, x, m, max_condition, exact, c, w) == 2


_A = types.Array(types.float64, 2, "C")

#: The signature of the symmetric solves as callbacks (:func:`symmetric_solver`): the
#: arguments and results of :func:`solve_symmetric`, C-contiguous float64 matrices.
SYMMETRIC_SOLVE = types.Tuple((types.float64, types.boolean))(
    _A, types.int64, _A, _A, types.int64, types.float64, types.boolean, _A, _A)


@cache
def symmetric_solver(decide: bool = True):
    """The symmetric solve as a compiled callback of :data:`SYMMETRIC_SOLVE` (once per
    process; cached like every compiled function).

    Parameters
    ----------
    decide : bool, optional
        :func:`solve_symmetric`, which decides every system (the exact condition number
        where the bound does not certify it); False: :func:`certify_symmetric`, which
        solves only what the bound certifies and compiles no Jacobi iteration.

    Returns
    -------
    numba CFunc
        Called by the row steps as ``tables.solve(a, n, b, x, m, max_condition, exact, c,
        w)``.
    """
    fn = solve_symmetric if decide else certify_symmetric
    return compiled_callback(fn.py_func, SYMMETRIC_SOLVE, refcounts=False)


@compiled(python=False)
def lu_factor(a, n, lu, piv):
    """LU factors with partial pivoting of ``a[:n, :n]`` into ``lu``; False if singular."""
    for i in range(n):
        for j in range(n):
            lu[i, j] = a[i, j]
    for k in range(n):
        p = k
        big = abs(lu[k, k])
        for i in range(k + 1, n):
            if abs(lu[i, k]) > big:
                big = abs(lu[i, k])
                p = i
        piv[k] = p
        if not big > 0.0 or not math.isfinite(big):
            return False
        if p != k:
            for j in range(n):
                lu[k, j], lu[p, j] = lu[p, j], lu[k, j]
        for i in range(k + 1, n):
            lu[i, k] /= lu[k, k]
            f = lu[i, k]
            for j in range(k + 1, n):
                lu[i, j] -= f * lu[k, j]
    return True


@compiled(python=False)
def lu_solve(lu, piv, n, b, x):
    """Solve for one right-hand side ``b`` (``(>= n,)``) with the factors of :func:`lu_factor`."""
    for i in range(n):
        x[i] = b[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= lu[i, k] * x[k]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= lu[i, k] * x[k]
        x[i] = s / lu[i, i]


@compiled(python=False)
def _lu_bound(a, n, lu, piv, e, y):
    """``max(|A|_F, 1) |A^-1|_F`` from the LU factors."""
    fro = 0.0
    for i in range(n):
        for j in range(n):
            fro += a[i, j] * a[i, j]
    inv = 0.0
    for k in range(n):
        for i in range(n):
            e[i] = 0.0
        e[k] = 1.0
        lu_solve(lu, piv, n, e, y)
        for i in range(n):
            inv += y[i] * y[i]
    return max(math.sqrt(fro), 1.0) * math.sqrt(inv)


@compiled(python=False)
def solve_general(a, n, b, x, max_condition, exact, lu, w, piv):
    """Solve a general ``a[:n, :n] x = b`` (one right-hand side) if it is usable.

    As :func:`solve_symmetric`, with vectors ``b`` and ``x``.

    ``lu`` and ``w`` are ``(>= n, >= n)`` scratch, ``piv`` an ``(>= n,)`` int scratch;
    ``w[:, 0]`` and ``w[:, 1]`` also serve as vectors (columns, strided like the caller's
    ``b`` and ``x``, so that :func:`lu_solve` is compiled for one layout).
    """
    factored = lu_factor(a, n, lu, piv)
    if factored and not exact:
        if _lu_bound(a, n, lu, piv, w[:, 0], w[:, 1]) <= max_condition:
            lu_solve(lu, piv, n, b, x)
            return np.nan, True
    cond = general_condition(a, n, w)
    if not factored:
        return (cond if cond > max_condition else np.inf), False
    if cond <= max_condition:
        lu_solve(lu, piv, n, b, x)
        return cond, True
    return cond, False
