"""PETSc KSP behind the solver seam: CG + GAMG or hypre BoomerAMG, GMRES for nonsymmetric.

:class:`PETScSolver` takes a scipy sparse matrix (solved in one process) or a
``petsc4py.PETSc.Mat`` (an MPIAIJ matrix spread over ranks, e.g. from
:class:`~sparse_meshfree.distributed.DistributedOperators`) and returns the same
:class:`~sparse_meshfree.solvers.base.SolveReport` as the pyamg backend:

* symmetric, diagonal of one sign: conjugate gradients, preconditioned by
  GAMG (PETSc's smoothed aggregation) or hypre's BoomerAMG (classical AMG);
* otherwise (the radial matrices of Eq. 11): restarted GMRES (restart 40),
  right-preconditioned, so its residual is the true one.

The tolerance is on the unpreconditioned relative residual
``||b - A x|| / ||b||``, recomputed from ``x`` at the end, as for the pyamg
backend. A negative diagonal (``L`` rather than ``-L``) is solved as
``(-A) x = -b``. PETSc options of the KSP and PC go through ``options``
(e.g. ``{"pc_gamg_threshold": 0.02}``), under a prefix of their own.

petsc4py is not a dependency (PyPI has no PETSc wheels): it is imported when
a solver is built, and its absence is a one-line :class:`ImportError` naming
how to get it (``bash tools/mpi.sh setup``). :func:`petsc_module` and
:func:`mpi_module` are those lazy imports, shared with
:mod:`sparse_meshfree.distributed`.
"""

from __future__ import annotations

import importlib
import itertools
import sys
import time

import numpy as np
from scipy import sparse

from .amg import GMRES_RESTART
from .base import SolveReport, check_solve_arguments, report_failure
from .properties import as_square_csr, check_solvable, matrix_properties, same_shape_matrix

__all__ = ["HOW_TO_INSTALL", "PRECONDITIONERS", "PETScSolver", "missing", "mpi_module",
           "petsc_module", "to_petsc"]

#: Where the MPI/PETSc environment comes from (``tools/mpi.sh``, ``docs/scale-out.md``).
HOW_TO_INSTALL = ("Debian's python3-petsc4py and python3-mpi4py for /usr/bin/python3: run "
                  "'bash tools/mpi.sh setup' and use .venv-mpi/ (docs/scale-out.md)")

#: Preconditioners by name: the PETSc PC type and its options. GAMG squares the graph of
#: the first level by default, which on the wide meshfree stencils (29-229 entries a row)
#: leaves two levels of complexity 1.01 and twice the iterations: without it, 11 CG
#: iterations instead of 19 on the 2D Poisson matrix of 65,536 rows (docs/scale-out.md).
PRECONDITIONERS = {
    "gamg": ("gamg", {"pc_gamg_square_graph": 0}),
    "hypre": ("hypre", {"pc_hypre_type": "boomeramg"}),
    "jacobi": ("jacobi", {}),
}

_COUNTER = itertools.count()


def missing() -> str | None:
    """Why MPI/PETSc cannot be used here (one line), or None when they can."""
    for name in ("mpi4py", "petsc4py"):
        try:
            __import__(name)
        except ImportError as exc:
            return f"{name} is not importable ({exc}); install {HOW_TO_INSTALL}"
    return None


def _import(package: str, module: str):
    """``package.module`` imported; ImportError with the install hint when it is missing."""
    try:
        top = importlib.import_module(package)
    except ImportError as exc:
        raise ImportError(f"sparse_meshfree needs {package} here ({exc}); install "
                          f"{HOW_TO_INSTALL}") from None
    if package == "petsc4py" and "petsc4py.PETSc" not in sys.modules:
        top.init()
    return importlib.import_module(f"{package}.{module}")


def mpi_module():
    """``mpi4py.MPI``; ImportError with the install hint when it is missing."""
    return _import("mpi4py", "MPI")


def petsc_module():
    """``petsc4py.PETSc``, initialised; ImportError with the install hint when it is missing."""
    return _import("petsc4py", "PETSc")


def _diagonal_signs(PETSc, mat) -> tuple[float, float]:
    """(min, max) of the diagonal over every rank."""
    diag = mat.getDiagonal()
    lo, hi = diag.min()[1], diag.max()[1]
    diag.destroy()
    return float(lo), float(hi)


class PETScSolver:
    """A PETSc KSP for one matrix (the set-up runs here; a solve changes nothing).

    Parameters
    ----------
    matrix : (M, M) sparse matrix or petsc4py.PETSc.Mat
        A scipy matrix is solved in this process (``PETSc.COMM_SELF``); a PETSc
        matrix on its own communicator (any number of ranks).
    krylov : {"auto", "cg", "gmres"}, optional
        ``"auto"``: CG for a symmetric matrix with a one-signed diagonal, GMRES
        otherwise.
    preconditioner : {"gamg", "hypre", "jacobi"}, optional
        GAMG (PETSc's smoothed aggregation) or hypre BoomerAMG.
    options : dict, optional
        PETSc options (without the leading ``-``) for this solver's KSP/PC.

    Attributes
    ----------
    matrix : the matrix given
    method : str
        The Krylov method chosen.
    label : str
        ``"<krylov>+<preconditioner>"`` as reports give it.
    setup_time : float
    ksp : petsc4py.PETSc.KSP

    Examples
    --------
    Needs petsc4py (not run as a doctest)::

        from scipy import sparse
        A = sparse.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(50, 50)).tocsr()
        x, report = PETScSolver(A, preconditioner="hypre").solve(np.ones(50), tol=1e-10)
        report.method, report.converged          # ('cg+hypre', True)
    """

    def __init__(self, matrix, *, krylov: str = "auto", preconditioner: str = "gamg",
                 options: dict | None = None):
        if not isinstance(krylov, str) or krylov not in ("auto", "cg", "gmres"):
            raise ValueError(f"krylov must be 'auto', 'cg' or 'gmres', got {krylov!r}")
        method = krylov
        if preconditioner not in PRECONDITIONERS:
            raise ValueError(f"preconditioner must be one of {list(PRECONDITIONERS)}, got "
                             f"{preconditioner!r}")
        PETSc = petsc_module()
        self.matrix = matrix
        t0 = time.perf_counter()
        if isinstance(matrix, PETSc.Mat):
            rows, cols = matrix.getSize()
            if rows != cols:
                raise ValueError(f"matrix must be square, got global size {(rows, cols)}")
            self._serial = False
            mat = matrix
            lo, hi = _diagonal_signs(PETSc, mat)
            sign = 1 if lo > 0 else -1 if hi < 0 else 0
            symmetric = bool(mat.isSymmetric(1e-10 * max(abs(lo), abs(hi), 1e-300)))
        else:
            a = as_square_csr("matrix", matrix)
            props = matrix_properties(a)
            check_solvable(a, props)
            self._serial = True
            sign, symmetric = props.diagonal_sign, props.symmetric
            mat = to_petsc(a)
        if method == "auto":
            method = "cg" if symmetric and sign != 0 else "gmres"
        if method == "cg" and sign == 0:
            raise ValueError("krylov='cg' needs a diagonal of one sign (a definite matrix)")
        self.method, self.preconditioner = method, preconditioner
        self._sign = -1.0 if sign < 0 else 1.0
        if self._sign < 0:
            mat = mat.copy()
            mat.scale(-1.0)
        self._mat = mat
        self._pmat = mat  # the matrix the preconditioner was built from
        self._sign_known = sign
        self._options = dict(options or {})
        self.ksp = self._ksp(PETSc, mat, method, preconditioner, self._options)
        self.ksp.setUp()
        self.setup_time = time.perf_counter() - t0

    def with_matrix(self, matrix, *, symmetric: bool | None = None) -> PETScSolver:
        """A solver of a changed ``matrix`` that keeps this one's preconditioner (no new set-up).

        The new solver runs its Krylov method on ``matrix`` with the preconditioner
        built for :attr:`matrix` (PETSc's ``KSPSetOperators(ksp, A_new, P_old)`` with
        the preconditioner reused): cheap while the matrices are close (a new
        conductivity, time step or Newton iterate). The two solvers share the PC; each
        solve sets its own operators, so neither changes the other's results.

        Parameters
        ----------
        matrix : (M, M) sparse matrix or petsc4py.PETSc.Mat
            The same kind, shape and diagonal sign as :attr:`matrix` (a PETSc matrix
            on the same communicator). Referenced, not copied.
        symmetric : bool, optional
            Whether ``matrix`` is symmetric, if known (skips the check): a CG solver
            given a nonsymmetric matrix solves it with GMRES.

        Returns
        -------
        PETScSolver
            ``setup_time`` 0.
        """
        PETSc = petsc_module()
        if self._serial:
            if isinstance(matrix, PETSc.Mat):
                raise TypeError("matrix must be a scipy sparse matrix, as the set-up's")
            a, sign = same_shape_matrix(matrix, self.matrix)
            if symmetric is None:
                symmetric = matrix_properties(a).symmetric
            mat = to_petsc(a)
        else:
            if not isinstance(matrix, PETSc.Mat):
                raise TypeError(f"matrix must be a petsc4py.PETSc.Mat, as the set-up's, got "
                                f"{type(matrix).__name__}")
            if matrix.getSize() != self.matrix.getSize():
                raise ValueError(f"matrix must have the global size of the set-up's matrix, "
                                 f"{self.matrix.getSize()}, got {matrix.getSize()}")
            lo, hi = _diagonal_signs(PETSc, matrix)
            sign = 1 if lo > 0 else -1 if hi < 0 else 0
            if symmetric is None:
                symmetric = bool(matrix.isSymmetric(1e-10 * max(abs(lo), abs(hi), 1e-300)))
            mat = matrix
        if sign != self._sign_known:
            raise ValueError(f"matrix has a diagonal of sign {sign:+d} where the preconditioner "
                             f"was built for sign {self._sign_known:+d}: build a new solver")
        if self._sign < 0:
            mat = mat.copy()
            mat.scale(-1.0)
        method = self.method if symmetric or self.method == "gmres" else "gmres"
        new = object.__new__(PETScSolver)
        new.__dict__.update(self.__dict__)
        new.matrix, new._mat, new.method = matrix, mat, method
        ksp = PETSc.KSP().create(comm=mat.getComm())
        ksp.setType(method)
        if method == "gmres":
            ksp.setGMRESRestart(GMRES_RESTART)
            ksp.setPCSide(PETSc.PC.Side.RIGHT)
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        ksp.setPC(self.ksp.getPC())
        new.ksp = ksp
        new.setup_time = 0.0
        return new

    @property
    def label(self) -> str:
        """``"cg+gamg"``, ``"gmres+hypre"``, ..."""
        return f"{self.method}+{self.preconditioner}"

    @staticmethod
    def _ksp(PETSc, mat, method, preconditioner, options):
        ksp = PETSc.KSP().create(comm=mat.getComm())
        prefix = f"sparse_meshfree_{next(_COUNTER)}_"
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(mat)
        ksp.setType(method)
        if method == "gmres":
            ksp.setGMRESRestart(GMRES_RESTART)
            ksp.setPCSide(PETSc.PC.Side.RIGHT)  # the unpreconditioned residual
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        pc_type, pc_options = PRECONDITIONERS[preconditioner]
        ksp.getPC().setType(pc_type)
        db = PETSc.Options()
        for key, value in {**pc_options, **options}.items():
            db[prefix + key] = value
        ksp.setFromOptions()
        for key in {**pc_options, **options}:
            del db[prefix + key]
        return ksp

    def solve(self, rhs, *, tol: float = 1e-8, maxiter: int = 200, x0=None,
              on_failure: str = "warn"):
        """Solve ``A x = rhs`` to ``||rhs - A x|| <= tol ||rhs||``.

        Parameters
        ----------
        rhs : (M,) float array or petsc4py.PETSc.Vec
            For a distributed matrix: a Vec of its row layout, or this rank's
            part of one as an array.
        tol : float, optional
        maxiter : int, optional
        x0 : same kind as ``rhs``, optional
            Initial guess (default zero).
        on_failure : {"warn", "raise", "ignore"}, optional

        Returns
        -------
        x : (M,) float array, or petsc4py.PETSc.Vec when ``rhs`` is a Vec
            For a distributed matrix given an array: this rank's part.
        report : SolveReport
        """
        PETSc = petsc_module()
        as_vec = isinstance(rhs, PETSc.Vec)
        n_local = self._mat.getLocalSize()[0]
        if as_vec:
            b_arr = rhs.getArray(readonly=True)
            x_arr = None if x0 is None else x0.getArray(readonly=True)
        else:
            b_arr, x_arr = rhs, x0
        b_arr, tol, maxiter, x_arr = check_solve_arguments(n_local, b_arr, tol, maxiter, x_arr,
                                                          on_failure)
        # the operators of this solver (the PC may be shared with a with_matrix solver):
        # the preconditioner is rebuilt only when its own matrix changed, never for A
        self.ksp.setOperators(self._mat, self._pmat)
        self.ksp.getPC().setReusePreconditioner(self._mat is not self._pmat)
        x, b = self._mat.createVecs()
        b.setArray(self._sign * b_arr)
        x.setArray(x_arr)
        self.ksp.setInitialGuessNonzero(x0 is not None)
        self.ksp.setTolerances(rtol=tol, atol=0.0, max_it=maxiter)
        self.ksp.setConvergenceHistory(length=maxiter + 1, reset=True)
        t0 = time.perf_counter()
        self.ksp.solve(b, x)
        solve_time = time.perf_counter() - t0
        history = np.array(self.ksp.getConvergenceHistory(), dtype=float)
        iterations = int(self.ksp.getIterationNumber())
        reason = int(self.ksp.getConvergedReason())
        # the relative residual recomputed from x, as every backend reports it
        r = b.duplicate()
        self._mat.mult(x, r)
        r.aypx(-1.0, b)
        norm_b = b.norm()
        rel = r.norm() / norm_b if norm_b > 0 else r.norm()
        residuals = history / (norm_b if norm_b > 0 else 1.0)
        converged = bool(np.isfinite(rel) and rel <= tol)
        if converged:
            message = f"reached tol {tol:.0e} in {iterations} iterations"
        else:
            message = (f"did not converge: relative residual {rel:.2e} > tol {tol:.0e} after "
                       f"{iterations} iterations (maxiter {maxiter}, KSP reason {reason})")
        levels, complexity = self._hierarchy(PETSc)
        report = SolveReport(self.label, converged, iterations, residuals, float(rel), tol,
                             self.setup_time, solve_time, levels, complexity, None, message)
        report_failure(report, on_failure)
        for v in (b, r):
            v.destroy()
        if as_vec:
            return x, report
        out = np.array(x.getArray(readonly=True))
        x.destroy()
        return out, report

    def _hierarchy(self, PETSc) -> tuple[int | None, float | None]:
        """GAMG's levels and operator complexity (sum of every level's nonzeros over A's)."""
        pc = self.ksp.getPC()
        if pc.getType() != "gamg":
            return None, None
        levels = int(pc.getMGLevels())
        info = PETSc.Mat.InfoType.GLOBAL_SUM
        nnz = [pc.getMGSmoother(k).getOperators()[0].getInfo(info)["nz_used"]
               for k in range(levels)]
        return levels, float(sum(nnz) / nnz[-1])


def to_petsc(matrix, comm=None):
    """A scipy sparse matrix as a sequential PETSc AIJ matrix (one process).

    Parameters
    ----------
    matrix : (R, C) sparse matrix
    comm : petsc4py.PETSc.Comm, optional
        Default ``PETSc.COMM_SELF``.

    Returns
    -------
    petsc4py.PETSc.Mat
    """
    PETSc = petsc_module()
    a = sparse.csr_array(matrix)
    mat = PETSc.Mat().createAIJ(size=a.shape, csr=(
        a.indptr.astype(PETSc.IntType), a.indices.astype(PETSc.IntType), a.data),
        comm=comm or PETSc.COMM_SELF)
    mat.assemble()
    return mat
