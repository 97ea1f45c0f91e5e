"""The annulus of the boundary studies as rules of the distributed tests: the circles and
their normals as functions of the points (a rank sees its own particles only)."""

from __future__ import annotations

import numpy as np
from _mpi_helpers import pieces

from sparse_meshfree.bench._annulus import HOLE_CENTRE, HOLE_RADIUS, OUTER_RADIUS
from sparse_meshfree.bench.boundaries import gradient

CENTRE = np.asarray(HOLE_CENTRE)


def on_hole(x):
    """(G,) bool: the points on the hole's circle."""
    return np.abs(np.linalg.norm(x - CENTRE, axis=1) - HOLE_RADIUS) <= 1e-9


def on_circle(x):
    """(G,) bool: the points on the outer circle."""
    return np.abs(np.linalg.norm(x, axis=1) - OUTER_RADIUS) <= 1e-9


def normal(x):
    """(G, 2) outward unit normals: into the hole on the hole, out of the disc elsewhere."""
    n = np.where(on_hole(x)[:, None], CENTRE - x, x)
    return n / np.linalg.norm(n, axis=1)[:, None]


def flux(x):
    """(G,) ``n . grad u`` of the studies' manufactured ``u``."""
    return np.sum(gradient(x) * normal(x), axis=1)


def split(p, targets, comm, seed, *, normals=True):
    """This rank's ``DistributedOperators`` of a random piece of the annulus particles ``p``
    (correction 3, delta 1.75, ``targets`` a (N,) bool mask; with ``p.normals`` unless
    ``normals`` is False) and the (N,) order of the pieces' particles over the ranks."""
    from sparse_meshfree.distributed import DistributedOperators

    parts = pieces(p.n, comm.size, seed=seed)
    mine = parts[comm.rank]
    ops = DistributedOperators(p.points[mine], p.volumes[mine], h=p.h[mine], delta=1.75,
                               correction=3, targets=targets[mine],
                               normals=p.normals[mine] if normals else None, comm=comm)
    return ops, np.concatenate(parts)
