"""A sparse LU factorisation (SuperLU) behind the solver protocol.

:class:`DirectSolver` factorises once and solves any number of right-hand
sides; :func:`direct_solve` is the one-call form, used to cross-check the
iterative backends on small systems.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sla

from ..validation import as_float_array
from .base import ConvergenceWarning, SolveReport, relative_residual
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

    def solve(self, rhs, *, tol=None, maxiter=None, x0=None, on_failure: str = "warn"):
        """Solve ``A x = rhs`` with the factorisation.

        Parameters
        ----------
        rhs : (M,) float array
        tol, maxiter, x0 : optional
            Accepted for the solver protocol; a direct solve does not iterate.
        on_failure : {"warn", "raise", "ignore"}, optional
            For a non-finite solution.

        Returns
        -------
        x : (M,) float array
        report : SolveReport
            ``method="direct"``, ``iterations=0``; ``converged`` is False (with a
            warning) only for a non-finite solution.
        """
        a = self.matrix
        b = as_float_array("rhs", rhs, ndim=1, shape=(a.shape[0],))
        t0 = time.perf_counter()
        x = self._lu.solve(b)
        solve_time = time.perf_counter() - t0
        rel = relative_residual(a, x, b, float(np.linalg.norm(b)))
        ok = bool(np.isfinite(rel))
        report = SolveReport("direct", ok, 0, np.array([rel]), rel, np.nan, self.setup_time,
                             solve_time,
                             message="SuperLU" if ok else "SuperLU returned a non-finite solution")
        if not ok and on_failure != "ignore":
            warnings.warn(f"direct solve: {report.message}", ConvergenceWarning, stacklevel=2)
        return x, report


def direct_solve(matrix, rhs):
    """Solve ``A x = rhs`` with a sparse LU factorisation (SuperLU).

    Parameters
    ----------
    matrix : (M, M) sparse matrix
    rhs : (M,) float array

    Returns
    -------
    x : (M,) float array
    report : SolveReport
        ``method="direct"``, ``iterations=0``; ``converged`` is False (with a
        warning) only for a singular matrix or a non-finite solution.
    """
    a = as_square_csr("matrix", matrix)
    b = as_float_array("rhs", rhs, ndim=1, shape=(a.shape[0],))  # before the factorisation
    return DirectSolver(a).solve(b)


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
