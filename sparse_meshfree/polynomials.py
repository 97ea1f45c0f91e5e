"""Monomial bases of the higher-order corrections: the polynomials of degree <= q in d variables.

The basis of :class:`~sparse_meshfree.correction.HighOrder` is
``P(d) = [(d / l)^alpha]`` over the multi-indices ``alpha`` with ``|alpha| <= q``,
ordered by degree (then lexicographically, highest power of ``xi_0`` first), so
that the basis of every lower degree is a leading block of it: the moment matrix
of degree ``q - 1`` is a leading sub-matrix of that of degree ``q``, and a row
falling back to a lower degree solves a smaller leading system of the same
moments. Index 0 is the constant. The compiled pass builds the basis row by row
from :func:`basis_table` (each monomial is its parent times one coordinate), up
to degree ``2 q``: the moment matrix has only as many distinct entries as there
are monomials of degree ``<= 2 q`` (:func:`moment_index`), 165 instead of 630 in
3D at ``q = 4``.
"""

from __future__ import annotations

from functools import cache
from math import comb

import numpy as np

__all__ = ["basis_size", "basis_table", "moment_index", "monomials"]


def basis_size(dim: int, degree: int) -> int:
    """Number of monomials of degree ``<= degree`` in ``dim`` variables, ``C(dim + q, q)``.

    Examples
    --------
    >>> basis_size(2, 4), basis_size(3, 4)
    (15, 35)
    """
    return comb(int(dim) + int(degree), int(degree))


@cache
def monomials(dim: int, degree: int) -> np.ndarray:
    """Exponents of the basis, ``(P, dim)`` int64, in the order of the module docstring.

    Examples
    --------
    >>> monomials(2, 2).tolist()
    [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    """
    out = []
    for q in range(int(degree) + 1):
        level = [e for e in _compositions(q, int(dim))]
        out.extend(sorted(level, reverse=True))
    arr = np.array(out, dtype=np.int64).reshape(-1, int(dim))
    arr.setflags(write=False)
    return arr


def _compositions(total: int, parts: int):
    if parts == 1:
        yield (total,)
        return
    for first in range(total, -1, -1):
        for rest in _compositions(total - first, parts - 1):
            yield (first, *rest)


@cache
def basis_table(dim: int, degree: int) -> np.ndarray:
    """How the compiled pass builds the basis: ``(P, 6)`` int64 rows
    ``(parent, axis, linear, square, degree, radial)``.

    Monomial ``u > 0`` is monomial ``parent`` times ``d_axis / l``;
    ``linear >= 0`` is the coordinate of a linear monomial ``d_a / l`` (else
    ``-1``), ``square >= 0`` the coordinate of a pure square ``(d_c / l)^2``
    (else ``-1``); ``degree`` is ``|alpha|`` and ``radial`` the exponent ``alpha_1`` of the
    first coordinate (``r`` in radial systems: the monomials odd in ``r`` drop out of the
    Laplacian on the axis, where a regular field is even in ``r``). Row 0 (the constant) has
    ``parent = axis = -1``.

    Examples
    --------
    >>> basis_table(1, 2)[:, :5].tolist()
    [[-1, -1, -1, -1, 0], [0, 0, 0, -1, 1], [1, 0, -1, 0, 2]]
    """
    exps = monomials(dim, degree)
    index = {tuple(e): u for u, e in enumerate(exps)}
    table = np.zeros((len(exps), 6), dtype=np.int64)
    table[0, :4] = -1
    for u in range(1, len(exps)):
        e = exps[u]
        axis = int(np.flatnonzero(e)[0])
        parent = e.copy()
        parent[axis] -= 1
        deg = int(e.sum())
        table[u] = (index[tuple(parent)], axis, axis if deg == 1 else -1,
                    axis if deg == 2 and e[axis] == 2 else -1, deg, int(e[0]))
    table.setflags(write=False)
    return table


@cache
def moment_index(dim: int, degree: int) -> np.ndarray:
    """Which monomial of degree ``<= 2 degree`` each moment-matrix entry is, ``(P, P)`` int64.

    Entry ``(u, v)`` of ``sum_j omega_j P_u P_v`` is the moment of monomial
    ``moment_index[u, v]`` of :func:`monomials` ``(dim, 2 degree)`` (whose leading
    ``P`` rows are the basis of ``degree``).

    Examples
    --------
    >>> moment_index(1, 2).tolist()
    [[0, 1, 2], [1, 2, 3], [2, 3, 4]]
    """
    exps = monomials(dim, degree)
    index = {tuple(e): u for u, e in enumerate(monomials(dim, 2 * degree))}
    out = np.array([[index[tuple(a + b)] for b in exps] for a in exps], dtype=np.int64)
    out = out.reshape(len(exps), len(exps))
    out.setflags(write=False)
    return out
