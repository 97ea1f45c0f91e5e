"""How good a fill is: spacing of the neighbours, maximality, boundary and normals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .base import Domain

__all__ = ["FillQuality", "fill_quality"]


@dataclass(frozen=True)
class FillQuality:
    """Figures of one fill (see :func:`fill_quality`)."""

    #: Fraction of particles whose nearest-neighbour distance / h is within [0.5, 1.5].
    nn_within: float
    #: Smallest and largest nearest-neighbour distance / h.
    nn_min: float
    nn_max: float
    #: Largest, over the probe points, of ``min_k |x - x_k| / h_k``: at most 1 when every
    #: point is within a spacing of a particle (the sampling is maximal).
    coverage: float
    #: Largest ``|distance(x_b)|`` of the boundary particles, relative to the domain's size.
    boundary_offset: float
    #: Largest ``|n_b - domain.normal(x_b)|`` of the boundary particles (on a domain with
    #: corners or edges the fill's bisectors there differ from either side's normal).
    normal_error: float
    #: Probe points used for ``coverage``.
    probes: int


def fill_quality(particles, domain: Domain, *, probes: int = 1_000_000,
                 neighbours: int = 8) -> FillQuality:
    """Measure a fill.

    Parameters
    ----------
    particles : Particles
        From :func:`~sparse_meshfree.fill` (``h`` per particle, ``boundary``, ``normals``).
    domain : Domain
        The domain filled.
    probes : int, optional
        About how many points of a lattice over the domain's bounds to test coverage on.
    neighbours : int, optional
        Particles searched about each probe for ``min_k |x - x_k| / h_k``.

    Returns
    -------
    FillQuality
    """
    x = particles.points
    d = x.shape[1]
    h = np.broadcast_to(np.asarray(particles.h, dtype=float), (len(x),))
    tree = cKDTree(x)
    dist, _ = tree.query(x, k=2)
    ratio = dist[:, 1] / h
    lower, upper = domain.bounds
    size = float(np.max(upper - lower))
    per_axis = max(2, round(probes ** (1.0 / d)))
    axes = [np.linspace(lower[a], upper[a], per_axis) for a in range(d)]
    grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    grid = grid[domain.contains(grid)]
    k = min(neighbours, len(x))
    gd, gi = tree.query(grid, k=k)
    gd, gi = gd.reshape(len(grid), k), gi.reshape(len(grid), k)
    coverage = float((gd / h[gi]).min(axis=1).max()) if len(grid) else 0.0
    b = particles.boundary
    xb = x[b]
    offset = float(np.abs(domain.distance(xb)).max() / size) if b.any() else 0.0
    err = np.linalg.norm(particles.normals[b] - domain.normal(xb), axis=1) if b.any() \
        else np.zeros(0)
    return FillQuality(
        nn_within=float(np.mean((ratio >= 0.5) & (ratio <= 1.5))),
        nn_min=float(ratio.min()), nn_max=float(ratio.max()), coverage=coverage,
        boundary_offset=offset,
        normal_error=float(err.max()) if len(err) else 0.0,
        probes=len(grid))
