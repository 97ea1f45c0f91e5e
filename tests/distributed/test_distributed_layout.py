"""Repartition, halo, vector layouts, the new-lambda dissipation and collective errors."""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from _mpi_helpers import compare_csr, pieces, verdict

from sparse_meshfree.distributed import DistributedOperators


def lattice_split(comm, *, dim=3, cells=10, delta=1.5, seed=0, coords="cartesian",
                  empty_rank=None, correction=0):
    """A ghosted lattice split at random over the ranks, and its serial ordering."""
    h = 1.0 / cells
    upper = [1.0] * dim
    p = sm.lattice([0.0] * dim, upper, h, ghost_layers=3, coords=coords)
    parts = pieces(p.n, comm.size, seed, empty_rank=empty_rank)
    mine = parts[comm.rank]
    ops = DistributedOperators(p.points[mine], p.volumes[mine], h=h, delta=delta,
                               coords=coords, targets=p.interior[mine], comm=comm,
                               correction=correction)
    order = np.concatenate(parts)
    return p, ops, order, mine


def test_repartition_balances_targets_and_no_rank_holds_everything(comm):
    p, ops, _, _ = lattice_split(comm, cells=12)
    m = comm.allgather(ops.n_owned_targets)
    held = comm.allgather(ops.n_owned + ops.n_halo)
    n = p.n
    levels = int(np.ceil(np.log2(comm.size))) if comm.size > 1 else 0
    assert sum(m) == int(p.interior.sum())
    assert max(m) - min(m) <= max(levels, 1) if comm.size > 1 else m == [sum(m)]
    if comm.size > 1:  # each rank: its share plus a halo, far from all N particles
        assert max(held) < 0.8 * n, (held, n)
    # owned particles: a contiguous numbering in serial order within the rank
    assert np.all(np.diff(ops.serial_index) > 0)
    assert np.all(np.diff(ops.serial_rows) > 0)
    # every particle is owned exactly once
    owned = np.concatenate(comm.allgather(ops.serial_index))
    assert np.array_equal(np.sort(owned), np.arange(n))


def test_halo_holds_every_neighbour_and_updates_from_the_owner(comm):
    _, ops, _, _ = lattice_split(comm, cells=9, delta=1.3)
    # the local values after one update are those of the owners (a function of position)
    values = np.sin(3 * ops.points).sum(axis=1)
    local = ops.halo.update(values)
    want = np.sin(3 * ops.local.particles.points).sum(axis=1)
    assert np.array_equal(local, want)
    two = ops.halo.update(np.stack([values, -values], axis=1))
    assert np.array_equal(two, np.stack([want, -want], axis=1))


def test_laplacian_3d_with_halos_and_an_empty_rank(comm):
    p, ops, order, _ = lattice_split(comm, cells=8, empty_rank=1, seed=4)
    got = ops.gather(ops.laplacian())
    grad = ops.gather(ops.gradient())
    info = ops.matrix_info(ops.gradient())

    def check():
        targets = np.flatnonzero(p.interior[order])
        ref = sm.Operators(p.points[order], p.volumes[order], h=p.h, delta=1.5,
                           targets=targets)
        return compare_csr(got, ref.laplacian()) or compare_csr(grad, ref.gradient()) or \
            (None if info["mallocs"] == 0 else f"{info['mallocs']} mallocs")

    verdict(comm, check)


def test_vectors_products_and_moves(comm):
    p, ops, order, mine = lattice_split(comm, dim=2, cells=16, seed=2)
    L, G, D = ops.laplacian(), ops.gradient(), ops.divergence()
    f = np.cos(ops.points[:, 0]) * np.exp(2 * ops.points[:, 1])
    x = ops.vector(f)
    y = L.createVecLeft()
    L.mult(x, y)
    gy = G.createVecLeft()
    G.mult(x, gy)
    assert gy.getBlockSize() == 2
    V = np.stack([ops.points[:, 0] ** 2, ops.points[:, 0] * ops.points[:, 1]], axis=1)
    dv = D.createVecLeft()
    D.mult(ops.vector(V), dv)
    lap_f = ops.gather_vector(y, kind="targets")
    grad_f = ops.gather_vector(gy, kind="targets")
    div_v = ops.gather_vector(dv, kind="targets")
    f_all = ops.gather_vector(x)
    # input order <-> owned order
    mine_f = np.cos(p.points[mine, 0]) * np.exp(2 * p.points[mine, 1])
    moved = ops.redistribute(np.stack([mine_f, 2 * mine_f], axis=1))
    assert np.array_equal(moved[:, 0], f) and np.array_equal(moved[:, 1], 2 * f)
    assert np.array_equal(ops.to_input(f), mine_f)
    assert np.array_equal(ops.to_input(x), mine_f)

    def check():
        pts = p.points[order]
        ref = sm.Operators(pts, p.volumes[order], h=p.h, delta=1.5,
                           targets=np.flatnonzero(p.interior[order]))
        fs = np.cos(pts[:, 0]) * np.exp(2 * pts[:, 1])
        vs = np.stack([pts[:, 0] ** 2, pts[:, 0] * pts[:, 1]], axis=1)
        if not np.array_equal(f_all, fs):
            return "gather_vector of the particle layout is not the serial field"
        for got, want, what in ((lap_f, ref.laplacian() @ fs, "L f"),
                                (grad_f, sm.split_components(ref.gradient() @ fs, 2), "G f"),
                                (div_v, ref.divergence() @ sm.stack_components(vs), "D v")):
            err = np.abs(got - want).max() / np.abs(want).max()
            if err > 1e-13:
                return f"{what}: relative difference {err:.3g}"
        return None

    verdict(comm, check)


def test_dissipation_new_lambda_is_one_halo_update_and_no_search(comm, monkeypatch):
    p, ops, order, _ = lattice_split(comm, dim=2, cells=12, seed=3, coords="cylindrical")
    lam1 = 1.0 + ops.points[:, 0] ** 2
    D = ops.dissipation(lam1)
    first = ops.gather(D)
    # a new lambda: no neighbour search, no kernel evaluation, one halo update
    import sparse_meshfree.operators as serial_ops

    def no_search(*args, **kwargs):
        raise AssertionError("a new lambda ran a neighbour search")

    monkeypatch.setattr(serial_ops, "find_neighbours", no_search)
    updates = []
    real_update = ops.halo.update
    monkeypatch.setattr(ops.halo, "update", lambda v: updates.append(1) or real_update(v))
    lam2 = np.exp(-ops.points[:, 1])
    D2 = ops.dissipation(ops.vector(lam2))
    again = ops.dissipation(lam2, out=D)  # refilled in place, same pattern: no mallocs
    const = ops.gather(ops.dissipation(2.0))
    assert again is D and len(updates) == 3
    second, refilled = ops.gather(D2), ops.gather(D)
    info = ops.matrix_info(D)
    monkeypatch.undo()  # the serial reference below searches

    def check():
        pts = p.points[order]
        ref = sm.Operators(pts, p.volumes[order], h=p.h, delta=1.5, coords="cylindrical",
                           targets=np.flatnonzero(p.interior[order]))
        return (compare_csr(first, ref.dissipation(1.0 + pts[:, 0] ** 2))
                or compare_csr(second, ref.dissipation(np.exp(-pts[:, 1])))
                or compare_csr(refilled, ref.dissipation(np.exp(-pts[:, 1])))
                or compare_csr(const, ref.dissipation(2.0))
                or (None if info["mallocs"] == 0 else f"{info['mallocs']} mallocs"))

    verdict(comm, check)


def test_errors_are_raised_on_every_rank(comm):
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 0.1, ghost_layers=2, coords="cylindrical")
    parts = pieces(p.n, comm.size, 7)
    mine = parts[comm.rank]
    targets = p.interior[mine].copy()
    if comm.rank == comm.size - 1:  # one rank passes a ghost beyond the axis as a target
        targets |= p.points[mine, 0] < 0
    with pytest.raises(ValueError, match="radius >= 0"):
        DistributedOperators(p.points[mine], p.volumes[mine], h=0.1, delta=1.5,
                             coords="cylindrical", targets=targets, comm=comm)
    bad = p.volumes[mine].copy()
    if comm.rank == 0:
        bad[:1] = -1.0
    with pytest.raises(ValueError, match="volumes"):
        DistributedOperators(p.points[mine], bad, h=0.1, delta=1.5, coords="cylindrical",
                             targets=p.interior[mine], comm=comm)
    with pytest.raises(ValueError, match="need the volumes"):
        DistributedOperators(p.points[mine], None, h=0.1, delta=1.5, comm=comm)
    with pytest.raises(ValueError, match="no rank passed a target"):
        DistributedOperators(p.points[mine], p.volumes[mine], h=0.1, delta=1.5,
                             targets=np.zeros(len(mine), dtype=bool), comm=comm)


def test_owners_do_not_depend_on_the_input_split(comm):
    """The same particles in the same serial order, split at other places: the same owners."""
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 20, ghost_layers=3)
    owners = []
    for cuts in (np.linspace(0, p.n, comm.size + 1).astype(int),
                 np.concatenate([[0], np.sort(np.random.default_rng(9).integers(
                     0, p.n, comm.size - 1)), [p.n]])):
        mine = np.arange(cuts[comm.rank], cuts[comm.rank + 1])
        ops = DistributedOperators(p.points[mine], p.volumes[mine], h=p.h, delta=1.5,
                                   targets=p.interior[mine], comm=comm)
        owner = np.full(p.n, -1)
        for rank, ids in enumerate(comm.allgather(ops.serial_index)):
            owner[ids] = rank
        owners.append(owner)
    assert (owners[0] >= 0).all() and np.array_equal(owners[0], owners[1])


def test_ranks_must_agree_on_the_parameters(comm):
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 0.1, ghost_layers=2)
    mine = np.array_split(np.arange(p.n), comm.size)[comm.rank]
    if comm.size == 1:
        pytest.skip("needs two ranks that disagree")
    delta = 1.5 if comm.rank else 1.6
    with pytest.raises(ValueError, match="same dimension, h, delta"):
        DistributedOperators(p.points[mine], p.volumes[mine], h=0.1, delta=delta, comm=comm)
