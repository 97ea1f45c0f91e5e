"""Neighbour search on a lattice: one integer stencil shared by every row.

When the particles sit on a regular grid (``x = origin + k h`` with integer
``k``, up to rounding), the neighbours of a target are the grid points at a
fixed set of integer offsets. The search then costs one table look-up per
candidate instead of a tree walk or distance computation, and, when the
particle numbering follows the grid's C order (as :func:`~sparse_meshfree.lattice`
makes it), the offsets sorted by their linear index give sorted CSR rows
directly.

The compiled count and fill passes over this grid are those of
:func:`sparse_meshfree._compiled.search.plan_search` with ``grid=`` (the row fill
:func:`~sparse_meshfree._compiled.search.fill_lattice_row`). The result is exactly
the pattern of the general search: an offset is kept without a distance
computation only when the measured deviation of the points from the grid (plus
rounding) cannot move the pair across the cut-off; pairs at the few offsets
where it could are decided by their computed distance, as in the general search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._compiled.pairs import column_bounds

__all__ = ["LatticeGrid", "detect_lattice"]

_EPS = np.finfo(np.float64).eps

#: Largest deviation from the grid (in units of the spacing) still treated as a lattice.
#: (Correctness does not depend on it: offsets the deviation could move across the
#: cut-off are decided by computed distances. It only keeps that exception rare.)
MAX_DEVIATION = 1e-6
#: Largest grid (padded cells per particle) for which the look-up table is worth it.
MAX_CELLS_PER_POINT = 8.0


@dataclass(frozen=True, eq=False)
class LatticeGrid:
    """A regular grid holding every particle, with its look-up table and stencil.

    Attributes
    ----------
    lookup : (G,) int32 array
        Particle at each cell of the padded grid, -1 where none.
    gid : (N,) int64 array
        Linear (C-order) padded-grid index of each particle.
    extent : (d,) int64 array
        Unpadded grid size per axis.
    full : bool
        Every grid cell holds a particle (a complete box).
    monotone : bool
        Particle index increases with ``gid`` (sorted rows come for free).
    offsets : (S,) int64 array
        Linear offsets of the stencil, ascending.
    offset_vectors : (S, d) int64 array
        Integer offsets, in the same order.
    ambiguous : (S,) bool array
        Offsets whose pairs must be decided by their computed distance.
    reach : (d,) int64 array
        Largest ``|offset|`` per axis over the stencil.
    """

    lookup: np.ndarray
    gid: np.ndarray
    extent: np.ndarray
    full: bool
    monotone: bool
    offsets: np.ndarray
    offset_vectors: np.ndarray
    ambiguous: np.ndarray
    reach: np.ndarray

    @property
    def self_offset(self) -> int:
        """Position of the zero offset in the stencil."""
        return int(np.searchsorted(self.offsets, 0))


#: Points tested first (an irregular cloud is refused from them alone).
SAMPLE = 4096


def _column_abs_max(a: np.ndarray) -> np.ndarray:
    """``np.abs(a).max(axis=0)``, a column at a time."""
    lo, hi = column_bounds(a)
    return np.maximum(-lo, hi)


def detect_lattice(points: np.ndarray, spacing, cut_squared: float) -> LatticeGrid | None:
    """The lattice of ``points`` with spacing ``spacing``, or None if they are not on one.

    Parameters
    ----------
    points : (N, d) float array
    spacing : float or (d,) float array
        Grid spacing ``h`` (per axis).
    cut_squared : float
        Squared cut-off: pairs with ``|r_ij|^2 < cut_squared`` are neighbours.

    Returns
    -------
    LatticeGrid or None
        None when a point is off the grid by more than ``1e-6 h``, two points share
        a grid cell, or the grid would be much larger than the point set.
    """
    n, d = points.shape
    h = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (d,)).copy()
    if not (np.isfinite(h).all() and (h > 0).all()):
        return None
    origin = column_bounds(points)[0]
    # the first points first: an irregular cloud fails there, without (N, d) temporaries
    # (the head's deviation and scale are at most the whole set's, so its test is implied)
    for part in (points[:SAMPLE], points):
        k = np.rint((part - origin) / h)
        dev = _column_abs_max(part - (origin + k * h))
        scale = _column_abs_max(part)
        dev = dev + 4.0 * _EPS * (scale + h)  # the measured deviation is itself rounded
        if (dev > MAX_DEVIATION * h).any():
            return None
    k = k.astype(np.int64)
    extent = column_bounds(k)[1] + 1
    reach = np.floor(np.sqrt(cut_squared) / h).astype(np.int64) + 1
    vectors, ambiguous = _stencil(h, dev, reach, cut_squared)
    if len(vectors) == 0:
        return None
    reach = np.abs(vectors).max(axis=0)
    shape = extent + 2 * reach
    cells = float(np.prod(shape.astype(np.float64)))
    if cells > max(MAX_CELLS_PER_POINT * n, 4096.0) or cells >= np.iinfo(np.int64).max / 4:
        return None
    strides = np.ones(d, dtype=np.int64)
    for a in range(d - 2, -1, -1):
        strides[a] = strides[a + 1] * shape[a + 1]
    gid = (k + reach) @ strides
    lookup = np.full(int(cells), -1, dtype=np.int32 if n < 2**31 - 1 else np.int64)
    lookup[gid] = np.arange(n, dtype=lookup.dtype)
    if not np.array_equal(lookup[gid], np.arange(n, dtype=lookup.dtype)):
        return None  # two particles in one grid cell
    offsets = vectors @ strides
    order = np.argsort(offsets)
    return LatticeGrid(lookup=lookup, gid=gid, extent=extent,
                       full=bool(n == np.prod(extent)), monotone=bool((np.diff(gid) > 0).all()),
                       offsets=offsets[order], offset_vectors=vectors[order],
                       ambiguous=ambiguous[order], reach=reach)


def _stencil(h, dev, reach, cut_squared):
    """Integer offsets that may hold a neighbour, and whether a distance must decide."""
    d = len(h)
    grids = np.meshgrid(*[np.arange(-w, w + 1) for w in reach], indexing="ij")
    vectors = np.stack([g.ravel() for g in grids], axis=1).astype(np.int64)
    sep = np.abs(vectors) * h  # ideal |separation| per axis
    d2 = (sep * sep).sum(axis=1)
    # bound on |computed d2 - ideal d2|: grid deviation of both points, rounding of
    # the differences, squares and sum
    e = 2.0 * dev + 4.0 * _EPS * (sep + h)
    slack = (2.0 * sep * e + e * e).sum(axis=1) + 8.0 * d * _EPS * d2
    sure_in = d2 + slack < cut_squared
    sure_out = d2 - slack >= cut_squared
    keep = ~sure_out
    return vectors[keep], ~sure_in[keep]
