"""Compiled passes over assembled matrices: the new-lambda dissipation and CSR products.

Each is a function of a range of rows (elements, for the triad) that releases
the GIL, run on every thread by :func:`~sparse_meshfree._compiled._threads.run_rows`;
each row is summed by one thread in a fixed order, so the results do not depend
on the number of threads. A row's loop reads views of the row's entries (see
:mod:`~sparse_meshfree._compiled.cache`: the CSR product 1.4-1.6x faster on one thread).
"""

from __future__ import annotations

from .cache import compiled

__all__ = ["csr_matvec", "dissipation_rows", "jacobian_rows", "segment_rows", "triad"]


@compiled
def dissipation_rows(r0, r1, indptr, indices, self_positions, targets, lap, lam, out):
    """Rows ``[r0, r1)`` of ``D(lam).data`` from the Laplacian's entries ``lap``.

    Entry ``(i, j != i)`` is ``L_ij (lam_i + lam_j) / 2``; the diagonal makes the
    row sum to zero (the sum of the stored entries).
    """
    for i in range(r0, r1):
        li = lam[targets[i]]
        k0, k1 = indptr[i], indptr[i + 1]
        d = self_positions[i] - k0
        row_lap, cols, row = lap[k0:k1], indices[k0:k1], out[k0:k1]
        s = 0.0
        for k in range(k1 - k0):
            if k != d:
                row[k] = 0.5 * row_lap[k] * (li + lam[cols[k]])
                s += row[k]
        row[d] = -s


@compiled
def jacobian_rows(r0, r1, indptr, indices, self_positions, targets, lap, lam_prime, u, out):
    """Rows ``[r0, r1)`` of ``J = d(D(lam) u)/d lam diag(lam')`` on the Laplacian's pattern.

    Off-diagonal ``L_ij (u_j - u_i) lam'_j / 2``; the diagonal ``lam'_i sum_j L_ij
    (u_j - u_i) / 2`` (the self entry's own term is zero until it is written last).
    """
    for i in range(r0, r1):
        own = targets[i]
        k0, k1 = indptr[i], indptr[i + 1]
        row_lap, cols, row = lap[k0:k1], indices[k0:k1], out[k0:k1]
        row_sum = 0.0
        for k in range(k1 - k0):
            w = 0.5 * row_lap[k] * (u[cols[k]] - u[own])
            row_sum += w
            row[k] = w * lam_prime[cols[k]]
        out[self_positions[i]] = lam_prime[own] * row_sum


@compiled
def segment_rows(a0, a1, data, plus, source, weight, starts, out):
    """Segments ``[a0, a1)`` of ``out[a] = sum_k weight[k] (data + plus)[source[k]]``
    (``plus`` empty: ``data`` alone); segment ``a`` is ``[starts[a], starts[a + 1])``, the
    last ending at ``len(source)``."""
    add = plus.shape[0] > 0
    count, total = starts.shape[0], source.shape[0]
    for a in range(a0, a1):
        k0, k1 = starts[a], starts[a + 1] if a + 1 < count else total
        src, wts = source[k0:k1], weight[k0:k1]
        acc = 0.0
        for k in range(k1 - k0):
            value = data[src[k]]
            if add:
                value += plus[src[k]]
            acc += wts[k] * value
        out[a] = acc


@compiled
def csr_matvec(r0, r1, indptr, indices, data, x, y):
    """Rows ``[r0, r1)`` of ``y = A x`` for the CSR arrays of ``A`` (sums in row order)."""
    for i in range(r0, r1):
        k0, k1 = indptr[i], indptr[i + 1]
        row, cols = data[k0:k1], indices[k0:k1]
        s = 0.0
        for k in range(k1 - k0):
            s += row[k] * x[cols[k]]
        y[i] = s


@compiled
def triad(i0, i1, a, b, c, s):
    """STREAM triad ``a = b + s c`` on the elements ``[i0, i1)`` (the bandwidth reference)."""
    for i in range(i0, i1):
        a[i] = b[i] + s * c[i]
