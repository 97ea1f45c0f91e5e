"""Compiled passes over assembled matrices: the new-lambda dissipation and CSR products.

Each is a function of a range of rows (elements, for the triad) that releases
the GIL, run on every thread by :func:`~sparse_meshfree._compiled._threads.run_rows`;
each row is summed by one thread in a fixed order, so the results do not depend
on the number of threads.
"""

from __future__ import annotations

import numba

__all__ = ["csr_matvec", "dissipation_rows", "triad"]


@numba.njit(cache=True, nogil=True)
def dissipation_rows(r0, r1, indptr, indices, self_positions, targets, lap, lam, out):
    """Rows ``[r0, r1)`` of ``D(lam).data`` from the Laplacian's entries ``lap``.

    Entry ``(i, j != i)`` is ``L_ij (lam_i + lam_j) / 2``; the diagonal makes the
    row sum to zero (the sum of the stored entries).
    """
    for i in range(r0, r1):
        li = lam[targets[i]]
        d = self_positions[i]
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if k != d:
                out[k] = 0.5 * lap[k] * (li + lam[indices[k]])
                s += out[k]
        out[d] = -s


@numba.njit(cache=True, nogil=True)
def csr_matvec(r0, r1, indptr, indices, data, x, y):
    """Rows ``[r0, r1)`` of ``y = A x`` for the CSR arrays of ``A`` (sums in row order)."""
    for i in range(r0, r1):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += data[k] * x[indices[k]]
        y[i] = s


@numba.njit(cache=True, nogil=True)
def triad(i0, i1, a, b, c, s):
    """STREAM triad ``a = b + s c`` on the elements ``[i0, i1)`` (the bandwidth reference)."""
    for i in range(i0, i1):
        a[i] = b[i] + s * c[i]
