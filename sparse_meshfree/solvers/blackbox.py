"""One call from a matrix and a right-hand side to a solution: :func:`solve`."""

from __future__ import annotations

import dataclasses

from .base import make_solver
from .direct import direct_difference

__all__ = ["solve"]


def solve(matrix, rhs, *, method: str = "auto", tol: float = 1e-8, maxiter: int = 200,
          x0=None, cross_check: bool = False, on_failure: str = "warn", **options):
    """Solve ``A x = rhs``: set up the backend ``method`` and solve once.

    Parameters
    ----------
    matrix : (M, M) sparse matrix
    rhs : (M,) float array
    method : str, optional
        A backend of :func:`~sparse_meshfree.solvers.base.make_solver`:
        ``"auto"`` (pyamg SA with CG or flexible GMRES, chosen from the matrix),
        ``"cg"``, ``"gmres"`` or ``"direct"`` (SuperLU).
    tol, maxiter, x0, on_failure
        See :meth:`~sparse_meshfree.solvers.amg.AMGSolver.solve`.
    cross_check : bool, optional
        Also solve directly (SuperLU) and report ``||x - x_direct|| / ||x_direct||``
        as ``report.direct_difference`` (a factorisation: small systems).
    **options
        Further keywords of the backend.

    Returns
    -------
    x : (M,) float array
    report : SolveReport

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import sparse
    >>> A = sparse.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(50, 50)).tocsr()
    >>> x, report = solve(A, np.ones(50), cross_check=True)
    >>> report.converged, report.direct_difference < 1e-7
    (True, True)
    """
    solver = make_solver(matrix, method, **options)
    x, report = solver.solve(rhs, tol=tol, maxiter=maxiter, x0=x0, on_failure=on_failure)
    if cross_check:
        report = dataclasses.replace(report,
                                     direct_difference=direct_difference(solver.matrix, x, rhs))
    return x, report
