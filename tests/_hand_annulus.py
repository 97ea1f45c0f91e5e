"""A hand-built cloud of the disc with an off-centre hole, for the tests of the rules'
``normals=`` path: every particle in-domain, the normals given beside the particles.

The studies use ``geometry.fill`` (``sparse_meshfree/bench/_annulus.py``), whose boundary
particles are not in-domain (a Dirichlet rule eliminates them; flux and Robin rules make
them unknowns). This cloud is the other layout a user may bring: boundary particles marked
in-domain, so that every particle is an unknown and a Dirichlet rule is an identity row.
It builds

* one ring of particles on each circle (the outer circle and the hole), at
  spacing ``h`` along the circle, with the exact outward normals of the domain
  (``x / R`` outside, pointing into the hole on the hole) and volumes ``h^2 / 2``;
* a lattice of spacing ``h`` jittered by ``+- jitter h`` per axis, clipped to the
  annulus at a distance ``>= h / 2`` from both circles, volumes ``h^2``.

Every particle is in-domain (``interior``): the rings are boundary particles
whose rows the boundary rules replace, without ghosts.
"""

from __future__ import annotations

import numpy as np

from sparse_meshfree.bench._annulus import HOLE_CENTRE, HOLE_RADIUS, OUTER_RADIUS, AnnulusCloud
from sparse_meshfree.particles import Particles
from sparse_meshfree.validation import positive_scalar

__all__ = ["AnnulusCloud", "annulus"]


def _ring(centre, radius, h):
    count = max(int(np.ceil(2.0 * np.pi * radius / h)), 8)
    angle = 2.0 * np.pi * (np.arange(count) + 0.5) / count
    unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return np.asarray(centre) + radius * unit, unit


def annulus(h: float, *, jitter: float = 0.25, seed: int = 0,
            gap: float = 0.5) -> AnnulusCloud:
    """A jittered particle cloud of the disc with an off-centre hole (2D Cartesian).

    Parameters
    ----------
    h : float
        Spacing (``1 / h`` a whole number is not required).
    jitter : float, optional
        Jitter of the lattice per axis in units of ``h``, ``0 <= jitter < 0.5``.
    seed : int, optional
    gap : float, optional
        Smallest distance of a lattice particle from either circle, in units of ``h``.

    Returns
    -------
    AnnulusCloud

    Examples
    --------
    >>> cloud = annulus(0.125)
    >>> int(cloud.outer.sum()), int(cloud.hole.sum())
    (51, 16)
    """
    h = positive_scalar("h", h)
    if not 0.0 <= jitter < 0.5:
        raise ValueError(f"jitter must be in [0, 0.5), got {jitter!r}")
    rng = np.random.default_rng(seed)
    outer, n_outer = _ring((0.0, 0.0), OUTER_RADIUS, h)
    hole, n_hole = _ring(HOLE_CENTRE, HOLE_RADIUS, h)
    axis = np.arange(-OUTER_RADIUS - h, OUTER_RADIUS + 2 * h, h)
    grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    grid = grid + rng.uniform(-jitter * h, jitter * h, grid.shape)
    keep = (np.linalg.norm(grid, axis=1) <= OUTER_RADIUS - gap * h) & \
        (np.linalg.norm(grid - np.asarray(HOLE_CENTRE), axis=1) >= HOLE_RADIUS + gap * h)
    inner = grid[keep]
    points = np.concatenate([outer, hole, inner])
    volumes = np.concatenate([np.full(len(outer) + len(hole), 0.5 * h * h),
                              np.full(len(inner), h * h)])
    normals = np.concatenate([n_outer, -n_hole, np.zeros_like(inner)])
    n = len(points)
    is_outer = np.zeros(n, dtype=bool)
    is_outer[: len(outer)] = True
    is_hole = np.zeros(n, dtype=bool)
    is_hole[len(outer): len(outer) + len(hole)] = True
    return AnnulusCloud(Particles(points, volumes, h=h), normals, is_outer, is_hole)
