"""Flux and Robin rows on distributed operators (issue 23): gather == serial, PETSc solves.

The disc with an off-centre hole of the serial studies, filled by ``geometry.fill`` with
its normals; each rank passes a random piece of the particles. Dirichlet outside (or
Robin ``2 u + du/dn = g``) and the flux ``du/dn = g`` on the hole, correction 3: the rows
at the hole's (and in the Robin case the circle's) particles are targets whose operator
rows the boundary rows replace.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import spsolve

import sparse_meshfree as sm
from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from _annulus_rules import flux as _flux
from _annulus_rules import normal as _normal
from _annulus_rules import on_circle as _on_circle
from _annulus_rules import on_hole as _on_hole
from _annulus_rules import split
from _mpi_helpers import compare_csr, verdict

from sparse_meshfree.bench._annulus import annulus
from sparse_meshfree.bench.boundaries import exact, source
from sparse_meshfree.solvers import PETScSolver

RULES = {
    "dirichlet": lambda bc: bc.flux(_flux, where=_on_hole).dirichlet(exact, where=_on_circle),
    "robin": lambda bc: bc.flux(_flux, where=_on_hole).robin(
        2.0, 1.0, lambda x: 2.0 * exact(x) + _flux(x), where=_on_circle),
}


@pytest.fixture(scope="module")
def cloud():
    return annulus(1 / 16).particles


@pytest.mark.parametrize("case", sorted(RULES))
def test_flux_and_robin_rows_gather_to_the_serial_system(comm, cloud, case):
    p, rules = cloud, RULES[case]
    # the rows of flux and Robin particles are targets; Dirichlet ones stay columns
    targets = p.interior | _on_hole(p.points) | (_on_circle(p.points) & (case == "robin"))
    ops, order = split(p, targets, comm, seed=7)
    a, b = ops.column_map(rules).reduce("laplacian", source(ops.target_points), scale=-1.0)
    info = a.getInfo(a.InfoType.GLOBAL_SUM)
    x, report = PETScSolver(a).solve(b, tol=1e-10)
    got_a, got_b = ops.gather(a), ops.gather_vector(b)
    got_x = ops.gather_vector(x, kind="targets")

    def check():
        q = sm.Particles(p.points[order], p.volumes[order], h=p.h[order],
                         interior=targets[order], boundary=p.boundary[order],
                         normals=p.normals[order])
        serial = sm.Operators.from_particles(q, delta=1.75, correction=3)
        cmap = rules(sm.BoundaryConditions(q)).column_map(operators=serial)
        want_a, want_b = cmap.reduce(-serial.laplacian(), source(q.points[q.interior]))
        msg = compare_csr(got_a, want_a, rtol=1e-12) or (
            None if np.abs(got_b - want_b).max() <= 1e-12 * np.abs(want_b).max()
            else f"right-hand sides differ by {np.abs(got_b - want_b).max():.2e}")
        if msg:
            return msg
        if info["mallocs"] != 0:
            return f"{info['mallocs']} mallocs"
        if not report.converged or report.iterations > 100:
            return f"{report}"
        u = spsolve(csc_matrix(want_a), want_b)
        diff = np.linalg.norm(got_x - u) / np.linalg.norm(u)
        if diff > 1e-8:  # both within tol (relative residual) of the same system
            return f"the distributed solution differs from the serial one by {diff:.2e}"
        err = np.abs(cmap.extend(got_x) - exact(q.points)).max()
        print(f"\n{case} {comm.size} ranks: {report.method} {report.iterations} iterations, "
              f"max error {err:.2e}")
        return None

    verdict(comm, check)


def test_a_flux_rule_at_a_non_target_is_an_error_on_every_rank(comm, cloud):
    p = cloud
    ops, _ = split(p, p.interior, comm, seed=2)
    with pytest.raises(ValueError, match="not targets of the DistributedOperators"):
        ops.column_map(RULES["dirichlet"])


def test_rows_beyond_the_halo_are_refused(comm, cloud):
    """Without normals= the halo is sized for delta only; a flux rule with the rule's own
    normals then needs boundary_delta= (the rows would silently miss neighbours)."""
    p = cloud
    targets = p.interior | _on_hole(p.points)
    ops, _ = split(p, targets, comm, seed=4, normals=False)
    rules = lambda bc: bc.flux(_flux, where=_on_hole, normals=_normal).dirichlet(  # noqa: E731
        exact, where=_on_circle)
    with pytest.raises(ValueError, match="beyond the halo"):
        ops.column_map(rules)
