"""A ball ``|x - centre| <= radius``: an interval in 1D, a disc in 2D, a ball in 3D."""

from __future__ import annotations

import math

import numpy as np

from ..validation import as_float_array, positive_scalar
from .base import Domain
from .pieces import Curve, EndPoint, Surface

__all__ = ["Ball"]


class Ball(Domain):
    """The ball ``|x - centre| <= radius``.

    Parameters
    ----------
    center : (d,) float array
        d = 1, 2, 3.
    radius : float

    Examples
    --------
    >>> disc = Ball([0.0, 0.0], 1.0)
    >>> disc.distance([[0.5, 0.0], [0.0, 2.0]]).tolist()
    [-0.5, 1.0]
    >>> disc.normal([[0.0, 0.5]]).tolist()
    [[0.0, 1.0]]
    """

    def __init__(self, center, radius):
        c = as_float_array("center", np.atleast_1d(center), ndim=1).copy()
        if c.size not in (1, 2, 3):
            raise ValueError(f"center must have 1, 2 or 3 entries, got {center!r}")
        self.center = c
        self.center.flags.writeable = False
        self.radius = positive_scalar("radius", radius)
        self.dim = c.size

    def __repr__(self) -> str:
        return f"Ball({self.center.tolist()}, {self.radius!r})"

    @property
    def bounds(self):
        return self.center - self.radius, self.center + self.radius

    @property
    def measure(self) -> float:
        d = self.dim
        return math.pi ** (d / 2) / math.gamma(d / 2 + 1) * self.radius**d

    def _distance(self, x):
        return np.linalg.norm(x - self.center, axis=1) - self.radius

    def _normal(self, x):
        v = x - self.center
        norm = np.linalg.norm(v, axis=1)
        out = np.zeros_like(v)
        out[:, 0] = 1.0  # the centre: any direction
        ok = norm > 0.0
        out[ok] = v[ok] / norm[ok, None]
        return out

    def boundary_pieces(self):
        c, r = self.center, self.radius
        if self.dim == 1:
            return [EndPoint(c - r, np.array([-1.0])), EndPoint(c + r, np.array([1.0]))]
        if self.dim == 2:
            def point(t):
                t = np.asarray(t, dtype=float)
                return np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], axis=1)

            def normal(t):
                t = np.asarray(t, dtype=float)
                return np.stack([np.cos(t), np.sin(t)], axis=1)

            return [Curve(point, normal, 0.0, 2.0 * math.pi, closed=True)]

        def project(x):
            n = self._normal(x)
            return c + r * n, n

        def keep(x):
            return np.ones(len(x), dtype=bool)

        return [Surface(project, keep, c + np.array([0.0, 0.0, r]))]
