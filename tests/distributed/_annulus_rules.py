"""The annulus of the boundary studies as rules of the distributed tests: the circles and
their normals as functions of the points (a rank sees its own particles only)."""

from __future__ import annotations

import numpy as np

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
