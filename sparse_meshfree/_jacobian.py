"""The Newton term of a conductivity that depends on the solution, on the Laplacian's pattern.

With ``D(lam)`` the dissipation of Eq. 9 (entry ``(i, j != i)``:
``L_ij (lam_i + lam_j) / 2``, rows summing to zero), the derivative of
``D(lam(u)) u`` with respect to ``u`` is ``D(lam) + J`` with

``J = d(D(lam) u)/d lam * diag(lam'(u))``:

* off-diagonal ``(i, j)``: ``L_ij (u_j - u_i) lam'_j / 2``,
* diagonal ``(i, i)``: ``lam'_i sum_j L_ij (u_j - u_i) / 2``,

where ``u_i``, ``lam'_i`` are the values at row ``i``'s own particle and ``L_off``
is read as for ``D``. ``J`` has the Laplacian's pattern and is written by one pass
over its nonzeros, block of rows by block of rows (numpy) or as one fused loop
(numba), with one contiguous row range per thread for large matrices: the same
kind of product as :mod:`~sparse_meshfree._dissipation`, and like it no neighbour
search, no kernel evaluation, no temporaries of the matrix's size.
"""

from __future__ import annotations

import itertools

import numpy as np

from . import jit
from ._dissipation import _pool, threads

__all__ = ["dissipation_jacobian_values", "row_ranges"]

#: Pairs per block of the numpy path (temporaries stay in cache).
BLOCK_PAIRS = 1 << 16

#: Below this many nonzeros the product runs in the calling thread.
PARALLEL_PAIRS = 1 << 20


def row_ranges(indptr: np.ndarray, parts: int) -> list[tuple[int, int]]:
    """Split rows into at most ``parts`` contiguous ranges of about equal nonzeros.

    Parameters
    ----------
    indptr : (M + 1,) int array
    parts : int

    Returns
    -------
    list of (int, int)
        ``[start, stop)`` row ranges covering ``0 .. M`` in order.

    Examples
    --------
    >>> row_ranges(np.array([0, 5, 10, 15, 20]), 2)
    [(0, 2), (2, 4)]
    """
    m = len(indptr) - 1
    cuts = np.searchsorted(indptr, np.linspace(0, int(indptr[-1]), parts + 1)[1:-1])
    bounds = np.unique(np.concatenate([[0], cuts, [m]]))
    return [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def _rows(pattern, start, stop, u, lam_prime, lap_data, out, block_pairs):
    """The numpy pass over rows ``[start, stop)`` in blocks of about ``block_pairs`` pairs."""
    ptr, idx, selfp, tg = (pattern.indptr, pattern.indices, pattern.self_positions,
                           pattern.targets)
    rows_per_block = max(1, int(block_pairs * (stop - start)
                                // max(int(ptr[stop]) - int(ptr[start]), 1)))
    for r0 in range(start, stop, rows_per_block):
        r1 = min(r0 + rows_per_block, stop)
        p0, p1 = int(ptr[r0]), int(ptr[r1])
        j = idx[p0:p1]
        # w_ij = L_ij (u_j - u_i) / 2, zero at the self entry (u_j = u_i there)
        w = u[j] - np.repeat(u[tg[r0:r1]], np.diff(ptr[r0:r1 + 1]))
        w *= lap_data[p0:p1]
        w *= 0.5
        sums = np.add.reduceat(w, ptr[r0:r1] - p0)
        w *= lam_prime[j]
        w[selfp[r0:r1] - p0] = lam_prime[tg[r0:r1]] * sums
        out[p0:p1] = w


def dissipation_jacobian_values(pattern, lap_data: np.ndarray, lam_prime: np.ndarray,
                                u: np.ndarray, out: np.ndarray, *,
                                block_pairs: int = BLOCK_PAIRS) -> np.ndarray:
    """Write the entries of ``J = d(D(lam) u)/d lam * diag(lam')`` into ``out``.

    Parameters
    ----------
    pattern : NeighbourPattern
        The ``(M, N)`` pattern ``J`` shares with the Laplacian.
    lap_data : (nnz,) float array
        The Laplacian's entries (Eq. 8), in the pattern's order.
    lam_prime : (N,) float64 array
        ``d lambda / d u`` at every particle.
    u : (N,) float64 array
        The field ``D(lam)`` acts on, at every particle (ghosts included).
    out : (nnz,) float array
        Where the entries go (not the memory of ``lap_data``).
    block_pairs : int, optional
        Rows are taken in blocks of about this many nonzeros (numpy path).

    Returns
    -------
    (nnz,) float array
        ``out``, written.
    """
    ranges = row_ranges(pattern.indptr, threads() if len(lap_data) >= PARALLEL_PAIRS else 1)
    if jit.enabled():
        _compiled(pattern, lap_data, lam_prime, u, out, len(ranges))
    elif len(ranges) == 1:
        _rows(pattern, *ranges[0], u, lam_prime, lap_data, out, block_pairs)
    else:
        pool = _pool(len(ranges))
        jobs = [pool.submit(_rows, pattern, a, b, u, lam_prime, lap_data, out, block_pairs)
                for a, b in ranges]
        for job in jobs:
            job.result()
    return out


if jit.available():  # pragma: no cover - exercised only where numba is installed
    numba = jit.numba

    def _jacobian_loop(indptr, indices, self_positions, targets, lap, lam_prime, u, out):
        """``out = J.data``: one pass over the Laplacian's nonzeros (rows over threads).

        The self entry's term is zero (``u_j = u_i``) until its value is written last.
        """
        for i in numba.prange(len(indptr) - 1):
            own = targets[i]
            row_sum = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                w = 0.5 * lap[k] * (u[indices[k]] - u[own])
                row_sum += w
                out[k] = w * lam_prime[indices[k]]
            out[self_positions[i]] = lam_prime[own] * row_sum

    # one thread: the serial compilation (no thread-pool launch, which costs more than a
    # small matrix's whole pass); more: the parallel one
    _serial = numba.njit(cache=True, nogil=True)(_jacobian_loop)
    _parallel = numba.njit(cache=True, nogil=True, parallel=True)(_jacobian_loop)

    def _compiled(pattern, lap_data, lam_prime, u, out, nt):
        args = (pattern.indptr, pattern.indices, pattern.self_positions, pattern.targets,
                lap_data, lam_prime, u, out)
        if nt <= 1:
            _serial(*args)
            return
        numba.set_num_threads(max(1, min(int(nt), numba.config.NUMBA_NUM_THREADS)))
        _parallel(*args)
else:  # pragma: no cover - numba missing
    def _compiled(pattern, lap_data, lam_prime, u, out, nt):
        raise RuntimeError("numba is not installed")
