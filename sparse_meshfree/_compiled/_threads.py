"""Threads of the compiled loops: ``SPARSE_MESHFREE_THREADS``, else the usable cores.

Every parallel loop of :mod:`sparse_meshfree._compiled` hands whole rows to
threads (each row is computed by one thread, sequentially), so the results do
not depend on the number of threads, bit for bit.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import numba

__all__ = ["max_threads", "threads", "using_threads"]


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


def max_threads() -> int:
    """Threads numba's pool has (``NUMBA_NUM_THREADS``, fixed when numba starts)."""
    return int(numba.config.NUMBA_NUM_THREADS)


@contextmanager
def using_threads(n: int | None = None):
    """Run the enclosed compiled loops on ``n`` threads (default :func:`threads`).

    ``n`` is capped at numba's pool size; the previous count is restored on exit.
    """
    n = threads() if n is None else max(1, int(n))
    old = numba.get_num_threads()
    numba.set_num_threads(min(n, max_threads()))
    try:
        yield numba.get_num_threads()
    finally:
        numba.set_num_threads(old)
