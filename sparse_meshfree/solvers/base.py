"""The solver seam: one protocol, one report, and a registry of backends by name.

A *solver* is an object built from one square matrix (the set-up: an AMG
hierarchy, a factorisation, a PETSc KSP) whose ``solve(rhs, ...)`` returns the
solution and a :class:`SolveReport`; a solve changes nothing in the solver,
so one set-up serves any number of right-hand sides. Backends are found by
name through :func:`make_solver`:

=============== ==========================================================
``auto``        pyamg smoothed aggregation, CG or flexible GMRES chosen from
                the matrix (:class:`~sparse_meshfree.solvers.amg.AMGSolver`)
``cg``          pyamg smoothed aggregation + conjugate gradients
``gmres``       pyamg nonsymmetric smoothed aggregation + flexible GMRES
``direct``      SuperLU (:class:`~sparse_meshfree.solvers.direct.DirectSolver`)
``petsc``       PETSc KSP: CG + GAMG or GMRES + GAMG chosen from the matrix
                (:class:`~sparse_meshfree.solvers.petsc.PETScSolver`; needs
                petsc4py, and takes distributed ``PETSc.Mat`` matrices too)
``petsc-hypre`` the same with hypre BoomerAMG
=============== ==========================================================

A new backend is one module defining a class with this protocol, and one
entry in :data:`BACKENDS` (or a :func:`register_backend` call).

A backend whose set-up can serve a changed matrix (a preconditioner kept across
the iterations and steps of a time-dependent or nonlinear solve) also defines
``with_matrix(matrix, *, symmetric=None) -> Solver``: a solver of ``matrix``
that keeps this solver's set-up (its ``setup_time`` 0, neither solver changed);
the pyamg backend keeps its hierarchy as the preconditioner of the Krylov
method on the new matrix (a PETSc backend: ``KSPSetOperators(ksp, A_new,
P_old)``). :class:`~sparse_meshfree.solvers.reuse.ReusingSolver` uses it and
decides when to set up anew; backends without it are set up for every new
matrix.
"""

from __future__ import annotations

import importlib
import warnings
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..validation import as_float_array, positive_scalar

__all__ = ["BACKENDS", "ON_FAILURE", "ConvergenceError", "ConvergenceWarning", "SolveReport",
           "Solver", "backend_names", "check_solve_arguments", "make_solver", "register_backend",
           "relative_residual", "report_failure", "require_finite"]

#: What a solve that does not reach its tolerance does: warn, raise or nothing.
ON_FAILURE = ("warn", "raise", "ignore")


class ConvergenceWarning(UserWarning):
    """A Krylov solve stopped before reaching its tolerance."""


class ConvergenceError(RuntimeError):
    """A Krylov solve stopped before reaching its tolerance (``on_failure="raise"``).

    Attributes
    ----------
    report : SolveReport
    """

    def __init__(self, message: str, report: SolveReport):
        super().__init__(message)
        self.report = report


@dataclass(frozen=True)
class SolveReport:
    """What one solve did.

    Attributes
    ----------
    method : str
        ``"cg+sa"``, ``"fgmres+sa-nonsymmetric"`` or ``"direct"``.
    converged : bool
        The final relative residual ``||b - A x|| / ||b||`` is at most ``tol``.
    iterations : int
        Krylov iterations (0 for a direct solve).
    residuals : (iterations + 1,) float array
        Relative residual history, from the initial guess on (as the Krylov
        method measures it: for CG and flexible GMRES the unpreconditioned residual).
    relative_residual : float
        ``||b - A x|| / ||b||`` recomputed from the returned ``x``.
    tol : float
    setup_time, solve_time : float
        Seconds for the hierarchy (or factorisation) and for this solve.
    levels : int or None
        AMG levels.
    operator_complexity : float or None
        Sum of the nonzeros of every level over those of ``A``.
    direct_difference : float or None
        ``||x - x_direct|| / ||x_direct||`` when cross-checked with a direct solve.
    message : str
    """

    method: str
    converged: bool
    iterations: int
    residuals: np.ndarray = field(repr=False)
    relative_residual: float
    tol: float
    setup_time: float
    solve_time: float
    levels: int | None = None
    operator_complexity: float | None = None
    direct_difference: float | None = None
    message: str = ""

    def __str__(self) -> str:
        status = "converged" if self.converged else "NOT CONVERGED"
        if self.method == "direct":
            return (f"direct: {status} ({self.message}), relative residual "
                    f"{self.relative_residual:.2e} (tol {self.tol:.0e}), factorisation "
                    f"{self.setup_time:.3f} s, solve {self.solve_time:.3f} s")
        amg = "" if self.levels is None else \
            f", {self.levels} levels, complexity {self.operator_complexity:.2f}"
        check = "" if self.direct_difference is None else \
            f", |x - x_direct|/|x_direct| = {self.direct_difference:.1e}"
        return (f"{self.method}: {status} in {self.iterations} iterations, relative residual "
                f"{self.relative_residual:.2e} (tol {self.tol:.0e}), setup {self.setup_time:.3f} s,"
                f" solve {self.solve_time:.3f} s{amg}{check}")


def relative_residual(a, x, b, norm_b) -> float:
    """``||b - A x|| / norm_b`` (the absolute residual when ``norm_b`` is 0)."""
    r = float(np.linalg.norm(b - a @ x))
    return r / norm_b if norm_b > 0 else r


class Solver(Protocol):
    """A solver of ``A x = b`` for one matrix ``A``.

    Attributes
    ----------
    matrix : (M, M) csr_array
        The matrix it was built for.
    setup_time : float
        Seconds the set-up took.

    Notes
    -----
    Optional: ``with_matrix(matrix, *, symmetric=None) -> Solver``, a solver of
    a changed matrix of the same shape that reuses this set-up (see the module
    docstring).
    """

    matrix: object
    setup_time: float

    def solve(self, rhs, *, tol: float = 1e-8, maxiter: int = 200, x0=None,
              on_failure: str = "warn") -> tuple[np.ndarray, SolveReport]:
        """Solve ``A x = rhs`` to ``||rhs - A x|| <= tol ||rhs||``; changes no state.

        Returns
        -------
        x : (M,) float array
        report : SolveReport
        """
        ...  # pragma: no cover - protocol


def check_solve_arguments(n: int, rhs, tol, maxiter, x0, on_failure):
    """Validate the arguments of ``Solver.solve`` for an ``(n, n)`` matrix.

    Returns
    -------
    rhs : (n,) float array
    tol : float
    maxiter : int
    x0 : (n,) float array
        A fresh copy (zeros if ``x0`` is None).

    Raises
    ------
    ValueError
        For a malformed argument, or a right-hand side whose norm overflows float64
        (its solve could only end in NaNs).
    """
    b = as_float_array("rhs", rhs, ndim=1, shape=(n,))
    with np.errstate(over="ignore"):
        norm = float(np.linalg.norm(b))
    if not np.isfinite(norm):
        raise ValueError(f"rhs: its norm overflows float64 (entries up to "
                         f"{float(np.abs(b).max()):.3g}); rescale the problem (divide rhs by its "
                         f"largest entry and multiply the solution by it)")
    tol = positive_scalar("tol", tol)
    if isinstance(maxiter, bool) or not isinstance(maxiter, (int, np.integer)) or maxiter < 1:
        raise ValueError(f"maxiter must be a positive integer, got {maxiter!r}")
    if not isinstance(on_failure, str) or on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure must be one of {ON_FAILURE}, got {on_failure!r}")
    x = np.zeros(n) if x0 is None else as_float_array("x0", x0, ndim=1, shape=(n,)).copy()
    return b, tol, int(maxiter), x


def report_failure(report: SolveReport, on_failure: str, *, stacklevel: int = 3) -> None:
    """Apply the ``on_failure`` policy to a report that did not converge."""
    if report.converged:
        return
    text = f"{report.method} {report.message}"
    if on_failure == "raise":
        raise ConvergenceError(text, report)
    if on_failure == "warn":
        warnings.warn(text, ConvergenceWarning, stacklevel=stacklevel)


def require_finite(x: np.ndarray, report: SolveReport) -> None:
    """Raise :class:`ConvergenceError` if the solution is not finite, whatever ``on_failure``.

    A solution with NaN or Inf entries is never returned as a result.

    Parameters
    ----------
    x : (M,) float array
    report : SolveReport
    """
    bad = ~np.isfinite(x)
    if bad.any():
        raise ConvergenceError(
            f"{report.method}: the solution is not finite ({int(bad.sum())} of {x.size} entries "
            f"are NaN or Inf): the iteration overflowed float64; rescale the problem or check "
            f"the matrix", report)


#: Backends by name: ``(module of sparse_meshfree.solvers, class, keyword defaults)``,
#: imported on first use (an optional dependency is needed only when it is asked for).
BACKENDS: dict[str, tuple[str, str, dict]] = {
    "auto": ("amg", "AMGSolver", {"method": "auto"}),
    "cg": ("amg", "AMGSolver", {"method": "cg"}),
    "gmres": ("amg", "AMGSolver", {"method": "gmres"}),
    "direct": ("direct", "DirectSolver", {}),
    "petsc": ("petsc", "PETScSolver", {"preconditioner": "gamg"}),
    "petsc-hypre": ("petsc", "PETScSolver", {"preconditioner": "hypre"}),
}

_REGISTERED: dict = {}


def register_backend(name: str, factory) -> None:
    """Make ``factory(matrix, **options)`` (returning a :class:`Solver`) the backend ``name``.

    Parameters
    ----------
    name : str
    factory : callable
    """
    if not isinstance(name, str) or not name or not callable(factory):
        raise TypeError(f"register_backend needs a name and a callable, got {name!r}, "
                        f"{factory!r}")
    _REGISTERED[name] = factory


def backend_names() -> tuple[str, ...]:
    """Names :func:`make_solver` accepts."""
    return tuple(dict.fromkeys([*BACKENDS, *_REGISTERED]))


def make_solver(matrix, method: str = "auto", **options) -> Solver:
    """Build the solver ``method`` for ``matrix`` (the set-up runs here).

    Parameters
    ----------
    matrix : (M, M) sparse matrix
    method : str, optional
        A backend name (:func:`backend_names`).
    **options
        Keywords of the backend's class.

    Returns
    -------
    Solver

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import sparse
    >>> A = sparse.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(20, 20)).tocsr()
    >>> solver = make_solver(A, "direct")
    >>> x, report = solver.solve(np.ones(20))
    >>> report.method, report.converged
    ('direct', True)
    """
    if isinstance(method, str) and method in _REGISTERED:
        return _REGISTERED[method](matrix, **options)
    if not isinstance(method, str) or method not in BACKENDS:
        raise ValueError(f"method must be one of {list(backend_names())}, got {method!r}")
    module, cls, defaults = BACKENDS[method]
    factory = getattr(importlib.import_module(f"{__package__}.{module}"), cls)
    return factory(matrix, **{**defaults, **options})
