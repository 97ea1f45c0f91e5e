"""Distributed tests: ``bash tools/mpi.sh test`` runs them by ``mpiexec -n P`` for P = 1, 2, 3.

Every rank runs every test; the tests are collective (each rank takes the same path
through the same MPI calls) and check on rank 0, then broadcast the verdict
(``_mpi_helpers.verdict``), so that all ranks pass or fail together. Without
mpi4py/petsc4py every module skips with the one-line reason of
``sparse_meshfree.distributed.missing()``.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def comm():
    """``MPI.COMM_WORLD``."""
    from mpi4py import MPI
    return MPI.COMM_WORLD
