"""One solver set-up kept across a sequence of changing matrices, with a rebuild rule.

The matrices of a time-dependent or nonlinear solve change a little from one
nonlinear iteration or time step to the next (a new conductivity, Newton
iterate or step size). An AMG hierarchy built for one of them remains a good
preconditioner for the next ones for a while, and building it costs more than
several solves. :class:`ReusingSolver` builds a solver through the seam
(:func:`~sparse_meshfree.solvers.base.make_solver`) and then solves every new
matrix with the backend's ``with_matrix`` (the kept set-up as the
preconditioner of the Krylov method on the new matrix), until the rule says
it has gone stale:

**The rebuild rule.** The first solve after a set-up fixes the rate
``iterations / decades`` (decades of relative residual reduction,
``-log10(residual)``). A later solve with the kept set-up that needs more than
``growth * rate * decades + slack`` iterations (defaults: ``growth = 1.5``,
``slack = 2``) marks it stale: the next solve sets up anew for its matrix. A
solve with the kept set-up that does not converge is repeated at once with a
new set-up, and so is one the backend's ``with_matrix`` refuses (a diagonal of
another sign than the set-up's). The rule compares rates, not raw counts, because the tolerances of
an inexact Newton method change from one solve to the next.

Backends without ``with_matrix`` (the direct solver) are set up for every
changed matrix. :attr:`ReusingSolver.counts` says how often each happened.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from .base import make_solver, report_failure

__all__ = ["ReuseCounts", "ReusingSolver"]


@dataclass
class ReuseCounts:
    """How a :class:`ReusingSolver` served its solves.

    Attributes
    ----------
    solves : int
        Solves asked for (a repeated solve counts once).
    setups : int
        Set-ups (hierarchies, factorisations), the first one included.
    reuses : int
        Solves of a changed matrix with a kept set-up.
    rebuilds_growth : int
        Set-ups because a kept one had needed too many iterations.
    rebuilds_failure : int
        Set-ups because a solve with a kept one did not converge (the solve was
        repeated), or because the backend could not keep it for the new matrix.
    iterations : int
        Krylov iterations of all solves, repeats included.
    setup_seconds, solve_seconds : float
    """

    solves: int = 0
    setups: int = 0
    reuses: int = 0
    rebuilds_growth: int = 0
    rebuilds_failure: int = 0
    iterations: int = 0
    setup_seconds: float = 0.0
    solve_seconds: float = 0.0

    def as_dict(self) -> dict:
        """The counts as a JSON-ready dict."""
        return dict(self.__dict__)


def _decades(residual: float) -> float:
    return -math.log10(min(max(residual, 1e-16), 1.0)) if residual > 0 else 16.0


class ReusingSolver:
    """Solves a sequence of changing matrices of one shape, keeping a set-up while it is fast.

    Parameters
    ----------
    method : str, optional
        A backend of :func:`~sparse_meshfree.solvers.base.make_solver`.
    growth : float, optional
        Allowed growth of the iterations per decade before a rebuild (see the
        module docstring).
    slack : int, optional
        Iterations allowed on top of that.
    **options
        Keywords of the backend.

    Attributes
    ----------
    counts : ReuseCounts
    solver : Solver or None
        The solver of the last solve.

    Examples
    --------
    >>> import numpy as np
    >>> import pyamg
    >>> from scipy import sparse
    >>> A = sparse.csr_array(pyamg.gallery.poisson((40, 40), format="csr"))
    >>> rs = ReusingSolver()
    >>> for shift in (1.0, 1.1, 1.2):
    ...     x, report = rs.solve(A + shift * sparse.eye_array(1600, format="csr"), np.ones(1600))
    >>> rs.counts.setups, rs.counts.reuses, report.converged
    (1, 2, True)
    """

    def __init__(self, method: str = "auto", *, growth: float = 1.5, slack: int = 2,
                 **options):
        if not (isinstance(growth, (int, float)) and growth >= 1.0):
            raise ValueError(f"growth must be a number >= 1, got {growth!r}")
        if isinstance(slack, bool) or not isinstance(slack, int) or slack < 0:
            raise ValueError(f"slack must be a non-negative integer, got {slack!r}")
        self.method, self.growth, self.slack, self.options = method, float(growth), slack, options
        self.counts = ReuseCounts()
        self.solver = None
        self._base = None  # the solver of the last set-up
        self._rate: float | None = None  # iterations per decade of its first solve
        self._stale = False

    def _setup(self, matrix):
        t0 = time.perf_counter()
        # a copy: the caller may refill ``matrix`` in place, the set-up must not follow it
        self._base = make_solver(matrix.copy(), self.method, **self.options)
        self.counts.setups += 1
        self.counts.setup_seconds += time.perf_counter() - t0
        self._rate, self._stale = None, False
        return self._base

    def solve(self, matrix, rhs, *, changed: bool = True, symmetric: bool | None = None,
              tol: float = 1e-8, maxiter: int = 200, x0=None, on_failure: str = "warn"):
        """Solve ``matrix @ x = rhs``, with the kept set-up where the rule allows.

        Parameters
        ----------
        matrix : (M, M) sparse matrix
            The matrix of this solve (it may be the previous one refilled in place).
        rhs : (M,) float array
        changed : bool, optional
            False when ``matrix`` is the one of the previous solve with the same
            entries (then that solver is used as it is).
        symmetric : bool, optional
            Whether ``matrix`` is symmetric, if known (passed to ``with_matrix``).
        tol, maxiter, x0, on_failure
            As for ``Solver.solve``.

        Returns
        -------
        x : (M,) float array
        report : SolveReport
        """
        self.counts.solves += 1
        kept = False
        if self._base is None or self._stale:
            if self._stale:
                self.counts.rebuilds_growth += 1
            self.solver = self._setup(matrix)
        elif changed:
            with_matrix = getattr(self._base, "with_matrix", None)
            if with_matrix is None:
                self.solver = self._setup(matrix)
            else:
                try:
                    self.solver = with_matrix(matrix, symmetric=symmetric)
                    self.counts.reuses += 1
                    kept = True
                except ValueError:  # the kept set-up cannot serve it (e.g. a diagonal sign)
                    self.counts.rebuilds_failure += 1
                    self.solver = self._setup(matrix)
        else:
            kept = self.solver is not self._base
        x, report = self._run(rhs, tol, maxiter, x0)
        if kept and not report.converged:
            self.counts.rebuilds_failure += 1
            self.solver = self._setup(matrix)
            x, report = self._run(rhs, tol, maxiter, x0)
        decades = _decades(report.relative_residual)
        if self._rate is None:
            self._rate = report.iterations / max(decades, 0.1)
        elif kept and report.iterations > self.growth * self._rate * decades + self.slack:
            self._stale = True
        report_failure(report, on_failure)
        return x, report

    def _run(self, rhs, tol, maxiter, x0):
        x, report = self.solver.solve(rhs, tol=tol, maxiter=maxiter, x0=x0, on_failure="ignore")
        self.counts.iterations += report.iterations
        self.counts.solve_seconds += report.solve_time
        return x, report
