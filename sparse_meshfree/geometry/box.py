"""An axis-aligned box ``lower <= x <= upper`` in 1, 2 or 3 dimensions."""

from __future__ import annotations

import itertools

import numpy as np

from ..validation import as_float_array
from .base import Domain
from .pieces import Curve, EndPoint, Surface

__all__ = ["Box"]


class Box(Domain):
    """The box ``lower <= x <= upper``.

    Parameters
    ----------
    lower, upper : (d,) float array
        Opposite corners, ``lower < upper`` on every axis (d = 1, 2, 3).

    Examples
    --------
    >>> b = Box([0.0, 0.0], [2.0, 1.0])
    >>> b.contains([[1.0, 0.5], [3.0, 0.5]]).tolist()
    [True, False]
    >>> b.distance([[1.0, 0.5]]).tolist(), b.normal([[1.9, 0.5]]).tolist()
    ([-0.5], [[1.0, 0.0]])
    """

    def __init__(self, lower, upper):
        lo = as_float_array("lower", np.atleast_1d(lower), ndim=1).copy()
        hi = as_float_array("upper", np.atleast_1d(upper), ndim=1).copy()
        if lo.shape != hi.shape or lo.size not in (1, 2, 3):
            raise ValueError(f"lower and upper must have 1, 2 or 3 entries each, got "
                             f"lower={lower!r}, upper={upper!r}")
        if (hi <= lo).any():
            raise ValueError(f"need lower < upper on every axis, got lower={lower!r}, "
                             f"upper={upper!r}")
        self.lower, self.upper = lo, hi
        self.dim = lo.size
        for a in (lo, hi):
            a.flags.writeable = False

    def __repr__(self) -> str:
        return f"Box({self.lower.tolist()}, {self.upper.tolist()})"

    @property
    def bounds(self):
        return self.lower.copy(), self.upper.copy()

    @property
    def measure(self) -> float:
        return float(np.prod(self.upper - self.lower))

    def _contains(self, x):
        return ((x >= self.lower) & (x <= self.upper)).all(axis=1)

    def _distance(self, x):
        centre = 0.5 * (self.lower + self.upper)
        q = np.abs(x - centre) - 0.5 * (self.upper - self.lower)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)

    def _normal(self, x):
        centre = 0.5 * (self.lower + self.upper)
        q = np.abs(x - centre) - 0.5 * (self.upper - self.lower)
        sign = np.where(x >= centre, 1.0, -1.0)
        out = np.zeros_like(x)
        rows = np.arange(len(x))
        out[rows, np.argmax(q, axis=1)] = sign[rows, np.argmax(q, axis=1)]
        gap = np.maximum(q, 0.0) * sign
        norm = np.linalg.norm(gap, axis=1)
        away = norm > 0.0
        out[away] = gap[away] / norm[away, None]
        return out

    def boundary_pieces(self):
        lo, hi, d = self.lower, self.upper, self.dim
        if d == 1:
            return [EndPoint(lo.copy(), np.array([-1.0])), EndPoint(hi.copy(), np.array([1.0]))]
        if d == 2:
            corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
            from .polygon import segment

            return [segment(corners[k], corners[(k + 1) % 4]) for k in range(4)]
        return self._edges() + self._faces()

    def _edges(self):
        lo, hi = self.lower, self.upper
        edges = []
        for a in range(3):
            b, c = (a + 1) % 3, (a + 2) % 3
            for sb, sc in itertools.product((0, 1), repeat=2):
                start = lo.copy()
                start[b] = (lo, hi)[sb][b]
                start[c] = (lo, hi)[sc][c]
                stop = start.copy()
                stop[a] = hi[a]
                n = np.zeros(3)
                n[b] = 1.0 if sb else -1.0
                n[c] = 1.0 if sc else -1.0
                n /= np.sqrt(2.0)
                edges.append(_straight(start, stop, n))
        return edges

    def _faces(self):
        lo, hi = self.lower, self.upper
        faces = []
        for a in range(3):
            others = [b for b in range(3) if b != a]
            for side, value in ((-1.0, lo[a]), (1.0, hi[a])):
                n = np.zeros(3)
                n[a] = side

                def project(x, a=a, value=value, n=n):
                    y = x.copy()
                    y[:, a] = value
                    return y, np.broadcast_to(n, x.shape).copy()

                def keep(x, others=others):
                    return ((x[:, others] > lo[others]) & (x[:, others] < hi[others])).all(axis=1)

                start = 0.5 * (lo + hi)
                start[a] = value
                faces.append(Surface(project, keep, start))
        return faces


def _straight(start: np.ndarray, stop: np.ndarray, normal: np.ndarray) -> Curve:
    """The segment ``start -> stop`` (any dimension) with one fixed normal."""
    start, stop, normal = (np.array(v, dtype=float) for v in (start, stop, normal))

    def point(t):
        t = np.asarray(t, dtype=float)[:, None]
        return (1.0 - t) * start + t * stop

    def nrm(t):
        return np.broadcast_to(normal, (np.size(t), normal.size)).copy()

    return Curve(point, nrm, 0.0, 1.0)
