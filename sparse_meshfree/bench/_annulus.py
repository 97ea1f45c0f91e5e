"""The disc with an off-centre hole of the boundary studies, filled by ``geometry.fill``.

``fill(Ball([0, 0], 1) - Ball(HOLE_CENTRE, HOLE_RADIUS), h)``: boundary particles on
both circles at spacing ``h`` with their outward normals (``x / R`` outside, into the
hole on the hole), the interior by the advancing front, volumes from the spacing.
:func:`annulus` adds which boundary particles are on which circle. (Until issue 20's
``fill`` landed this module built the cloud by hand: a jittered lattice clipped to the
annulus and one ring per circle.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Ball, fill
from ..particles import Particles
from ..validation import positive_scalar

__all__ = ["AnnulusCloud", "annulus"]

#: The domain: the unit disc less the disc of radius ``HOLE_RADIUS`` at ``HOLE_CENTRE``.
OUTER_RADIUS = 1.0
HOLE_CENTRE = (0.3, 0.1)
HOLE_RADIUS = 0.3


@dataclass(frozen=True, eq=False)
class AnnulusCloud:
    """The particles of :func:`annulus` and which circle each boundary particle is on.

    Attributes
    ----------
    particles : Particles
    normals : (N, d) float array
        Outward unit normals on the boundary, zero elsewhere (``particles.normals``).
    outer, hole : (N,) bool array
        The boundary particles on the outer circle and on the hole's.
    """

    particles: Particles
    normals: np.ndarray
    outer: np.ndarray
    hole: np.ndarray

    @property
    def boundary(self) -> np.ndarray:
        """(N,) bool array: the particles of either circle."""
        return self.outer | self.hole


def annulus(h: float, *, seed: int = 0) -> AnnulusCloud:
    """The fill of the disc with an off-centre hole (2D Cartesian) at spacing ``h``.

    Parameters
    ----------
    h : float
        Spacing.
    seed : int, optional
        Seed of the fill.

    Returns
    -------
    AnnulusCloud

    Examples
    --------
    >>> cloud = annulus(0.125)
    >>> int(cloud.outer.sum()), int(cloud.hole.sum())
    (50, 15)
    """
    h = positive_scalar("h", h)
    domain = Ball([0.0, 0.0], OUTER_RADIUS) - Ball(list(HOLE_CENTRE), HOLE_RADIUS)
    p = fill(domain, h, seed=seed)
    to_hole = np.linalg.norm(p.points - np.asarray(HOLE_CENTRE), axis=1)
    hole = p.boundary & (np.abs(to_hole - HOLE_RADIUS) <= 1e-9)
    outer = p.boundary & ~hole
    return AnnulusCloud(p, p.normals, outer, hole)
