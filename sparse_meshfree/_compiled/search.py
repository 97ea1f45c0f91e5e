"""Compiled neighbour search: a count pass and a fill pass over row chunks on every core.

Both searches write the final CSR arrays of the pattern directly: a count
pass gives the neighbours of every row (so ``indptr``), a fill pass writes
each row's sorted columns and its self position. The criterion and the
arithmetic are those of :mod:`sparse_meshfree.neighbours` (``|r_ij|^2 <
cut^2``, ``r_ij`` summed axis by axis), so every search gives the same pattern.

* Lattice (:class:`~sparse_meshfree._stencil.LatticeGrid`): one integer
  stencil, a table look-up per candidate, computed distances only at the
  offsets the grid's measured deviation leaves ambiguous.
* Cells (:class:`CellList`): particles sorted by cell; a target's candidates
  are, per column of cells along the fastest axis, one contiguous range of the
  sorted particles, trimmed to the cells the support can reach.

Rows come out sorted without sorting when the particle numbering follows the
cells' order (lattices, jittered lattices in C or Fortran order: the cell
axes are ordered like the numbering, and cells are one spacing wide when the
spacing is known); otherwise each row is sorted (insertion sort while it is
nearly sorted, else a quicksort).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._threads import run_rows
from .layout import allocate_pattern, row_chunks

__all__ = ["CellList", "cell_search", "lattice_counts", "lattice_search", "sort_row"]

#: Rows per chunk of the count passes.
COUNT_ROWS = 4096


@numba.njit(cache=True, nogil=True)
def sort_row(buf, n):
    """Sort ``buf[:n]`` in place: insertion sort, a quicksort once it is far from sorted."""
    moves = 0
    for i in range(1, n):
        v = buf[i]
        j = i - 1
        while j >= 0 and buf[j] > v:
            buf[j + 1] = buf[j]
            j -= 1
            moves += 1
        buf[j + 1] = v
        if moves > 8 * n:
            buf[:n].sort()
            return


@numba.njit(cache=True, nogil=True, inline="always")
def _distance2(x, t, y, q):
    """``|x_t - y_q|^2`` summed axis by axis (``x`` rows are points, ``y`` columns)."""
    s = 0.0
    for a in range(x.shape[1]):
        v = x[t, a] - y[a, q]
        s += v * v
    return s


@numba.njit(cache=True, nogil=True, inline="always")
def _keep(t0, t1, t2, y, q, cut2):
    """``|x_t - y_q|^2 < cut2`` for 3-padded coordinates (``y`` is ``(3, N)``).

    The sum runs axis by axis as in :func:`_distance2`: padded axes add ``0.0``,
    which changes no bit.
    """
    v0 = t0 - y[0, q]
    v1 = t1 - y[1, q]
    v2 = t2 - y[2, q]
    return v0 * v0 + v1 * v1 + v2 * v2 < cut2


# -- lattice --------------------------------------------------------------------
@numba.njit(cache=True, nogil=True)
def _lattice_row(t, gid, lookup, offsets, ambiguous, x, xt, cut2, out, n0):
    """Neighbours of particle ``t`` on the lattice, in stencil order, into ``out[n0:]``
    (``out`` of size 0: count only). Returns the count."""
    n = 0
    g = gid[t]
    for s in range(offsets.shape[0]):
        c = lookup[g + offsets[s]]
        if c < 0:
            continue
        if ambiguous[s] and not _distance2(x, t, xt, c) < cut2:
            continue
        if out.shape[0] > 0:
            out[n0 + n] = c
        n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _lattice_counts(r0, r1, targets, gid, lookup, offsets, ambiguous, x, xt, cut2, counts):
    empty = np.empty(0, dtype=lookup.dtype)
    for r in range(r0, r1):
        counts[r] = _lattice_row(targets[r], gid, lookup, offsets, ambiguous, x, xt, cut2,
                                 empty, 0)


@numba.njit(cache=True, nogil=True)
def _lattice_fill(r0, r1, targets, gid, lookup, offsets, ambiguous, x, xt, cut2, monotone,
                  indptr, indices, self_pos):
    for r in range(r0, r1):
        t = targets[r]
        p0 = indptr[r]
        n = _lattice_row(t, gid, lookup, offsets, ambiguous, x, xt, cut2, indices, p0)
        if not monotone:
            sort_row(indices[p0:p0 + n], n)
        for p in range(p0, p0 + n):
            if indices[p] == t:
                self_pos[r] = p


def _lattice_args(grid, points, targets):
    x = np.ascontiguousarray(points, dtype=np.float64)
    return (np.asarray(targets, dtype=np.int64), grid.gid, grid.lookup, grid.offsets,
            np.asarray(grid.ambiguous, dtype=np.bool_), x, x.T)


def _row_bounds(m: int) -> np.ndarray:
    return np.unique(np.r_[np.arange(0, m, COUNT_ROWS), m]).astype(np.int64)


def lattice_counts(grid, points: np.ndarray, targets: np.ndarray, cut_squared: float):
    """(M,) int64 array: neighbours of each target on the lattice (self included).

    Parameters
    ----------
    grid : LatticeGrid
    points : (N, d) float array
    targets : (M,) int array
    cut_squared : float
    """
    args = _lattice_args(grid, points, targets)
    counts = np.empty(len(args[0]), dtype=np.int64)
    run_rows(_lattice_counts, _row_bounds(len(counts)), *args, cut_squared, counts)
    return counts


def lattice_search(grid, points: np.ndarray, targets: np.ndarray, cut_squared: float):
    """Pattern arrays of the lattice search (see :mod:`sparse_meshfree._stencil`).

    Parameters
    ----------
    grid : LatticeGrid
    points : (N, d) float array
    targets : (M,) int array
    cut_squared : float

    Returns
    -------
    indptr : (M + 1,) int array
    indices : (nnz,) int array
    self_positions : (M,) int array
    """
    args = _lattice_args(grid, points, targets)
    counts = np.empty(len(args[0]), dtype=np.int64)
    run_rows(_lattice_counts, _row_bounds(len(counts)), *args, cut_squared, counts)
    indptr, indices, self_pos = allocate_pattern(counts, len(points))
    del counts
    run_rows(_lattice_fill, row_chunks(indptr, 1 << 16), *args, cut_squared,
             bool(grid.monotone), indptr, indices, self_pos)
    return indptr, indices, self_pos


# -- cells --------------------------------------------------------------------------
#: Dense cell table only while it is at most this many cells per particle.
MAX_CELLS_PER_POINT = 8.0


@numba.njit(cache=True, nogil=True)
def _counting_sort(keys, n_cells, order, start):
    """Stable sort of ``keys`` (in ``[0, n_cells)``): ``order`` and the cell starts."""
    start[:] = 0
    for k in keys:
        start[k + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(keys.shape[0]):
        k = keys[i]
        order[fill[k]] = i
        fill[k] += 1


@numba.njit(cache=True, nogil=True, inline="always")
def _span(dense, start, cell_keys, klo, khi):
    """Sorted positions of the particles of the cells with keys ``klo .. khi``."""
    if dense:
        return start[klo], start[khi + 1]
    return (start[np.searchsorted(cell_keys, klo)],
            start[np.searchsorted(cell_keys, khi + 1)])


@numba.njit(cache=True, nogil=True)
def _cell_row(t, x3, xs, order, key, dense, start, cell_keys, col_off, col_reach, cut2, buf):
    """Neighbours of particle ``t`` in cell order into ``buf`` (size 0: count only).

    ``x3`` and ``xs`` are the coordinates padded to 3 axes, ``(3, N)``, in particle
    and in cell order. With a buffer every candidate is stored and kept by
    advancing the count (no unpredictable branch); ``buf`` needs one spare slot.
    """
    t0, t1, t2 = x3[0, t], x3[1, t], x3[2, t]
    kt = key[t]
    n = 0
    fill = buf.shape[0] > 0
    for c in range(col_off.shape[0]):
        mid = kt + col_off[c]
        lo, hi = _span(dense, start, cell_keys, mid - col_reach[c], mid + col_reach[c])
        if fill:
            for q in range(lo, hi):
                buf[n] = order[q]
                n += _keep(t0, t1, t2, xs, q, cut2)
        else:
            for q in range(lo, hi):
                n += _keep(t0, t1, t2, xs, q, cut2)
    return n


@numba.njit(cache=True, nogil=True)
def _cell_counts(r0, r1, targets, x3, xs, order, key, dense, start, cell_keys, col_off,
                 col_reach, cut2, counts):
    empty = np.empty(0, dtype=order.dtype)
    for r in range(r0, r1):
        counts[r] = _cell_row(targets[r], x3, xs, order, key, dense, start, cell_keys,
                              col_off, col_reach, cut2, empty)


@numba.njit(cache=True, nogil=True)
def _cell_fill(r0, r1, targets, x3, xs, order, key, dense, start, cell_keys, col_off,
               col_reach, cut2, indptr, indices, self_pos):
    width = 0
    for r in range(r0, r1):
        width = max(width, indptr[r + 1] - indptr[r])
    buf = np.empty(width + 1, dtype=indices.dtype)
    for r in range(r0, r1):
        t = targets[r]
        p0 = indptr[r]
        n = _cell_row(t, x3, xs, order, key, dense, start, cell_keys, col_off, col_reach,
                      cut2, buf)
        sort_row(buf, n)
        for p in range(n):
            indices[p0 + p] = buf[p]
            if buf[p] == t:
                self_pos[r] = p0 + p


class CellList:
    """Particles sorted by cubic cells, with the columns of cells a support reaches.

    Parameters
    ----------
    points : (N, d) float array
    cut : float
        Cut-off radius: pairs closer than it are neighbours.
    spacing : float, optional
        Particle spacing ``h``: cells are ``h`` wide when ``R / 4 <= h <= R`` (a
        lattice-like cloud numbered along its grid then gives sorted rows), else
        ``R / 3``.

    Attributes
    ----------
    key : (N,) int64 array
        Linear cell index of each particle (the axes ordered slowest first, as
        the numbering runs).
    order : (N,) int array
        Particles sorted by cell (index order within a cell).
    sorted_x : (3, N) float array
        Coordinates in :attr:`order`, padded with zeros to three axes.
    dense : bool
        The cell table ``start`` has an entry per cell (else per occupied cell,
        found by binary search in ``cell_keys``).
    start : (C + 1,) int array
        First sorted position of each (occupied) cell.
    column_offsets, column_reach : (K,) int64 arrays
        Key offset of each column of cells along the fastest axis and how many
        cells it reaches each way.
    """

    def __init__(self, points: np.ndarray, cut: float, spacing=None):
        x = np.asarray(points, dtype=np.float64)
        n, d = x.shape
        size = cut / 3.0
        if spacing is not None and np.ndim(spacing) == 0 and cut / 4.0 <= spacing <= cut:
            size = float(spacing)
        origin = x.min(axis=0) if n else np.zeros(d)
        span = float((x.max(axis=0) - origin).max()) if n else 0.0
        # at most 2^(60/d) cells per axis, so that the linear keys fit int64 (a cut tiny
        # against the cloud's extent would overflow them); larger cells are still exact
        size = max(size, span / 2.0 ** (60 // d))
        reach = math.ceil(cut / size) + 1  # trimmed below to the cells within reach
        axes = _slowest_first(x)
        cell = np.floor((x[:, axes] - origin[axes]) / size).astype(np.int64)
        shape = cell.max(axis=0) + 1 + 2 * reach if n else np.ones(d, dtype=np.int64)
        strides = np.ones(d, dtype=np.int64)
        for a in range(d - 2, -1, -1):
            strides[a] = strides[a + 1] * shape[a + 1]
        cell += reach
        self.key = cell @ strides
        del cell
        itype = np.int32 if n < 2**31 - 1 else np.int64
        n_cells = float(np.prod(shape.astype(np.float64)))
        self.dense = n_cells <= max(MAX_CELLS_PER_POINT * n, 4096.0)
        if self.dense:
            self.order = np.empty(n, dtype=itype)
            self.start = np.empty(int(n_cells) + 1, dtype=itype)
            _counting_sort(self.key, int(n_cells), self.order, self.start)
            self.cell_keys = np.empty(0, dtype=np.int64)
        else:
            self.order = np.argsort(self.key, kind="stable").astype(itype)
            self.cell_keys, first = np.unique(self.key[self.order], return_index=True)
            self.start = np.r_[first, n].astype(itype)
        self.sorted_x = _padded(x[self.order])
        slack = 8.0 * np.finfo(np.float64).eps * float(np.abs(x).max(initial=0.0) + 1e-300)
        self.column_offsets, self.column_reach = _columns(d, reach, size, cut, slack, strides)

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held."""
        return sum(a.nbytes for a in (self.key, self.order, self.start, self.cell_keys,
                                      self.sorted_x, self.column_offsets, self.column_reach))


def _slowest_first(x: np.ndarray) -> np.ndarray:
    """Axes ordered by how slowly the coordinates change along the numbering."""
    if len(x) < 2:
        return np.arange(x.shape[1])
    step = np.abs(np.diff(x[: min(len(x), 1 << 20)], axis=0)).mean(axis=0)
    return np.argsort(step, kind="stable")


def _columns(d, reach, size, cut, slack, strides):
    """Columns of cells (offsets along the leading axes) and their reach along the last.

    A cell ``v`` cells away along an axis is at least ``(|v| - 1) size`` away; the
    gaps are shrunk by ``slack`` (the rounding of the binning) so that no pair within
    ``cut`` is ever missed.
    """
    lead = np.array(np.meshgrid(*[np.arange(-reach, reach + 1)] * (d - 1), indexing="ij"))
    lead = lead.reshape(d - 1, -1).T if d > 1 else np.zeros((1, 0), dtype=np.int64)
    gap = np.maximum(np.maximum(np.abs(lead) - 1, 0) * size - slack, 0.0)
    room = cut * cut - (gap * gap).sum(axis=1)
    keep = room > 0
    lead, room = lead[keep], room[keep]
    # |dz| cells reach along the last axis while (|dz| - 1) size - slack < sqrt(room)
    dz = np.floor((np.sqrt(room) + slack) / size).astype(np.int64) + 1
    return (lead @ strides[:-1]).astype(np.int64), np.minimum(dz, reach).astype(np.int64)


def _padded(x: np.ndarray) -> np.ndarray:
    """``(3, N)`` coordinates: ``x.T`` and zero rows for the missing axes."""
    out = np.zeros((3, len(x)))
    out[: x.shape[1]] = x.T
    return out


def cell_search(points: np.ndarray, targets: np.ndarray, cut_squared: float, spacing=None):
    """Pattern arrays of the cell-list search.

    Parameters
    ----------
    points : (N, d) float array
    targets : (M,) int array
    cut_squared : float
        Pairs with ``|r_ij|^2 < cut_squared`` are kept.
    spacing : float, optional
        See :class:`CellList`.

    Returns
    -------
    indptr : (M + 1,) int array
    indices : (nnz,) int array
    self_positions : (M,) int array
    """
    x = np.ascontiguousarray(points, dtype=np.float64)
    cells = CellList(x, math.sqrt(cut_squared), spacing)
    targets = np.asarray(targets, dtype=np.int64)
    counts = np.empty(len(targets), dtype=np.int64)
    bounds = _row_bounds(len(targets))
    args = (_padded(x), cells.sorted_x, cells.order, cells.key, cells.dense, cells.start,
            cells.cell_keys, cells.column_offsets, cells.column_reach, cut_squared)
    run_rows(_cell_counts, bounds, targets, *args, counts)
    indptr, indices, self_pos = allocate_pattern(counts, len(x))
    del counts
    run_rows(_cell_fill, row_chunks(indptr, 1 << 16), targets, *args, indptr, indices, self_pos)
    return indptr, indices, self_pos
