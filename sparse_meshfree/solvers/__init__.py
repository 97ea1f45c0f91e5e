"""Solvers layer: boundary conditions on assembled matrices, and the solver seam.

* :mod:`~sparse_meshfree.solvers.boundary`: ghost-particle rules folded into an
  assembled ``(M, N)`` operator as one column map, giving a square system;
* :mod:`~sparse_meshfree.solvers.base`: the solver protocol, its
  :class:`SolveReport`, and the registry of backends by name
  (:func:`make_solver`);
* :mod:`~sparse_meshfree.solvers.properties`: what a solver needs to know about a
  matrix (symmetry, signs, dominance);
* backends: :mod:`~sparse_meshfree.solvers.amg` (pyamg, the default),
  :mod:`~sparse_meshfree.solvers.direct` (SuperLU),
  :mod:`~sparse_meshfree.solvers.petsc` (PETSc KSP with GAMG or hypre; petsc4py is
  imported only when it is used);
* :func:`solve`: one call from ``A, b`` to ``x, report``;
* time-dependent and nonlinear heat: :mod:`~sparse_meshfree.solvers.coefficients`
  (``lambda(u, x, t)``, ``q(u, x, t)``), :mod:`~sparse_meshfree.solvers.heat` (the
  semi-discrete equation and its stage matrices), :mod:`~sparse_meshfree.solvers.folding`
  (in-place folds by the column map), :mod:`~sparse_meshfree.solvers.schemes`,
  :mod:`~sparse_meshfree.solvers.nonlinear` (Picard, Newton),
  :mod:`~sparse_meshfree.solvers.reuse` (one set-up across changing matrices) and
  :func:`integrate` (:mod:`~sparse_meshfree.solvers.transient`).

This layer imports the core only; nothing in the core imports it.
"""

from .amg import GMRES_RESTART, STRENGTH, AMGSolver
from .base import (
    BACKENDS,
    ConvergenceError,
    ConvergenceWarning,
    Solver,
    SolveReport,
    backend_names,
    make_solver,
    register_backend,
)
from .blackbox import solve
from .boundary import BoundaryConditions, ColumnMap, mirror_images
from .coefficients import Coefficient
from .direct import DirectSolver, direct_solve
from .folding import FoldPlan
from .heat import HeatState, HeatSystem
from .nonlinear import NonlinearReport, solve_stage
from .petsc import PETScSolver
from .properties import SYMMETRY_TOL, ZERO_ROW_SUM, MatrixProperties, matrix_properties
from .reuse import ReuseCounts, ReusingSolver
from .schemes import SCHEMES
from .transient import NonlinearConvergenceError, TransientReport, TransientResult, integrate

__all__ = [
    "BACKENDS",
    "GMRES_RESTART",
    "SCHEMES",
    "STRENGTH",
    "SYMMETRY_TOL",
    "ZERO_ROW_SUM",
    "AMGSolver",
    "BoundaryConditions",
    "Coefficient",
    "ColumnMap",
    "ConvergenceError",
    "ConvergenceWarning",
    "DirectSolver",
    "FoldPlan",
    "HeatState",
    "HeatSystem",
    "MatrixProperties",
    "NonlinearConvergenceError",
    "NonlinearReport",
    "PETScSolver",
    "ReuseCounts",
    "ReusingSolver",
    "SolveReport",
    "Solver",
    "TransientReport",
    "TransientResult",
    "backend_names",
    "direct_solve",
    "integrate",
    "make_solver",
    "matrix_properties",
    "mirror_images",
    "register_backend",
    "solve",
    "solve_stage",
]
