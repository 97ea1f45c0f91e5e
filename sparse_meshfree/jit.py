"""The compiled (numba) loops, as other layers may use them.

Every hot loop of the library is compiled (:mod:`sparse_meshfree._compiled`):
neighbour search, assembly, the new-lambda dissipation and the CSR product,
each over chunks of rows on every core. This module is their public face:
the decorator every compiled function of the package is made with (:func:`compiled`:
cached in the package's one cache directory), the thread count
(``SPARSE_MESHFREE_THREADS``, default the usable cores), the
row-parallel driver, where the compiled code is cached and how long this process
spent compiling it (:func:`compile_seconds`: keep it out of the timings of the
work), the CSR product of
:meth:`~sparse_meshfree.Operators.apply`, and the STREAM triad the benchmarks
compare products with.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from ._compiled import cache_directory
from ._compiled._threads import run_rows, threads
from ._compiled.cache import compile_seconds, compiled
from ._compiled.layout import row_chunks
from ._compiled.products import csr_matvec
from ._compiled.products import triad as _triad

__all__ = ["cache_directory", "compile_seconds", "compiled", "matvec", "numba", "run_rows",
           "stopwatch", "threads", "triad"]

#: Nonzeros per chunk of rows of :func:`matvec`.
MATVEC_CHUNK = 1 << 16


def stopwatch():
    """A clock of the work alone: the seconds since it started, less those this process
    spent compiling the package's code meanwhile (a first call on an empty cache).

    Returns
    -------
    callable
        ``elapsed()``: float seconds.

    Examples
    --------
    >>> clock = stopwatch()
    >>> clock() >= 0.0
    True
    """
    t0, c0 = time.perf_counter(), compile_seconds()
    return lambda: max(0.0, time.perf_counter() - t0 - (compile_seconds() - c0))


def matvec(matrix, x: np.ndarray) -> np.ndarray:
    """``matrix @ x`` for a CSR matrix, rows over every core (sums in row order).

    Parameters
    ----------
    matrix : (R, C) csr_array
        Canonical or not (entries are summed in storage order).
    x : (C,) float array

    Returns
    -------
    (R,) float array
        float64, or float32 when both are float32; the same for any thread count.
    """
    x = np.ascontiguousarray(x)
    if x.shape != (matrix.shape[1],):
        raise ValueError(f"x must have shape ({matrix.shape[1]},), got {x.shape}")
    y = np.empty(matrix.shape[0], dtype=np.result_type(matrix.data, x))
    run_rows(csr_matvec, row_chunks(matrix.indptr, MATVEC_CHUNK), matrix.indptr,
             matrix.indices, matrix.data, x, y)
    return y


def triad(a: np.ndarray, b: np.ndarray, c: np.ndarray, s: float) -> None:
    """STREAM triad ``a = b + s c`` on every thread (the benchmarks' bandwidth reference).

    Parameters
    ----------
    a, b, c : (n,) float arrays
    s : float
    """
    n = len(a)
    run_rows(_triad, np.linspace(0, n, 65).astype(np.int64) if n else np.zeros(1, np.int64),
             a, b, c, s)
