"""Weighted segment sums of gathered entries: ``out[a] = sum_k weight[k] data[source[k]]``.

The kernel behind in-place folds of a matrix by a column map
(:class:`~sparse_meshfree.solvers.folding.FoldPlan`): entries of one matrix are
gathered, weighted and summed in contiguous segments into the entries of
another, with no temporaries of either's size beyond one preallocated buffer
(numpy) or none at all (a fused compiled loop, when numba is available).
"""

from __future__ import annotations

import numpy as np

from . import jit

__all__ = ["segment_sums"]


def segment_sums(data: np.ndarray, source: np.ndarray, weight: np.ndarray,
                 starts: np.ndarray, out: np.ndarray, buffer: np.ndarray,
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
    buffer : (K,) float64 array
        Workspace of the numpy path.
    plus : (n,) float array, optional
        Added to ``data`` before the gather.

    Returns
    -------
    (S,) float array
        ``out``.

    Examples
    --------
    >>> out = np.empty(2)
    >>> segment_sums(np.array([1.0, 2.0, 3.0]), np.array([0, 2, 1]), np.array([1.0, 1.0, -1.0]),
    ...              np.array([0, 2]), out, np.empty(3)).tolist()
    [4.0, -2.0]
    """
    if jit.enabled():
        _compiled(data, data[:0] if plus is None else plus, source, weight, starts, out)
        return out
    np.take(data, source, out=buffer)
    if plus is not None:
        buffer += plus[source]
    buffer *= weight
    np.add.reduceat(buffer, starts, out=out)
    return out


if jit.available():  # pragma: no cover - exercised only where numba is installed
    numba = jit.numba

    @numba.njit(cache=True, nogil=True)
    def _compiled(data, plus, source, weight, starts, out):
        """The weighted segment sums of ``data (+ plus, unless it is empty)``."""
        add = len(plus) > 0
        count, total = len(starts), len(source)
        for a in range(count):
            acc = 0.0
            for k in range(starts[a], starts[a + 1] if a + 1 < count else total):
                value = data[source[k]]
                if add:
                    value += plus[source[k]]
                acc += weight[k] * value
            out[a] = acc
else:  # pragma: no cover - numba missing
    def _compiled(data, plus, source, weight, starts, out):
        raise RuntimeError("numba is not installed")
