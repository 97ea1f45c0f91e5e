"""Compiled (numba), multi-core hot loops: neighbour search, assembly, products.

One implementation per hot loop, in small modules:

==================  ==========================================================
module              compiles
==================  ==========================================================
``kernels``         kernel shapes ``w(q)``, ``w'(q)/q`` by kernel id
``metric``          the metric factors of Eq. 11 and the exact metric, by ``k``
``linalg``          small dense solves and condition numbers of one row
``pairs``           one row's pairs: separations, volumes; row sums
``corrections``     corrected values, gradients, Brookshaw weights
``laplacians``      Eq. 8 and the consistent Laplacians' weights
``writers``         one row writer per operator
``rows``            the row pass: all requested operators of chunks of rows
``layout``          index arrays of block operators, row chunks
``search``          lattice and cell-list searches (count and fill passes)
``products``        new-lambda dissipation, CSR product, triad
``_threads``        ``SPARSE_MESHFREE_THREADS``
==================  ==========================================================

Every function compiles with ``cache=True``: a second process loads the
machine code from disk instead of compiling. Numba keys its cache on each
function's own source file only, so a change in a helper module would leave
the compiled callers stale; the cache therefore lives in a directory named
after a hash of this package's sources (:func:`cache_directory`), and every
change of them compiles afresh.
"""

from __future__ import annotations

import hashlib
import os
import pathlib

import numba

__all__ = ["cache_directory"]

_HERE = pathlib.Path(__file__).resolve().parent


def _source_hash() -> str:
    h = hashlib.sha256()
    for path in sorted(_HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_directory() -> str:
    """Where the compiled code of this version of the sources is cached.

    ``$NUMBA_CACHE_DIR`` if set, else the user's cache directory
    (``$XDG_CACHE_HOME`` or ``~/.cache``), then ``sparse_meshfree-<source hash>``.
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "sparse_meshfree")
    return os.path.join(base, f"sparse_meshfree-{_source_hash()}")


def _compile_into_cache_directory():
    """Import every module with numba's cache directory set to :func:`cache_directory`."""
    old = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = cache_directory()
    try:
        from . import (  # noqa: F401 - imported for their compiled functions
            corrections,
            kernels,
            laplacians,
            layout,
            linalg,
            metric,
            pairs,
            products,
            rows,
            search,
            writers,
        )
    finally:
        numba.config.CACHE_DIR = old


_compile_into_cache_directory()
