"""Compiled point-polygon queries: ray-crossing parity and the nearest edge."""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["nearest_edges", "parity"]


@numba.njit(cache=True, nogil=True)
def parity(points, vertices, out):
    """``out[p]`` = True when a ray from ``points[p]`` towards +x crosses the polygon's
    edges an odd number of times."""
    nv = vertices.shape[0]
    for p in range(points.shape[0]):
        px, py = points[p, 0], points[p, 1]
        inside = False
        for e in range(nv):
            ax, ay = vertices[e, 0], vertices[e, 1]
            f = e + 1 if e + 1 < nv else 0
            bx, by = vertices[f, 0], vertices[f, 1]
            if (ay > py) != (by > py):
                xc = ax + (py - ay) * (bx - ax) / (by - ay)
                if px < xc:
                    inside = not inside
        out[p] = inside


@numba.njit(cache=True, nogil=True)
def nearest_edges(points, vertices, dist, edge, u):
    """The nearest edge of each point, its parameter ``u`` in [0, 1] and the distance."""
    nv = vertices.shape[0]
    for p in range(points.shape[0]):
        px, py = points[p, 0], points[p, 1]
        best = np.inf
        for e in range(nv):
            ax, ay = vertices[e, 0], vertices[e, 1]
            f = e + 1 if e + 1 < nv else 0
            ex, ey = vertices[f, 0] - ax, vertices[f, 1] - ay
            t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
            t = min(max(t, 0.0), 1.0)
            dx, dy = px - ax - t * ex, py - ay - t * ey
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
                edge[p] = e
                u[p] = t
        dist[p] = np.sqrt(best)
