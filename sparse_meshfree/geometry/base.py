"""The domain protocol: ``dim``, ``contains``, signed ``distance``, ``normal``, set operations.

A domain is a closed region of ``R^d`` (d = 1, 2, 3). Every method is vectorised over
points. Besides the four queries of the protocol, a domain tells :func:`~sparse_meshfree.fill`
where its boundary is: :meth:`Domain.boundary_pieces` (curves in 2D, surfaces in 3D, end
points in 1D) and a bounding box (:attr:`Domain.bounds`).
"""

from __future__ import annotations

import numpy as np

from ..validation import as_float_array

__all__ = ["SET_OPERATIONS", "Domain", "check_points"]


def check_points(points, dim: int) -> np.ndarray:
    """``points`` as a finite ``(P, dim)`` float array (one point ``(dim,)`` is promoted).

    Parameters
    ----------
    points : (P, dim) or (dim,) float array
    dim : int

    Returns
    -------
    (P, dim) float array
    """
    a = np.asarray(points, dtype=float) if not isinstance(points, (str, bytes)) else points
    if isinstance(a, np.ndarray) and a.ndim == 1 and a.shape == (dim,):
        a = a[None, :]
    return as_float_array("points", a, ndim=2, shape=(None, dim))


class Domain:
    """A region of ``R^d``: the base of :class:`Box`, :class:`Ball`, :class:`Polygon`, ...

    Subclasses define :attr:`dim`, :attr:`bounds`, :meth:`_distance` (signed, negative
    inside), :meth:`_normal` (outward unit normal of the nearest boundary point) and
    :meth:`boundary_pieces`; :meth:`contains` is ``distance <= 0`` unless overridden.
    ``a | b``, ``a & b`` and ``a - b`` are the union, intersection and difference.
    """

    dim: int

    # -- the protocol -----------------------------------------------------
    def contains(self, points) -> np.ndarray:
        """Which points lie in the closed domain.

        Parameters
        ----------
        points : (P, d) float array

        Returns
        -------
        (P,) bool array
        """
        return self._contains(check_points(points, self.dim))

    def distance(self, points) -> np.ndarray:
        """Signed distance to the boundary: negative inside, positive outside.

        Parameters
        ----------
        points : (P, d) float array

        Returns
        -------
        (P,) float array
            Exact for the primitives; for set operations the usual min/max
            combination (exact on the boundary and in sign, a bound elsewhere).
        """
        return self._distance(check_points(points, self.dim))

    def normal(self, points) -> np.ndarray:
        """Outward unit normal of the boundary point nearest to each point.

        Parameters
        ----------
        points : (P, d) float array

        Returns
        -------
        (P, d) float array
            Unit vectors.
        """
        return self._normal(check_points(points, self.dim))

    # -- what subclasses provide -------------------------------------------
    def _contains(self, x: np.ndarray) -> np.ndarray:
        return self._distance(x) <= 0.0

    def _distance(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _normal(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        """``(lower, upper)``, two ``(d,)`` arrays: a box holding the domain."""
        raise NotImplementedError

    @property
    def measure(self) -> float:
        """Length, area or volume of the domain.

        Where no formula is known: in 1D and 2D from the boundary, ``(1/d) \\oint x . n``
        (the divergence theorem; Gauss-Legendre on each curve, to round-off for smooth
        pieces); in 3D the fraction of a 100^3 grid over the bounds inside the domain.
        """
        from .pieces import Curve, EndPoint

        pieces = self.boundary_pieces() if self.dim < 3 else []
        if pieces and all(isinstance(p, EndPoint) for p in pieces):
            return float(sum(p.point[0] * p.normal[0] for p in pieces))
        if pieces and all(isinstance(p, Curve) for p in pieces):
            return 0.5 * sum(_flux(p) for p in pieces)
        lower, upper = self.bounds
        n = {1: 200_000, 2: 1_000, 3: 100}[self.dim]
        axes = [lower[a] + (np.arange(n) + 0.5) * (upper[a] - lower[a]) / n
                for a in range(self.dim)]
        grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        return float(self._contains(grid).mean() * np.prod(upper - lower))

    def boundary_pieces(self):  # pragma: no cover - abstract
        """The boundary as a list of pieces (see :mod:`.pieces`)."""
        raise NotImplementedError

    # -- set operations -----------------------------------------------------
    def __or__(self, other: Domain) -> Domain:
        return SET_OPERATIONS["|"](self, other)

    def __and__(self, other: Domain) -> Domain:
        return SET_OPERATIONS["&"](self, other)

    def __sub__(self, other: Domain) -> Domain:
        return SET_OPERATIONS["-"](self, other)


def _flux(curve) -> float:
    """``\\int x . n ds`` along a curve: Gauss-Legendre on 64 panels of 16 nodes."""
    g, w = np.polynomial.legendre.leggauss(16)
    edges = np.linspace(curve.t0, curve.t1, 65)
    half = 0.5 * (edges[1:] - edges[:-1])
    t = ((edges[:-1] + edges[1:]) * 0.5)[:, None] + half[:, None] * g[None]
    t = t.ravel()
    step = 1e-6 * (curve.t1 - curve.t0)
    speed = np.linalg.norm(curve.point(t + step) - curve.point(t - step), axis=1) / (2 * step)
    x_dot_n = np.einsum("pa,pa->p", curve.point(t), curve.normal(t))
    return float(np.sum(x_dot_n * speed * (half[:, None] * w[None]).ravel()))


#: ``"|"``, ``"&"``, ``"-"`` -> the class of the combined domain (filled in by
#: :mod:`.setops`, which the package imports: the operations live there, beside each other).
SET_OPERATIONS: dict = {}
