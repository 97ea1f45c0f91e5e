"""The PETSc backend behind the solver seam, on serial (scipy) matrices."""

from __future__ import annotations

import numpy as np
import pytest

from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from sparse_meshfree.solvers import (
    AMGSolver,
    ConvergenceError,
    ConvergenceWarning,
    make_solver,
)


@pytest.mark.parametrize("method", ["petsc", "petsc-hypre"])
@pytest.mark.parametrize("system", ["cartesian_system", "radial_system"])
def test_petsc_backend_matches_pyamg(request, system, method):
    s = request.getfixturevalue(system)
    solver = make_solver(s.matrix, method)
    x, report = solver.solve(s.rhs, tol=1e-10)
    u, _ = AMGSolver(s.matrix).solve(s.rhs, tol=1e-10)
    krylov = "cg" if system == "cartesian_system" else "gmres"
    assert report.method == f"{krylov}+{'gamg' if method == 'petsc' else 'hypre'}"
    assert report.converged and report.relative_residual <= 1e-10
    res = np.linalg.norm(s.rhs - s.matrix @ x) / np.linalg.norm(s.rhs)
    assert res == pytest.approx(report.relative_residual, rel=1e-6)
    assert np.linalg.norm(x - u) / np.linalg.norm(u) < 1e-9
    assert len(report.residuals) == report.iterations + 1 and report.residuals[0] == 1.0
    assert report.setup_time > 0 and report.solve_time > 0
    # no state changed by a solve: the same answer again, and from a guess
    x2, report2 = solver.solve(s.rhs, tol=1e-10)
    assert np.array_equal(x, x2) and report2.iterations == report.iterations
    x3, report3 = solver.solve(s.rhs, tol=1e-10, x0=x)
    assert report3.iterations <= 1 and np.allclose(x3, x, rtol=1e-9)


def test_negative_diagonal_and_failures(cartesian_system):
    s = cartesian_system
    x, report = make_solver(-s.matrix, "petsc").solve(-s.rhs, tol=1e-10)
    u, _ = make_solver(s.matrix, "petsc").solve(s.rhs, tol=1e-10)
    assert report.method == "cg+gamg" and np.allclose(x, u, rtol=1e-9, atol=0)
    solver = make_solver(s.matrix, "petsc-hypre")
    with pytest.warns(ConvergenceWarning, match="did not converge"):
        _, bad = solver.solve(s.rhs, tol=1e-14, maxiter=1)
    assert not bad.converged and bad.iterations == 1
    with pytest.raises(ConvergenceError) as err:
        solver.solve(s.rhs, tol=1e-14, maxiter=1, on_failure="raise")
    assert err.value.report.iterations == 1
    with pytest.raises(ValueError, match="krylov must be"):
        make_solver(s.matrix, "petsc", krylov="bicg")
    with pytest.raises(ValueError, match="preconditioner must be"):
        make_solver(s.matrix, "petsc", preconditioner="ilu0")


@pytest.mark.parametrize("method", ["petsc", "petsc-hypre"])
def test_with_matrix_keeps_the_preconditioner(cartesian_system, method):
    """A shifted matrix solved with the set-up's preconditioner: no set-up, the same answer
    as a fresh solver, and the first solver unchanged (issue 14's PETScSolver.with_matrix)."""
    from scipy import sparse

    s = cartesian_system
    solver = make_solver(s.matrix, method)
    shifted = s.matrix + 0.05 * abs(s.matrix.diagonal()).mean() * sparse.eye_array(
        s.matrix.shape[0], format="csr")
    kept = solver.with_matrix(shifted)
    assert kept.setup_time == 0.0 and kept.ksp.getPC() == solver.ksp.getPC()
    x, report = kept.solve(s.rhs, tol=1e-10)
    fresh, _ = make_solver(shifted, method).solve(s.rhs, tol=1e-10)
    diff = np.linalg.norm(x - fresh) / np.linalg.norm(fresh)
    assert report.converged and diff < 1e-7, diff  # two solves to a residual of 1e-10
    # the original still solves its own matrix (each solve sets its operators)
    u, again = solver.solve(s.rhs, tol=1e-10)
    res = np.linalg.norm(s.rhs - s.matrix @ u) / np.linalg.norm(s.rhs)
    assert again.converged and res <= 1e-10
    with pytest.raises(ValueError, match="sign"):
        solver.with_matrix(-s.matrix)
    with pytest.raises(ValueError, match="shape"):
        solver.with_matrix(s.matrix[:-1, :-1])


def test_reusing_solver_with_petsc(cartesian_system):
    """ReusingSolver keeps one PETSc set-up across changing matrices."""
    from scipy import sparse

    from sparse_meshfree.solvers import ReusingSolver

    s = cartesian_system
    reuse = ReusingSolver("petsc")
    eye = sparse.eye_array(s.matrix.shape[0], format="csr")
    scale = abs(s.matrix.diagonal()).mean()
    for k in range(4):
        _, report = reuse.solve(s.matrix + 0.01 * k * scale * eye, s.rhs, tol=1e-10)
        assert report.converged
    assert reuse.counts.setups == 1 and reuse.counts.reuses == 3, reuse.counts
