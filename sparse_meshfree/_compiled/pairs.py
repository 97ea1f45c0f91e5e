"""Compiled per-row pair data: separations, volumes and raw kernel values of one row.

The compiled counterpart of :class:`~sparse_meshfree.pairs.PairBlock` for a
single target row: the row's pairs are gathered into scratch arrays (one
column per pair, ``P`` the row's neighbour count) that every correction and
writer of the row reads. Particles are read from one ``(N, 4)`` array
``[xi_1, xi_2, xi_3, b]`` (coordinates padded with zeros to three axes, so
that a neighbour is one cache line and the loops have a fixed trip count;
the padded axes add exact zeros). Loops run over the pairs innermost, and
row sums are :func:`dot` products whose summation the compiler may reassociate
into vector lanes: their order is fixed by the compiled code and the row's
length, never by the thread.
"""

from __future__ import annotations

import numpy as np

from .cache import compiled

__all__ = ["column_bounds", "dot", "gather", "pack", "shepard_sums", "total"]


def pack(points: np.ndarray, volumes: np.ndarray) -> np.ndarray:
    """``(N, 4)`` float64 array ``[xi_1, xi_2, xi_3, b_j]``, zeros for the missing axes.

    Parameters
    ----------
    points : (N, d) float array
    volumes : (N,) float array

    Returns
    -------
    (N, 4) float array
    """
    n, d = points.shape
    out = np.zeros((n, 4))
    out[:, :d] = points
    out[:, 3] = volumes
    return out


def column_bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest coordinate along each axis, a column at a time.

    ``points.min(axis=0)`` of an ``(N, 3)`` array runs numpy's reduction three values at
    a time, 10x slower than one column's ``min()``: 16 ms against 1.4 ms for 512,000
    points, where the search before the row passes runs on one core.

    Parameters
    ----------
    points : (N, d) float array, N >= 1

    Returns
    -------
    lo, hi : (d,) float arrays
    """
    d = points.shape[1]
    return (np.array([points[:, a].min() for a in range(d)], dtype=points.dtype),
            np.array([points[:, a].max() for a in range(d)], dtype=points.dtype))


@compiled(python=False, fastmath={"reassoc"})
def dot(a, b, cnt):
    """``sum_p a[p] b[p]`` over ``p < cnt``, the summation reassociated into vector lanes.

    The order of the partial sums is fixed by the compiled code and ``cnt`` alone, so the
    result is the same on every thread; it may differ from a sequential sum by rounding.
    """
    s = 0.0
    for p in range(cnt):
        s += a[p] * b[p]
    return s


@compiled(python=False, fastmath={"reassoc"})
def total(a, cnt):
    """``sum_p a[p]`` over ``p < cnt`` (reassociated as :func:`dot`)."""
    s = 0.0
    for p in range(cnt):
        s += a[p]
    return s


@compiled(python=False)
def gather(off, cnt, idx, t, xb, xs, k, sep, r2, bv, rj):
    """Pairs of the row of target ``t`` with neighbours ``idx[off:off + cnt]``.

    Parameters
    ----------
    off, cnt : int
        First entry of the row in ``idx`` and its neighbour count.
    idx : int array
        The neighbours: rows of ``xb`` (the pattern's columns), or columns of
        ``xs`` (where a search has just read them) when ``xs`` is not empty.
    t : int
        Target particle.
    xb : (N, 4) float array
        Particles (:func:`pack`).
    xs : (4, N) or (4, 0) float array
        The columns of the particles in another order, or empty.
    k : int
        Metric exponent (``rj`` is filled only when ``k > 0``).
    sep : (3, >= cnt) float array
        Out: ``r_ij = x_i - x_j`` (zero rows for the padded axes).
    r2, bv, rj : (>= cnt,) float arrays
        Out: ``|r_ij|^2`` (summed axis by axis), ``b_j`` and (radial) ``xi_1j``.
    """
    t0, t1, t2 = xb[t, 0], xb[t, 1], xb[t, 2]
    row = idx[off:off + cnt]  # a view (see _compiled.cache)
    if xs.shape[1] > 0:
        for p in range(cnt):
            j = row[p]
            _pair(p, t0 - xs[0, j], t1 - xs[1, j], t2 - xs[2, j], xs[3, j], sep, r2, bv)
        if k > 0:
            for p in range(cnt):
                rj[p] = xs[0, row[p]]
        return
    for p in range(cnt):
        j = row[p]
        _pair(p, t0 - xb[j, 0], t1 - xb[j, 1], t2 - xb[j, 2], xb[j, 3], sep, r2, bv)
    if k > 0:
        for p in range(cnt):
            rj[p] = xb[row[p], 0]


@compiled(inline="always")
def _pair(p, v0, v1, v2, b, sep, r2, bv):
    sep[0, p] = v0
    sep[1, p] = v1
    sep[2, p] = v2
    r2[p] = v0 * v0 + v1 * v1 + v2 * v2
    bv[p] = b


@compiled(python=False)
def shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp):
    """``S_i = sum_j b_j W_ij`` (returned) and ``grad_i S_i = sum_j b_j F_ij r_ij``.

    ``grad_s`` receives the ``d`` components; ``tmp`` is ``(>= cnt,)`` scratch.
    """
    for p in range(cnt):
        tmp[p] = bv[p] * f[p]
    for a in range(d):
        grad_s[a] = dot(tmp, sep[a], cnt)
    return dot(bv, w, cnt)
