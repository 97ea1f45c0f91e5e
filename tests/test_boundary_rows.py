"""Boundary particles without ghosts: Dirichlet, flux and Robin rows (issue 23).

The annulus (a disc with an off-centre hole) is hand-built (``tests/_hand_annulus.py``):
every particle in-domain, the normals given to the rules (``normals=``). The same domain
filled by ``geometry.fill`` is in ``test_fill_boundaries.py`` and the studies.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
from _hand_annulus import annulus
from scipy import sparse
from scipy.sparse import linalg as sla

import sparse_meshfree as sm
from sparse_meshfree.bench import boundaries as bb
from sparse_meshfree.convergence import convergence_slope
from sparse_meshfree.solvers import BoundaryConditions, HeatSystem, integrate, solve


def cubic(x):
    return 0.5 + x[:, 0] - 0.7 * x[:, 1] + 0.4 * x[:, 0] ** 2 * x[:, 1] - 0.3 * x[:, 1] ** 3


def cubic_gradient(x):
    return np.stack([1.0 + 0.8 * x[:, 0] * x[:, 1],
                     -0.7 + 0.4 * x[:, 0] ** 2 - 0.9 * x[:, 1] ** 2], axis=1)


def cubic_source(x):  # -Lap u
    return -(0.8 * x[:, 1] - 1.8 * x[:, 1])


@pytest.fixture(scope="module")
def cloud():
    return annulus(1 / 10, seed=3)


def _rules(cloud, case, u=cubic, grad=cubic_gradient):
    p = cloud.particles
    bc = BoundaryConditions(p, normals=cloud.normals)
    flux = np.sum(grad(p.points) * cloud.normals, axis=1)
    if case == "dirichlet":
        bc.dirichlet(u, where=cloud.outer)
    else:
        bc.robin(2.0, 0.5, 2.0 * u(p.points) + 0.5 * flux, where=cloud.outer)
    return bc.flux(flux, where=cloud.hole)


@pytest.mark.parametrize("case", ["dirichlet", "robin"])
def test_cubic_solution_is_exact(cloud, case):
    """Correction 3 reproduces cubics in the Laplacian and the gradient: the solve is exact."""
    bc = _rules(cloud, case)
    p = cloud.particles
    ops = sm.Operators.from_particles(p, delta=1.75, correction=3, targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(-ops.laplacian(), cubic_source(p.points[ops.targets]))
    assert a.shape == (p.n, p.n)
    u = sla.spsolve(sparse.csc_matrix(a), b)
    np.testing.assert_allclose(cmap.extend(u), cubic(p.points), atol=1e-9)


def test_flux_rows_are_normal_gradients(cloud):
    p = cloud.particles
    bc = BoundaryConditions(p, normals=cloud.normals).flux(0.0, where=cloud.hole)
    ops = sm.Operators.from_particles(p, delta=1.75, correction=2)
    cmap = bc.column_map(operators=ops, boundary_delta=1.75)  # the operators' own gradient
    idx = np.flatnonzero(cloud.hole)
    np.testing.assert_array_equal(cmap.boundary_particles, idx)
    grad = ops.gradient()
    want = sum(sparse.diags_array(cloud.normals[idx, a]) @ grad[a * p.n + idx]
               for a in range(2))
    np.testing.assert_allclose(cmap.boundary_rows.toarray(), want.toarray(), atol=1e-12)
    # the rows of a gradient assembled at those particles only are the same
    again = bc.column_map(operators=sm.Operators.from_particles(
        p, delta=1.75, correction=2, targets=bc.operator_targets), boundary_delta=1.75)
    np.testing.assert_allclose(again.boundary_rows.toarray(), want.toarray(), atol=1e-12)


def test_operator_rows_at_every_unknown_or_targets_only(cloud):
    """``reduce`` takes the operator at every unknown (boundary rows unused) or at the targets."""
    p = cloud.particles
    bc = _rules(cloud, "dirichlet")
    full = sm.Operators.from_particles(p, delta=1.75, correction=2)
    cmap = bc.column_map(operators=full)
    f = cubic_source(p.points)
    a1, b1 = cmap.reduce(-full.laplacian(), f)
    lap = full.laplacian()[cmap.operator_positions]
    a2, b2 = cmap.reduce(-lap, f[cmap.operator_targets])
    assert abs(a1 - a2).max() == 0.0
    np.testing.assert_array_equal(b1, b2)
    with pytest.raises(ValueError, match="one row per unknown"):
        cmap.reduce(-lap[:-1], 0.0)


@pytest.mark.parametrize("scale", ["diagonal", "none", 7.0])
def test_scaling_does_not_change_the_solution(cloud, scale):
    p = cloud.particles
    bc = _rules(cloud, "robin")
    ops = sm.Operators.from_particles(p, delta=1.75, correction=3, targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(-ops.laplacian(), cubic_source(p.points[ops.targets]),
                       boundary_scale=scale)
    u = cmap.extend(sla.spsolve(sparse.csc_matrix(a), b))
    np.testing.assert_allclose(u, cubic(p.points), atol=1e-9)
    if scale == "diagonal":  # every diagonal entry is the operator rows' median one
        diag = a.diagonal()[cmap.boundary_positions]
        assert np.allclose(diag, np.median(a.diagonal()[cmap.operator_positions]))


@pytest.mark.parametrize("where", ["mask", "indices", "callable"])
def test_where_forms(cloud, where):
    p = cloud.particles
    mask = cloud.hole
    form = {"mask": mask, "indices": np.flatnonzero(mask),
            "callable": lambda x: np.isin(np.arange(len(x)), np.flatnonzero(mask))}[where]
    bc = BoundaryConditions(p, normals=cloud.normals).flux(1.0, where=form)
    np.testing.assert_array_equal(bc.boundary_particles, np.flatnonzero(mask))
    np.testing.assert_array_equal(bc.operator_targets, np.flatnonzero(~mask))


def test_dirichlet_on_ghosts_and_rows_together():
    """Ghost particles are eliminated, in-domain particles get identity rows."""
    p = sm.lattice([0.0], [1.0], 0.1, ghost_layers=2)
    right = p.points[:, 0] > 0.9
    bc = BoundaryConditions(p).dirichlet(lambda x: 1.0 - x[:, 0] ** 2,
                                         where=right | (p.points[:, 0] < 0))
    bc.dirichlet(lambda x: 1.0 - x[:, 0] ** 2)  # the ghosts beyond x = 1
    ops = sm.Operators.from_particles(p, delta=1.0, targets=bc.operator_targets)
    cmap = bc.column_map()
    assert cmap.n_boundary_rows == 1 and cmap.n_unknowns == 10
    a, b = cmap.reduce(-ops.laplacian(), 2.0)
    u = np.linalg.solve(a.toarray(), b)
    np.testing.assert_allclose(u, 1.0 - p.points[p.interior, 0] ** 2, atol=1e-12)


@pytest.mark.parametrize("build, match", [
    (lambda p, n: BoundaryConditions(p).flux(0.0, where=np.arange(3)), "carry no normals"),
    (lambda p, n: BoundaryConditions(p, normals=n).flux(0.0), "where is required"),
    (lambda p, n: BoundaryConditions(p, normals=0 * n).flux(0.0, where=[0]), "is zero"),
    (lambda p, n: BoundaryConditions(p, normals=n).robin(0.0, 0.0, 1.0, where=[0]),
     "both zero"),
    (lambda p, n: BoundaryConditions(p, normals=n).flux(0.0, where=[0]).flux(1.0, where=[0]),
     "no in-domain particle"),
    (lambda p, n: BoundaryConditions(p, normals=n).flux(0.0, where=np.ones(3, bool)),
     "shape"),
    (lambda p, n: BoundaryConditions(p, normals=n).flux(0.0, where=[0]).column_map(),
     "needs operators="),
    (lambda p, n: BoundaryConditions(p, normals=n).flux("a", where=[0]), "number"),
])
def test_bad_rules(cloud, build, match):
    with pytest.raises((ValueError, TypeError), match=match):
        build(cloud.particles, cloud.normals)


def test_flux_rule_rejects_ghosts():
    p = sm.lattice([0.0], [1.0], 0.25, ghost_layers=1)
    with pytest.raises(ValueError, match="ghost"):
        BoundaryConditions(p, normals=np.ones((p.n, 1))).flux(0.0, where=p.ghost)


def test_no_fallback_warnings_at_the_operator_targets(cloud, caplog):
    """The Laplacian assembled at the operator targets only: no row falls back."""
    p = cloud.particles
    bc = _rules(cloud, "dirichlet")
    with caplog.at_level(logging.WARNING, logger="sparse_meshfree"):
        ops = sm.Operators.from_particles(p, delta=1.75, correction=3,
                                          targets=bc.operator_targets)
        ops.laplacian()
        bc.column_map(operators=ops)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


@pytest.mark.slow
@pytest.mark.parametrize("case", bb.CASES)
def test_annulus_orders(case):
    """Issue 23's check: correction 3 at delta 1.75, order >= 2.8, max error at 1/64 <= 5e-5;
    the default solve converges in at most 100 iterations."""
    hs = (1 / 16, 1 / 32, 1 / 64)
    rows = [bb.poisson(h, case, 3, 1.75, solvers=("auto",)) for h in hs]
    errors = [r.error for r in rows]
    order = convergence_slope(hs, errors)
    assert order >= 2.8, f"{case}: order {order:.2f}, errors {errors}"
    assert errors[-1] <= 5e-5, f"{case}: max error {errors[-1]:.2e} at h = 1/64"
    its = [r.iterations["auto"] for r in rows]
    assert all(0 < i <= 100 for i in its), f"{case}: iterations {its}"
    assert all(r.warnings == 0 for r in rows)


def test_default_solve_on_boundary_rows(cloud):
    p = cloud.particles
    bc = _rules(cloud, "robin")
    ops = sm.Operators.from_particles(p, delta=1.75, correction=3, targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(-ops.laplacian(), cubic_source(p.points[ops.targets]))
    u, report = solve(a, b, tol=1e-10)
    assert report.converged and report.iterations <= 30, report
    np.testing.assert_allclose(cmap.extend(u), cubic(p.points), atol=1e-7)


@pytest.mark.parametrize("scheme, order", [("backward_euler", 0.9), ("bdf2", 1.9),
                                           ("crank_nicolson", 1.9)])
def test_heat_time_order_with_a_time_dependent_flux(scheme, order):
    dts, errors = bb.heat_in_time((5, 10, 20), h=1 / 12, scheme=scheme)
    got = convergence_slope(dts, errors)
    assert got >= order, f"{scheme}: time order {got:.2f}, errors {errors}"


def test_heat_boundary_rows_hold_at_every_step(cloud):
    """The algebraic rows: ``B u = g(t)`` after every step (to the solver's tolerance)."""
    p = cloud.particles
    flux = np.sum(cubic_gradient(p.points) * cloud.normals, axis=1)

    def rules(t):
        bc = BoundaryConditions(p, normals=cloud.normals)
        return bc.dirichlet(np.cos(t) * cubic(p.points), where=cloud.outer).flux(
            np.cos(t) * flux, where=cloud.hole)

    ops = sm.Operators.from_particles(p, delta=1.75, correction=3,
                                      targets=rules(0.0).operator_targets)
    first = rules(0.0).column_map(operators=ops)
    system = HeatSystem(ops, lambda t: rules(t).column_map(rows_from=first), 1.0)
    assert system.algebraic.sum() == cloud.boundary.sum()
    seen = []

    def check(t, u):
        cmap = system.column_map(t)
        seen.append(np.abs(cmap.boundary_rows @ cmap.extend(u) - cmap.boundary_values).max()
                    / np.abs(cmap.boundary_values).max())

    integrate(system, cubic, end=0.2, steps=4, callback=check)
    assert len(seen) == 4 and max(seen) < 1e-6, seen


def test_heat_with_a_conductivity_field_keeps_a_steady_cubic(cloud):
    """The dissipation path (lambda of x, refilled into the spliced rows): a steady cubic
    with Dirichlet and flux rows stays where it is (correction 3 is exact for it)."""
    from sparse_meshfree.solvers import Coefficient

    p = cloud.particles
    flux = np.sum(cubic_gradient(p.points) * cloud.normals, axis=1)
    bc = BoundaryConditions(p, normals=cloud.normals).dirichlet(cubic, where=cloud.outer)
    bc.flux(flux, where=cloud.hole)
    ops = sm.Operators.from_particles(p, delta=1.75, correction=3, targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)

    def lam(x):
        return 1.0 + 0.3 * x[:, 0]

    def q(u, x, t):  # -div(lam grad u) of the cubic
        return -(lam(x) * (-cubic_source(x)) + 0.3 * cubic_gradient(x)[:, 0])

    system = HeatSystem(ops, cmap, Coefficient(lambda u, x, t: lam(x), uses_u=False,
                                               uses_t=False),
                        heat_source=Coefficient(q, uses_u=False, uses_t=False))
    assert system.operators_used == ("dissipation",)
    res = integrate(system, cubic, end=0.5, steps=5)
    np.testing.assert_allclose(cmap.extend(res.u), cubic(p.points), atol=1e-10)
