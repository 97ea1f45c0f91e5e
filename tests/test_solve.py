"""The solve layer: matrix properties, the choice of AMG settings, reports, failures."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree.solvers import (
    AMGSolver,
    ConvergenceError,
    ConvergenceWarning,
    direct_solve,
    matrix_properties,
    solve,
)


def _poisson_1d(n):
    return sparse.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(n, n)).tocsr()


@pytest.mark.parametrize("n", [50, 500])  # dense and ARPACK paths
def test_properties_of_the_1d_poisson_matrix(n):
    p = matrix_properties(_poisson_1d(n), spectrum=True)
    assert p.symmetric and p.structurally_symmetric and p.z_matrix and p.m_matrix
    assert p.diagonal_sign == 1 and p.min_dominance == 1.0 and p.components == 1
    assert p.strictly_dominant_rows == pytest.approx(2 / n)
    k = np.array([1, n])
    exact = 2.0 - 2.0 * np.cos(k * np.pi / (n + 1))
    np.testing.assert_allclose(p.symmetric_part_eigenvalues, exact, rtol=1e-8)


def test_properties_sign_invariant_and_nonsymmetric():
    a = sparse.csr_array([[2.0, -1.5, 0.0], [-0.5, 2.0, -1.0], [0.0, -1.0, 3.0]])
    p, q = matrix_properties(a), matrix_properties(-a)
    d = (a - a.T).toarray()
    assert p.asymmetry == pytest.approx(np.linalg.norm(d) / np.linalg.norm(a.toarray()))
    assert not p.symmetric and p.structurally_symmetric and p.m_matrix
    assert q.diagonal_sign == -1 and q.m_matrix and q.asymmetry == p.asymmetry
    np.testing.assert_allclose(p.dominance, [2 / 1.5, 2 / 1.5, 3.0])


def test_properties_not_m_matrix():
    mixed = sparse.csr_array([[1.0, 0.5], [0.5, -1.0]])
    p = matrix_properties(mixed)
    assert p.diagonal_sign == 0 and not p.z_matrix and not p.m_matrix
    positive_offdiag = sparse.csr_array([[2.0, 1.0], [1.0, 2.0]])
    p = matrix_properties(positive_offdiag)
    assert p.same_sign_offdiagonal == 1.0 and not p.m_matrix
    singular = _poisson_1d(5).tolil()
    singular[0, 0] = singular[4, 4] = 1.0  # zero row sums everywhere: no strict row
    assert not matrix_properties(singular.tocsr()).m_matrix


def test_meshfree_matrices(cartesian_system, radial_system):
    """Cartesian Dirichlet: symmetric M-matrix. Radial: nonsymmetric M-matrix, symmetric
    after the diagonal scaling by r (the metric factor sqrt(r_j / r_i) of Eq. 11)."""
    pc = matrix_properties(cartesian_system.matrix)
    pr = matrix_properties(radial_system.matrix)
    assert pc.symmetric and pc.m_matrix
    assert not pr.symmetric and pr.asymmetry > 1e-2 and pr.m_matrix
    p = radial_system.particles
    r = p.points[p.interior, 0]
    assert matrix_properties(sparse.diags_array(r) @ radial_system.matrix).symmetric


@pytest.mark.parametrize("system, method, label", [
    ("cartesian_system", "cg", "cg+sa"),
    ("radial_system", "gmres", "fgmres+sa-nonsymmetric"),
])
def test_auto_settings_and_report(system, method, label, request):
    s = request.getfixturevalue(system)
    solver = AMGSolver(s.matrix)
    assert solver.method == method
    x, rep = solver.solve(s.rhs, tol=1e-8, cross_check=True)
    assert rep.method == label and rep.converged and rep.relative_residual <= 1e-8
    assert len(rep.residuals) == rep.iterations + 1 and rep.residuals[0] == pytest.approx(1.0)
    assert rep.residuals[-1] <= 1e-8 and 0 < rep.iterations <= 15
    assert rep.direct_difference < 1e-6
    assert rep.levels >= 2 and 1.0 <= rep.operator_complexity < 2.0
    assert rep.setup_time > 0 and rep.solve_time > 0
    assert "converged in" in str(rep)
    true = np.linalg.norm(s.rhs - s.matrix @ x) / np.linalg.norm(s.rhs)
    assert true == pytest.approx(rep.relative_residual)


def test_negative_diagonal_is_solved_as_its_negative(cartesian_system):
    a, b = -cartesian_system.matrix, cartesian_system.rhs
    x, rep = solve(a, b)
    assert rep.method == "cg+sa" and rep.converged
    x_lu, _ = direct_solve(a, b)
    np.testing.assert_allclose(x, x_lu, rtol=0, atol=1e-6 * np.abs(x_lu).max())


def test_cg_on_nonsymmetric_matrix_is_reported_not_hidden(radial_system):
    """Forcing CG on the nonsymmetric radial matrix may converge or not; either way the
    report tells the truth about the residual."""
    x, rep = AMGSolver(radial_system.matrix, method="cg").solve(
        radial_system.rhs, maxiter=50, on_failure="ignore")
    true = np.linalg.norm(radial_system.rhs - radial_system.matrix @ x)
    assert rep.relative_residual == pytest.approx(true / np.linalg.norm(radial_system.rhs))
    assert rep.converged == (rep.relative_residual <= 1e-8)


def test_non_convergence_warns_raises_or_stays_quiet(cartesian_system):
    a, b = cartesian_system.matrix, cartesian_system.rhs
    with pytest.warns(ConvergenceWarning, match=r"did not converge: relative residual .* > tol"):
        _, rep = solve(a, b, tol=1e-14, maxiter=2)
    assert not rep.converged and rep.iterations == 2 and "NOT CONVERGED" in str(rep)
    with pytest.raises(ConvergenceError, match=r"after 2 iterations") as info:
        solve(a, b, tol=1e-14, maxiter=2, on_failure="raise")
    assert info.value.report.relative_residual > 1e-14
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, rep = solve(a, b, tol=1e-14, maxiter=2, on_failure="ignore")
    assert not rep.converged


def test_initial_guess_and_zero_rhs(cartesian_system):
    a, b = cartesian_system.matrix, cartesian_system.rhs
    x_lu, _ = direct_solve(a, b)
    _, rep = solve(a, b, x0=x_lu)
    assert rep.converged and rep.iterations == 0
    x, rep = solve(a, np.zeros_like(b))
    assert rep.converged and not x.any()


def test_hierarchy_reused_for_several_right_hand_sides(cartesian_system):
    solver = AMGSolver(cartesian_system.matrix)
    rng = np.random.default_rng(2)
    for _ in range(3):
        b = rng.normal(size=cartesian_system.matrix.shape[0])
        _, rep = solver.solve(b)
        assert rep.converged and rep.setup_time == solver.setup_time


def test_direct_solve():
    a = _poisson_1d(30)
    x, rep = direct_solve(a, np.ones(30))
    i = np.arange(1, 31)
    np.testing.assert_allclose(x, i * (31 - i) / 2.0, rtol=1e-10)
    assert rep.method == "direct" and rep.converged and rep.iterations == 0
    assert "direct: converged (SuperLU)" in str(rep)
    with pytest.raises(ValueError, match=r"matrix is singular"):
        direct_solve(sparse.csr_array(np.zeros((3, 3))), np.ones(3))


@pytest.mark.parametrize("call, error, match", [
    (lambda a: solve(np.eye(3), np.ones(3)), TypeError, r"matrix must be a scipy.sparse"),
    (lambda a: solve(a[:, :5], np.ones(10)), ValueError, r"square matrix, got shape \(10, 5\)"),
    (lambda a: solve(a, np.ones(9)), ValueError, r"rhs must have shape \(10,\)"),
    (lambda a: solve(a, np.ones(10), tol=0.0), ValueError, r"tol must be finite and > 0"),
    (lambda a: solve(a, np.ones(10), maxiter=0), ValueError, r"maxiter must be a positive"),
    (lambda a: solve(a, np.ones(10), method="jacobi"), ValueError, r"method must be one of"),
    (lambda a: solve(a, np.ones(10), on_failure="x"), ValueError, r"on_failure must be one"),
    (lambda a: solve(a, np.full(10, np.nan)), ValueError, r"rhs must be finite"),
    (lambda a: AMGSolver(sparse.csr_array([[1.0, 0.0], [0.0, -1.0]]), method="cg"),
     ValueError, r"method='cg' needs a diagonal of one sign"),
])
def test_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call(_poisson_1d(10))


# -- the solver seam (issue 12) -----------------------------------------------------------
def test_backends_by_name(cartesian_system):
    from sparse_meshfree.solvers import DirectSolver, backend_names, make_solver

    assert {"auto", "cg", "gmres", "direct"} <= set(backend_names())
    a, b = cartesian_system.matrix, cartesian_system.rhs
    xd, _ = make_solver(a, "direct").solve(b)
    for method in ("auto", "cg", "gmres"):
        solver = make_solver(a, method)
        assert solver.setup_time >= 0 and solver.matrix.shape == a.shape
        x, rep = solver.solve(b, tol=1e-10)
        assert rep.converged, (method, rep)
        assert np.linalg.norm(x - xd) <= 1e-8 * np.linalg.norm(xd)
    assert isinstance(make_solver(a, "direct"), DirectSolver)
    with pytest.raises(ValueError, match=r"method must be one of \['auto', 'cg', 'gmres', "
                                         r"'direct'"):
        make_solver(a, "petsc-nope")


def test_registered_backend_is_found(cartesian_system):
    from sparse_meshfree.solvers import backend_names, make_solver, register_backend
    from sparse_meshfree.solvers.base import _REGISTERED
    from sparse_meshfree.solvers.direct import DirectSolver

    register_backend("lu-test", DirectSolver)
    try:
        assert "lu-test" in backend_names()
        _, rep = make_solver(cartesian_system.matrix, "lu-test").solve(cartesian_system.rhs)
        assert rep.method == "direct" and rep.converged
    finally:
        _REGISTERED.pop("lu-test")


def test_a_solve_changes_no_solver_state():
    """A CG breakdown is handled inside that solve: the next solve starts with CG again."""
    p = sm.lattice([0, 0], [1, 1], 1 / 16, ghost_layers=3)
    cmap = sm.BoundaryConditions(p).dirichlet(0.0).column_map()
    a, b = cmap.reduce(-sm.Operators.from_particles(p, delta=1.52).laplacian(),
                       np.ones(int(p.interior.sum())))
    m = sparse.csr_array(a - 25.0 * sparse.eye_array(a.shape[0]))  # indefinite
    solver = AMGSolver(m)
    before = (solver.method, solver.label)
    _, first = solver.solve(b, tol=1e-10)
    _, second = solver.solve(b, tol=1e-10)
    assert (solver.method, solver.label) == before == ("cg", "cg+sa")
    assert first.method == second.method == "fgmres+sa"
    assert first.iterations == second.iterations
    assert "CG broke down" in second.message


def test_one_call_solve_is_the_package_function(cartesian_system):
    _, rep = sm.solve(cartesian_system.matrix, cartesian_system.rhs, method="direct",
                      cross_check=True)
    assert rep.method == "direct" and rep.direct_difference == pytest.approx(0.0, abs=1e-12)
