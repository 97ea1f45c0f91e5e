"""Domains and particle generation in them (part of the core layer).

* Domains (one per module): :class:`Box`, :class:`Ball`, :class:`Polygon`,
  :func:`from_mesh` (a closed surface mesh or a volume mesh's boundary, read with
  meshio), and their unions, intersections and differences (``a | b``, ``a & b``,
  ``a - b``, :mod:`.setops`). Each has ``dim``, ``contains(points)``, a signed
  ``distance(points)`` (negative inside) and ``normal(points)`` (outward, unit).
* :func:`fill`: boundary particles at the local spacing with their normals, interior
  particles by an advancing-front Poisson-disk method (compiled, :mod:`._front`).

``docs/geometry.md`` shows them at work and measures the quality of the fills.
"""

from .ball import Ball
from .base import Domain
from .box import Box
from .fill import fill, spacing_function
from .mesh import TriangleMesh, from_mesh, icosphere
from .plot import plot_fill
from .polygon import Polygon
from .quality import FillQuality, fill_quality
from .setops import Difference, Intersection, Union

__all__ = [
    "Ball",
    "Box",
    "Difference",
    "Domain",
    "FillQuality",
    "Intersection",
    "Polygon",
    "TriangleMesh",
    "Union",
    "fill",
    "fill_quality",
    "from_mesh",
    "icosphere",
    "plot_fill",
    "spacing_function",
]
