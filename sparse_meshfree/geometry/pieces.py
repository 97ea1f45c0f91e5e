"""Pieces of a boundary: the end points of 1D domains, curves in 2D, surfaces in 3D.

:func:`~sparse_meshfree.fill` places the boundary particles piece by piece:

* :class:`EndPoint` (1D): one particle, normal ``-1`` or ``+1``;
* :class:`Curve` (2D, or a 3D edge): a parametrised curve ``x(t)``, ``t`` in
  ``[t0, t1]``, walked at the local spacing (:func:`walk`) with both ends on it (the
  corners) unless it is closed;
* :class:`Surface` (3D): a projection onto the surface and a test of which projected
  points belong to the piece; sampled by the advancing front on the surface.

Each piece knows its outward unit normal; a set operation keeps a sub-range of a curve
(:meth:`Curve.clip`) or restricts a surface's ``keep`` test, and flips the normal of the
subtracted domain's pieces.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["Curve", "EndPoint", "Surface", "walk"]

#: Samples of a curve per expected particle when :func:`walk` integrates ``1 / s``.
SAMPLES_PER_PARTICLE = 16


@dataclass(frozen=True)
class EndPoint:
    """The end of an interval: ``point`` (1,) and outward ``normal`` (1,) (``-1`` or ``+1``)."""

    point: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class Curve:
    """A curve ``x(t)``, ``t0 <= t <= t1``, with its outward unit normal ``n(t)``.

    Parameters
    ----------
    point : callable (T,) -> (T, D)
    normal : callable (T,) -> (T, D)
        Outward unit normals (before ``flip``).
    t0, t1 : float
    closed : bool
        ``x(t0) == x(t1)``: no corner, the walk does not repeat the end.
    flip : bool
        The normal points the other way (a subtracted domain's boundary).
    axis : bool
        The curve lies on the axis ``r = 0`` of a radial coordinate system.
    """

    point: Callable
    normal_: Callable
    t0: float
    t1: float
    closed: bool = False
    flip: bool = False
    axis: bool = False

    def normal(self, t: np.ndarray) -> np.ndarray:
        """(T, D) outward unit normals at the parameters ``t`` (T,)."""
        n = self.normal_(t)
        return -n if self.flip else n

    def clip(self, inside: Callable[[np.ndarray], np.ndarray], *, flip: bool = False,
             samples: int = 4096) -> list[Curve]:
        """The parts of the curve where ``inside(points) -> (T,) float`` is negative.

        ``inside`` is a signed distance (negative where the part is kept). The ends of
        the parts are found by bisection to round-off: they are the corners where this
        curve meets another domain's boundary.
        """
        t = np.linspace(self.t0, self.t1, samples + 1)
        f = inside(self.point(t))
        keep = f < 0.0
        if keep.all():
            return [replace(self, flip=self.flip ^ flip)]
        if not keep.any():
            return []
        change = np.flatnonzero(keep[1:] != keep[:-1])
        lo, hi = t[change].copy(), t[change + 1].copy()
        klo = keep[change]
        for _ in range(60):  # bisection on "kept" (robust where inside() is flat, = 0)
            mid = 0.5 * (lo + hi)
            same = (inside(self.point(mid)) < 0.0) == klo
            lo = np.where(same, mid, lo)
            hi = np.where(same, hi, mid)
        roots = 0.5 * (lo + hi)
        edges = np.concatenate([[self.t0], roots, [self.t1]])
        starts_inside = [bool(keep[0])]
        for _ in roots:
            starts_inside.append(not starts_inside[-1])
        parts = [(a, b) for a, b, k in zip(edges[:-1], edges[1:], starts_inside, strict=True)
                 if k and b > a]
        if self.closed and keep[0] and keep[-1] and len(parts) > 1:
            # the part through t0 == t1 is one part: run it past t1
            (_a0, b0), (an, _) = parts[0], parts[-1]
            period = self.t1 - self.t0
            parts = [(an, b0 + period), *parts[1:-1]]
        return [replace(self, t0=float(a), t1=float(b), closed=False, flip=self.flip ^ flip)
                for a, b in parts]


@dataclass(frozen=True)
class Surface:
    """A surface of a 3D domain, sampled by the advancing front on it.

    Parameters
    ----------
    project : callable (P, 3) -> ((P, 3), (P, 3))
        The nearest points of the surface and their outward unit normals (before ``flip``).
    keep : callable (P, 3) -> (P,) bool
        Which projected points belong to this piece (e.g. inside a face's rectangle, or
        outside the other domain of a union).
    start : (3,) float array
        A point of the piece where the front may start if no other particle is near.
    flip : bool
        The normal points the other way.
    """

    project: Callable
    keep: Callable
    start: np.ndarray
    flip: bool = False
    restrict: tuple = field(default=())

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projected points (P, 3) and outward unit normals (P, 3)."""
        x, n = self.project(points)
        return x, (-n if self.flip else n)

    def kept(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool: the projected points of this piece (and of every restriction)."""
        ok = self.keep(points)
        for f in self.restrict:
            ok &= f(points) < 0.0
        return ok

    def restricted(self, inside: Callable, *, flip: bool = False) -> Surface:
        """The part where the signed function ``inside`` is negative."""
        return replace(self, restrict=(*self.restrict, inside), flip=self.flip ^ flip)


def walk(curve: Curve, spacing: Callable[[np.ndarray], np.ndarray], *,
         scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameters and points of particles along a curve at the local spacing.

    The count is ``round(integral of ds / s)`` (at least 1 interval, 3 on a closed curve)
    and the particles sit at equal steps of that integral, so their arc-length gaps follow
    ``s``; an open curve's two ends are particles.

    Parameters
    ----------
    curve : Curve
    spacing : callable (P, D) -> (P,)
    scale : float
        A typical spacing (sets the sampling of the integral).

    Returns
    -------
    t : (K,) float array
    points : (K, D) float array
        Exactly ``curve.point(t)``.
    """
    t = np.linspace(curve.t0, curve.t1, 257)
    x = curve.point(t)
    length = float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())
    samples = int(min(max(256, SAMPLES_PER_PARTICLE * length / scale), 4_000_000))
    t = np.linspace(curve.t0, curve.t1, samples + 1)
    x = curve.point(t)
    ds = np.linalg.norm(np.diff(x, axis=0), axis=1)
    mid = curve.point(0.5 * (t[1:] + t[:-1]))
    f = np.concatenate([[0.0], np.cumsum(ds / spacing(mid))])
    total = f[-1]
    intervals = max(3 if curve.closed else 1, int(np.rint(total)))
    targets = np.linspace(0.0, total, intervals + 1)
    if curve.closed:
        targets = targets[:-1]
    tk = np.interp(targets, f, t)
    if not curve.closed:
        tk[0], tk[-1] = curve.t0, curve.t1
    return tk, curve.point(tk)
