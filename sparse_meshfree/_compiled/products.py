"""Compiled passes over assembled matrices: the new-lambda dissipation and CSR products.

Both run over chunks of rows on every core, each row by one thread in a fixed
order, so their results do not depend on the number of threads.
"""

from __future__ import annotations

import numba

__all__ = ["csr_matvec", "dissipation_rows", "triad"]


@numba.njit(cache=True, nogil=True, parallel=True)
def dissipation_rows(bounds, indptr, indices, self_positions, targets, lap, lam, out):
    """``out = D(lam).data`` from the Laplacian's entries ``lap``, in one pass.

    Entry ``(i, j != i)`` is ``L_ij (lam_i + lam_j) / 2``; the diagonal makes the
    row sum to zero (the sum of the stored entries). ``bounds`` are row chunks.
    """
    for ch in numba.prange(bounds.shape[0] - 1):
        for i in range(bounds[ch], bounds[ch + 1]):
            li = lam[targets[i]]
            d = self_positions[i]
            s = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                if k != d:
                    out[k] = 0.5 * lap[k] * (li + lam[indices[k]])
                    s += out[k]
            out[d] = -s


@numba.njit(cache=True, nogil=True, parallel=True)
def csr_matvec(bounds, indptr, indices, data, x, y):
    """``y = A x`` for the CSR arrays of ``A`` (rows in chunks ``bounds``, sums in row order)."""
    for ch in numba.prange(bounds.shape[0] - 1):
        for i in range(bounds[ch], bounds[ch + 1]):
            s = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                s += data[k] * x[indices[k]]
            y[i] = s


@numba.njit(cache=True, nogil=True, parallel=True)
def triad(a, b, c, s):
    """STREAM triad ``a = b + s c`` on every core (the memory-bandwidth reference)."""
    for i in numba.prange(a.shape[0]):
        a[i] = b[i] + s * c[i]
