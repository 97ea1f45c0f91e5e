"""Threads of the compiled loops: ``SPARSE_MESHFREE_THREADS``, else the usable cores.

Every compiled pass is a function of a range of rows that releases the GIL
(``nogil``); :func:`run_rows` splits the rows into contiguous groups of chunks
and calls it on a pool of Python threads (no numba parallel region: no
threading layer to choose, and no second compilation of the pass inside one).
Each row is computed by one thread, sequentially, so the results do not depend
on the number of threads, bit for bit.
"""

from __future__ import annotations

import functools
import itertools
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["GROUPS_PER_THREAD", "run_rows", "threads"]

#: Groups of chunks per thread (load balance against other processes on the cores).
GROUPS_PER_THREAD = 4

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None


def threads() -> int:
    """Threads asked for: ``SPARSE_MESHFREE_THREADS`` (a whole number >= 1), else the usable cores.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If ``SPARSE_MESHFREE_THREADS`` is not a whole number.
    """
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


def _executor(n: int) -> ThreadPoolExecutor:
    global _pool
    with _lock:
        if _pool is None or _pool._max_workers < n:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(n, thread_name_prefix="sparse_meshfree")
        return _pool


def run_rows(fn, bounds: np.ndarray, *args, n_threads: int | None = None,
             group_chunks: int | None = None, progress=None) -> list:
    """Call ``fn(r0, r1, *args)`` over the row chunks ``bounds`` on every thread.

    Parameters
    ----------
    fn : callable
        A compiled (``nogil``) function of a row range ``[r0, r1)``.
    bounds : (C + 1,) int array
        Row chunk bounds (:func:`~sparse_meshfree._compiled.layout.row_chunks`); a
        thread gets contiguous groups of chunks.
    *args
        The rest of ``fn``'s arguments.
    n_threads : int, optional
        Default :func:`threads`.
    group_chunks : int, optional
        Chunks per group (one call of ``fn``); the pool hands the groups to the threads
        as they come free, so a long pass waits for its threads once, at its end. Default:
        :data:`GROUPS_PER_THREAD` groups per thread.
    progress : callable, optional
        ``progress(r1)``: called in the calling thread after each group, in row order, with
        the end of the rows done so far.

    Returns
    -------
    list
        ``fn``'s results, one per group in row order.
    """
    nt = threads() if n_threads is None else max(1, int(n_threads))
    chunks = len(bounds) - 1
    if chunks <= 0:
        return []
    if group_chunks is not None:
        cuts = np.r_[np.arange(0, chunks, max(1, int(group_chunks))), chunks]
    else:
        groups = min(chunks, nt * GROUPS_PER_THREAD) if nt > 1 else 1
        cuts = np.unique(np.linspace(0, chunks, groups + 1).round().astype(np.int64))
    spans = [(int(bounds[a]), int(bounds[b])) for a, b in itertools.pairwise(cuts)]
    if nt == 1 or len(spans) == 1:
        calls = (functools.partial(fn, r0, r1, *args) for r0, r1 in spans)
    else:
        pool = _executor(nt)
        calls = [pool.submit(fn, r0, r1, *args).result for r0, r1 in spans]
    out = []
    for (_, r1), call in zip(spans, calls, strict=True):
        out.append(call())
        if progress is not None:
            progress(r1)
    return out
