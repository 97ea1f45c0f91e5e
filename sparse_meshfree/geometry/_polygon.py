"""Compiled point-polygon queries: ray-crossing parity (edges bucketed in strips) and the
nearest edge."""

from __future__ import annotations

import numpy as np

from ..jit import compiled

__all__ = ["contains_in_strips", "nearest_edges", "strips"]


@compiled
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


def strips(vertices: np.ndarray, tol: float):
    """Edges bucketed by horizontal strips: ``(lower y, 1 / strip height, count, ptr, edges)``.

    Every edge is listed in each strip its y-range (widened by ``tol``) meets, so a point's
    horizontal ray and its on-edge test need only its own strip's edges.
    """
    nv = len(vertices)
    a, b = vertices, np.roll(vertices, -1, axis=0)
    ylo = np.minimum(a[:, 1], b[:, 1]) - tol
    yhi = np.maximum(a[:, 1], b[:, 1]) + tol
    lo, hi = float(ylo.min()), float(yhi.max())
    count = max(1, min(4 * nv, 1 << 16))
    inv = count / (hi - lo)
    first = np.clip(np.floor((ylo - lo) * inv).astype(np.int64), 0, count - 1)
    last = np.clip(np.floor((yhi - lo) * inv).astype(np.int64), 0, count - 1)
    span = last - first + 1
    edge = np.repeat(np.arange(nv), span)
    strip = np.repeat(first, span) + (np.arange(span.sum()) - np.repeat(np.cumsum(span) - span,
                                                                        span))
    order = np.argsort(strip, kind="stable")
    ptr = np.zeros(count + 1, dtype=np.int64)
    np.add.at(ptr, strip + 1, 1)
    return lo, inv, count, np.cumsum(ptr), edge[order].astype(np.int64)


@compiled
def contains_in_strips(points, vertices, lo, inv, count, ptr, edges, tol, out):
    """``out[p]``: ``points[p]`` is inside (odd ray parity) or within ``tol`` of an edge."""
    nv = vertices.shape[0]
    for p in range(points.shape[0]):
        px, py = points[p, 0], points[p, 1]
        k = int(np.floor((py - lo) * inv))
        if k < 0 or k >= count:
            out[p] = False
            continue
        inside = False
        near = False
        for m in range(ptr[k], ptr[k + 1]):
            e = edges[m]
            ax, ay = vertices[e, 0], vertices[e, 1]
            f = e + 1 if e + 1 < nv else 0
            bx, by = vertices[f, 0], vertices[f, 1]
            if (ay > py) != (by > py):
                xc = ax + (py - ay) * (bx - ax) / (by - ay)
                if px < xc:
                    inside = not inside
            ex, ey = bx - ax, by - ay
            t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
            t = min(max(t, 0.0), 1.0)
            dx, dy = px - ax - t * ex, py - ay - t * ey
            if dx * dx + dy * dy <= tol * tol:
                near = True
        out[p] = inside or near
