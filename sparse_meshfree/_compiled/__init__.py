"""Compiled (numba), multi-core hot loops: neighbour search, assembly, products.

One implementation per hot loop, in small modules:

==================  ==========================================================
module              compiles
==================  ==========================================================
``kernels``         a kernel class's ``pair(q)`` as a row callback; row kernel values
``metric``          the metric factors of Eq. 11 and the exact metric, by ``k``
``linalg``          small dense solves and condition numbers of one row
``pairs``           one row's pairs: separations, volumes; row sums
``corrections``     corrected values, gradients, Brookshaw weights
``laplacians``      Eq. 8 and the consistent Laplacians' weights
``writers``         one row writer per operator
``structures``      the named tuples the passes take (parameters, pattern, row)
``steps``           the row steps of the paper's kernels and of ``correction=1``
``high_order``      the row step of ``correction = 2, 3, 4``
``rows``            the row-pass skeleton, its writer dispatch, one pass per step
``layout``          index arrays of block operators, row chunks
``search``          lattice and cell-list searches (count and fill passes)
``products``        new-lambda dissipation, CSR product, triad
``_threads``        ``SPARSE_MESHFREE_THREADS``
``cache``           how every function here is compiled and cached
==================  ==========================================================

Every function is made by :func:`~sparse_meshfree._compiled.cache.compiled`: a
second process loads the machine code from disk instead of compiling, from a
directory named after a hash of all the package's sources (numba alone would
key each function on its own file, and leave callers of a changed helper
stale), and nothing is written inside the package.
"""

from __future__ import annotations

from .cache import cache_directory

__all__ = ["cache_directory"]
