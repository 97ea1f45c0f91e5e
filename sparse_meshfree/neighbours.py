"""Neighbour search: the sparsity pattern shared by every operator.

The pattern is a CSR structure of the pairs ``(i, j)``, ``i`` a target and
``j`` any particle with ``|x_i - x_j| < R`` (``R`` the kernel's support
radius), columns sorted in each row. Every target's own particle is in its row
(the self pair), so no row is empty. Pairs within a relative ``1e-12`` of the
support edge are left out: their kernel weights are below ``1e-35`` and
keeping them would make lattice patterns depend on rounding.

Three searches give the same pattern (the criterion is ``|r_ij|^2 < (R (1 -
1e-12))^2`` in each):

* ``"lattice"``: particles on a regular grid (given its spacing); one integer
  stencil and a table look-up per candidate (:mod:`sparse_meshfree._stencil`);
* ``"cells"``: any cloud; a cell list with vectorised distances
  (:mod:`sparse_meshfree._cells`), two compiled passes when numba is installed;
* ``"kdtree"``: scipy's ``cKDTree.query_ball_point`` (the reference; slow for
  more than about 1e5 rows, kept for checks).

``"auto"`` takes the lattice search when the points are on the grid of the
given spacing and the cell list otherwise.
"""

from __future__ import annotations

import itertools
import logging
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import jit
from ._cells import CellGrid
from ._stencil import detect_lattice, lattice_counts, lattice_fill

__all__ = ["EDGE_TOLERANCE", "SEARCH_METHODS", "NeighbourPattern", "estimate_pair_count",
           "find_neighbours", "index_dtype", "search_workspace_bytes"]

log = logging.getLogger(__name__)

EDGE_TOLERANCE = 1e-12

#: Names accepted by ``find_neighbours(method=...)``.
SEARCH_METHODS = ("auto", "lattice", "cells", "kdtree")


def index_dtype(*maxima: int) -> type:
    """``int32`` when every value fits, else ``int64`` (what scipy.sparse accepts)."""
    return np.int32 if max(maxima) < np.iinfo(np.int32).max else np.int64


@dataclass(frozen=True, eq=False)
class NeighbourPattern:
    """CSR sparsity pattern of the target-neighbour pairs.

    Attributes
    ----------
    indptr : (M + 1,) int array
        Row pointers; row ``i`` holds the neighbours of target ``i``.
    indices : (nnz,) int array
        Column (particle) indices, sorted within each row.
    targets : (M,) int array
        Particle index of each target (row).
    self_positions : (M,) int array
        Position in ``indices`` of each row's self pair ``(i, targets[i])``.
    n_columns : int
        Number of particles N.
    radius : float
        Search radius used.
    method : str
        Search that found it (``"lattice"``, ``"cells"`` or ``"kdtree"``).
    """

    indptr: np.ndarray
    indices: np.ndarray
    targets: np.ndarray
    self_positions: np.ndarray
    n_columns: int
    radius: float
    method: str = "kdtree"

    @property
    def shape(self) -> tuple[int, int]:
        """``(M, N)``."""
        return (len(self.indptr) - 1, self.n_columns)

    @property
    def nnz(self) -> int:
        """Number of pairs (self pairs included)."""
        return int(self.indptr[-1])

    @property
    def nbytes(self) -> int:
        """Bytes held by the pattern's arrays."""
        return int(sum(a.nbytes for a in (self.indptr, self.indices, self.targets,
                                          self.self_positions)))

    @property
    def counts(self) -> np.ndarray:
        """(M,) int array: neighbours per target (self included)."""
        return np.diff(self.indptr)

    def row_of_pair(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Row index of each pair in the row range ``[start, stop)``.

        Returns
        -------
        (P,) int array
            ``P = indptr[stop] - indptr[start]``; values are relative to ``start``.
        """
        stop = len(self.indptr) - 1 if stop is None else stop
        counts = np.diff(self.indptr[start:stop + 1])
        return np.repeat(np.arange(stop - start, dtype=self.indices.dtype), counts)

    def row_blocks(self, max_pairs: int):
        """Split the rows into contiguous blocks of about ``max_pairs`` pairs.

        Yields
        ------
        (start, stop) : tuple of int
            Row range of each block (at least one row).
        """
        m = len(self.indptr) - 1
        bounds = np.searchsorted(self.indptr, np.arange(0, self.nnz, max(int(max_pairs), 1)),
                                 side="right") - 1
        bounds = np.unique(np.concatenate([bounds, [m]]))
        for start, stop in itertools.pairwise(bounds):
            yield int(start), int(stop)


def _cut_squared(radius: float) -> float:
    r = radius * (1.0 - EDGE_TOLERANCE)
    return r * r


def find_neighbours(points: np.ndarray, targets: np.ndarray, radius: float, *,
                    method: str = "auto", spacing=None, block_rows: int = 65536,
                    max_candidates: int = 1 << 21) -> NeighbourPattern:
    """All pairs within ``radius``: the CSR pattern shared by every operator.

    Parameters
    ----------
    points : (N, d) float array
        All particles.
    targets : (M,) int array
        Particle index of each row.
    radius : float
        Support radius ``R``; pairs with ``|r_ij| < R (1 - 1e-12)`` are kept.
    method : {"auto", "lattice", "cells", "kdtree"}, optional
        Search algorithm (see the module docstring); every one gives the same pattern.
    spacing : float or (d,) float array, optional
        Lattice spacing ``h``: lets ``"auto"`` use the lattice search when the
        points lie on that grid (required by ``"lattice"``).
    block_rows : int, optional
        Targets per query of the k-d tree search.
    max_candidates : int, optional
        Candidate pairs per vectorised block of the lattice and cell searches
        (bounds their temporaries, about 40 bytes each).

    Returns
    -------
    NeighbourPattern

    Examples
    --------
    >>> import numpy as np
    >>> x = (np.arange(5.0) + 0.5)[:, None]
    >>> pat = find_neighbours(x, np.arange(5), 2.0, spacing=1.0)
    >>> pat.method, pat.counts.tolist(), pat.indices[:5].tolist()
    ('lattice', [2, 3, 3, 3, 2], [0, 1, 0, 1, 2])
    """
    if method not in SEARCH_METHODS:
        raise ValueError(f"method must be one of {list(SEARCH_METHODS)}, got {method!r}")
    points = np.asarray(points, dtype=np.float64)
    targets = np.asarray(targets)
    t0 = time.perf_counter()
    cut2 = _cut_squared(radius)
    grid = None
    if method in ("auto", "lattice") and spacing is not None:
        grid = detect_lattice(points, spacing, cut2)
    if method == "lattice" and grid is None:
        raise ValueError(f"method='lattice' needs points on a regular grid of spacing "
                         f"{spacing!r} (each within 1e-6 h of a grid point, one per cell)")
    if grid is not None:
        pattern = _lattice_search(grid, points, targets, radius, cut2, max_candidates)
    elif method == "kdtree":
        pattern = _kdtree_search(points, targets, radius, block_rows)
    else:
        pattern = _cell_search(points, targets, radius, cut2, max_candidates)
    log.debug("neighbour search (%s): %d rows, %d pairs in %.3f s", pattern.method,
              len(targets), pattern.nnz, time.perf_counter() - t0)
    return pattern


def _finish(indptr, indices, targets, self_positions, n, radius, method) -> NeighbourPattern:
    tg = np.asarray(targets, dtype=indices.dtype).copy()
    self_positions = self_positions.astype(indptr.dtype, copy=False)
    for a in (indptr, indices, self_positions, tg):
        a.flags.writeable = False
    return NeighbourPattern(indptr, indices, tg, self_positions, n, float(radius), method)


def _allocate(counts: np.ndarray, n: int):
    nnz = int(counts.sum())
    itype = index_dtype(nnz, n)
    indptr = np.zeros(len(counts) + 1, dtype=itype)
    np.cumsum(counts, out=indptr[1:])
    return indptr, np.empty(nnz, dtype=itype), np.empty(len(counts), dtype=itype)


def _lattice_search(grid, points, targets, radius, cut2, max_candidates) -> NeighbourPattern:
    counts = lattice_counts(grid, points, targets, cut2, max_candidates=max_candidates)
    indptr, indices, self_pos = _allocate(counts, len(points))
    lattice_fill(grid, points, targets, cut2, indptr, indices, self_pos,
                 max_candidates=max_candidates)
    return _finish(indptr, indices, targets, self_pos, len(points), radius, "lattice")


def _cell_search(points, targets, radius, cut2, max_candidates) -> NeighbourPattern:
    compiled = jit.enabled()
    # compiled loops pay little per cell range: larger cells, fewer ranges
    cells = CellGrid(points, radius, cells_per_cut=1 if compiled else 2)
    components = np.ascontiguousarray(points.T)
    if compiled and cells.dense:
        return _cell_search_compiled(cells, components, points, targets, radius, cut2)
    step = cells.block_rows(targets, max_candidates)
    m = len(targets)
    counts = np.empty(m, dtype=np.int64)
    chunks = []
    for start in range(0, m, step):
        c, cols = cells.neighbours(components, targets[start:start + step], cut2)
        counts[start:start + len(c)] = c
        chunks.append(cols)
    indptr, indices, _ = _allocate(counts, len(points))
    pos = 0
    for i, cols in enumerate(chunks):
        indices[pos:pos + len(cols)] = cols
        pos += len(cols)
        chunks[i] = None  # free as we go
    return _finish(indptr, indices, targets, _self_positions(indptr, indices, targets),
                   len(points), radius, "cells")


def _cell_search_compiled(cells, components, points, targets, radius, cut2):
    """The cell-list search as two compiled passes over the rows: count, then fill."""
    keys = cells.key[targets]
    tx = np.ascontiguousarray(points[targets].T)
    sx = cells._sorted_components(components)
    counts = np.empty(len(targets), dtype=np.int64)
    jit.cell_counts(keys, tx, cells.offsets, cells.start, sx, cut2, counts)
    indptr, indices, self_pos = _allocate(counts, len(points))
    jit.cell_fill(keys, tx, cells.offsets, cells.start, sx, cut2, cells.order,
                     np.asarray(targets, dtype=indices.dtype), indptr, indices, self_pos)
    return _finish(indptr, indices, targets, self_pos, len(points), radius, "cells")


def _self_positions(indptr, indices, targets, block_rows: int = 1 << 15) -> np.ndarray:
    """Position of each row's own particle, block by block (no (nnz,) temporaries)."""
    m = len(targets)
    out = np.empty(m, dtype=np.int64)
    for start in range(0, m, block_rows):
        stop = min(m, start + block_rows)
        p0, p1 = int(indptr[start]), int(indptr[stop])
        counts = np.diff(indptr[start:stop + 1])
        hit = np.flatnonzero(indices[p0:p1] == np.repeat(
            np.asarray(targets[start:stop], dtype=indices.dtype), counts))
        if len(hit) != stop - start:  # cannot happen: distance 0 < r
            raise RuntimeError("neighbour search lost a self pair")
        out[start:stop] = hit + p0
    return out


def _kdtree_search(points, targets, radius, block_rows) -> NeighbourPattern:
    """The reference search: ``cKDTree.query_ball_point`` in blocks of rows."""
    n = points.shape[0]
    m = len(targets)
    tree = cKDTree(points)
    r = radius * (1.0 - EDGE_TOLERANCE)
    counts = np.empty(m, dtype=np.int64)
    chunks = []
    for start in range(0, m, block_rows):
        rows = tree.query_ball_point(points[targets[start:start + block_rows]], r,
                                     return_sorted=True)
        c = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
        counts[start:start + len(rows)] = c
        chunks.append(np.fromiter(itertools.chain.from_iterable(rows), dtype=np.int64,
                                  count=int(c.sum())))
    indptr, indices, _ = _allocate(counts, n)
    if chunks:
        np.concatenate(chunks, out=indices, casting="unsafe")
    return _finish(indptr, indices, targets, _self_positions(indptr, indices, targets), n,
                   radius, "kdtree")


def estimate_pair_count(points: np.ndarray, targets: np.ndarray, radius: float, *,
                        spacing=None, sample: int = 2000, seed: int = 0) -> tuple[int, bool]:
    """Number of pairs the search will find, before running it.

    Exact (and cheap) for a lattice; otherwise counted exactly on a random
    sample of ``sample`` targets with a k-d tree and scaled to all rows.

    Parameters
    ----------
    points : (N, d) float array
    targets : (M,) int array
    radius : float
    spacing : float, optional
        Lattice spacing (enables the exact lattice count).
    sample : int, optional
        Targets counted when the count is estimated.
    seed : int, optional
        Seed of the sample.

    Returns
    -------
    nnz : int
        Pairs (self pairs included).
    exact : bool
        False when ``nnz`` is a sampled estimate.

    Examples
    --------
    >>> import numpy as np
    >>> x = (np.arange(5.0) + 0.5)[:, None]
    >>> estimate_pair_count(x, np.arange(5), 2.0, spacing=1.0)
    (13, True)
    """
    points = np.asarray(points, dtype=np.float64)
    targets = np.asarray(targets)
    cut2 = _cut_squared(radius)
    grid = detect_lattice(points, spacing, cut2) if spacing is not None else None
    if grid is not None:
        return int(lattice_counts(grid, points, targets, cut2).sum()), True
    m = len(targets)
    tree = cKDTree(points)
    r = radius * (1.0 - EDGE_TOLERANCE)
    if m <= sample:
        return int(tree.query_ball_point(points[targets], r, return_length=True).sum()), True
    pick = np.random.default_rng(seed).choice(m, size=sample, replace=False)
    c = tree.query_ball_point(points[targets[pick]], r, return_length=True)
    return int(np.ceil(c.mean() * m)), False


def search_workspace_bytes(method: str, n_points: int, n_targets: int, n_pairs: int, *,
                           max_candidates: int = 1 << 21) -> int:
    """Upper bound of the temporaries of a search, beside the pattern it returns.

    Parameters
    ----------
    method : str
        ``"lattice"``, ``"cells"`` or ``"kdtree"`` (``"auto"`` counts as ``"cells"``).
    n_points, n_targets, n_pairs : int
        ``N``, ``M`` and the pair count.
    max_candidates : int, optional
        Candidates per vectorised block.

    Returns
    -------
    int
    """
    # candidate indices, distances, masks of one block: the stencil's candidates are
    # at most ~2 a pair (123 for 93 at delta = 1.5 in 3D), the cell list's at most ~8
    if method == "lattice":  # look-up table of the padded grid, counts
        return 48 * min(max_candidates, 2 * n_pairs + 4096) + 4 * 8 * n_points + 8 * n_targets
    block = 48 * min(max_candidates, 8 * n_pairs + 4096)
    if method == "kdtree":  # the tree, and Python lists of one block of rows (~40 B a pair)
        return 64 * n_points + 40 * int(n_pairs * min(1.0, 65536 / max(n_targets, 1))) \
            + 8 * n_pairs
    # cells: keys/order/sorted coordinates, per-block column arrays until copied
    return block + 40 * n_points + 8 * n_targets + 4 * n_pairs
