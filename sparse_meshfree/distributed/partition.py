"""Recursive coordinate bisection of a particle set spread over MPI ranks.

Every rank passes its own particles; nothing moves while the cuts are found.
A group of ``k`` ranks (at first all ``P``) is cut across the longest side of
the bounding box of its particles into ``k // 2`` and ``k - k // 2`` ranks,
with the weight (the number of targets) split in the same ratio, until every
group is one rank. Each cut is exact: particles are ordered by ``(coordinate,
serial index)``, so ties (a lattice plane) are split by index and the result
does not depend on how the particles were spread over the ranks. A cut is
found by a 64-way search on the integer image of the coordinate (11 steps at
most) and then on the serial index, each step one ``Allreduce`` of 63 numbers
per group, on local data sorted once per level: ``O(log P)`` levels of
``O(n log n)`` local work and about 20 small reductions.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["bisection_owners", "ordered_keys"]

_INT64_MAX = np.iinfo(np.int64).max


def ordered_keys(x: np.ndarray) -> np.ndarray:
    """Integers in the order of the floats: ``a < b`` iff ``key(a) < key(b)`` (finite input).

    Parameters
    ----------
    x : (n,) float64 array

    Returns
    -------
    (n,) int64 array
        ``-0.0`` maps just below ``+0.0``.

    Examples
    --------
    >>> k = ordered_keys(np.array([-2.0, -0.5, -0.0, 0.0, 1e-300, 3.0]))
    >>> bool((np.diff(k) > 0).all())
    True
    """
    u = np.ascontiguousarray(x, dtype=np.float64).view(np.int64)
    return np.where(u >= 0, u, np.int64(-1) - (u & np.int64(_INT64_MAX)))


#: Probes per group and search step: each step narrows the bracket ``PROBES + 1``-fold with
#: one ``Allreduce`` (a 64-bit key range in 11 steps, not 64).
PROBES = 63


def _bisect(comm, mpi, low, high, count_at_most, target):
    """Per group, the smallest integer ``v`` in ``(low, high]`` with ``count_at_most(v) >= target``.

    ``low`` and ``high`` are Python ints per group with ``W(low) < target <= W(high)``; they
    are the same on every rank (they follow from reduced counts), so every rank stops
    at the same step.
    """
    low, high = list(low), list(high)
    while any(hi - lo > 1 for lo, hi in zip(low, high, strict=True)):
        probes = [[lo + (hi - lo) * (j + 1) // (PROBES + 1) for lo, hi in
                   zip(low, high, strict=True)] for j in range(PROBES)]
        w = np.zeros((PROBES, len(low)))
        comm.Allreduce(np.array([count_at_most(p) for p in probes], dtype=np.float64), w,
                       op=mpi.SUM)
        for g in range(len(low)):
            for j in range(PROBES):  # probes ascend: the first one that reaches the target
                if w[j, g] >= target[g]:
                    high[g] = min(high[g], probes[j][g])
                    break
                low[g] = max(low[g], probes[j][g])
    return high


def bisection_owners(comm, points: np.ndarray, weights: np.ndarray,
                     serial: np.ndarray) -> np.ndarray:
    """The rank that owns each local particle after recursive coordinate bisection.

    Collective over ``comm``.

    Parameters
    ----------
    comm : mpi4py.MPI.Intracomm
    points : (n, d) float array
        This rank's particles (``n`` may be 0).
    weights : (n,) float array
        Non-negative weights to balance (1 for a target, 0 for a ghost); a group
        whose weights are all zero is balanced by count.
    serial : (n,) int array
        Globally unique index of each particle (ties on a coordinate go by it).

    Returns
    -------
    (n,) int64 array
        Owner rank in ``[0, comm.size)``. A group of ``k`` ranks with weight ``W``
        gives its first ``k // 2`` ranks the smallest prefix of the order
        ``(coordinate, serial)`` whose weight reaches ``W (k // 2) / k``.
    """
    from ..solvers.petsc import mpi_module as mpi
    MPI = mpi()
    n, d = points.shape
    weights = np.asarray(weights, dtype=np.float64)
    serial = np.asarray(serial, dtype=np.int64)
    lo = np.zeros(n, dtype=np.int64)  # the group of each particle: ranks [lo, hi)
    hi = np.full(n, comm.size, dtype=np.int64)
    n_total = comm.allreduce(n, op=MPI.SUM)
    while True:
        groups = _active_groups(comm, MPI, lo, hi)
        if len(groups) == 0:
            return lo
        ng = len(groups)
        gid = np.searchsorted(groups[:, 0], lo)
        gid = np.where((gid < ng) & (groups[np.minimum(gid, ng - 1), 0] == lo)
                       & (hi - lo > 1), gid, -1)
        by_group = np.argsort(gid, kind="stable")
        by_group = by_group[gid[by_group] >= 0]
        gsorted = gid[by_group]
        start = np.searchsorted(gsorted, np.arange(ng), side="left")
        stop = np.searchsorted(gsorted, np.arange(ng), side="right")
        present = stop > start
        # the longest side of each group's bounding box
        box_lo = np.full((ng, d), np.inf)
        box_hi = np.full((ng, d), -np.inf)
        if present.any():
            pts = points[by_group]
            box_lo[present] = np.minimum.reduceat(pts, start[present], axis=0)
            box_hi[present] = np.maximum.reduceat(pts, start[present], axis=0)
        comm.Allreduce(MPI.IN_PLACE, box_lo, op=MPI.MIN)
        comm.Allreduce(MPI.IN_PLACE, box_hi, op=MPI.MAX)
        axis = np.argmax(box_hi - box_lo, axis=1)
        # the weights to balance (counts where a group has no weight)
        w = weights[by_group]
        totals = np.zeros(ng)
        comm.Allreduce(np.bincount(gsorted, w, minlength=ng).astype(np.float64), totals,
                       op=MPI.SUM)
        w = np.where(totals[gsorted] > 0, w, 1.0)
        comm.Allreduce(np.bincount(gsorted, w, minlength=ng).astype(np.float64), totals,
                       op=MPI.SUM)
        k = groups[:, 1] - groups[:, 0]
        target = totals * (k // 2) / k
        # local particles sorted by (group, key, serial); prefix sums of their weights
        key = ordered_keys(points[by_group, axis[gsorted]]) if len(by_group) else \
            np.zeros(0, dtype=np.int64)
        order = np.lexsort((serial[by_group], key, gsorted))
        by_group, ks, w = by_group[order], key[order], w[order]
        ss = serial[by_group]
        cw = np.concatenate([[0.0], np.cumsum(w)])
        first = np.where(present, ks[np.minimum(start, len(ks) - 1)] if len(ks) else 0,
                         _INT64_MAX)
        last = np.where(present, ks[np.maximum(stop - 1, 0)] if len(ks) else 0, -_INT64_MAX)
        comm.Allreduce(MPI.IN_PLACE, first, op=MPI.MIN)
        comm.Allreduce(MPI.IN_PLACE, last, op=MPI.MAX)
        cut = _bisect(comm, MPI, [int(v) - 1 for v in first], [int(v) for v in last],
                      functools.partial(_weight_below, cw, ks, start, stop), target)
        # ties at the cut key are split by serial index
        done = np.zeros(ng)
        comm.Allreduce(_weight_below(cw, ks, start, stop, [c - 1 for c in cut]), done,
                       op=MPI.SUM)
        t0 = [s + int(np.searchsorted(ks[s:e], c, side="left"))
              for s, e, c in zip(start, stop, cut, strict=True)]
        t1 = [s + int(np.searchsorted(ks[s:e], c, side="right"))
              for s, e, c in zip(start, stop, cut, strict=True)]
        tie = _bisect(comm, MPI, [-1] * ng, [n_total] * ng,
                      functools.partial(_weight_below, cw, ss, t0, t1), target - done)
        g = gid[by_group]
        cut_key, cut_serial = np.array(cut, dtype=np.int64)[g], np.array(tie, dtype=np.int64)[g]
        left = (ks < cut_key) | ((ks == cut_key) & (ss <= cut_serial))
        middle = lo[by_group] + (k // 2)[g]
        lo[by_group] = np.where(left, lo[by_group], middle)
        hi[by_group] = np.where(left, middle, hi[by_group])


def _weight_below(cw, sorted_values, starts, stops, bounds):
    """Per segment ``[start, stop)`` of ``sorted_values``: the weight of values ``<= bound``."""
    pos = [s + int(np.searchsorted(sorted_values[s:e], v, side="right"))
           for s, e, v in zip(starts, stops, bounds, strict=True)]
    return cw[pos] - cw[np.asarray(starts, dtype=np.int64)]


def _active_groups(comm, MPI, lo, hi):
    """(G, 2) int array: the groups ``[first rank, end rank)`` of more than one rank, by rank."""
    mine = np.unique(lo[hi - lo > 1])
    firsts = np.zeros(comm.size, dtype=np.int64)
    mask = np.zeros(comm.size, dtype=np.int64)
    mask[mine] = 1
    comm.Allreduce(mask, firsts, op=MPI.MAX)
    los = np.flatnonzero(firsts)
    if len(los) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    # the end of a group: from any particle in it (every rank sees the same split history)
    ends = np.zeros(comm.size, dtype=np.int64)
    have = hi - lo > 1
    ends[lo[have]] = hi[have]
    comm.Allreduce(MPI.IN_PLACE, ends, op=MPI.MAX)
    return np.stack([los, ends[los]], axis=1)
