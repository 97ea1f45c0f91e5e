"""Compiled index arrays of block operators (the layout of :mod:`sparse_meshfree.blocks`).

A block operator is an ``R x C`` grid of blocks with the neighbour pattern's
sparsity; block row ``br`` with ``nb`` blocks stores row ``i`` at
``base_br + nb * indptr[i]``, its blocks side by side in column order. The
index arrays are written chunk by chunk of rows on every thread.
"""

from __future__ import annotations

import numpy as np

from ._threads import run_rows
from .cache import compiled

__all__ = ["allocate_pattern", "block_index_arrays", "even_chunks", "index_dtype",
           "pattern_indptr", "read_only", "row_chunks"]


def read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``.

    The compiled passes take the pattern's arrays so, whoever owns them: numba types an
    array by its dtype, layout and writability, and compiles a function once for each
    combination it meets (a fill pass and a row pass, or a caller's writable copy,
    would otherwise compile the same loop twice).

    Parameters
    ----------
    a : ndarray

    Returns
    -------
    ndarray
        ``a``'s memory, not writeable.
    """
    v = a.view()
    v.flags.writeable = False
    return v


def index_dtype(*maxima: int) -> type:
    """``int32`` when every value fits, else ``int64`` (what scipy.sparse accepts)."""
    return np.int32 if max(maxima) < np.iinfo(np.int32).max else np.int64


def allocate_pattern(counts: np.ndarray, n: int):
    """The arrays of a pattern with ``counts`` neighbours per row and ``n`` columns.

    Parameters
    ----------
    counts : (M,) int array
    n : int

    Returns
    -------
    indptr : (M + 1,) int array
        Filled (cumulative counts).
    indices : (nnz,) int array
        Empty.
    self_positions : (M,) int array
        Empty.
    """
    indptr = pattern_indptr(counts, n)
    nnz = int(indptr[-1])
    return indptr, np.empty(nnz, dtype=indptr.dtype), np.empty(len(counts), dtype=indptr.dtype)


def pattern_indptr(counts: np.ndarray, n: int) -> np.ndarray:
    """(M + 1,) int array: the cumulative ``counts``, of the pattern's index dtype (that of
    :func:`allocate_pattern`, for ``n`` columns).

    Parameters
    ----------
    counts : (M,) int array
    n : int
    """
    nnz = int(counts.sum())
    indptr = np.empty(len(counts) + 1, dtype=index_dtype(nnz, n))
    indptr[0] = 0
    np.cumsum(counts, out=indptr[1:])
    return indptr


def even_chunks(m: int, rows: int) -> np.ndarray:
    """Bounds ``(C + 1,)`` of contiguous chunks of ``rows`` rows of ``m`` (the last shorter).

    Parameters
    ----------
    m : int
    rows : int

    Returns
    -------
    (C + 1,) int64 array
        Starts with 0, ends with ``m``.
    """
    return np.unique(np.r_[np.arange(0, m, rows), m]).astype(np.int64)


def row_chunks(indptr: np.ndarray, pairs: int) -> np.ndarray:
    """Bounds ``(C + 1,)`` of contiguous row chunks of about ``pairs`` pairs (at least one row).

    Parameters
    ----------
    indptr : (M + 1,) int array
    pairs : int

    Returns
    -------
    (C + 1,) int64 array
        Starts with 0, ends with ``M``; empty chunks are dropped.
    """
    m = len(indptr) - 1
    nnz = int(indptr[-1])
    cuts = np.searchsorted(indptr, np.arange(0, nnz, max(int(pairs), 1), dtype=np.int64),
                           side="right") - 1
    return np.unique(np.concatenate([[0], cuts, [m]]).astype(np.int64))


@compiled
def _fill(r0, r1, indptr, indices, n, present, base, out):
    nnz = indices.shape[0]
    for i in range(r0, r1):
        p0 = indptr[i]
        cnt = indptr[i + 1] - p0
        cols = indices[p0:p0 + cnt]  # views of the row (see _compiled.cache)
        for br in range(present.shape[0]):
            nb = 0
            for bc in range(present.shape[1]):
                nb += present[br, bc]
            start = base[br] * nnz + nb * p0
            for bc in range(present.shape[1]):
                if present[br, bc]:
                    shift = bc * n
                    block = out[start:start + cnt]
                    for p in range(cnt):
                        block[p] = cols[p] + shift
                    start += cnt


def block_index_arrays(indptr, indices, n: int, present, itype, pairs: int = 1 << 16):
    """Column indices and row pointers of a block operator (read-only).

    Parameters
    ----------
    indptr : (M + 1,) int array
        The neighbour pattern's row pointers.
    indices : (nnz,) int array
        Its columns.
    n : int
        Columns N of one block.
    present : (R, C) bool array
        Which blocks are nonzero.
    itype : numpy dtype
        Index dtype of the operator.
    pairs : int, optional
        Pairs per chunk of rows.

    Returns
    -------
    indices : (nb_total * nnz,) int array
    indptr : (R * M + 1,) int array
    """
    present = np.asarray(present, dtype=np.int64)
    per_row = present.sum(axis=1)
    base = np.concatenate([[0], np.cumsum(per_row)[:-1]]).astype(np.int64)
    nnz = int(indptr[-1])
    out = np.empty(int(per_row.sum()) * nnz, dtype=itype)
    run_rows(_fill, row_chunks(indptr, pairs), read_only(indptr), read_only(indices), itype(n),
             present, base, out)
    starts = [base[br] * nnz + per_row[br] * indptr[:-1].astype(np.int64)
              for br in range(present.shape[0])]
    ptr = np.concatenate([*starts, [len(out)]]).astype(itype)
    out.flags.writeable = False
    ptr.flags.writeable = False
    return out, ptr
