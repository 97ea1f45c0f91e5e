"""A sparse LU factorisation (SuperLU) behind the solver protocol.

:class:`DirectSolver` factorises once and solves any number of right-hand
sides; :func:`direct_solve` is the one-call form, used to cross-check the
iterative backends on small systems.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sla

from ..validation import as_float_array
from .base import (
    SolveReport,
    check_solve_arguments,
    relative_residual,
    report_failure,
    require_finite,
)
from .properties import as_square_csr

__all__ = ["DirectSolver", "direct_difference", "direct_solve"]


class DirectSolver:
    """SuperLU factorisation of one matrix.

    Parameters
    ----------
    matrix : (M, M) sparse matrix

    Attributes
    ----------
    matrix : (M, M) csr_array
    setup_time : float
        Seconds of the factorisation.

    Raises
    ------
    ValueError
        If SuperLU finds the matrix exactly singular.
    """

    def __init__(self, matrix):
        self.matrix = as_square_csr("matrix", matrix)
        t0 = time.perf_counter()
        try:
            self._lu = sla.splu(sparse.csc_array(self.matrix))
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise ValueError(f"matrix is singular: SuperLU says {exc}") from None
        self.setup_time = time.perf_counter() - t0

    def solve(self, rhs, *, tol: float = 1e-8, maxiter=None, x0=None,
              on_failure: str = "warn"):
        """Solve ``A x = rhs`` with the factorisation, and check the residual.

        Parameters
        ----------
        rhs : (M,) float array
        tol : float, optional
            The solve has converged when ``||rhs - A x|| <= tol ||rhs||``. A factorisation
            of a singular (or numerically singular) matrix can return an ``x`` far from
            solving an inconsistent system; this is where that shows.
        maxiter, x0 : optional
            Accepted (and validated) for the solver protocol; a direct solve does not
            iterate.
        on_failure : {"warn", "raise", "ignore"}, optional
            What a residual above ``tol`` does besides ``converged = False``: a
            ``ConvergenceWarning``, a ``ConvergenceError``, or nothing.

        Returns
        -------
        x : (M,) float array
        report : SolveReport
            ``method="direct"``, ``iterations=0``, ``converged`` from the residual.

        Raises
        ------
        ConvergenceError
            If the solution is not finite (whatever ``on_failure`` says), or with
            ``on_failure="raise"`` if the residual is above ``tol``.
        """
        a = self.matrix
        n = a.shape[0]
        b, tol, _, _ = check_solve_arguments(n, rhs, tol, 1 if maxiter is None else maxiter,
                                             x0, on_failure)
        t0 = time.perf_counter()
        x = self._lu.solve(b)
        solve_time = time.perf_counter() - t0
        with np.errstate(over="ignore", invalid="ignore"):
            rel = relative_residual(a, x, b, float(np.linalg.norm(b)))
        ok = bool(np.isfinite(rel) and rel <= tol)
        message = ("SuperLU" if ok else
                   f"SuperLU: relative residual {rel:.2e} > tol {tol:.0e}: the matrix is "
                   f"singular or too ill-conditioned for this right-hand side (an "
                   f"inconsistent system has no solution)")
        report = SolveReport("direct", ok, 0, np.array([rel]), rel, tol, self.setup_time,
                             solve_time, message=message)
        require_finite(x, report)
        report_failure(report, on_failure)
        return x, report


def direct_solve(matrix, rhs, *, tol: float = 1e-8, on_failure: str = "warn"):
    """Solve ``A x = rhs`` with a sparse LU factorisation (SuperLU).

    Parameters
    ----------
    matrix : (M, M) sparse matrix
    rhs : (M,) float array
    tol, on_failure : optional
        As for :meth:`DirectSolver.solve`.

    Returns
    -------
    x : (M,) float array
    report : SolveReport
        ``method="direct"``, ``iterations=0``; ``converged`` is False (with a
        warning by default) when the relative residual is above ``tol``.

    Raises
    ------
    ValueError
        If SuperLU finds the matrix exactly singular.
    """
    a = as_square_csr("matrix", matrix)
    b = as_float_array("rhs", rhs, ndim=1, shape=(a.shape[0],))  # before the factorisation
    return DirectSolver(a).solve(b, tol=tol, on_failure=on_failure)


def direct_difference(matrix, x, rhs) -> float:
    """``||x - x_direct|| / ||x_direct||``, with ``x_direct`` from :func:`direct_solve`.

    Parameters
    ----------
    matrix : (M, M) sparse matrix
    x, rhs : (M,) float arrays

    Returns
    -------
    float
    """
    x_direct, _ = direct_solve(matrix, rhs)
    return float(np.linalg.norm(x - x_direct) / max(np.linalg.norm(x_direct),
                                                    np.finfo(float).tiny))
