"""Lazy imports of mpi4py and petsc4py, with a one-line reason when they are missing.

Neither is a dependency of the package (PyPI has no PETSc wheels): importing
:mod:`sparse_meshfree.distributed` works without them, and the first call that
needs MPI or PETSc raises :class:`ImportError` saying how to get them.
"""

from __future__ import annotations

import sys

__all__ = ["HOW_TO_INSTALL", "missing", "mpi", "petsc"]

#: Where the MPI/PETSc environment comes from (README, ``tools/mpi.sh``).
HOW_TO_INSTALL = ("Debian's python3-petsc4py and python3-mpi4py with /usr/bin/python3: run "
                  "'bash tools/mpi.sh setup' and use .venv-mpi/ (see docs/scale-out.md)")


def missing() -> str | None:
    """Why the distributed layer cannot run here (one line), or None when it can."""
    for name in ("mpi4py", "petsc4py"):
        try:
            __import__(name)
        except ImportError as exc:
            return f"{name} is not importable ({exc}); install {HOW_TO_INSTALL}"
    return None


def mpi():
    """The ``mpi4py.MPI`` module (ImportError with the install hint if missing)."""
    try:
        from mpi4py import MPI
    except ImportError as exc:
        raise ImportError(f"sparse_meshfree.distributed needs mpi4py ({exc}); install "
                          f"{HOW_TO_INSTALL}") from None
    return MPI


def petsc():
    """The ``petsc4py.PETSc`` module, initialised (ImportError with the hint if missing)."""
    try:
        import petsc4py
    except ImportError as exc:
        raise ImportError(f"sparse_meshfree.distributed needs petsc4py ({exc}); install "
                          f"{HOW_TO_INSTALL}") from None
    if "petsc4py.PETSc" not in sys.modules:
        petsc4py.init()
    from petsc4py import PETSc
    return PETSc
