"""Time-dependent and nonlinear heat: the Newton term, the folds, the schemes' orders,
Newton's quadratic convergence, the solver reuse, and the work each conductivity causes.

The manufactured solutions (sympy) and the order studies are those of
``examples/transient_orders.py`` (which prints the numbers of docs/transient.md).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pyamg
import pytest
from cases import CASES
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree.solvers import (
    AMGSolver,
    BoundaryConditions,
    Coefficient,
    FoldPlan,
    HeatSystem,
    NonlinearConvergenceError,
    ReusingSolver,
    integrate,
)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))
orders = importlib.import_module("transient_orders")
Manufactured, U, X1, T = orders.Manufactured, orders.U, orders.X1, orders.T


# -- the Newton term ----------------------------------------------------------------------
def _dense_jacobian(lap, targets, lam_prime, u):
    jac = np.zeros_like(lap)
    for i, ti in enumerate(targets):
        off = np.flatnonzero(lap[i])
        off = off[off != ti]
        jac[i, off] = lap[i, off] * (u[off] - u[ti]) * lam_prime[off] / 2
        jac[i, ti] = lam_prime[ti] * np.sum(lap[i, off] * (u[off] - u[ti])) / 2
    return jac


@pytest.mark.parametrize("name", sorted(CASES))
def test_dissipation_jacobian_matches_the_formula(name):
    case = CASES[name]()
    ops = case.operators()
    rng = np.random.default_rng(3)
    n = len(case.points)
    u, lam_prime = rng.normal(size=n), rng.uniform(-1, 1, n)
    jac = ops.dissipation_jacobian(lam_prime, u)
    want = _dense_jacobian(ops.laplacian().toarray(), ops.targets, lam_prime, u)
    np.testing.assert_allclose(jac.toarray(), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    assert np.shares_memory(jac.indices, ops.laplacian().indices)
    again = ops.dissipation_jacobian(2 * lam_prime, u, out=jac)
    assert again is jac
    np.testing.assert_allclose(jac.toarray(), 2 * want, rtol=1e-12,
                               atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("numba", ["0", "1"])
def test_dissipation_jacobian_paths_agree(monkeypatch, numba):
    """numpy and numba, serial and threaded: the same entries to rounding."""
    from sparse_meshfree import _jacobian, jit

    if numba == "1" and not jit.available():
        pytest.skip("numba is not installed")
    case = CASES["cart3d-lattice"]()
    ops = case.operators()
    rng = np.random.default_rng(4)
    u, lam_prime = rng.normal(size=len(case.points)), rng.uniform(0, 1, len(case.points))
    monkeypatch.setenv("SPARSE_MESHFREE_NUMBA", "0")
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "1")
    reference = ops.dissipation_jacobian(lam_prime, u).data.copy()
    monkeypatch.setenv("SPARSE_MESHFREE_NUMBA", numba)
    monkeypatch.setattr(_jacobian, "PARALLEL_PAIRS", 0)
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "3")
    np.testing.assert_allclose(ops.dissipation_jacobian(lam_prime, u).data, reference,
                               rtol=1e-13, atol=1e-13 * np.abs(reference).max())


@pytest.mark.parametrize("coords", ["cartesian", "cylindrical"])
def test_newton_matrix_is_the_derivative_of_the_residual(coords):
    """The stage matrix of a Newton iteration against central differences of G(u)."""
    mms = Manufactured(coords, orders.SMOOTH, 1 + U**2 / 4 + X1**2 / 5 + T / 10)
    system = mms.system(1 / 8)
    rng = np.random.default_rng(7)
    m = system.operators.n_targets
    u, t, a, beta = mms.exact(system.points, 0.3) + 0.1 * rng.normal(size=m), 0.3, 7.0, 0.5
    r = rng.normal(size=m)

    def g(v):
        return system.residual(system.evaluate(v, t), a, beta, r)

    state = system.evaluate(u, t)
    jac, changed = system.stage_matrix(state, a, beta, newton=True)
    assert changed
    jac = jac.toarray()
    e = 1e-6
    for k in range(5):
        v = rng.normal(size=m)
        fd = (g(u + e * v) - g(u - e * v)) / (2 * e)
        np.testing.assert_allclose(jac @ v, fd, rtol=0, atol=1e-7 * np.abs(fd).max(),
                                   err_msg=f"direction {k}")
    picard, _ = system.stage_matrix(system.evaluate(u, t), a, beta, newton=False)
    assert np.abs(picard.toarray() - jac).max() > 1e-3 * np.abs(jac).max()  # J matters


def test_dissipation_jacobian_refuses_bad_input():
    ops = CASES["cart2d-lattice"]().operators()
    n = ops.n_particles
    with pytest.raises(ValueError, match=r"u must have shape"):
        ops.dissipation_jacobian(1.0, np.zeros(n + 1))
    with pytest.raises(ValueError, match=r"lam_prime must be finite"):
        ops.dissipation_jacobian(np.full(n, np.nan), np.zeros(n))
    with pytest.raises(ValueError, match=r"out must be a matrix returned by this object's "
                                         r"dissipation_jacobian"):
        ops.dissipation_jacobian(1.0, np.zeros(n), out=ops.laplacian())


# -- folds and solver reuse ------------------------------------------------------------------
@pytest.mark.parametrize("coords", ["cartesian", "cylindrical"])
def test_fold_plan_matches_the_column_map(coords):
    """Mirror, odd mirror, Neumann with a flux, corners: the in-place fold is ``K @ P``."""
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 1 / 12, ghost_layers=4, coords=coords)
    bc = BoundaryConditions(p)
    bc = bc.symmetry_axis() if coords == "cylindrical" else bc.mirror(0, 0.0)
    cmap = bc.neumann(1, 0.0, flux=2.0).dirichlet_wall(1, 0.5, 1.0).dirichlet(0.5).column_map()
    ops = sm.Operators.from_particles(p, delta=1.4)
    lam = 1 + p.points[:, 0] + p.points[:, 1] ** 2
    d = ops.dissipation(lam)
    plan = FoldPlan(d, cmap)
    diag = np.linspace(1, 2, ops.n_targets)
    folded = plan.fold(d.data, scale=-0.5, diagonal=diag)
    want = -0.5 * cmap.fold(d) + sparse.diags_array(diag)
    np.testing.assert_allclose(folded.toarray(), want.toarray(), rtol=0,
                               atol=1e-13 * np.abs(want.toarray()).max())
    assert folded.has_canonical_format and (folded.diagonal() != 0).all()
    again = plan.fold(ops.dissipation(2 * lam, out=d).data, out=folded)
    assert again is folded
    np.testing.assert_allclose(folded.toarray(), 2 * cmap.fold(d / 2).toarray(), rtol=1e-12,
                               atol=1e-12 * np.abs(want.toarray()).max())
    summed = plan.fold(d.data, plus=d.data.copy(), scale=0.5).toarray()  # (D + D) / 2
    np.testing.assert_allclose(summed, folded.toarray(), rtol=1e-12,
                               atol=1e-12 * np.abs(summed).max())
    asym = float(sparse.linalg.norm(folded - folded.T) / sparse.linalg.norm(folded))
    assert plan.asymmetry(folded) == pytest.approx(asym, rel=1e-10, abs=1e-15)
    with pytest.raises(ValueError, match="from this plan"):
        plan.fold(d.data, out=cmap.fold(d))


def _poisson(n=30):
    return sparse.csr_array(pyamg.gallery.poisson((n, n), format="csr"))


def test_with_matrix_keeps_the_hierarchy():
    a = _poisson()
    solver = AMGSolver(a)
    b = np.ones(a.shape[0])
    shifted = a + 0.3 * sparse.eye_array(a.shape[0], format="csr")
    reused = solver.with_matrix(shifted)
    x, report = reused.solve(b, tol=1e-10)
    assert report.converged and reused.hierarchy is solver.hierarchy and reused.setup_time == 0
    np.testing.assert_allclose(shifted @ x, b, rtol=0, atol=1e-8)
    assert solver.matrix is not reused.matrix and solver.method == "cg"
    skew = shifted + 0.2 * sparse.diags_array([1.0, -1.0], offsets=[1, -1],
                                              shape=a.shape).tocsr()
    x, report = solver.with_matrix(skew).solve(b, tol=1e-10)
    assert report.method == "fgmres+sa" and report.converged  # CG would not be a method
    with pytest.raises(ValueError, match="diagonal of sign -1"):
        solver.with_matrix(-a)
    with pytest.raises(ValueError, match="shape"):
        solver.with_matrix(a[:10, :10])


def test_reusing_solver_follows_its_rule():
    """Close matrices reuse one set-up; a far-off one is rebuilt; direct sets up each time."""
    a = _poisson()
    b = np.ones(a.shape[0])
    eye = sparse.eye_array(a.shape[0], format="csr")
    rs = ReusingSolver()
    for shift in (0.0, 0.01, 0.02, 0.03):
        x, report = rs.solve(a + shift * eye, b)
        assert report.converged
    assert (rs.counts.setups, rs.counts.reuses, rs.counts.rebuilds_growth) == (1, 3, 0)
    x, report = rs.solve(a + shift * eye, b, changed=False)  # same matrix: same solver
    assert rs.counts.reuses == 3 and rs.counts.solves == 5
    # the hierarchy of a Laplacian is poor for a matrix dominated by a huge 1D stiffness
    stiff = a + 50.0 * sparse.diags_array([-1.0, 2.0, -1.0], offsets=[-30, 0, 30],
                                          shape=a.shape).tocsr()
    for _ in range(3):
        x, report = rs.solve(stiff, b)
        np.testing.assert_allclose(stiff @ x, b, rtol=0, atol=1e-6)
    assert rs.counts.rebuilds_growth + rs.counts.rebuilds_failure >= 1
    assert rs.counts.setups == 1 + rs.counts.rebuilds_growth + rs.counts.rebuilds_failure
    direct = ReusingSolver("direct")
    for shift in (0.0, 0.1):
        direct.solve(a + shift * eye, b)
    assert (direct.counts.setups, direct.counts.reuses) == (2, 0)


# -- what each conductivity costs -------------------------------------------------------------
@pytest.mark.parametrize("lam, operators, refills", [
    (2.0, ("laplacian",), 0),
    (Coefficient(lambda u, x, t: 1 + x[:, 0] ** 2, uses_u=False, uses_t=False),
     ("dissipation",), 1),
    (Coefficient(lambda u, x, t: 1 + t * x[:, 0] ** 2, uses_u=False), ("dissipation",), 5),
    (Coefficient(lambda u, x, t: 1 + u ** 2, uses_t=False), ("dissipation",), None),
])
def test_refills_follow_the_conductivity(lam, operators, refills):
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 1 / 8, ghost_layers=4)
    ops = sm.Operators.from_particles(p, delta=1.5)
    system = HeatSystem(ops, BoundaryConditions(p).dirichlet(1.0), lam, heat_source=1.0)
    res = integrate(system, 0.0, end=0.1, steps=4, scheme="backward_euler")
    assert res.report.operators == operators == system.operators_used
    assert ops.assembled == operators
    got = res.report.refills
    if refills is None:  # one refill per evaluated iterate, a Newton term per solve
        assert got["dissipation"] == res.report.nonlinear_iterations + res.report.steps
        assert got["dissipation_jacobian"] == res.report.nonlinear_iterations > 4
    else:  # the time-dependent one: t = 0.025 ... 0.1 (backward Euler never needs t = 0)
        assert got["dissipation"] == (refills if refills < 5 else 4)
        assert got["dissipation_jacobian"] == 0 and res.report.iterations.max() == 1
        # fixed stage matrix (constant or x-dependent, fixed dt): folded once, one set-up
        if refills in (0, 1):
            assert got["fold"] == 1 and res.report.solver["setups"] == 1


def test_boundary_rules_may_not_change_in_time():
    p = sm.lattice([0.0], [1.0], 0.1, ghost_layers=2)
    ops = sm.Operators.from_particles(p, delta=1.0)

    def boundary(t):
        bc = BoundaryConditions(p)
        return (bc.mirror(0, 0.0) if t > 0.5 else bc).dirichlet(0.0)

    system = HeatSystem(ops, boundary, 1.0)
    with pytest.raises(ValueError, match="changed the rules"):
        integrate(system, 1.0, end=1.0, steps=4)


def test_bad_arguments_name_themselves():
    p = sm.lattice([0.0], [1.0], 0.1, ghost_layers=2)
    ops = sm.Operators.from_particles(p, delta=1.0)
    system = HeatSystem(ops, BoundaryConditions(p).dirichlet(0.0), 1.0)
    with pytest.raises(ValueError, match="scheme must be one of"):
        integrate(system, 0.0, end=1.0, steps=2, scheme="rk4")
    with pytest.raises(ValueError, match="adaptive steps need scheme='bdf2'"):
        integrate(system, 0.0, end=1.0, adaptive=True, scheme="crank_nicolson")
    with pytest.raises(ValueError, match="steps is required"):
        integrate(system, 0.0, end=1.0)
    with pytest.raises(ValueError, match="end must be after start"):
        integrate(system, 0.0, end=0.0, steps=2)
    with pytest.raises(ValueError, match="nonlinear must be one of"):
        integrate(system, 0.0, end=1.0, steps=2, nonlinear="anderson")
    with pytest.raises(ValueError, match=r"initial must have shape \(10,\)"):
        integrate(system, np.zeros(3), end=1.0, steps=2)
    with pytest.raises(ValueError, match="capacity"):
        HeatSystem(ops, BoundaryConditions(p).dirichlet(0.0), 1.0, capacity=-1.0)
    with pytest.raises(ValueError, match="unknowns must be the operators"):
        HeatSystem(sm.Operators.from_particles(p, delta=1.0, targets=None),
                   BoundaryConditions(p).dirichlet(0.0), 1.0)
    with pytest.raises(ValueError, match="uses none of u, x and t is a constant"):
        Coefficient(lambda u, x, t: 1.0, uses_u=False, uses_t=False, uses_x=False)
    with pytest.raises(ValueError, match="one value per point"):
        HeatSystem(ops, BoundaryConditions(p).dirichlet(0.0),
                   lambda u, x, t: np.ones(3)).evaluate(np.zeros(10), 0.0)


def test_failed_iterations_raise_with_the_report():
    p = sm.lattice([0.0], [1.0], 0.05, ghost_layers=2)
    ops = sm.Operators.from_particles(p, delta=1.0)
    lam = Coefficient(lambda u, x, t: np.exp(8 * u), uses_t=False)
    system = HeatSystem(ops, BoundaryConditions(p).dirichlet(1.0), lam)
    with pytest.raises(NonlinearConvergenceError, match="picard did not reach") as info:
        integrate(system, 0.0, end=10.0, steps=1, nonlinear="picard", max_iterations=3)
    assert info.value.report.iterations == 3


# -- orders of accuracy -----------------------------------------------------------------------
@pytest.mark.parametrize("scheme", sorted(orders.SCHEMES))
def test_temporal_order_against_the_exact_solution(scheme):
    """2D Cartesian, lambda(u, x, t), q(u), Neumann flux(t) and Dirichlet(t) ghosts; the
    solution is linear in space, where the operators are exact: the error is the
    time-stepping's."""
    res, order = orders.temporal_cartesian(scheme), orders.SCHEMES[scheme]
    assert abs(res["order"] - order) < 0.12, (scheme, res)
    assert res["errors"][-1] < (1e-5 if order == 1 else 1e-7), res


@pytest.mark.parametrize("scheme", sorted(orders.SCHEMES))
def test_temporal_order_in_r_z(scheme):
    """r-z, lambda(u, x, t): the spatial error (5.0e-3 at h = 1/8; 1.7e-3 at 1/16) is the
    same for every step size and cancels in the differences of solutions with halved
    steps (Richardson)."""
    res, order = orders.temporal_rz(scheme), orders.SCHEMES[scheme]
    assert abs(res["order"] - order) < 0.12, (scheme, res)
    assert 3e-3 < res["error"] < 8e-3, res  # the spatial error dominates at h = 1/8


@pytest.mark.parametrize("coords", ["cartesian", "cylindrical"])
def test_spatial_order_at_small_dt(coords):
    """BDF2, 4 steps (8 steps change the errors by < 0.2 %): order >= 1.9 in h."""
    res = orders.spatial(coords, 64)
    assert res["order"] >= 1.9 and min(res["pairwise"]) >= 1.9, (coords, res)
    assert res["errors"][-1] < 1e-3, res


# -- Newton and Picard ------------------------------------------------------------------------
@pytest.mark.parametrize("solver", ["auto", "direct"])
def test_newton_converges_quadratically_and_picard_agrees(solver):
    state, newton = orders.strongly_nonlinear("newton", solver)
    r = newton.residuals
    assert newton.converged and newton.iterations <= 6, r
    # above the rounding floor (about 1e-12 here), log r_{k+1} / log r_k ~ 2
    ratios = orders.log_ratios(r)
    assert len(ratios) >= 2 and ratios.min() > 1.75, (ratios, r)
    picard_state, picard = orders.strongly_nonlinear("picard", solver)
    assert picard.converged and picard.iterations > 2 * newton.iterations, picard.residuals
    contraction = picard.residuals[-1] / picard.residuals[-2]
    assert 0.05 < contraction < 0.8, picard.residuals  # linear convergence
    assert np.abs(picard_state.u - state.u).max() < 1e-9 * np.abs(state.u).max()


# -- adaptive steps ---------------------------------------------------------------------------
def test_adaptive_bdf2_meets_its_tolerance():
    mms = Manufactured("cartesian", orders.LINEAR_IN_SPACE, orders.LAM)
    errs, steps = [], []
    for rtol in (1e-3, 1e-5):
        err, res = mms.run(1 / 8, None, "bdf2", 1.0, adaptive=True, rtol=rtol, atol=1e-8,
                             dt0=1e-3)
        errs.append(err)
        steps.append(res.report.steps)
        sizes = res.report.step_sizes
        assert res.t == 1.0 and sizes.sum() == pytest.approx(1.0, rel=1e-12)
        assert sizes.max() > 20 * sizes[0]  # the steps grew from dt0
        assert np.all(sizes[1:] / sizes[:-1] <= 2.0 * (1 + 1e-12))
    # errors follow the tolerance (BDF2: the global error ~ rtol)
    assert errs[0] < 20 * 1e-3 and errs[1] < 20 * 1e-5, errs
    assert errs[1] < errs[0] / 10 and steps[1] > steps[0], (errs, steps)


def test_transient_benchmark_runs():
    """The benchmark behind docs/transient.md, at a tiny size (its figures are not checked:
    timings are not tested)."""
    from sparse_meshfree.bench import transient as bench

    rows = bench.run(cells=[16], steps=2, repeat=1)
    row = rows[0]
    assert row["steps"] == 2 and row["setups"] >= 1 and row["newton_per_step"] >= 1
    assert all(row[k] > 0 for k in ("step", "t_refill", "t_fresh", "ratio_update"))
    text = bench.markdown(rows)
    assert "fresh assembly" in text and text.count("| 16 |") == 3


@pytest.mark.slow
@pytest.mark.parametrize("coords", ["cartesian", "cylindrical"])
def test_spatial_order_down_to_h_1_128(coords):
    """The spatial study one level finer (8192 unknowns)."""
    res = orders.spatial(coords, 128)
    assert min(res["pairwise"]) >= 1.9 and res["errors"][-1] < 2.5e-4, (coords, res)


@pytest.mark.parametrize("coords, dim", [("cartesian", 1), ("cylindrical", 1),
                                         ("spherical", 1), ("cartesian", 3),
                                         ("cylindrical", 2)])
def test_linear_steps_in_every_coordinate_system(coords, dim):
    """Backward Euler with lambda(x) and a Dirichlet(t) boundary against the recursion
    ``(rho_c/dt + A) u^{n+1} = rho_c u^n / dt + b(t_{n+1})``, ``A, b`` the square system of
    ``-D u_all = q`` from ColumnMap.reduce, solved by SuperLU."""
    h = {1: 1 / 16, 2: 1 / 8, 3: 1 / 5}[dim]
    p = sm.lattice([0.0] * dim, [1.0] * dim, h, ghost_layers=3, coords=coords)
    ops = sm.Operators.from_particles(p, delta=1.3)
    x = np.asarray(p.points)
    lam_values = 1 + x[:, 0] ** 2

    def rules(t):
        bc = BoundaryConditions(p)
        if coords != "cartesian":
            bc.symmetry_axis()
        return bc.dirichlet(lambda g: np.cos(t) + g[:, -1])

    lam = Coefficient(lambda u, y, t: 1 + y[:, 0] ** 2, uses_u=False, uses_t=False)
    system = HeatSystem(ops, rules, lam, heat_source=3.0, capacity=2.0)
    u0 = np.sin(np.pi * x[p.interior, 0])
    dt, steps = 0.02, 5
    res = integrate(system, u0, end=dt * steps, steps=steps, scheme="backward_euler",
                    method="direct", tol=1e-12)
    u = u0
    for n in range(1, steps + 1):
        # -D P u = q + D c: the square system of -D u_all = q
        a, b = rules(n * dt).column_map().reduce(-ops.dissipation(lam_values), 3.0)
        stage = 2.0 / dt * sparse.eye_array(len(u)) + a
        u = sparse.linalg.spsolve(stage.tocsc(), 2.0 * u / dt + b)
    np.testing.assert_allclose(res.u, u, rtol=0, atol=1e-9 * np.abs(u).max())
    assert res.report.refills["dissipation"] == 1 and res.report.refills["boundary"] == steps
