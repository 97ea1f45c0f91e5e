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
* ``"cells"``: any cloud; a cell list;
* ``"kdtree"``: scipy's ``cKDTree.query_ball_point`` (the reference; slow for
  more than about 1e5 rows, kept for checks).

The lattice and cell searches are compiled (:mod:`sparse_meshfree._compiled.search`):
a count pass and a fill pass over chunks of rows on every core, writing the
final CSR arrays directly.

``"auto"`` takes scipy's k-d tree for a small problem (at most :data:`KDTREE_PAIRS`
pairs, estimated from the bounding box's density: :func:`search_method`), and otherwise
the lattice search when the points are on the grid of the given spacing and the cell
list elsewhere. Below that size the tree is the faster search in a fresh process: the
compiled search's first call in a process took 0.3-0.4 s, mostly loading its machine
code from the compile cache (compiling it on an empty one took 3-5 s), against 4 ms for
the tree at 10k pairs and 97 ms at 230k (``python benchmarks/bench_small_search.py``).
A program that searches many times in one process (a convergence study over many
levels) loads the compiled search once, and is faster with ``method="lattice"`` or
``"cells"`` for every size.
"""

from __future__ import annotations

import itertools
import logging
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ._compiled.layout import allocate_pattern, index_dtype, row_chunks
from ._compiled.pairs import column_bounds, pack
from ._compiled.search import SearchPlan, lattice_counts, plan_search
from ._stencil import detect_lattice

__all__ = ["CELL_COUNT_NEIGHBOURS", "EDGE_TOLERANCE", "KDTREE_PAIRS", "SEARCH_METHODS",
           "NeighbourPattern", "estimate_pair_count", "find_neighbours", "index_dtype",
           "mean_neighbours", "pattern_of_plan", "plan_neighbours", "search_method",
           "search_workspace_bytes"]

log = logging.getLogger(__name__)

EDGE_TOLERANCE = 1e-12

#: Names accepted by ``find_neighbours(method=...)``.
SEARCH_METHODS = ("auto", "lattice", "cells", "kdtree")

#: ``"auto"`` takes the k-d tree up to this many pairs (:func:`search_method`).
KDTREE_PAIRS = 1 << 18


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
    radius : float or (M,) float array
        Search radius used: one for every row, or each row's (a per-particle
        smoothing length: the support of row ``i`` is its target's, *gather*).
    method : str
        Search that found it (``"lattice"``, ``"cells"`` or ``"kdtree"``).
    """

    indptr: np.ndarray
    indices: np.ndarray
    targets: np.ndarray
    self_positions: np.ndarray
    n_columns: int
    radius: float | np.ndarray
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
        for start, stop in itertools.pairwise(row_chunks(self.indptr, max_pairs)):
            yield int(start), int(stop)

    def rows(self, start: int, stop: int) -> NeighbourPattern:
        """The pattern of the rows ``[start, stop)`` alone (its arrays are views or small).

        Returns
        -------
        NeighbourPattern
            ``(stop - start, N)``.
        """
        p0, p1 = int(self.indptr[start]), int(self.indptr[stop])
        return NeighbourPattern(self.indptr[start:stop + 1] - self.indptr.dtype.type(p0),
                                self.indices[p0:p1], self.targets[start:stop],
                                self.self_positions[start:stop] - self.indptr.dtype.type(p0),
                                self.n_columns, self.radius if np.ndim(self.radius) == 0
                                else self.radius[start:stop], self.method)


def _cut_squared(radius):
    r = radius * (1.0 - EDGE_TOLERANCE)
    return r * r


def _radius(radius, m: int):
    """``radius`` as a float, or as a read-only ``(M,)`` float64 array of per-row radii."""
    if np.ndim(radius) == 0:
        return float(radius)
    r = np.array(radius, dtype=np.float64)
    if r.shape != (m,):
        raise ValueError(f"radius must be a number or one per target, shape ({m},); got "
                         f"shape {r.shape}")
    if not (np.isfinite(r).all() and (r > 0).all()):
        k = int(np.flatnonzero(~(np.isfinite(r) & (r > 0)))[0])
        raise ValueError(f"radius must be positive and finite, got radius[{k}] = {r[k]!r}")
    r.flags.writeable = False
    return r


def find_neighbours(points: np.ndarray, targets: np.ndarray, radius: float, *,
                    method: str = "auto", spacing=None, block_rows: int = 65536,
                    max_candidates=None) -> NeighbourPattern:
    """All pairs within ``radius``: the CSR pattern shared by every operator.

    Parameters
    ----------
    points : (N, d) float array
        All particles.
    targets : (M,) int array
        Particle index of each row.
    radius : float or (M,) float array
        Support radius ``R`` (one, or each row's); pairs with ``|r_ij| < R (1 - 1e-12)``
        are kept.
    method : {"auto", "lattice", "cells", "kdtree"}, optional
        Search algorithm (see the module docstring); every one gives the same pattern
        (per-row radii: ``"cells"`` or ``"kdtree"``).
    spacing : float or (d,) float array, optional
        Lattice spacing ``h``: lets ``"auto"`` use the lattice search when the
        points lie on that grid (required by ``"lattice"``).
    block_rows : int, optional
        Targets per query of the k-d tree search.
    max_candidates : optional
        Deprecated and ignored (it bounded the vectorised blocks of the numpy
        searches of 0.1.0; the compiled searches keep one row at a time).

    Returns
    -------
    NeighbourPattern

    Examples
    --------
    >>> import numpy as np
    >>> x = (np.arange(5.0) + 0.5)[:, None]
    >>> pat = find_neighbours(x, np.arange(5), 2.0, spacing=1.0)
    >>> pat.method, pat.counts.tolist(), pat.indices[:5].tolist()
    ('kdtree', [2, 3, 3, 3, 2], [0, 1, 0, 1, 2])
    >>> find_neighbours(x, np.arange(5), 2.0, method="lattice", spacing=1.0).method
    'lattice'
    """
    if max_candidates is not None:
        warnings.warn("find_neighbours(max_candidates=) is ignored since 0.2 (the compiled "
                      "searches need no candidate blocks)", DeprecationWarning, stacklevel=2)
    t0 = time.perf_counter()
    radius = _radius(radius, len(targets))
    plan = plan_neighbours(points, targets, radius, method=method, spacing=spacing)
    if plan is None:
        pattern = _kdtree_search(np.asarray(points, dtype=np.float64), np.asarray(targets),
                                 radius, block_rows)
    else:
        plan.fill()
        pattern = pattern_of_plan(plan, radius)
    log.debug("neighbour search (%s): %d rows, %d pairs in %.3f s", pattern.method,
              len(targets), pattern.nnz, time.perf_counter() - t0)
    return pattern


def plan_neighbours(points: np.ndarray, targets: np.ndarray, radius: float, *,
                    method: str = "auto", spacing=None, volumes=None) -> SearchPlan | None:
    """The count pass of a compiled search: what its fill pass (or an assembly) needs.

    Parameters
    ----------
    points : (N, d) float array
    targets : (M,) int array
    radius : float or (M,) float array
    method : {"auto", "lattice", "cells", "kdtree"}, optional
        As :func:`find_neighbours`.
    spacing : float or (d,) float array, optional
        As :func:`find_neighbours`.
    volumes : (N,) float array, optional
        Packed with the points, so that the first assembly pass can fill the
        pattern row by row (:func:`~sparse_meshfree.assembly.run_pass`).

    Returns
    -------
    SearchPlan or None
        ``None`` for ``method="kdtree"`` (no compiled passes).
    """
    points = np.asarray(points, dtype=np.float64)
    targets = np.asarray(targets)
    radius = _radius(radius, len(targets))
    method = search_method(points, len(targets), radius, method)
    if method == "kdtree":
        return None
    per_row = np.ndim(radius) > 0
    if per_row and method == "lattice":
        raise ValueError("method='lattice' needs one radius for every row; per-row radii "
                         "take method='cells' (or 'auto')")
    cut2 = _cut_squared(radius)
    grid = None
    if method in ("auto", "lattice") and spacing is not None and not per_row:
        grid = detect_lattice(points, spacing, cut2)
    if method == "lattice" and grid is None:
        raise ValueError(f"method='lattice' needs points on a regular grid of spacing "
                         f"{spacing!r} (each within 1e-6 h of a grid point, one per cell)")
    n = len(points)
    xb = pack(points, np.zeros(n) if volumes is None else
              np.broadcast_to(np.asarray(volumes, dtype=np.float64), (n,)))
    plan = plan_search(xb, points.shape[1], targets, cut2, grid=grid, spacing=spacing)
    plan.has_volumes = volumes is not None
    return plan


def search_method(points: np.ndarray, n_targets: int, radius, method: str = "auto") -> str:
    """The search ``method`` stands for: ``"kdtree"`` for ``"auto"`` on a small problem.

    ``"auto"`` is the k-d tree when ``n_targets`` times the neighbours a row at the
    bounding box's density (:func:`mean_neighbours` of the largest radius) is at most
    :data:`KDTREE_PAIRS`: below that the tree is faster than loading the compiled
    search's machine code from the cache, and a first call on an empty cache compiles
    no search. Otherwise (and every other method) ``method`` itself; ``"auto"`` then
    picks the lattice or the cell list in :func:`plan_neighbours`.

    Parameters
    ----------
    points : (N, d) float array
    n_targets : int
        Rows ``M``.
    radius : float or (M,) float array
    method : {"auto", "lattice", "cells", "kdtree"}, optional

    Returns
    -------
    str
        One of :data:`SEARCH_METHODS`.
    """
    if not isinstance(method, str) or method not in SEARCH_METHODS:
        raise ValueError(f"method must be one of {list(SEARCH_METHODS)}, got {method!r}")
    if method != "auto":
        return method
    points = np.asarray(points, dtype=np.float64)
    if n_targets == 0 or len(points) == 0:
        return "kdtree"
    pairs = n_targets * mean_neighbours(points, float(np.max(radius)))
    return "kdtree" if pairs <= KDTREE_PAIRS else method


def pattern_of_plan(plan: SearchPlan, radius: float) -> NeighbourPattern:
    """The :class:`NeighbourPattern` of a filled :class:`SearchPlan` (read-only arrays)."""
    if not plan.filled:
        raise ValueError("the search plan has not been filled yet")
    return _finish(plan.indptr, plan.indices, plan.self_positions, plan.targets,
                   plan.shape[1], radius, plan.method)


def _finish(indptr, indices, self_positions, targets, n, radius, method) -> NeighbourPattern:
    tg = np.asarray(targets, dtype=indices.dtype).copy()
    self_positions = self_positions.astype(indptr.dtype, copy=False)
    for a in (indptr, indices, self_positions, tg):
        a.flags.writeable = False
    return NeighbourPattern(indptr, indices, tg, self_positions, n, _radius(radius, len(tg)),
                            method)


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
    """The reference search: ``cKDTree.query_ball_point`` in blocks of rows, its
    candidates (within a hair beyond the cut: the tree keeps ``<=`` by its own
    arithmetic) kept by the compiled searches' test, ``|r_ij|^2 < cut^2`` with ``r_ij``
    summed axis by axis, so that a pair at exactly the cut is decided alike."""
    n = points.shape[0]
    m = len(targets)
    tree = cKDTree(points)
    cut2 = np.asarray(_cut_squared(radius))
    wide = np.sqrt(cut2) * (1.0 + 4 * EDGE_TOLERANCE)
    counts = np.empty(m, dtype=np.int64)
    chunks = []
    for start in range(0, m, block_rows):
        block = targets[start:start + block_rows]
        rows = tree.query_ball_point(points[block],
                                     wide if wide.ndim == 0 else wide[start:start + len(block)],
                                     return_sorted=True)
        c = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
        cols = np.fromiter(itertools.chain.from_iterable(rows), dtype=np.int64,
                           count=int(c.sum()))
        del rows
        row = np.repeat(np.arange(len(block)), c)
        owner = np.asarray(block, dtype=np.int64)[row]
        d2 = np.zeros(len(cols))
        for a in range(points.shape[1]):
            v = points[owner, a] - points[cols, a]
            d2 += v * v
        keep = d2 < (cut2 if cut2.ndim == 0 else cut2[start:start + len(block)][row])
        counts[start:start + len(block)] = np.bincount(row[keep], minlength=len(block))
        chunks.append(cols[keep])
    indptr, indices, _ = allocate_pattern(counts, n)
    if chunks:
        np.concatenate(chunks, out=indices, casting="unsafe")
    return _finish(indptr, indices, _self_positions(indptr, indices, targets), targets, n,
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
    radius : float or (M,) float array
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
    radius = _radius(radius, len(targets))
    cut2 = _cut_squared(radius)
    grid = detect_lattice(points, spacing, cut2) if spacing is not None and np.ndim(
        radius) == 0 else None
    if grid is not None:
        xb = pack(points, np.zeros(len(points)))
        return int(lattice_counts(grid, xb, targets, cut2).sum()), True
    m = len(targets)
    if m > sample and mean_neighbours(points, radius) > CELL_COUNT_NEIGHBOURS:
        counted = _cell_count_estimate(points, targets, radius, sample, seed)
        if counted is not None:
            return counted, False
    tree = cKDTree(points)
    r = np.asarray(radius) * (1.0 - EDGE_TOLERANCE)
    if m <= sample:
        return int(tree.query_ball_point(points[targets], r, return_length=True).sum()), True
    pick = np.random.default_rng(seed).choice(m, size=sample, replace=False)
    c = tree.query_ball_point(points[targets[pick]], r if r.ndim == 0 else r[pick],
                              return_length=True)
    return int(np.ceil(c.mean() * m)), False


#: Above this many neighbours a row (from the bounding box's density), the pair count is
#: estimated from cell occupancies, without enumerating any pair.
CELL_COUNT_NEIGHBOURS = 256

#: Cells per support radius of that estimate.
_CELLS_PER_RADIUS = 4


def mean_neighbours(points: np.ndarray, radius: float) -> float:
    """Points in a ball of ``radius`` at the bounding box's mean density (capped at N).

    Parameters
    ----------
    points : (N, d) float array
    radius : float

    Returns
    -------
    float
    """
    n, d = points.shape
    lo, hi = column_bounds(points)
    ext = np.maximum(hi - lo, 2.0 * radius)
    ball = {1: 2.0, 2: np.pi, 3: 4.0 / 3.0 * np.pi}.get(d, 1.0) * radius**d
    return float(min(n, n * ball / np.prod(ext)))


def _cell_count_estimate(points, targets, radius, sample, seed) -> int | None:
    """Pairs from cell occupancies: the points of the cells whose centres lie within
    ``radius`` of a sampled target's cell centre, summed with prefix sums along the last
    axis (no pair is enumerated; ``sample * ~(2k)^(d-1)`` look-ups). None when the grid
    would have more cells than ``4 N`` (small radii: the k-d tree sample is cheap then).
    """
    n, d = points.shape
    c = radius / _CELLS_PER_RADIUS
    lo, hi = column_bounds(points)
    shape = (np.floor((hi - lo) / c).astype(np.int64) + 1)
    if float(np.prod(shape.astype(float))) > 4.0 * n + 4096:
        return None
    cell = np.minimum(((points - lo) / c).astype(np.int64), shape - 1)
    counts = np.bincount(np.ravel_multi_index(tuple(cell.T), tuple(shape)),
                         minlength=int(np.prod(shape))).reshape(tuple(shape))
    prefix = np.zeros((*shape[:-1], shape[-1] + 1), dtype=np.int64)
    np.cumsum(counts, axis=-1, out=prefix[..., 1:])
    k = _CELLS_PER_RADIUS
    offsets = list(itertools.product(range(-k, k + 1), repeat=d - 1))
    lead = np.array(offsets, dtype=np.int64).reshape(len(offsets), d - 1)
    lead = lead[(lead**2).sum(axis=1) <= k * k]
    reach = np.sqrt(k * k - (lead**2).sum(axis=1))  # along the last axis, in cells
    inner = np.floor(reach - 0.5).astype(np.int64)  # cells wholly inside
    edge = reach - (inner + 0.5)  # the covered part of the next cell on either side
    pick = np.random.default_rng(seed).choice(len(targets), size=sample, replace=False)
    at = cell[targets[pick]]  # (S, d)
    rows = at[:, None, :-1] + lead[None, :, :]  # (S, O, d - 1)
    inside = ((rows >= 0) & (rows < shape[:-1])).all(axis=2)
    rows = np.where(inside[..., None], rows, 0)
    flat = prefix.reshape(-1, shape[-1] + 1)
    row_index = np.ravel_multi_index(tuple(np.moveaxis(rows, 2, 0)), tuple(shape[:-1])) \
        if d > 1 else np.zeros(rows.shape[:2], dtype=np.int64)

    def points_in(a, b):  # points of the cells a .. b - 1 of each row (clipped to the grid)
        a, b = np.clip(a, 0, shape[-1]), np.clip(b, 0, shape[-1])
        return flat[row_index, b] - flat[row_index, a]

    centre = at[:, None, -1]
    whole = points_in(centre - inner, centre + inner + 1)
    sides = points_in(centre - inner - 1, centre - inner) + \
        points_in(centre + inner + 1, centre + inner + 2)
    per_target = np.where(inside, whole + edge * sides, 0.0).sum(axis=1)
    # the rows sample the ball at their centres: scale by the ball's volume over the
    # stencil's (4.7 % in 2D), which makes the count exact for a uniform density
    ball = {1: 2.0, 2: np.pi, 3: 4.0 / 3.0 * np.pi}[d] * k**d
    per_target = np.minimum(per_target * (ball / float((2.0 * reach).sum())), n)
    return int(np.ceil(per_target.mean() * len(targets)))


def search_workspace_bytes(method: str, n_points: int, n_targets: int, n_pairs: int) -> int:
    """Upper bound of the temporaries of a search, beside the pattern it returns.

    Parameters
    ----------
    method : str
        ``"lattice"``, ``"cells"`` or ``"kdtree"`` (``"auto"`` counts as ``"cells"``).
    n_points, n_targets, n_pairs : int
        ``N``, ``M`` and the pair count.

    Returns
    -------
    int
    """
    n, m = int(n_points), int(n_targets)
    if method == "lattice":
        # the grid: look-up table (at most 8 cells a particle, int32), grid indices and
        # coordinates; its detection's (N, d) temporaries; the counts
        return 32 * n + 8 * n + 24 * n + 3 * 24 * n + 8 * m + 4096
    if method == "kdtree":  # the tree; one block of rows: its Python lists (~40 B a pair) and
        # candidates, then the exact test's arrays (~64 B a pair); the kept columns
        return 64 * n + 64 * int(n_pairs * min(1.0, 65536 / max(m, 1))) + 8 * n_pairs
    # cells: keys, order, cell table (at most 8 cells a particle), coordinates sorted and
    # padded to 3 axes, the binning's (N, d) temporaries, the classes; the counts; the
    # fill's runs (at most 4^3 classes of 11^2 + 1 runs of 16 B: a reach of 5 cells)
    return 8 * n + 8 * n + 8 * 4 * n + 24 * n + 24 * n + 3 * 24 * n + n + 8 * m + 4096 \
        + 64 * 122 * 16
