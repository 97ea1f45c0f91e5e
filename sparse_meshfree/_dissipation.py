"""The dissipation matrix of a new lambda from the Laplacian's entries (Eq. 9).

``D(lam) = (diag(lam_t) L_off + L_off diag(lam)) / 2 - diag(row sums)``: entry
``(i, j != i)`` is ``L_ij (lam_i + lam_j) / 2`` and the diagonal makes every
row sum to zero. One pass over the nonzeros, block of rows by block of rows,
writing straight into the output (no temporaries of the matrix's size), one
row range per thread for large matrices; a fused compiled loop when numba is
available.
"""

from __future__ import annotations

import functools
import itertools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import jit

__all__ = ["dissipation_values", "threads"]

#: Pairs per block of the numpy path (temporaries stay in cache).
BLOCK_PAIRS = 1 << 16

#: Below this many nonzeros the product runs in the calling thread.
PARALLEL_PAIRS = 1 << 20


def threads() -> int:
    """Threads of the new-lambda product: ``SPARSE_MESHFREE_THREADS``, else the usable cores."""
    env = os.environ.get("SPARSE_MESHFREE_THREADS")
    if env is not None:
        try:
            return max(1, int(env))
        except ValueError:
            raise ValueError(f"SPARSE_MESHFREE_THREADS must be a whole number, got {env!r}") \
                from None
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@functools.cache
def _pool(n: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(n, thread_name_prefix="sparse_meshfree")


def _rows(pattern, start, stop, half, half_t, lap_data, out, block_pairs):
    """The numpy pass over rows ``[start, stop)``, in blocks of about ``block_pairs`` pairs.

    The gather of ``half`` runs through two buffers allocated once per call
    (``np.take`` with an ``intp`` index and ``mode="clip"`` is numpy's unbuffered
    gather; the indices are in range by construction).
    """
    ptr, idx, selfp = pattern.indptr, pattern.indices, pattern.self_positions
    rows_per_block = max(1, int(block_pairs * (stop - start)
                                // max(int(ptr[stop]) - int(ptr[start]), 1)))
    firsts = np.arange(start, stop, rows_per_block)
    widest = int((ptr[np.minimum(firsts + rows_per_block, stop)] - ptr[firsts]).max(initial=0))
    index_buf, value_buf = np.empty(widest, np.intp), np.empty(widest)
    for r0 in range(start, stop, rows_per_block):
        r1 = min(r0 + rows_per_block, stop)
        p0, p1 = int(ptr[r0]), int(ptr[r1])
        j, v = index_buf[:p1 - p0], value_buf[:p1 - p0]
        np.copyto(j, idx[p0:p1])
        np.take(half, j, out=v, mode="clip")
        v += np.repeat(half_t[r0:r1], np.diff(ptr[r0:r1 + 1]))
        o = out[p0:p1]
        np.multiply(v, lap_data[p0:p1], out=o)
        sp = selfp[r0:r1] - p0
        o[sp] = 0.0
        o[sp] = -np.add.reduceat(o, ptr[r0:r1] - p0)


def dissipation_values(pattern, lap_data: np.ndarray, lam: np.ndarray, out: np.ndarray,
                       *, block_pairs: int = BLOCK_PAIRS) -> np.ndarray:
    """Write the entries of ``D(lam)`` into ``out``.

    Rows are independent, so large matrices are split into one contiguous row
    range per thread (:func:`threads`; numpy releases the GIL in every step).

    Parameters
    ----------
    pattern : NeighbourPattern
        Pattern of the Laplacian, ``(M, N)``.
    lap_data : (nnz,) float array
        Entries of the Laplacian (Eq. 8) in pattern order.
    lam : (N,) float64 array
        Conductivity at every particle.
    out : (nnz,) float array
        Output entries (may not be ``lap_data``).
    block_pairs : int, optional
        Pairs per block of the numpy path.

    Returns
    -------
    (nnz,) float array
        ``out``.
    """
    ptr, idx, selfp, tg = pattern.indptr, pattern.indices, pattern.self_positions, pattern.targets
    nt = threads() if len(lap_data) >= PARALLEL_PAIRS else 1
    if jit.enabled():
        jit.dissipation_values(ptr, idx, selfp, tg, lap_data, lam, out, nt)
        return out
    half = 0.5 * lam  # (lam_i + lam_j) / 2 == lam_i / 2 + lam_j / 2 exactly
    half_t = half[tg]
    m = len(ptr) - 1
    if nt == 1:
        _rows(pattern, 0, m, half, half_t, lap_data, out, block_pairs)
        return out
    cuts = np.searchsorted(ptr, np.linspace(0, int(ptr[-1]), nt + 1)[1:-1])
    bounds = np.unique(np.concatenate([[0], cuts, [m]]))
    futures = [_pool(nt).submit(_rows, pattern, int(a), int(b), half, half_t, lap_data, out,
                                block_pairs) for a, b in itertools.pairwise(bounds)]
    for f in futures:
        f.result()
    return out
