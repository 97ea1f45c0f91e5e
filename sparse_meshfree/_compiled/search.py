"""Compiled neighbour search: a count pass and a fill pass over row chunks on every core.

Both searches write the final CSR arrays of the pattern directly: a count
pass gives the neighbours of every row (so ``indptr``), a fill pass writes
each row's sorted columns and its self position. The criterion and the
arithmetic are those of :mod:`sparse_meshfree.neighbours` (``|r_ij|^2 <
cut^2``, ``r_ij`` summed axis by axis; coordinates are padded with zeros to
three axes, which adds exact zeros), so every search gives the same pattern.

* Lattice (:class:`~sparse_meshfree._stencil.LatticeGrid`): one integer
  stencil, a table look-up per candidate, computed distances only at the
  offsets the grid's measured deviation leaves ambiguous.
* Cells (:class:`CellList`): particles sorted by cell; a target's candidates
  are, per column of cells along the fastest axis, one contiguous range of the
  sorted particles, trimmed to the cells the support can reach.

A :class:`SearchPlan` runs the count pass and holds what the fill pass needs;
the fill runs alone (:meth:`SearchPlan.fill`) or row by row inside the first
assembly pass (:data:`FILL_ROW`: :func:`fill_cell_row`, :func:`fill_lattice_row`),
which then reads each neighbour's coordinates from where the search has just read them.

Rows come out sorted without sorting when the particle numbering follows the
cells' order (lattices, jittered lattices in C or Fortran order: the cell
axes are ordered like the numbering, and cells are one spacing wide when the
spacing is known); otherwise each row is sorted (insertion sort while it is
nearly sorted, else a Shell sort).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ._threads import run_rows
from .cache import compiled, compiled_with
from .layout import even_chunks, pattern_indptr, read_only, row_chunks
from .pairs import column_bounds

__all__ = ["FILL_ROW", "CellArrays", "CellList", "LatticeArrays", "NoSearch", "SearchPlan",
           "lattice_counts", "no_fill", "plan_search", "sort_pairs"]

#: Rows per chunk of the count passes.
COUNT_ROWS = 4096

#: Rows of one block of the cell list's count pass: consecutive rows whose targets lie in
#: one pencil of cells, within ``TILE`` cells, share one scan of their columns of cells
#: (a column's range is entered once for the block, not once per row: 1.8x faster on one
#: thread on the 512k jittered lattice, numbered along its grid).
TILE = 8

#: Fill sources of the row passes: a stored pattern, the cell list, the lattice stencil.
STORED, CELLS, LATTICE = 0, 1, 2

#: Classes of targets along each axis, by where they lie in their cell: a class scans
#: only the cells its support reaches from there (:func:`_class_runs`: 233 candidates a
#: row instead of 364 on the 512k jittered lattice, 107 of them neighbours).
BINS = 4

#: Dense cell table only while it is at most this many cells per particle.
MAX_CELLS_PER_POINT = 8.0


@compiled(python=False)
def _shell_sort(keys, vals, n):
    """Shell sort of ``keys[:n]`` (gaps ``(3^k - 1) / 2``), permuting ``vals[:n]`` alike."""
    gap = 1
    while gap < n // 3:
        gap = 3 * gap + 1
    while gap > 0:
        for i in range(gap, n):
            k, v = keys[i], vals[i]
            j = i
            while j >= gap and keys[j - gap] > k:
                keys[j] = keys[j - gap]
                vals[j] = vals[j - gap]
                j -= gap
            keys[j] = k
            vals[j] = v
        gap //= 3


@compiled(python=False)
def sort_pairs(keys, vals, n):
    """Sort ``keys[:n]`` in place, permuting ``vals[:n]`` alike.

    Insertion sort while the row is nearly sorted (the usual case), a Shell sort
    once it has moved more than ``8 n`` entries. Keys are distinct, so the result
    does not depend on the method.
    """
    moves = 0
    for i in range(1, n):
        k, v = keys[i], vals[i]
        j = i - 1
        while j >= 0 and keys[j] > k:
            keys[j + 1] = keys[j]
            vals[j + 1] = vals[j]
            j -= 1
            moves += 1
        keys[j + 1] = k
        vals[j + 1] = v
        if moves > 8 * n:
            _shell_sort(keys, vals, n)
            return


@compiled(inline="always")
def _keep(t0, t1, t2, y, q, cut2):
    """``|x_t - y_q|^2 < cut2`` for 3-padded coordinates, ``y`` by columns (``(>= 3, N)``:
    the candidate loops over a range of ``q`` vectorise)."""
    v0 = t0 - y[0, q]
    v1 = t1 - y[1, q]
    v2 = t2 - y[2, q]
    return v0 * v0 + v1 * v1 + v2 * v2 < cut2


@compiled(inline="always")
def _keep_row(t0, t1, t2, y, q, cut2):
    """:func:`_keep` for ``y`` by rows (``(N, >= 3)``, the packed particles)."""
    v0 = t0 - y[q, 0]
    v1 = t1 - y[q, 1]
    v2 = t2 - y[q, 2]
    return v0 * v0 + v1 * v1 + v2 * v2 < cut2


# -- lattice --------------------------------------------------------------------
@compiled(python=False)
def _lattice_row(t, xb, gid, lookup, offsets, ambiguous, cut2, out):
    """Neighbours of particle ``t`` on the lattice, in stencil order, into ``out``
    (size 0: count only). Returns the count."""
    n = 0
    g = gid[t]
    fill = out.shape[0] > 0
    t0, t1, t2 = xb[t, 0], xb[t, 1], xb[t, 2]
    for s in range(offsets.shape[0]):
        c = lookup[g + offsets[s]]
        if c < 0:
            continue
        if ambiguous[s] and not _keep_row(t0, t1, t2, xb, c, cut2):
            continue
        if fill:
            out[n] = c
        n += 1
    return n


# -- cells --------------------------------------------------------------------------
@compiled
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


@compiled(python=False)
def _first_at_least(keys, k):
    """The first index of the sorted integer ``keys`` whose key is ``>= k`` (``len(keys)``
    if none): ``np.searchsorted(keys, k)``, without compiling numba's generic version,
    whose comparisons cover floats, NaN and complex numbers.

    A function of its own, not inlined: :func:`_span` calls it twice, in the count pass
    and in the fill, and each inlined copy was typed and optimised again, though a dense
    cell table (the usual case) never takes that branch."""
    lo, hi = 0, keys.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < k:
            lo = mid + 1
        else:
            hi = mid
    return lo


@compiled(inline="always")
def _span(dense, start, cell_keys, klo, khi):
    """Sorted positions of the particles of the cells with keys ``klo .. khi``."""
    if dense:
        return start[klo], start[khi + 1]
    return start[_first_at_least(cell_keys, klo)], start[_first_at_least(cell_keys, khi + 1)]


@compiled(inline="always")
def _pencil_block(i, r1, targets, key, pencil):
    """The rows ``[i, i + b)`` (``b <= TILE``, ``i + b <= r1``) whose targets lie in one
    pencil of cells (one column along the fastest axis) within ``TILE`` cells of each
    other: ``(b, kmin, kmax)``, the least and greatest of their cell keys."""
    kmin = kmax = key[targets[i]]
    col = kmin // pencil
    b = 1
    while b < TILE and i + b < r1:
        k = key[targets[i + b]]
        if k // pencil != col or max(kmax, k) - min(kmin, k) >= TILE:
            break
        kmin, kmax = min(kmin, k), max(kmax, k)
        b += 1
    return b, kmin, kmax


@compiled(inline="always")
def _count_block(i, b, kmin, kmax, targets, xb, a, cut2s, lanes, nn, counts):
    """Neighbours of the rows ``[i, i + b)`` of one :func:`_pencil_block`, by the cell list,
    into ``counts``: every candidate of the block's columns is tested against each of its
    ``b`` targets (``lanes``: ``(4, TILE)`` scratch of their coordinates and cuts, ``nn``
    ``(TILE,)`` of their counts; both allocated by the caller, which this is inlined into,
    so that the compiler sees them apart from ``counts``).

    The block's cells, in each column of cells, are one contiguous range of the sorted
    particles, which holds each target's own range (a pencil's keys stay in the pencil:
    the cell table pads each axis by the reach), so a pair within the cut is counted
    once whichever block its row falls in.
    """
    xs = a.xs
    for j in range(b):
        t = targets[i + j]
        lanes[0, j], lanes[1, j], lanes[2, j] = xb[t, 0], xb[t, 1], xb[t, 2]
        lanes[3, j] = cut2s[i + j if cut2s.shape[0] > 1 else 0]
        nn[j] = 0
    for c in range(a.col_off.shape[0]):
        lo, hi = _span(a.dense[0], a.start, a.cell_keys, kmin + a.col_off[c] - a.col_reach[c],
                       kmax + a.col_off[c] + a.col_reach[c])
        for q in range(lo, hi):
            # :func:`_keep`'s test, the candidate read once for every lane (calling
            # _keep per lane reads it again each time: the count pass 1.3x slower)
            y0, y1, y2 = xs[0, q], xs[1, q], xs[2, q]
            for j in range(b):
                v0 = lanes[0, j] - y0
                v1 = lanes[1, j] - y1
                v2 = lanes[2, j] - y2
                nn[j] += v0 * v0 + v1 * v1 + v2 * v2 < lanes[3, j]
    for j in range(b):
        counts[i + j] = nn[j]


# -- both -----------------------------------------------------------------------------
@compiled
def _count_cell_rows(r0, r1, targets, xb, arrays, cut2s, counts):
    """Neighbours of the rows ``[r0, r1)`` by the cell list (self included), a pencil
    block of rows at a time (:func:`_pencil_block`); ``cut2s``: the squared cut of each
    row (``(M,)``), or of all (``(1,)``)."""
    a = arrays
    lanes = np.empty((4, TILE))
    nn = np.empty(TILE, dtype=np.int64)
    key, pencil = a.key, a.pencil[0]
    i = r0
    while i < r1:
        b, kmin, kmax = _pencil_block(i, r1, targets, key, pencil)
        _count_block(i, b, kmin, kmax, targets, xb, a, cut2s, lanes, nn, counts)
        i += b


@compiled(refcounts=False)
def _count_lattice_rows(r0, r1, targets, xb, arrays, cut2s, counts):
    """:func:`_count_cell_rows` by the lattice stencil (one cut, ``cut2s`` ``(1,)``)."""
    a = arrays
    empty = a.lookup[:0]  # count only (a view: this pass allocates nothing)
    for r in range(r0, r1):
        counts[r] = _lattice_row(targets[r], xb, a.gid, a.lookup, a.offsets, a.ambiguous,
                                 cut2s[0], empty)


#: The count pass of each search (each compiles only its own search).
_COUNT_ROWS = {CELLS: _count_cell_rows, LATTICE: _count_lattice_rows}


@compiled(inline="always")
def _store_row(r, t, n, cols, indptr, indices, self_pos):
    """Row ``r``'s sorted columns ``cols[:n]`` into ``indices``, and its self position."""
    p0 = indptr[r]
    row = indices[p0:p0 + n]  # a view (see _compiled.cache)
    for p in range(n):
        c = cols[p]
        row[p] = c
        if c == t:
            self_pos[r] = p0 + p


@compiled(python=False)
def fill_cell_row(r, targets, xb, arrays, cut2s, indptr, indices, self_pos, cols, where):
    """Row ``r`` of the pattern by the cell list: its sorted columns (``indices``, and
    ``cols``) and self position.

    The cells scanned are the runs of the target's class (where it lies in its cell:
    :attr:`CellList.runs`). Every candidate is stored and kept by advancing the count
    (no unpredictable branch), so ``where`` needs one spare slot. ``cut2s`` is the
    squared cut of each row (``(M,)``), or of all (``(1,)``). ``where`` receives, for
    each neighbour in column order, its position in the columns of the packed particles
    in cell order (``(4, N)``), so that the assembly can read it again from the cache.
    Returns the neighbour count.
    """
    a = arrays
    t = targets[r]
    cut2 = cut2s[r if cut2s.shape[0] > 1 else 0]
    t0, t1, t2 = xb[t, 0], xb[t, 1], xb[t, 2]
    runs, c, kt = a.runs, a.klass[t], a.key[t]
    xs, dense = a.xs, a.dense[0]
    # int64 from the start: a literal 0 would have numba compile sort_pairs (and its
    # Shell sort) a second time during typing, for ``n: Literal[int](0)`` (issue 21;
    # benchmarks/bench_compile.py names any function a first call compiles twice)
    n = np.int64(0)
    for j in range(runs.shape[1]):
        klo, khi = runs[c, j, 0], runs[c, j, 1]
        if klo > khi:  # the class's runs end
            break
        lo, hi = _span(dense, a.start, a.cell_keys, kt + klo, kt + khi)
        for q in range(lo, hi):
            # an unsigned index, which numba does not test for wrapping around (the count,
            # a sum, is not provably >= 0): the fused 512k Laplacian took 0.89 of the
            # time (benchmarks/bench_side_by_side.py, 10 rounds; same matrix)
            where[np.uint64(n)] = q
            n += _keep(t0, t1, t2, xs, q, cut2)
    for p in range(n):
        cols[p] = a.order[where[p]]
    sort_pairs(cols, where, n)
    _store_row(r, t, n, cols, indptr, indices, self_pos)
    return n


@compiled(python=False)
def fill_lattice_row(r, targets, xb, arrays, cut2s, indptr, indices, self_pos, cols, where):
    """:func:`fill_cell_row` by the lattice stencil (``where``: positions in the packed
    particles, which are the columns)."""
    a = arrays
    t = targets[r]
    # the target as int64, as the count pass reads it: one compile of _lattice_row
    n = _lattice_row(np.int64(t), xb, a.gid, a.lookup, a.offsets, a.ambiguous, cut2s[0], cols)
    for p in range(n):
        where[p] = cols[p]
    if not a.monotone[0]:
        sort_pairs(cols, where, n)
    _store_row(r, t, n, cols, indptr, indices, self_pos)
    return n


#: The row fill of each search (a pass compiles only its own search's).
FILL_ROW = {CELLS: fill_cell_row, LATTICE: fill_lattice_row}


def _fill_rows(r0, r1, targets, xb, arrays, cut2, indptr, indices, self_pos):
    """Rows ``[r0, r1)`` of the pattern by ``FILL`` (one of :data:`FILL_ROW`, bound per
    search: :data:`_FILL_ROWS`)."""
    width = 1
    for r in range(r0, r1):
        width = max(width, indptr[r + 1] - indptr[r])
    cols = np.empty(width + 1, dtype=indices.dtype)
    where = np.empty(width + 1, dtype=indices.dtype)
    for r in range(r0, r1):
        FILL(r, targets, xb, arrays, cut2, indptr, indices, self_pos, cols,  # noqa: F821
             where)


#: The fill pass of each search, its row fill a compile-time constant: taken as an
#: argument, it kept numba from caching the pass, which compiled again (0.6 s) in every
#: process that filled a pattern on its own (``Operators.pattern``, ``find_neighbours``).
_FILL_ROWS = {source: compiled_with(_fill_rows, {"FILL": fill}, f"_fill_rows_{name}")
              for source, fill, name in ((CELLS, fill_cell_row, "cells"),
                                         (LATTICE, fill_lattice_row, "lattice"))}


class CellList:
    """Particles sorted by cubic cells, with the columns of cells a support reaches.

    Parameters
    ----------
    xb : (N, 4) float array
        Packed particles (:func:`~sparse_meshfree._compiled.pairs.pack`).
    dim : int
        Number of coordinates d (the first ``d`` columns of ``xb``).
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
    sorted_xb : (4, N) float array
        The columns of the packed particles, in :attr:`order`.
    dense : bool
        The cell table ``start`` has an entry per cell (else per occupied cell,
        found by binary search in ``cell_keys``).
    start : (C + 1,) int array
        First sorted position of each (occupied) cell.
    column_offsets, column_reach : (K,) int64 arrays
        Key offset of each column of cells along the fastest axis and how many
        cells it reaches each way.
    klass : (N,) uint8 array
        Where each particle lies in its cell: :data:`BINS` classes along each axis.
    runs : (BINS^d, K + 1, 2) int64 array
        The runs of cells the fill scans for a target of each class, as key offsets
        ``[lo, hi]`` from its cell (then ``lo > hi``).
    pencil : int
        Cells along the fastest axis (padded): the keys of one column of cells are
        ``[c pencil, (c + 1) pencil)``.
    """

    def __init__(self, xb: np.ndarray, dim: int, cut: float, spacing=None):
        x = xb[:, :dim]
        n, d = x.shape
        size = cut / 3.0
        if spacing is not None and np.ndim(spacing) == 0 and cut / 4.0 <= spacing <= cut:
            size = float(spacing)
        origin, top = column_bounds(x) if n else (np.zeros(d), np.zeros(d))
        span = float((top - origin).max()) if n else 0.0
        # at most 2^(60/d) cells per axis, so that the linear keys fit int64 (a cut tiny
        # against the cloud's extent would overflow them); larger cells are still exact
        size = max(size, span / 2.0 ** (60 // d))
        reach = math.ceil(cut / size) + 1  # trimmed below to the cells within reach
        axes = _slowest_first(x)
        # the last cell along each axis is the top's (rounding and floor are monotone)
        shape = (np.floor((top - origin) / size).astype(np.int64)[axes] + 1 + 2 * reach
                 if n else np.ones(d, dtype=np.int64))
        strides = np.ones(d, dtype=np.int64)
        for a in range(d - 2, -1, -1):
            strides[a] = strides[a + 1] * shape[a + 1]
        self.pencil = int(shape[-1])
        self.key = np.zeros(n, dtype=np.int64)
        self.klass = np.zeros(n, dtype=np.uint8)
        for a, axis in enumerate(axes):  # a column at a time: no (N, d) temporaries
            u = x[:, axis] - origin[axis]
            u /= size
            cell = np.floor(u)
            u -= cell  # where the particle lies in its cell, in [0, 1): BINS classes
            u *= BINS  # (exact: BINS is a power of two)
            self.klass *= BINS
            self.klass += np.floor(u).astype(np.uint8)
            cell = cell.astype(np.int64)
            cell += reach
            cell *= strides[a]
            self.key += cell
        del cell, u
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
        self.sorted_xb = np.ascontiguousarray(xb[self.order].T)
        extent = float(np.maximum(-origin, top).max(initial=0.0))  # max |x|
        slack = 8.0 * np.finfo(np.float64).eps * (extent + 1e-300)
        self.column_offsets, self.column_reach, lead = _columns(d, reach, size, cut, slack,
                                                                strides)
        # the binning's and the cut test's rounding, in cells
        slack_cells = 64.0 * np.finfo(np.float64).eps * (extent + cut) / size
        self.runs = _class_runs(d, cut / size, slack_cells, lead, self.column_offsets,
                                self.column_reach)

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held."""
        return sum(a.nbytes for a in (self.key, self.order, self.start, self.cell_keys,
                                      self.sorted_xb, self.column_offsets, self.column_reach,
                                      self.klass, self.runs))


def _slowest_first(x: np.ndarray) -> np.ndarray:
    """Axes ordered by how slowly the coordinates change along the numbering."""
    if len(x) < 2:
        return np.arange(x.shape[1])
    head = x[: min(len(x), 1 << 20)]
    step = [np.abs(np.diff(head[:, a])).mean() for a in range(x.shape[1])]
    return np.argsort(step, kind="stable")


def _columns(d, reach, size, cut, slack, strides):
    """Columns of cells: their key offsets, their reach along the last axis and their
    offsets along the leading axes (``(K, d - 1)``, in cells).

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
    return ((lead @ strides[:-1]).astype(np.int64), np.minimum(dz, reach).astype(np.int64),
            lead.astype(np.float64))


def _class_runs(d, rc, slack, lead, offsets, reach):
    """The runs of cells each class of targets scans: ``(BINS^d, K + 1, 2)`` int64.

    A class is where its targets lie in their cell: ``[b / BINS, (b + 1) / BINS)``
    along each axis. A column ``lead`` cells away along the leading axes is at least
    ``g`` cells from any of them, and their support (``rc`` cells) reaches
    ``sqrt(rc^2 - g^2)`` cells along the last axis from where they lie: the column's
    run is those cells, as key offsets ``[lo, hi]`` from the target's cell, within
    the column's ``reach``. Every distance is widened by ``slack`` cells, so that no
    pair within the cut is missed. A class lists its runs in the columns' order (rows
    stay sorted where the numbering follows the cells), then ``lo > hi``.
    """
    bins = np.array(np.meshgrid(*[np.arange(BINS)] * d, indexing="ij")).reshape(d, -1).T
    flo, fhi = bins / BINS, (bins + 1) / BINS  # (C, d): the class index is row-major
    gap = np.maximum(np.maximum(lead[None] - fhi[:, None, :-1],
                                flo[:, None, :-1] - lead[None] - 1.0) - slack, 0.0)
    room = rc * rc - (gap * gap).sum(axis=2)  # (C, K)
    s = np.sqrt(np.maximum(room, 0.0)) + slack
    lo = np.maximum(np.floor(flo[:, -1:] - s), -reach).astype(np.int64)
    hi = np.minimum(np.floor(fhi[:, -1:] + s), reach).astype(np.int64)
    keep = (room > 0.0) & (lo <= hi)
    runs = np.empty((len(bins), len(offsets) + 1, 2), dtype=np.int64)
    runs[..., 0], runs[..., 1] = 1, 0
    for c in range(len(bins)):
        k = np.flatnonzero(keep[c])
        runs[c, :len(k), 0] = offsets[k] + lo[c, k]
        runs[c, :len(k), 1] = offsets[k] + hi[c, k]
    return runs


class SearchPlan:
    """A neighbour search with its count pass done: the pattern's arrays, to be filled.

    Made by :func:`plan_search`. :meth:`fill` writes the columns (or the first
    assembly pass does, row by row: :data:`FILL_ROW`); :attr:`filled` says whether
    that has happened.

    Attributes
    ----------
    method : str
        ``"lattice"`` or ``"cells"``.
    source : int
        :data:`LATTICE` or :data:`CELLS` (the fill source of the row passes).
    xb : (N, 4) float array
        The packed particles.
    arrays : CellArrays or LatticeArrays
        The search's arrays, as its count pass and row fill take them.
    indptr, indices, self_positions : int arrays
        The pattern (``indptr`` final; the others once filled).
    filled : bool
        The fill pass has run.
    has_volumes : bool
        ``xb`` carries the particle volumes (an assembly pass may fill the pattern).
    """

    def __init__(self, method, source, targets, xb, arrays, cut_squared, counts):
        self.method, self.source = method, source
        self.xb, self.arrays = xb, arrays
        self.cut_squared = _cuts(cut_squared)
        self.indptr = pattern_indptr(counts, len(xb))
        self._indices = self._self_positions = None  # allocated when first filled
        self.targets = np.asarray(targets, dtype=self.indptr.dtype)
        self.filled = False
        self.has_volumes = False

    @property
    def indices(self) -> np.ndarray:
        """(nnz,) int array: the pattern's columns (allocated on first use, filled by
        :meth:`fill` or the first assembly pass)."""
        if self._indices is None:
            itype = self.indptr.dtype
            self._indices = np.empty(self.nnz, dtype=itype)
            self._self_positions = np.empty(len(self.indptr) - 1, dtype=itype)
        return self._indices

    @property
    def self_positions(self) -> np.ndarray:
        """(M,) int array: each row's self pair (allocated with :attr:`indices`)."""
        self.indices  # noqa: B018 - allocate both
        return self._self_positions

    @property
    def workspace_bytes(self) -> int:
        """Bytes of the search's arrays held beside the pattern (packed particles, cell list
        or lattice tables)."""
        return int(self.xb.nbytes + sum(np.asarray(a).nbytes for a in self.arrays))

    @property
    def shape(self) -> tuple[int, int]:
        """``(M, N)``."""
        return (len(self.indptr) - 1, len(self.xb))

    @property
    def nnz(self) -> int:
        """Number of pairs."""
        return int(self.indptr[-1])

    @property
    def counts(self) -> np.ndarray:
        """(M,) int array: neighbours per target (self included)."""
        return np.diff(self.indptr)

    def fill_args(self) -> tuple:
        """The ``fill`` argument of the row passes, which then fill the pattern:
        ``(arrays, cut_squared, indices, self_positions)`` (the pass's source is
        :attr:`source`)."""
        return (self.arrays, self.cut_squared, self.indices, self.self_positions)

    def fill(self, pairs: int = 1 << 16) -> None:
        """Write the pattern's columns and self positions (the fill pass, every core).

        ``targets`` and ``indptr`` go in read-only, as the row passes take them, so that
        the row fill compiles once for both."""
        if not self.filled:
            run_rows(_FILL_ROWS[self.source], row_chunks(self.indptr, pairs),
                     read_only(self.targets), self.xb, self.arrays, self.cut_squared,
                     read_only(self.indptr), self.indices, self.self_positions)
            self.filled = True


#: The cell list's arrays, as its count pass and row fill take them: ``order`` (particles
#: sorted by cell), ``xs`` (their packed columns, ``(4, N)``), ``key``, ``dense`` (``(1,)``),
#: ``start``, ``cell_keys``, ``col_off``, ``col_reach`` and ``pencil`` (cells along the
#: fastest axis, ``(1,)``), and for the fill ``klass`` and ``runs`` (:attr:`CellList.klass`,
#: :attr:`CellList.runs`).
CellArrays = namedtuple("CellArrays", ["order", "xs", "key", "dense", "start", "cell_keys",
                                       "col_off", "col_reach", "pencil", "klass", "runs"])

#: The lattice stencil's arrays: ``xs`` (empty, ``(4, 0)``: the row passes read each
#: neighbour from the packed particles), ``gid``, ``lookup``, ``offsets``, ``ambiguous`` and
#: ``monotone`` (rows come out sorted, ``(1,)``).
LatticeArrays = namedtuple("LatticeArrays", ["xs", "gid", "lookup", "offsets", "ambiguous",
                                             "monotone"])

#: No search (a stored pattern): ``xs`` empty, as :data:`LatticeArrays`'s.
NoSearch = namedtuple("NoSearch", ["xs"])

# Each search hands the passes its own arrays only: numba's compile of a function grows
# faster than the number of array arguments it takes (benchmarks/bench_compile_arguments.py),
# and a pass compiles one search's fill.


def _cell_arrays(cells: CellList) -> CellArrays:
    """The :data:`CellArrays` of ``cells``."""
    return CellArrays(cells.order, cells.sorted_xb, cells.key, np.array([cells.dense]),
                      cells.start, cells.cell_keys, cells.column_offsets, cells.column_reach,
                      np.array([cells.pencil], dtype=np.int64), cells.klass, cells.runs)


def _lattice_arrays(xb: np.ndarray, grid) -> LatticeArrays:
    """The :data:`LatticeArrays` of ``grid`` (lookup in the index dtype of ``xb``'s size)."""
    itype = np.int32 if len(xb) < 2**31 - 1 else np.int64
    return LatticeArrays(np.empty((4, 0)), grid.gid, grid.lookup.astype(itype, copy=False),
                         grid.offsets, np.asarray(grid.ambiguous, dtype=np.bool_),
                         np.array([bool(grid.monotone)]))


def no_fill(itype) -> tuple:
    """The ``fill`` argument of the row passes when the pattern is given (no search)."""
    none = np.zeros(1, dtype=itype)
    return (NoSearch(np.empty((4, 0))), np.zeros(1), none, none)


def _cuts(cut_squared) -> np.ndarray:
    """The squared cuts as the compiled passes take them: ``(1,)`` or ``(M,)`` float64."""
    return np.ascontiguousarray(np.atleast_1d(np.asarray(cut_squared, dtype=np.float64)))


def plan_search(xb: np.ndarray, dim: int, targets: np.ndarray, cut_squared: float, *,
                grid=None, spacing=None) -> SearchPlan:
    """Count the neighbours of every target: a :class:`SearchPlan` ready to fill.

    Parameters
    ----------
    xb : (N, 4) float array
        Packed particles (:func:`~sparse_meshfree._compiled.pairs.pack`).
    dim : int
        Number of coordinates d.
    targets : (M,) int array
    cut_squared : float or (M,) float array
        Pairs with ``|r_ij|^2 < cut_squared`` (of the row's target) are neighbours.
    grid : LatticeGrid, optional
        The particles' lattice: the stencil search (else the cell list).
    spacing : float, optional
        See :class:`CellList`.

    Returns
    -------
    SearchPlan
    """
    targets = read_only(np.asarray(targets, dtype=np.int64))  # one type, whoever owns them
    cuts = _cuts(cut_squared)
    if grid is not None:
        if len(cuts) > 1:
            raise ValueError("the lattice search needs one cut for every row")
        method, source, arrays = "lattice", LATTICE, _lattice_arrays(xb, grid)
    else:
        cells = CellList(xb, dim, math.sqrt(float(cuts.max())), spacing)
        method, source, arrays = "cells", CELLS, _cell_arrays(cells)
    counts = np.empty(len(targets), dtype=np.int64)
    run_rows(_COUNT_ROWS[source], even_chunks(len(targets), COUNT_ROWS), targets, xb, arrays,
             cuts, counts)
    return SearchPlan(method, source, targets, xb, arrays, cut_squared, counts)


def lattice_counts(grid, xb: np.ndarray, targets: np.ndarray, cut_squared: float):
    """(M,) int64 array: neighbours of each target on the lattice (self included).

    Parameters
    ----------
    grid : LatticeGrid
    xb : (N, 4) float array
        Packed particles.
    targets : (M,) int array
    cut_squared : float
    """
    targets = read_only(np.asarray(targets, dtype=np.int64))  # as plan_search's
    counts = np.empty(len(targets), dtype=np.int64)
    run_rows(_count_lattice_rows, even_chunks(len(targets), COUNT_ROWS), targets, xb,
             _lattice_arrays(xb, grid), _cuts(cut_squared), counts)
    return counts
