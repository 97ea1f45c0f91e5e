"""The compiled (numba) loops: the new-lambda dissipation and the cell-list search.

Used only when numba is installed (``pip install sparse_meshfree[fast]``) and
the environment variable ``SPARSE_MESHFREE_NUMBA`` is not ``0``; every caller
has a pure-numpy path giving the same result to rounding. Each loop here is
one fused pass over the nonzeros where numpy needs several (measured in
``benchmarks/``).
"""

from __future__ import annotations

import os

import numpy as np

try:  # pragma: no cover - depends on the environment
    import numba
except ImportError:  # pragma: no cover
    numba = None

__all__ = ["available", "enabled"]


def available() -> bool:
    """True when numba can be imported."""
    return numba is not None


def enabled() -> bool:
    """True when the compiled loops are used (numba present, ``SPARSE_MESHFREE_NUMBA != 0``)."""
    return numba is not None and os.environ.get("SPARSE_MESHFREE_NUMBA", "1") != "0"


if numba is not None:  # pragma: no cover - exercised only where numba is installed

    @numba.njit(cache=True, nogil=True, parallel=True)
    def _dissipation_rows(indptr, indices, self_positions, targets, lap, lam, out):
        """``out = D(lam).data``: one pass over the Laplacian's nonzeros, rows over threads."""
        m = len(indptr) - 1
        for i in numba.prange(m):
            li = lam[targets[i]]
            s = 0.0
            d = self_positions[i]
            for k in range(indptr[i], indptr[i + 1]):
                if k != d:
                    v = 0.5 * lap[k] * (li + lam[indices[k]])
                    out[k] = v
                    s += out[k]
            out[d] = -s

    def dissipation_values(indptr, indices, self_positions, targets, lap, lam, out, threads):
        """The fused new-lambda loop (see ``_dissipation``) on ``threads`` threads."""
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        _dissipation_rows(indptr, indices, self_positions, targets, lap, lam, out)

    @numba.njit(cache=True, nogil=True)
    def triad(a, b, c, s):
        """STREAM triad ``a = b + s c`` in one pass."""
        for i in range(len(a)):
            a[i] = b[i] + s * c[i]

    @numba.njit(cache=True, nogil=True)
    def _cell_pass(r, cell, target_x, start, sorted_x, cut_squared, order, buf, n):
        """Visit the particles of ``cell`` for row ``r``; kept columns go to ``buf[n:]``
        unless ``buf`` is None (a branch numba removes at compile time). Returns the new
        count ``n``."""
        d = sorted_x.shape[0]
        for p in range(start[cell], start[cell + 1]):
            d2 = 0.0
            for a in range(d):
                s = target_x[a, r] - sorted_x[a, p]
                d2 += s * s
            if d2 < cut_squared:
                if buf is not None:
                    buf[n] = order[p]
                n += 1
        return n

    @numba.njit(cache=True, nogil=True)
    def cell_counts(target_keys, target_x, offsets, start, sorted_x, cut_squared, counts):
        """Neighbours of each row (the criterion and arithmetic of ``CellGrid.neighbours``)."""
        for r in range(len(target_keys)):
            n = 0
            for o in offsets:
                n = _cell_pass(r, target_keys[r] + o, target_x, start, sorted_x, cut_squared,
                               None, None, n)
            counts[r] = n

    @numba.njit(cache=True, nogil=True)
    def _merge_runs(buf, tmp, bounds, n_runs):
        """Merge ``n_runs`` adjacent ascending runs of ``buf`` (limits in ``bounds``)."""
        src, dst = buf, tmp
        while n_runs > 1:
            k = 0
            for r in range(0, n_runs, 2):
                a, m = bounds[r], bounds[r + 1]
                b = bounds[r + 2] if r + 1 < n_runs else m
                i, j, o = a, m, a
                while i < m and j < b:
                    if src[j] < src[i]:
                        dst[o] = src[j]
                        j += 1
                    else:
                        dst[o] = src[i]
                        i += 1
                    o += 1
                while i < m:
                    dst[o] = src[i]
                    i += 1
                    o += 1
                while j < b:
                    dst[o] = src[j]
                    j += 1
                    o += 1
                bounds[k] = a
                k += 1
            bounds[k] = bounds[n_runs]
            n_runs = k
            src, dst = dst, src
        return src

    @numba.njit(cache=True, nogil=True)
    def cell_fill(target_keys, target_x, offsets, start, sorted_x, cut_squared, order,
                  targets, indptr, indices, self_positions):
        """Sorted neighbour columns of each row into ``indices``; self positions.

        Same criterion and arithmetic as :func:`cell_counts`. The kept columns of
        one cell are ascending (cells list their particles in index order), so a
        row is a few ascending runs, merged pairwise instead of sorted.
        """
        width = 0
        for r in range(len(target_keys)):
            width = max(width, indptr[r + 1] - indptr[r])
        buf = np.empty(width, dtype=indices.dtype)
        tmp = np.empty(width, dtype=indices.dtype)
        bounds = np.empty(len(offsets) + 1, dtype=np.int64)
        for r in range(len(target_keys)):
            n = 0
            runs = 0
            for o in offsets:
                first = n
                n = _cell_pass(r, target_keys[r] + o, target_x, start, sorted_x, cut_squared,
                               order, buf, n)
                if n > first:
                    bounds[runs] = first
                    runs += 1
            bounds[runs] = n
            out = _merge_runs(buf, tmp, bounds, runs) if runs > 1 else buf
            lo = indptr[r]
            t = targets[r]
            for i in range(n):
                indices[lo + i] = out[i]
                if out[i] == t:
                    self_positions[r] = lo + i
