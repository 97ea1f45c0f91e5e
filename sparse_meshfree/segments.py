"""Weighted segment sums of gathered entries: ``out[a] = sum_k weight[k] data[source[k]]``.

The kernel behind in-place folds of a matrix by a column map
(:class:`~sparse_meshfree.solvers.folding.FoldPlan`): entries of one matrix are
gathered, weighted and summed in contiguous segments into the entries of
another, in one compiled pass over segment ranges on every core
(:func:`sparse_meshfree._compiled.products.segment_rows`), with no temporaries.
"""

from __future__ import annotations

import numpy as np

from ._compiled._threads import run_rows
from ._compiled.products import segment_rows

__all__ = ["segment_sums"]

#: Terms per chunk of segments (one thread's unit of work).
CHUNK_TERMS = 1 << 16


def segment_sums(data: np.ndarray, source: np.ndarray, weight: np.ndarray,
                 starts: np.ndarray, out: np.ndarray, *,
                 plus: np.ndarray | None = None) -> np.ndarray:
    """``out[a] = sum_{k in [starts[a], starts[a+1])} weight[k] * data[source[k]]``.

    With ``plus``, the entries gathered are ``data + plus`` (summed on the fly).

    Parameters
    ----------
    data : (n,) float array
    source : (K,) int array
        Indices into ``data``.
    weight : (K,) float array
    starts : (S,) int array
        First term of each segment; increasing, ``starts[0] = 0``, every segment
        non-empty (the last ends at ``K``).
    out : (S,) float64 array
    plus : (n,) float array, optional
        Added to ``data`` before the gather.

    Returns
    -------
    (S,) float array
        ``out`` (the same for any number of threads: each segment is summed in order).

    Examples
    --------
    >>> out = np.empty(2)
    >>> segment_sums(np.array([1.0, 2.0, 3.0]), np.array([0, 2, 1]), np.array([1.0, 1.0, -1.0]),
    ...              np.array([0, 2]), out).tolist()
    [4.0, -2.0]
    """
    bounds = np.searchsorted(starts, np.arange(0, len(source), CHUNK_TERMS), side="right") - 1
    bounds = np.unique(np.r_[0, bounds, len(starts)]).astype(np.int64)
    run_rows(segment_rows, bounds, data, data[:0] if plus is None else plus, source, weight,
             starts, out)
    return out
