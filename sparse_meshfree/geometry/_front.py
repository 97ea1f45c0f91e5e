"""The compiled part of the advancing front: a background grid and the candidate test.

Particles are kept in a uniform background grid of cells (a linked list per cell:
``head[cell]`` is the newest particle of the cell, ``chain[p]`` the next one). A
candidate is accepted when no particle lies closer than its radius; the candidates of a
round are tested one after the other, so an accepted candidate rejects the later ones
near it (Slak & Kosec, SIAM J. Sci. Comput. 41(5), 2019, Algorithm 1, with the domain
test done beforehand for the whole round). Points are stored with three coordinates (a
2D point has ``z = 0`` and the grid one layer).
"""

from __future__ import annotations

import numpy as np

from ..jit import compiled

__all__ = ["accept", "insert", "nearest_gap", "uncovered_vertices"]


@compiled
def _index(v, lower, inv_cell, size):
    """The cell index of coordinate ``v`` along one axis (clamped to the grid)."""
    k = int(np.floor((v - lower) * inv_cell))
    return min(max(k, 0), size - 1)


@compiled
def _flat(points, p, lower, inv_cell, shape):
    i = _index(points[p, 0], lower[0], inv_cell, shape[0])
    j = _index(points[p, 1], lower[1], inv_cell, shape[1])
    k = _index(points[p, 2], lower[2], inv_cell, shape[2])
    return (i * shape[1] + j) * shape[2] + k


@compiled
def insert(points, chain, head, start, stop, lower, inv_cell, shape):
    """Put the stored points ``start:stop`` into the grid (no test)."""
    for p in range(start, stop):
        flat = _flat(points, p, lower, inv_cell, shape)
        chain[p] = head[flat]
        head[flat] = p


@compiled
def _cell_free(x0, x1, x2, r2, points, chain, head, flat):
    q = head[flat]
    while q >= 0:
        d0 = points[q, 0] - x0
        d1 = points[q, 1] - x1
        d2 = points[q, 2] - x2
        if d0 * d0 + d1 * d1 + d2 * d2 < r2:
            return False
        q = chain[q]
    return True


@compiled
def _free(xs, m, radius, points, chain, head, lower, inv_cell, shape):
    """True when no stored point is closer to ``xs[m]`` than ``radius``.

    The point's own cell first (where a refusing neighbour most often is), then the
    cells within ``radius``.
    """
    x0, x1, x2 = xs[m, 0], xs[m, 1], xs[m, 2]
    ci = _index(x0, lower[0], inv_cell, shape[0])
    cj = _index(x1, lower[1], inv_cell, shape[1])
    ck = _index(x2, lower[2], inv_cell, shape[2])
    r2 = radius * radius
    if not _cell_free(x0, x1, x2, r2, points, chain, head, (ci * shape[1] + cj) * shape[2] + ck):
        return False
    reach = int(np.ceil(radius * inv_cell))
    for i in range(max(ci - reach, 0), min(ci + reach, shape[0] - 1) + 1):
        for j in range(max(cj - reach, 0), min(cj + reach, shape[1] - 1) + 1):
            for k in range(max(ck - reach, 0), min(ck + reach, shape[2] - 1) + 1):
                if i == ci and j == cj and k == ck:
                    continue
                if not _cell_free(x0, x1, x2, r2, points, chain, head,
                                  (i * shape[1] + j) * shape[2] + k):
                    return False
    return True


@compiled
def accept(candidates, radii, points, chain, head, count, lower, inv_cell, shape, taken):
    """Test the candidates in order; store the accepted ones after ``points[:count]``.

    Parameters
    ----------
    candidates : (M, 3) float array
    radii : (M,) float array
        No stored point may be closer to a candidate than its radius.
    points : (C, 3) float array
        The store; ``C >= count + M``.
    chain, head : int64 arrays
        The grid's lists.
    count : int
        Points stored so far.
    taken : (M,) bool array
        Set to which candidates were accepted.

    Returns
    -------
    int
        The new count.
    """
    n = count
    for m in range(candidates.shape[0]):
        if _free(candidates, m, radii[m], points, chain, head, lower, inv_cell, shape):
            points[n, 0] = candidates[m, 0]
            points[n, 1] = candidates[m, 1]
            points[n, 2] = candidates[m, 2]
            flat = _flat(points, n, lower, inv_cell, shape)
            chain[n] = head[flat]
            head[flat] = n
            taken[m] = True
            n += 1
        else:
            taken[m] = False
    return n


@compiled
def nearest_gap(probes, radii, points, chain, head, lower, inv_cell, shape, out):
    """``out[p]`` = True when no stored point lies within ``radii[p]`` of ``probes[p]``."""
    for p in range(probes.shape[0]):
        out[p] = _free(probes, p, radii[p], points, chain, head, lower, inv_cell, shape)


@compiled
def _covered_in_cell(z0, z1, p, q, points, spacing, chain, head, flat):
    k = head[flat]
    while k >= 0:
        if k != p and k != q:
            d0 = points[k, 0] - z0
            d1 = points[k, 1] - z1
            r = spacing[k]
            if d0 * d0 + d1 * d1 < r * r:
                return True
        k = chain[k]
    return False


@compiled
def _covered(z0, z1, p, q, points, spacing, chain, head, lower, inv_cell, shape, reach):
    """True when a particle other than ``p`` and ``q`` has ``(z0, z1)`` within its spacing
    (the cells in rings about the point's own, nearest first)."""
    ci = _index(z0, lower[0], inv_cell, shape[0])
    cj = _index(z1, lower[1], inv_cell, shape[1])
    for ring in range(reach + 1):
        for i in range(max(ci - ring, 0), min(ci + ring, shape[0] - 1) + 1):
            edge = i == ci - ring or i == ci + ring
            step = 1 if edge else 2 * ring
            j = cj - ring
            while j <= cj + ring:
                if 0 <= j < shape[1] and _covered_in_cell(z0, z1, p, q, points, spacing, chain,
                                                          head, i * shape[1] + j):
                    return True
                j += max(step, 1)
    return False


@compiled
def uncovered_vertices(points, spacing, count, chain, head, lower, inv_cell, shape,
                       out, parent):
    """2D: the crossings of the circles ``|x - x_p| = s_p`` that no other circle covers.

    The region no disc ``|x - x_k| < s_k`` covers has its corners at such crossings, so
    there is none exactly when the discs cover everything between the particles (the
    sampling is maximal). ``out`` (C, 3) receives the points, ``parent`` (C, 2) the two
    particles; returns how many (stops at C).
    """
    smax = 0.0
    for p in range(count):
        smax = max(smax, spacing[p])
    reach = int(np.ceil(smax * inv_cell))
    m = 0
    for p in range(count):
        x0, x1, rp = points[p, 0], points[p, 1], spacing[p]
        ci = _index(x0, lower[0], inv_cell, shape[0])
        cj = _index(x1, lower[1], inv_cell, shape[1])
        reach_p = int(np.ceil((rp + smax) * inv_cell))
        for i in range(max(ci - reach_p, 0), min(ci + reach_p, shape[0] - 1) + 1):
            for j in range(max(cj - reach_p, 0), min(cj + reach_p, shape[1] - 1) + 1):
                q = head[i * shape[1] + j]
                while q >= 0:
                    if q > p:
                        rq = spacing[q]
                        d0 = points[q, 0] - x0
                        d1 = points[q, 1] - x1
                        dd = d0 * d0 + d1 * d1
                        dist = np.sqrt(dd)
                        if 0.0 < dist < rp + rq and dist > abs(rp - rq):
                            a = (rp * rp - rq * rq + dd) / (2.0 * dist)
                            hgt = np.sqrt(max(rp * rp - a * a, 0.0))
                            u0, u1 = d0 / dist, d1 / dist
                            for sgn in (-1.0, 1.0):
                                z0 = x0 + a * u0 - sgn * hgt * u1
                                z1 = x1 + a * u1 + sgn * hgt * u0
                                if not _covered(z0, z1, p, q, points, spacing, chain, head,
                                                lower, inv_cell, shape, reach):
                                    if m < out.shape[0]:
                                        out[m, 0] = z0
                                        out[m, 1] = z1
                                        out[m, 2] = 0.0
                                        parent[m, 0] = p
                                        parent[m, 1] = q
                                    m += 1
                    q = chain[q]
    return min(m, out.shape[0])
