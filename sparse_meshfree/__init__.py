"""sparse_meshfree: meshfree (SPH/RKPM) derivative operators as scipy.sparse matrices.

The kernel estimates of Ma & Zhao (J. Appl. Comput. Mech. 4(3), 2018) for the
function (Eq. 4), gradient (5), curl (6), divergence (7), Laplacian (8) and
dissipation ``div(lambda grad phi)`` (9), in Cartesian (1D/2D/3D),
cylindrical (1D r, 2D r-z) and spherical (1D r) coordinates, assembled once
into CSR so that evaluating one is a matrix-vector product.

The package is layered; imports point one way only (core <- solvers <-
paper, scenes <- cli, bench):

* the core, the modules of this package: particles (boxes: :func:`lattice`;
  any domain at any spacing: :func:`fill` and the domains of
  :mod:`sparse_meshfree.geometry`) -> neighbours -> kernel values per pair and
  their corrections -> operator matrices (:class:`Operators`, each operator
  declared once in ``registry``);
* :mod:`sparse_meshfree.solvers`: boundary conditions on the assembled
  matrices and the solver seam (:func:`solve`, :func:`make_solver`; pyamg and
  SuperLU backends);
* :mod:`sparse_meshfree.paper`: the paper's tables reproduced;
* :mod:`sparse_meshfree.scenes`: TOML scene files;
* ``sparse_meshfree.cli`` (the ``sparse-meshfree`` command) and
  ``sparse_meshfree.bench`` (the benchmarks).

The module paths of 0.1.0 that moved (``sparse_meshfree.boundary``,
``sparse_meshfree.solve``, ``sparse_meshfree.scene``, ...) still import, with a
``DeprecationWarning`` naming the new home; ``sparse_meshfree.solve`` is now
the one-call solve function.
"""

from . import _moved
from .clouds import jittered_lattice
from .convergence import (
    convergence_slope,
    error_norm,
    max_magnitude,
    observed_orders,
    relative_error,
)
from .coordinates import CoordinateSystem, get_coordinate_system
from .correction import (
    Correction,
    FirstOrder,
    HighOrder,
    NoCorrection,
    Shepard,
    get_correction,
)
from .diagnostics import Diagnostics
from .export import write_vtu, write_xdmf_series
from .fields import split_components, stack_components
from .geometry import fill
from .kernels import CubicSpline, Kernel, QuinticSpline, WendlandC2, get_kernel
from .memory import MemoryBudgetError, MemoryEstimate
from .moments import lattice_moments, moment_crossing
from .neighbours import NeighbourPattern, find_neighbours
from .operators import Operators
from .particles import Particles, lattice
from .registry import OPERATOR_NAMES, OPERATORS, OperatorSpec
from .second_derivatives import LAPLACIAN_SCHEMES
from .solvers import (
    AMGSolver,
    BoundaryConditions,
    Coefficient,
    ColumnMap,
    ConvergenceError,
    ConvergenceWarning,
    DirectSolver,
    HeatSystem,
    MatrixProperties,
    NonlinearConvergenceError,
    ReusingSolver,
    Solver,
    SolveReport,
    TransientResult,
    direct_solve,
    integrate,
    make_solver,
    matrix_properties,
    mirror_images,
    solve,
)
from .volumes import estimate_volumes

__version__ = "0.2.0.dev0"

_moved.install(__name__)

__all__ = [
    "LAPLACIAN_SCHEMES",
    "OPERATORS",
    "OPERATOR_NAMES",
    "AMGSolver",
    "BoundaryConditions",
    "Coefficient",
    "ColumnMap",
    "ConvergenceError",
    "ConvergenceWarning",
    "CoordinateSystem",
    "Correction",
    "CubicSpline",
    "Diagnostics",
    "DirectSolver",
    "FirstOrder",
    "HeatSystem",
    "HighOrder",
    "Kernel",
    "MatrixProperties",
    "MemoryBudgetError",
    "MemoryEstimate",
    "NeighbourPattern",
    "NoCorrection",
    "NonlinearConvergenceError",
    "OperatorSpec",
    "Operators",
    "Particles",
    "QuinticSpline",
    "ReusingSolver",
    "Shepard",
    "SolveReport",
    "Solver",
    "TransientResult",
    "WendlandC2",
    "convergence_slope",
    "direct_solve",
    "error_norm",
    "estimate_volumes",
    "fill",
    "find_neighbours",
    "get_coordinate_system",
    "get_correction",
    "get_kernel",
    "integrate",
    "jittered_lattice",
    "lattice",
    "lattice_moments",
    "make_solver",
    "matrix_properties",
    "max_magnitude",
    "mirror_images",
    "moment_crossing",
    "observed_orders",
    "relative_error",
    "solve",
    "split_components",
    "stack_components",
    "write_vtu",
    "write_xdmf_series",
]


def __getattr__(name: str):
    """``sparse_meshfree.<moved module>`` (0.1.0 paths): the deprecated stand-in."""
    if name in _moved.MOVED:
        import sys

        return sys.modules[f"{__name__}.{name}"]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
