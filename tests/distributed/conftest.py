"""Distributed tests: ``bash tools/mpi.sh test`` runs them by ``mpiexec -n P`` for P = 1, 2, 3.

Every rank runs every test; the tests are collective (each rank takes the same path
through the same MPI calls) and check on rank 0, then broadcast the verdict
(``_mpi_helpers.verdict``), so that all ranks pass or fail together. Without
mpi4py/petsc4py every module skips with the one-line reason of
``sparse_meshfree.distributed.missing()``.
"""

from __future__ import annotations

import sys

import pytest


@pytest.fixture(scope="session")
def comm():
    """``MPI.COMM_WORLD``."""
    from mpi4py import MPI
    return MPI.COMM_WORLD


def pytest_runtest_logreport(report):
    """On more than one rank, a failure stops every rank (the others would wait in MPI).

    A failed verdict fails on every rank at once, but an exception raised on one rank
    alone leaves the others blocked in the next collective call: the failing rank
    prints its report and aborts the job, so a broken test fails in seconds, not at
    the 15-minute timeout of ``tools/mpi.sh test``.
    """
    if not report.failed:
        return
    try:
        from mpi4py import MPI
    except ImportError:
        return
    world = MPI.COMM_WORLD
    if world.size > 1:
        sys.stderr.write(f"\n== rank {world.rank}: {report.nodeid} failed; aborting the job\n"
                         f"{report.longreprtext}\n")
        sys.stderr.flush()
        world.Abort(1)
