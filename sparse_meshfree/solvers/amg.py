"""pyamg as the preconditioner of a Krylov method: the default backend of the solver seam.

:class:`AMGSolver` picks pyamg settings from the
:func:`~sparse_meshfree.solvers.properties.matrix_properties` of a square
matrix, once per matrix, and solves for any number of right-hand sides:

* symmetric, diagonal of one sign: smoothed aggregation with symmetric
  settings as the preconditioner of conjugate gradients;
* otherwise: smoothed aggregation with ``symmetry="nonsymmetric"`` (restriction
  built from ``A^T``) as the right preconditioner of flexible GMRES, whose
  residual is the true residual.

Both use ``strength=("classical", {"theta": 0.25})``: a connection is strong
when it is at least a quarter of the largest in its row. The meshfree
stencils are wide (29 entries per row in 2D at ``delta = 1.52``, 61 at
2.2) with each off-diagonal a small fraction of the diagonal, so pyamg's
default ``symmetric`` strength either keeps every connection (``theta = 0``:
aggregates of a whole support, operator complexity 1.02, iterations growing
with the level) or none (``theta >= 0.15``). See ``docs/solvers.md``.

A matrix with a negative diagonal (``L`` itself rather than ``-L``) is solved
as ``(-A) x = -b``; the solution and the residuals are those of ``A x = b``.

Every solve returns a :class:`~sparse_meshfree.solvers.base.SolveReport`
(iterations, the relative residual history, times, the hierarchy). A solve that
does not reach ``tol`` has ``converged = False`` and, by default, emits a
:class:`~sparse_meshfree.solvers.base.ConvergenceWarning` (``on_failure="raise"``
raises :class:`~sparse_meshfree.solvers.base.ConvergenceError` instead).

Matrices AMG cannot solve are a ``ValueError`` before any setup: a zero row, a
zero diagonal entry, or a connected component whose rows all sum to zero (the
constants are in the null space: only mirror, symmetry or Neumann ghosts). A
symmetric matrix with a one-signed diagonal may still be indefinite (e.g.
``-Lap - c I``): when CG breaks down (``p.Ap <= 0``), ``method="auto"``
continues that solve with flexible GMRES on the same hierarchy, and the report
says so (the solver itself is unchanged: every solve starts with the method
chosen at set-up).
"""

from __future__ import annotations

import logging
import time
import warnings

import numpy as np
from scipy import linalg, sparse
from scipy.sparse import linalg as sla

from .base import (
    SolveReport,
    check_solve_arguments,
    relative_residual,
    report_failure,
    require_finite,
)
from .direct import direct_difference
from .properties import (
    SYMMETRY_TOL,
    as_square_csr,
    check_solvable,
    matrix_properties,
    same_shape_matrix,
)

__all__ = ["GMRES_RESTART", "STRENGTH", "AMGSolver"]

log = logging.getLogger(__name__)

#: Strength of connection used for both hierarchies (see the module docstring).
STRENGTH = ("classical", {"theta": 0.25})

#: Inner iterations of flexible GMRES before a restart (bounds its memory to
#: ``2 * restart`` vectors).
GMRES_RESTART = 40

_METHODS = ("auto", "cg", "gmres")


def _pyamg():
    """The pyamg module, imported on first use (0.3 s and 20 MB off ``import sparse_meshfree``)."""
    import pyamg

    return pyamg


class AMGSolver:
    """A pyamg hierarchy for one matrix, used as the preconditioner of a Krylov method.

    Parameters
    ----------
    matrix : (M, M) sparse matrix
    method : {"auto", "cg", "gmres"}, optional
        ``"auto"``: CG for a symmetric matrix with a one-signed diagonal,
        flexible GMRES otherwise (see the module docstring for the settings).

    Attributes
    ----------
    method : str
        The Krylov method chosen.
    properties : MatrixProperties
    hierarchy : pyamg.multilevel.MultilevelSolver
    setup_time : float

    Examples
    --------
    >>> import numpy as np
    >>> import pyamg
    >>> A = pyamg.gallery.poisson((30, 30), format="csr")
    >>> x, report = AMGSolver(A).solve(np.ones(900), tol=1e-8)
    >>> report.method, report.converged, report.relative_residual <= 1e-8
    ('cg+sa', True, True)
    """

    def __init__(self, matrix, *, method: str = "auto"):
        if not isinstance(method, str) or method not in _METHODS:
            raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
        a = as_square_csr("matrix", matrix)
        self.matrix = a
        t0 = time.perf_counter()
        self.properties = matrix_properties(a)
        requested = method
        if method == "auto":
            props = self.properties
            method = "cg" if props.symmetric and props.diagonal_sign != 0 else "gmres"
        if method == "cg" and self.properties.diagonal_sign == 0:
            raise ValueError("method='cg' needs a diagonal of one sign (a definite matrix); "
                             f"got {self.properties.summary()}")
        check_solvable(a, self.properties)
        self.method = method
        self._auto = requested == "auto"
        # Solve s A x = s b with s the sign of the diagonal (positive diagonal for AMG/CG).
        self._sign = -1.0 if self.properties.diagonal_sign < 0 else 1.0
        a_pos = a if self._sign > 0 else sparse.csr_array(-a)
        ones = np.ones((a.shape[0], 1))
        self._symmetric_hierarchy = method == "cg"
        if method == "cg":
            self.hierarchy = _pyamg().smoothed_aggregation_solver(
                a_pos, B=ones, symmetry="hermitian", strength=STRENGTH)
        else:
            self.hierarchy = _pyamg().smoothed_aggregation_solver(
                a_pos, B=ones, BH=ones.copy(), symmetry="nonsymmetric", strength=STRENGTH)
        self._a_pos = a_pos
        self.setup_time = time.perf_counter() - t0
        log.info("AMG setup (%s) in %.3f s: %d levels, operator complexity %.2f; %s",
                 self.method, self.setup_time, len(self.hierarchy.levels),
                 self.hierarchy.operator_complexity(), self.properties.summary())

    def with_matrix(self, matrix, *, symmetric: bool | None = None) -> AMGSolver:
        """A solver of a changed ``matrix`` that keeps this one's hierarchy (no new set-up).

        The solves run the Krylov method on ``matrix`` with this solver's V-cycle
        (built for :attr:`matrix`) as the preconditioner: cheap while the two
        matrices are close (a new conductivity, time step or Newton iterate);
        :class:`~sparse_meshfree.solvers.reuse.ReusingSolver` decides when to
        build a new hierarchy instead. Neither solver is changed.

        Parameters
        ----------
        matrix : (M, M) sparse matrix
            Same shape and diagonal sign as :attr:`matrix`. It is referenced,
            not copied; the hierarchy keeps referring to the set-up's matrix, so
            do not change that one's entries in place.
        symmetric : bool, optional
            Whether ``matrix`` is symmetric, if the caller knows (skips the
            check). A CG solver given a nonsymmetric matrix solves it with
            flexible GMRES on the same hierarchy.

        Returns
        -------
        AMGSolver
            ``setup_time`` 0; :attr:`hierarchy` shared with this solver.

        Examples
        --------
        >>> import numpy as np
        >>> import pyamg
        >>> from scipy import sparse
        >>> A = pyamg.gallery.poisson((30, 30), format="csr")
        >>> solver = AMGSolver(A)
        >>> shifted = solver.with_matrix(A + 0.5 * sparse.eye_array(900, format="csr"))
        >>> x, report = shifted.solve(np.ones(900))
        >>> report.converged, report.setup_time, shifted.hierarchy is solver.hierarchy
        (True, 0.0, True)
        """
        a, sign = same_shape_matrix(matrix, self.matrix)
        if sign != self.properties.diagonal_sign:
            raise ValueError(f"matrix has a diagonal of sign {sign:+d} where the hierarchy was "
                             f"built for sign {self.properties.diagonal_sign:+d}: build a new "
                             f"solver for it")
        method = self.method
        if method == "cg":
            if symmetric is None:
                norm = sla.norm(a)
                symmetric = norm == 0 or sla.norm(a - a.T) <= SYMMETRY_TOL * norm
            if not symmetric:
                method = "gmres"
        new = object.__new__(AMGSolver)
        new.__dict__.update(self.__dict__)
        new.matrix, new.method, new.setup_time = a, method, 0.0
        new._a_pos = a if self._sign > 0 else sparse.csr_array(-a)
        return new

    @property
    def label(self) -> str:
        """Name of the method chosen at set-up, as reports give it."""
        return self._label(self.method)

    def _label(self, method: str) -> str:
        if method == "cg":
            return "cg+sa"
        return "fgmres+sa" if self._symmetric_hierarchy else "fgmres+sa-nonsymmetric"

    def solve(self, rhs, *, tol: float = 1e-8, maxiter: int = 200, x0=None,
              cross_check: bool = False, on_failure: str = "warn"):
        """Solve ``A x = rhs`` to ``||rhs - A x|| <= tol ||rhs||``; the solver is not changed.

        Parameters
        ----------
        rhs : (M,) float array
        tol : float, optional
            Relative residual to reach.
        maxiter : int, optional
            Most Krylov iterations.
        x0 : (M,) float array, optional
            Initial guess (default zero).
        cross_check : bool, optional
            Also solve directly (SuperLU) and report the relative difference;
            costs a sparse factorisation, meant for small systems.
        on_failure : {"warn", "raise", "ignore"}, optional
            What a solve that does not reach ``tol`` does besides setting
            ``report.converged = False``: emit a ``ConvergenceWarning``, raise
            ``ConvergenceError``, or nothing.

        Returns
        -------
        x : (M,) float array
        report : SolveReport

        Raises
        ------
        ConvergenceError
            If the solution is not finite (whatever ``on_failure`` says), or with
            ``on_failure="raise"`` if it does not reach ``tol``.
        """
        n = self.matrix.shape[0]
        b, tol, maxiter, x = check_solve_arguments(n, rhs, tol, maxiter, x0, on_failure)
        t0 = time.perf_counter()
        norm_b = float(np.linalg.norm(b))
        bs = self._sign * b
        method = self.method
        history: list[float] = []
        done = 0
        indefinite = None  # iteration at which CG broke down on an indefinite system
        # Restart from the current iterate if the Krylov method's own residual
        # (recursive in CG) says "converged" but the recomputed one does not.
        for _ in range(3):
            res: list[float] = []
            x, info = self._krylov(method, bs, x, tol, maxiter - done, res)
            history.extend(res if not history else res[1:])
            done = len(history) - 1
            rel = relative_residual(self.matrix, x, b, norm_b)
            if info < 0 and method == "cg":  # p.Ap <= 0: not positive definite
                indefinite = done
                if not self._auto:
                    break
                log.warning("CG broke down after %d iterations: the matrix (or its AMG "
                            "preconditioner) is indefinite; continuing with flexible GMRES",
                            done)
                method = "gmres"
                continue
            if not np.isfinite(rel) or rel <= tol or done >= maxiter:
                break
        solve_time = time.perf_counter() - t0
        residuals = np.asarray(history) / (norm_b if norm_b > 0 else 1.0)
        converged = bool(np.isfinite(rel) and rel <= tol)
        diff = direct_difference(self.matrix, x, b) if cross_check else None
        if converged:
            message = f"reached tol {tol:.0e} in {done} iterations"
        elif not np.isfinite(rel):
            message = f"diverged: non-finite residual after {done} iterations"
        else:
            message = (f"did not converge: relative residual {rel:.2e} > tol {tol:.0e} after "
                       f"{done} iterations (maxiter {maxiter})")
        if indefinite is not None:
            message += (f"; CG broke down after {indefinite} iterations: the matrix (or its "
                        f"AMG preconditioner) is not positive definite" +
                        ("" if method == "cg" else ", continued with flexible GMRES") +
                        ("" if converged else "; AMG is not reliable for indefinite systems "
                         "(e.g. a shifted Laplacian): use method='direct'"))
        report = SolveReport(self._label(method), converged, done, residuals, float(rel), tol,
                             self.setup_time, solve_time, len(self.hierarchy.levels),
                             float(self.hierarchy.operator_complexity()), diff, message)
        log.info("%s", report)
        require_finite(x, report)
        report_failure(report, on_failure)
        return x, report

    def _krylov(self, method, b, x0, tol, maxiter, residuals):
        """Run ``method`` (``"cg"`` or ``"gmres"``); returns ``x`` and pyamg's ``info``.

        ``info`` is -1 at a CG breakdown.
        """
        if maxiter < 1:
            residuals.append(float(np.linalg.norm(b - self._a_pos @ x0)))
            return x0, 0
        m = self.hierarchy.aspreconditioner(cycle="V")
        n = self._a_pos.shape[0]
        # pyamg warns about a CG breakdown (reported here through info and the
        # SolveReport) and about ill-conditioned Hessenberg solves of a stagnating
        # GMRES (reported as non-convergence): keep those out of the caller's output
        # (pyamg's Krylov functions force their own warnings to "always": record them)
        with warnings.catch_warnings(record=True) as caught:
            if method == "cg":
                x, info = _pyamg().krylov.cg(self._a_pos, b, x0=x0, tol=tol, maxiter=maxiter, M=m,
                                          residuals=residuals)
            else:
                restart = max(1, min(GMRES_RESTART, maxiter, n))  # restart <= n: no warning
                outer = -(-maxiter // restart)
                x, info = _pyamg().krylov.fgmres(self._a_pos, b, x0=x0, tol=tol, restart=restart,
                                              maxiter=outer, M=m, residuals=residuals)
        for w in caught:
            noise = issubclass(w.category, linalg.LinAlgWarning) or \
                str(w.message).strip().startswith(("Indefinite matrix", "Indefinite precond"))
            if not noise:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return np.asarray(x, dtype=float), int(info)
