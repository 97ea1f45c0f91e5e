"""Scale-out: the operators of a particle set spread over MPI ranks, on PETSc.

Run under ``mpiexec -n P``; every rank passes its own particles to
:class:`DistributedOperators`, which repartitions them in space (recursive
coordinate bisection), exchanges a halo, assembles each rank's rows with the
serial :class:`~sparse_meshfree.operators.Operators` and returns PETSc MPIAIJ
matrices; :func:`integrate_heat` steps transient heat on them (backward Euler, BDF2, with
the boundary rows in time). Needs mpi4py and petsc4py, which are not dependencies of the package
(``bash tools/mpi.sh setup``; see ``docs/scale-out.md``): importing this
package works without them, constructing anything does not.
"""

from ..solvers.petsc import missing
from .heat import DistributedHeatResult, integrate_heat
from .operators import DistributedOperators

__all__ = ["DistributedHeatResult", "DistributedOperators", "integrate_heat", "missing"]
