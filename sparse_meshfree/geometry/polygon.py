"""A simple polygon in 2D (its vertices in order, either orientation)."""

from __future__ import annotations

import numpy as np

from ..validation import as_float_array
from . import _polygon
from .base import Domain
from .pieces import Curve

__all__ = ["Polygon", "segment"]

def segment(start, stop) -> Curve:
    """The segment ``start -> stop`` (2D) with the normal on its right (outward when the
    boundary runs counter-clockwise)."""
    start, stop = np.asarray(start, dtype=float), np.asarray(stop, dtype=float)
    e = stop - start
    normal = np.array([e[1], -e[0]]) / np.hypot(e[0], e[1])

    def point(t):
        t = np.asarray(t, dtype=float)[:, None]
        return (1.0 - t) * start + t * stop

    def nrm(t):
        return np.broadcast_to(normal, (np.size(t), 2)).copy()

    return Curve(point, nrm, 0.0, 1.0)


class Polygon(Domain):
    """The closed region inside a simple polygon.

    Parameters
    ----------
    vertices : (V, 2) float array
        The corners in order (clockwise or counter-clockwise; V >= 3), not repeated at
        the end.

    Examples
    --------
    >>> L = Polygon([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]])
    >>> L.contains([[0.5, 1.5], [1.5, 1.5]]).tolist()
    [True, False]
    >>> L.measure
    3.0
    """

    dim = 2

    def __init__(self, vertices):
        v = as_float_array("vertices", vertices, ndim=2, shape=(None, 2)).copy()
        if len(v) < 3:
            raise ValueError(f"vertices must hold at least 3 corners, got {len(v)}")
        area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if area == 0.0:
            raise ValueError("vertices: the polygon has zero area")
        if area < 0.0:
            v = v[::-1].copy()
        e = np.roll(v, -1, axis=0) - v
        length = np.hypot(e[:, 0], e[:, 1])
        if (length == 0.0).any():
            k = int(np.flatnonzero(length == 0.0)[0])
            raise ValueError(f"vertices[{k}] repeats the next vertex {v[k].tolist()!r}")
        self.vertices = v
        self.vertices.flags.writeable = False
        self._edge = e
        self._edge_normal = np.stack([e[:, 1], -e[:, 0]], axis=1) / length[:, None]
        self._area = abs(area)
        self._strips = None

    def __repr__(self) -> str:
        return f"Polygon({self.vertices.tolist()})"

    @property
    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def measure(self) -> float:
        return self._area

    def _nearest(self, x):
        """Distance to the boundary (P,), nearest edge (P,) and nearest point (P, 2)."""
        dist = np.empty(len(x))
        edge = np.zeros(len(x), dtype=np.int64)
        u = np.empty(len(x))
        _polygon.nearest_edges(np.ascontiguousarray(x), self.vertices, dist, edge, u)
        near = self.vertices[edge] + u[:, None] * self._edge[edge]
        return dist, edge, near

    def _contains(self, x):
        """Ray parity, or within round-off of an edge (the closed set), with the edges
        bucketed in horizontal strips (:func:`._polygon.strips`)."""
        if self._strips is None:
            self._strips = _polygon.strips(self.vertices, 1e-12 * self._scale)
        inside = np.empty(len(x), dtype=bool)
        _polygon.contains_in_strips(np.ascontiguousarray(x), self.vertices, *self._strips,
                                    1e-12 * self._scale, inside)
        return inside

    @property
    def _scale(self) -> float:
        lo, hi = self.bounds
        return float(np.max(hi - lo))

    def _distance(self, x):
        dist, _, _ = self._nearest(x)
        return np.where(self._contains(x), -dist, dist)

    def _normal(self, x):
        dist, edge, near = self._nearest(x)
        sign = np.where(self._contains(x), -1.0, 1.0)
        out = self._edge_normal[edge].copy()
        away = dist > 1e-12 * self._scale
        out[away] = sign[away, None] * (x[away] - near[away]) / dist[away, None]
        return out

    def boundary_pieces(self):
        v = self.vertices
        return [segment(v[k], v[(k + 1) % len(v)]) for k in range(len(v))]
