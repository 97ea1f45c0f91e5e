"""Distributed Poisson and steady heat: the serial boundary rules, PETSc solves, serial answers."""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from _mpi_helpers import compare_csr, pieces, verdict

from sparse_meshfree.distributed import DistributedOperators
from sparse_meshfree.solvers import AMGSolver, PETScSolver

DELTA = 1.5217376244  # the 2D exact-moment delta of docs/solvers.md

PROBLEMS = {
    # name: coords, operator, rules, source f(points), lambda(points) or None
    "poisson-2d": ("cartesian", "laplacian", lambda bc: bc.dirichlet(0.0),
                   lambda x: 40 * np.pi**2 * np.cos(2 * np.pi * x[:, 0])
                   * np.sin(6 * np.pi * x[:, 1]), None),
    "poisson-rz": ("cylindrical", "laplacian", lambda bc: bc.symmetry_axis().dirichlet(0.0),
                   lambda x: 1.0 + x[:, 0] ** 2 + np.sin(np.pi * x[:, 1]), None),
    "heat-2d": ("cartesian", "dissipation",
                lambda bc: bc.neumann(axis=0, position=0.0).dirichlet(lambda x: x[:, 1]),
                lambda x: 2.0 + np.cos(np.pi * x[:, 0]), lambda x: 1.0 + x[:, 0] ** 2),
    "heat-rz": ("cylindrical", "dissipation",
                lambda bc: bc.symmetry_axis().dirichlet(lambda x: 1.0 - x[:, 0] ** 2),
                lambda x: np.exp(-x[:, 1]), lambda x: 1.0 + 0.5 * x[:, 0] + x[:, 1] ** 2),
}


@pytest.mark.parametrize("preconditioner", ["gamg", "hypre"])
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_distributed_solve_is_the_serial_solution(comm, name, preconditioner):
    coords, op, rules, source, lam_of = PROBLEMS[name]
    h, tol = 1 / 32, 1e-10
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], h, ghost_layers=4, coords=coords)
    parts = pieces(p.n, comm.size, seed=len(name))
    order = np.concatenate(parts)
    mine = parts[comm.rank]
    ops = DistributedOperators(p.points[mine], p.volumes[mine], h=h, delta=DELTA,
                               coords=coords, targets=p.interior[mine], comm=comm)
    lam = None if lam_of is None else lam_of(ops.points)
    a, b = ops.column_map(rules).reduce(op, source(ops.target_points), lam=lam, scale=-1.0)
    info = a.getInfo(a.InfoType.GLOBAL_SUM)
    solver = PETScSolver(a, preconditioner=preconditioner)
    x, report = solver.solve(b, tol=tol)
    got_a, got_b = ops.gather(a), ops.gather_vector(b)
    got_x = ops.gather_vector(x, kind="targets")

    def check():
        q = sm.Particles(p.points[order], p.volumes[order], coords=coords,
                         interior=p.interior[order], h=h)
        serial = sm.Operators.from_particles(q, delta=DELTA)
        mat = serial.laplacian() if lam_of is None else serial.dissipation(lam_of(q.points))
        cmap = rules(sm.BoundaryConditions(q)).column_map()
        want_a, want_b = cmap.reduce(-mat, source(q.points[q.interior]))
        u, serial_report = AMGSolver(want_a).solve(want_b, tol=tol)
        res = np.linalg.norm(want_b - want_a @ got_x) / np.linalg.norm(want_b)
        diff = np.linalg.norm(got_x - u) / np.linalg.norm(u)
        msg = compare_csr(got_a, want_a) or (
            None if np.abs(got_b - want_b).max() <= 1e-14 * np.abs(want_b).max()
            else "right-hand sides differ")
        if msg:
            return msg
        if info["mallocs"] != 0:
            return f"{info['mallocs']} mallocs"
        if not (report.converged and res <= tol):
            return f"{report}: residual in the serial system {res:.2e}"
        # both solutions are within tol (relative residual) of the same system, so they
        # may differ by up to cond(A) tol; measured: below tol (3e-12 to 8e-11)
        if diff > 10 * tol:
            return (f"distributed {report.method} and serial {serial_report.method} solutions "
                    f"differ by {diff:.2e}")
        print(f"\n{name} {comm.size} ranks: {report.method} {report.iterations} iterations, "
              f"serial {serial_report.method} {serial_report.iterations}; "
              f"|x - x_serial| / |x_serial| = {diff:.1e}")
        return None

    verdict(comm, check)


def test_a_wall_is_checked_over_every_rank(comm):
    """A Neumann wall is fine when only some ranks see ghosts beyond it, and an error on
    every rank when none does (the serial rule, decided over all ranks)."""
    h = 1 / 16
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], h, ghost_layers=3)
    parts = pieces(p.n, comm.size, seed=3)
    mine = parts[comm.rank]
    ops = DistributedOperators(p.points[mine], p.volumes[mine], h=h, delta=1.5,
                               targets=p.interior[mine], comm=comm)
    ops.column_map(lambda bc: bc.neumann(axis=0, position=0.0).dirichlet(0.0))
    with pytest.raises(ValueError, match=r"the wall xi_0 = -0.5 has no ghost particle"):
        ops.column_map(lambda bc: bc.neumann(axis=0, position=-0.5).dirichlet(0.0))
