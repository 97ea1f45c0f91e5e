"""Union, intersection and difference of two domains (``a | b``, ``a & b``, ``a - b``).

The signed distance combines as ``min`` (union), ``max`` (intersection) and
``max(d_a, -d_b)`` (difference): exact on the boundary and in sign, a lower bound of the
distance elsewhere. The normal is that of the operand whose boundary is the nearer one.
The boundary keeps the parts of each operand's pieces that lie on the result's boundary
(a curve is cut where it crosses the other operand's boundary: there lie the corners).
"""

from __future__ import annotations

import numpy as np

from .base import SET_OPERATIONS, Domain
from .pieces import Curve, EndPoint, Surface

__all__ = ["Difference", "Intersection", "Union"]


def _clip(pieces, inside, *, flip=False):
    """The parts of ``pieces`` where ``inside(points) < 0`` (a signed function)."""
    out = []
    for p in pieces:
        if isinstance(p, EndPoint):
            if inside(p.point[None])[0] < 0.0:
                out.append(EndPoint(p.point, -p.normal if flip else p.normal))
        elif isinstance(p, Curve):
            out.extend(p.clip(inside, flip=flip))
        elif isinstance(p, Surface):
            out.append(p.restricted(inside, flip=flip))
        else:  # pragma: no cover - a new kind of piece
            raise TypeError(f"unknown boundary piece {p!r}")
    return out


class _Binary(Domain):
    symbol = "?"

    def __init__(self, a: Domain, b: Domain):
        for name, v in (("a", a), ("b", b)):
            if not isinstance(v, Domain):
                raise TypeError(f"{name} must be a Domain, got {type(v).__name__}: {v!r}")
        if a.dim != b.dim:
            raise ValueError(f"the domains have different dimensions: {a!r} is {a.dim}D, "
                             f"{b!r} is {b.dim}D")
        self.a, self.b, self.dim = a, b, a.dim

    def __repr__(self) -> str:
        return f"({self.a!r} {self.symbol} {self.b!r})"

    def _pick_normal(self, x, use_a):
        out = self.b._normal(x)
        if use_a.any():
            out[use_a] = self.a._normal(x[use_a])
        return out


class Union(_Binary):
    """Points in ``a`` or in ``b``."""

    symbol = "|"

    @property
    def bounds(self):
        (la, ua), (lb, ub) = self.a.bounds, self.b.bounds
        return np.minimum(la, lb), np.maximum(ua, ub)

    def _contains(self, x):
        return self.a._contains(x) | self.b._contains(x)

    def _distance(self, x):
        return np.minimum(self.a._distance(x), self.b._distance(x))

    def _normal(self, x):
        return self._pick_normal(x, self.a._distance(x) <= self.b._distance(x))

    def boundary_pieces(self):
        a, b = self.a, self.b
        return (_clip(a.boundary_pieces(), lambda x: -b._distance(x))
                + _clip(b.boundary_pieces(), lambda x: -a._distance(x)))


class Intersection(_Binary):
    """Points in both ``a`` and ``b``."""

    symbol = "&"

    @property
    def bounds(self):
        (la, ua), (lb, ub) = self.a.bounds, self.b.bounds
        lo, hi = np.maximum(la, lb), np.minimum(ua, ub)
        if (hi < lo).any():
            raise ValueError(f"{self!r}: the domains do not overlap")
        return lo, hi

    def _contains(self, x):
        return self.a._contains(x) & self.b._contains(x)

    def _distance(self, x):
        return np.maximum(self.a._distance(x), self.b._distance(x))

    def _normal(self, x):
        return self._pick_normal(x, self.a._distance(x) >= self.b._distance(x))

    def boundary_pieces(self):
        a, b = self.a, self.b
        return (_clip(a.boundary_pieces(), b._distance)
                + _clip(b.boundary_pieces(), a._distance))


class Difference(_Binary):
    """Points in ``a`` and not in the interior of ``b``."""

    symbol = "-"

    @property
    def bounds(self):
        return self.a.bounds

    def _contains(self, x):
        return self.a._contains(x) & (self.b._distance(x) >= 0.0)

    def _distance(self, x):
        return np.maximum(self.a._distance(x), -self.b._distance(x))

    def _normal(self, x):
        use_a = self.a._distance(x) >= -self.b._distance(x)
        out = -self.b._normal(x)
        if use_a.any():
            out[use_a] = self.a._normal(x[use_a])
        return out

    def boundary_pieces(self):
        a, b = self.a, self.b
        return (_clip(a.boundary_pieces(), lambda x: -b._distance(x))
                + _clip(b.boundary_pieces(), a._distance, flip=True))


SET_OPERATIONS.update({"|": Union, "&": Intersection, "-": Difference})
