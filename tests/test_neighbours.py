"""Every neighbour search gives the k-d tree's pattern exactly, on lattices and clouds."""

from __future__ import annotations

import numpy as np
import pytest
from cases import canonical
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree._stencil import detect_lattice
from sparse_meshfree.neighbours import (
    EDGE_TOLERANCE,
    KDTREE_PAIRS,
    _cut_squared,
    estimate_pair_count,
    find_neighbours,
    search_method,
    search_workspace_bytes,
)


def _same(a, b) -> bool:
    return (np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
            and np.array_equal(a.self_positions, b.self_positions)
            and np.array_equal(a.targets, b.targets))


def _lattice(dim, cells, delta, ghosts=None):
    h = 1.0 / cells
    g = int(np.ceil(2 * delta)) if ghosts is None else ghosts
    p = sm.lattice([0.0] * dim, [1.0] * dim, h, ghost_layers=g)
    return np.array(p.points), p.interior, h, 2.0 * delta * h


def _target_sets(n, interior, rng):
    return {"interior": np.flatnonzero(interior), "all": np.arange(n),
            "subset": np.sort(rng.choice(n, n // 3, replace=False))}


LATTICES = [(1, 50, 1.0), (2, 20, 1.5), (2, 16, 1.23), (3, 10, 1.5), (3, 8, 2.0), (3, 6, 2.5)]


@pytest.mark.parametrize("dim, cells, delta", LATTICES)
@pytest.mark.parametrize("targets", ["interior", "all", "subset"])
def test_lattice_and_cells_match_kdtree(dim, cells, delta, targets, compiled_search):
    pts, interior, h, radius = _lattice(dim, cells, delta)
    tg = _target_sets(len(pts), interior, np.random.default_rng(dim * 100 + cells))[targets]
    ref = find_neighbours(pts, tg, radius, method="kdtree")
    lat = find_neighbours(pts, tg, radius, spacing=h)
    cel = find_neighbours(pts, tg, radius, method="cells")
    assert lat.method == "lattice" and cel.method == "cells"
    assert _same(ref, lat) and _same(ref, cel)


def test_auto_takes_the_tree_for_a_small_problem(monkeypatch):
    """``"auto"`` is the k-d tree up to ``KDTREE_PAIRS`` pairs (at the bounding box's
    density), the lattice or cell search above; the pattern and the operators are the same
    either way, and an explicit method is kept whatever the size."""
    pts, interior, h, radius = _lattice(2, 20, 1.5)
    tg = np.flatnonzero(interior)
    small = find_neighbours(pts, tg, radius, spacing=h)
    assert small.method == "kdtree" and small.nnz <= KDTREE_PAIRS
    assert find_neighbours(pts, tg, radius, method="lattice", spacing=h).method == "lattice"
    assert search_method(pts, len(tg), radius, "cells") == "cells"
    ops = sm.Operators(pts, h**2, h=h, delta=1.5, targets=tg)
    lap = ops.laplacian()
    assert ops.pattern.method == "kdtree"
    import sparse_meshfree.neighbours as nb

    monkeypatch.setattr(nb, "KDTREE_PAIRS", small.nnz // 2)  # the same problem is large now
    big = find_neighbours(pts, tg, radius, spacing=h)
    assert big.method == "lattice" and _same(small, big)
    fused = sm.Operators(pts, h**2, h=h, delta=1.5, targets=tg)
    assert (abs(fused.laplacian() - lap)).nnz == 0 and fused.pattern.method == "lattice"
    rng = np.random.default_rng(3)
    cloud = rng.uniform(size=(3000, 3))  # about 180 neighbours a row: 540k pairs
    r = 3.5 * 3000 ** (-1 / 3)
    monkeypatch.setattr(nb, "KDTREE_PAIRS", KDTREE_PAIRS)
    assert search_method(cloud, 3000, r) == "auto"  # the lattice or cell search
    monkeypatch.setattr(nb, "KDTREE_PAIRS", 1 << 20)
    assert search_method(cloud, 3000, r) == "kdtree"
    assert search_method(cloud, 3000, np.full(3000, r)) == "kdtree"  # per-row radii
    assert search_method(cloud[:0], 0, r) == "kdtree"
    with pytest.raises(ValueError, match="method must be one of"):
        search_method(cloud, 3000, r, "octree")


@pytest.mark.parametrize("change", ["permuted", "holes", "jitter", "far", "big jitter"])
def test_lattice_variants_match_kdtree(change, compiled_search):
    """Permuted numbering (rows need sorting), missing points, jitter, far from the origin."""
    rng = np.random.default_rng(7)
    pts, _, h, radius = _lattice(3, 8, 1.5)
    if change == "permuted":
        pts = pts[rng.permutation(len(pts))]
    elif change == "holes":
        pts = pts[np.sort(rng.choice(len(pts), int(0.7 * len(pts)), replace=False))]
    elif change == "jitter":
        pts = pts + rng.uniform(-1e-13, 1e-13, size=pts.shape)
    elif change == "far":  # h/|x| = 1e-7: coordinates carry only ~9 digits of the offsets
        pts = pts + 1.25e6
    else:  # off the grid by up to 1e-7 h: the edge offsets are decided pair by pair
        pts = pts + rng.uniform(-1e-7, 1e-7, size=pts.shape) * h
    tg = np.arange(len(pts))
    ref = find_neighbours(pts, tg, radius, method="kdtree")
    lat = find_neighbours(pts, tg, radius, spacing=h)
    assert lat.method == "lattice"
    assert _same(ref, lat)


def test_edge_pairs_dropped_on_lattice():
    """delta = 1.5 in 3D: 93 neighbours, the 30 lattice points at exactly 2l are left out."""
    pts, interior, h, radius = _lattice(3, 8, 1.5)
    pat = find_neighbours(pts, np.flatnonzero(interior), radius, spacing=h)
    assert set(pat.counts.tolist()) == {93}
    inclusive = find_neighbours(pts, np.flatnonzero(interior), radius * (1 + 1e-9),
                                spacing=h)
    assert set(inclusive.counts.tolist()) == {123}


def test_near_edge_offsets_decided_by_distance():
    """A spacing within 1e-13 of the cut-off: the stencil cannot decide, the distances do."""
    pts, interior, h, _ = _lattice(2, 12, 1.5)
    radius = 3.0 * h * (1.0 + EDGE_TOLERANCE) * (1 + 3e-16)
    cut = radius * (1.0 - EDGE_TOLERANCE)
    assert detect_lattice(pts, h, cut * cut).ambiguous.any()
    tg = np.flatnonzero(interior)
    assert _same(find_neighbours(pts, tg, radius, method="kdtree"),
                 find_neighbours(pts, tg, radius, spacing=h))


@pytest.mark.parametrize("dim, n", [(1, 400), (2, 2000), (3, 4000)])
def test_cells_match_kdtree_on_clouds(dim, n, compiled_search):
    rng = np.random.default_rng(dim)
    pts = rng.uniform(size=(n, dim))
    radius = 3.0 * n ** (-1.0 / dim)
    tg = np.sort(rng.choice(n, n // 2, replace=False))
    ref = find_neighbours(pts, tg, radius, method="kdtree")
    auto = find_neighbours(pts, tg, radius, spacing=n ** (-1.0 / dim))  # not a lattice
    assert auto.method == "cells"
    assert _same(ref, auto)


@pytest.mark.parametrize("order", ["grid", "reversed", "shuffled in pencils"])
@pytest.mark.parametrize("shape", [(3, 4, 5), (6, 5, 2), (2, 3, 40)])
def test_cells_count_blocks_match_kdtree(order, shape):
    """The count pass's pencil blocks (up to 8 consecutive rows in one column of cells):
    rows numbered along the grid, backwards, or shuffled within a pencil; short pencils
    (a block meets the pencil's end) and long ones; each row its own radius."""
    rng = np.random.default_rng(sum(shape))
    h = 0.1
    grid = np.stack(np.meshgrid(*[np.arange(n) * h for n in shape], indexing="ij"), -1)
    pts = grid.reshape(-1, 3) + rng.uniform(-0.3 * h, 0.3 * h, (grid[..., 0].size, 3))
    tg = np.arange(len(pts))
    if order == "reversed":
        tg = tg[::-1].copy()
    elif order == "shuffled in pencils":
        tg = tg.reshape(-1, shape[-1])
        tg = np.array([rng.permutation(row) for row in tg]).ravel()
    radius = rng.uniform(1.5 * h, 3.0 * h, len(tg))
    ref = find_neighbours(pts, tg, radius, method="kdtree")
    cel = find_neighbours(pts, tg, radius, method="cells", spacing=h)
    assert cel.method == "cells"
    assert _same(ref, cel)


def _brute_counts(pts, radius):
    """Neighbours of every point by the searches' own criterion, pair by pair:
    ``|r_ij|^2 < cut^2``, ``r_ij`` summed axis by axis on coordinates padded to three."""
    x = np.zeros((len(pts), 3))
    x[:, :pts.shape[1]] = pts
    v = [x[:, None, a] - x[None, :, a] for a in range(3)]
    return ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) < _cut_squared(radius)).sum(axis=1)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("offset", [0.0, -0.37, 1.25e6])
@pytest.mark.parametrize("reach", [1.0, 2.0, 5**0.5, 2.5, 3.0])
def test_cells_trimmed_runs_keep_every_pair(dim, offset, reach):
    """The fill scans only the cells a target's class reaches (``CellList.runs``): on a
    lattice whose points sit on the cells' faces and at the cut from each other
    (``reach`` spacings, cells one spacing wide; the cut a hair below and above), also
    far from the origin, and on that lattice shaken by 1e-9 of a spacing, every row has
    the neighbours of a brute-force test of every pair, and the pattern is the k-d
    tree's (which keeps its candidates by the same test: at exactly the cut its own
    ``<=`` kept the pair that the compiled searches leave out)."""
    rng = np.random.default_rng(dim)
    h = 1.0 / 6
    for shake in (0.0, 1e-9):
        pts, _, _, _ = _lattice(dim, 6, 1.5, ghosts=2)
        pts = pts + offset + rng.uniform(-shake, shake, pts.shape) * h
        tg = np.arange(len(pts))
        for radius in (reach * h, reach * h * (1 + 1e-12), reach * h * (1 + 3e-12)):
            cel = find_neighbours(pts, tg, radius, method="cells", spacing=h)
            assert cel.method == "cells"
            assert np.array_equal(cel.counts, _brute_counts(pts, radius)), (shake, radius)
            assert _same(find_neighbours(pts, tg, radius, method="kdtree"), cel), \
                (shake, radius)


def test_cells_sparse_cell_table():
    """Two far-apart clusters: the cell table is hashed instead of dense."""
    rng = np.random.default_rng(3)
    pts = np.r_[rng.uniform(size=(300, 3)), rng.uniform(size=(300, 3)) + 1e4]
    tg = np.arange(600)
    assert _same(find_neighbours(pts, tg, 0.25, method="kdtree"),
                 find_neighbours(pts, tg, 0.25, method="cells"))


def test_pattern_is_canonical_csr():
    pts, interior, h, radius = _lattice(2, 10, 1.5)
    pat = find_neighbours(pts, np.flatnonzero(interior), radius, spacing=h)
    a = sparse.csr_array((np.ones(pat.nnz), pat.indices, pat.indptr), shape=pat.shape)
    assert canonical(a)
    assert pat.indices.dtype == np.int32 and not pat.indices.flags.writeable
    rows = np.repeat(np.arange(pat.shape[0]), pat.counts)
    assert np.array_equal(pat.indices[pat.self_positions], pat.targets)
    assert np.array_equal(rows[pat.self_positions], np.arange(pat.shape[0]))
    assert pat.nbytes == sum(x.nbytes for x in (pat.indptr, pat.indices, pat.targets,
                                                  pat.self_positions))


def test_lattice_method_requires_a_lattice():
    pts = np.random.default_rng(0).uniform(size=(50, 2))
    with pytest.raises(ValueError, match="method='lattice' needs points on a regular grid"):
        find_neighbours(pts, np.arange(50), 0.3, method="lattice", spacing=0.1)
    with pytest.raises(ValueError, match="method must be one of"):
        find_neighbours(pts, np.arange(50), 0.3, method="octree")


def test_operators_search_option():
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 0.05, ghost_layers=3)
    mats = {s: sm.Operators.from_particles(p, delta=1.5, search=s).laplacian()
            for s in ("lattice", "cells", "kdtree")}
    for s in ("cells", "kdtree"):
        assert (mats[s] != mats["lattice"]).nnz == 0, s
    with pytest.raises(ValueError, match="search must be one of"):
        sm.Operators.from_particles(p, delta=1.5, search="brute")


@pytest.mark.parametrize("lattice", [True, False])
def test_estimate_pair_count(lattice):
    if lattice:
        pts, interior, h, radius = _lattice(3, 8, 1.5)
        tg = np.flatnonzero(interior)
    else:
        rng = np.random.default_rng(5)
        pts, h = rng.uniform(size=(20000, 2)), None
        radius, tg = 0.02, np.arange(20000)
    nnz, exact = estimate_pair_count(pts, tg, radius, spacing=h, sample=500)
    true = find_neighbours(pts, tg, radius, spacing=h).nnz
    assert exact == lattice
    assert nnz == true if lattice else abs(nnz - true) < 0.05 * true, (nnz, true)


def test_search_workspace_is_an_upper_bound():
    import tracemalloc

    pts, interior, h, radius = _lattice(3, 12, 1.5)
    tg = np.flatnonzero(interior)
    for method, spacing in (("lattice", h), ("cells", None)):
        tracemalloc.start()
        pat = find_neighbours(pts, tg, radius, method=method, spacing=spacing)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        bound = pat.nbytes + search_workspace_bytes(method, len(pts), len(tg), pat.nnz)
        assert peak <= bound <= 2.5 * peak, (method, peak, bound)


def test_max_candidates_is_deprecated():
    pts, _, _, radius = _lattice(2, 8, 1.5)
    with pytest.warns(DeprecationWarning, match="max_candidates"):
        find_neighbours(pts, np.arange(len(pts)), radius, max_candidates=1 << 16)
