"""DistributedOperators against the serial Operators: every operator, coordinate system,
corrections 0, 1 and 3, on any number of ranks (``mpiexec -n P``)."""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from _mpi_helpers import compare_csr, pieces, verdict
from cases import Case

from sparse_meshfree.distributed import DistributedOperators

OPERATORS = ("interpolation", "gradient", "curl", "divergence", "laplacian", "dissipation")


class Split:
    """A case split over the ranks at random; the serial set is the concatenation."""

    def __init__(self, case, comm, seed, correction, *, empty_rank=None, **options):
        n = len(case.points)
        parts = pieces(n, comm.size, seed, empty_rank=empty_rank)
        is_target = np.zeros(n, dtype=bool)
        is_target[case.targets] = True
        rng = np.random.default_rng(seed + 1)
        # each rank's targets in a random order (the rows follow it)
        local_targets = [rng.permutation(np.flatnonzero(is_target[part])) for part in parts]
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])])
        self.serial_index = np.concatenate(parts)
        self.serial_targets = np.concatenate(
            [offsets[r] + t for r, t in enumerate(local_targets)]).astype(np.int64)
        mine = parts[comm.rank]
        self.case, self.correction, self.options = case, correction, options
        self.ops = DistributedOperators(
            case.points[mine], case.volumes[mine], h=case.h, delta=case.delta,
            coords=case.coords, correction=correction, targets=local_targets[comm.rank],
            comm=comm, **options)

    def serial(self) -> sm.Operators:
        c = self.case
        return sm.Operators(c.points[self.serial_index], c.volumes[self.serial_index], h=c.h,
                            delta=c.delta, coords=c.coords, correction=self.correction,
                            targets=self.serial_targets, **self.options)


def lam_of(points):
    return 1.0 + points[:, -1] ** 2 + 0.5 * np.abs(points[:, 0])


@pytest.mark.parametrize("correction", [0, 1, 3])
def test_every_operator_gathers_to_the_serial_matrix(comm, case, correction):
    s = Split(case, comm, seed=len(case.name), correction=correction)
    ops = s.ops
    names = [op for op in OPERATORS if op != "curl" or ops.dim in (2, 3)]
    mats = ops.assemble(*names)
    mats["dissipation"] = ops.dissipation(lam_of(ops.points))
    gathered = {op: ops.gather(mats[op]) for op in names}
    mallocs = {op: ops.matrix_info(mats[op])["mallocs"] for op in names}
    ref = s.serial() if comm.rank == 0 else None

    def check():
        for op in names:
            want = ref.dissipation(lam_of(ref.particles.points)) if op == "dissipation" \
                else ref.assemble(op)[op]
            msg = compare_csr(gathered[op], want)
            if msg:
                return f"{case.name}, correction={correction}, {op}, {comm.size} ranks: {msg}"
            if mallocs[op] != 0:
                return f"{op}: {mallocs[op]} mallocs during assembly"
        return None

    verdict(comm, check)


@pytest.mark.parametrize("kernel", ["quintic_spline", "wendland_c2"])
def test_other_kernels(comm, kernel):
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 1.0, (300, 2))
    case = Case("cloud", pts, rng.uniform(0.5, 1.5, 300) / 300, 300 ** -0.5, 1.4,
                "cartesian", np.flatnonzero((pts > 0.15).all(axis=1)))
    s = Split(case, comm, seed=5, correction=0, kernel=kernel)
    mats = s.ops.assemble("gradient", "laplacian")
    got = {k: s.ops.gather(m) for k, m in mats.items()}
    ref = s.serial() if comm.rank == 0 else None
    verdict(comm, lambda: next(
        (f"{kernel} {k}: {m}" for k in got if (m := compare_csr(got[k], ref.assemble(k)[k]))),
        None))


@pytest.mark.parametrize("correction", [0, 3])
def test_per_particle_h_gathers_to_the_serial_matrix(comm, correction):
    """A per-particle h travels with its particle: gather == serial (the gather support)."""
    rng = np.random.default_rng(11)
    n = 400
    pts = rng.uniform(0.0, 1.0, (n, 2))
    h = (1.0 + 3.0 * pts[:, 0]) / 40.0  # a spacing graded 4x along x
    parts = pieces(n, comm.size, 7)
    mine = parts[comm.rank]
    ops = DistributedOperators(pts[mine], h[mine] ** 2, h=h[mine], delta=1.75,
                               correction=correction, comm=comm)
    names = ("gradient", "laplacian")
    mats = ops.assemble(*names)
    got = {k: ops.gather(m) for k, m in mats.items()}
    order = np.concatenate(parts)
    ref = sm.Operators(pts[order], h[order] ** 2, h=h[order], delta=1.75,
                       correction=correction) if comm.rank == 0 else None
    verdict(comm, lambda: next(
        (f"correction={correction} {k}, {comm.size} ranks: {m}" for k in got
         if (m := compare_csr(got[k], ref.assemble(k)[k]))), None))


def test_negative_lambda_is_refused_on_every_rank(comm):
    """``dissipation(lam)`` with a negative entry on one rank: the same error on all of them
    (nobody left waiting in a collective); ``allow_negative=True`` assembles it."""
    rng = np.random.default_rng(2)
    n = 120
    pts = rng.uniform(0.0, 1.0, (n, 2))
    parts = pieces(n, comm.size, 4)
    mine = parts[comm.rank]
    ops = DistributedOperators(pts[mine], 1.0 / n, h=n ** -0.5, delta=1.5, comm=comm)
    lam = np.ones(len(ops.points))
    if comm.rank == comm.size - 1 and len(lam):
        lam[0] = -1.0
    negative = comm.allreduce(int((lam < 0).any()))
    if negative:
        with pytest.raises(ValueError, match="lam"):
            ops.dissipation(lam)
    d = ops.dissipation(lam, allow_negative=True)
    assert ops.gather(d) is not None or comm.rank != 0
