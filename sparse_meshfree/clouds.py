"""Irregular particle sets: jittered lattices (for tests, comparisons and users' studies)."""

from __future__ import annotations

import numpy as np

from .particles import Particles, lattice
from .validation import positive_scalar

__all__ = ["jittered_lattice"]


def jittered_lattice(lower, upper, h, fraction, *, seed=None, coords: str = "cartesian"
                     ) -> Particles:
    """A cell-centred lattice with every particle moved uniformly within ``+- fraction * h``.

    Parameters
    ----------
    lower, upper : (d,) float array or float
        Domain corners (whole cells of size ``h``).
    h : float
        Lattice spacing.
    fraction : float
        Jitter amplitude per axis in units of ``h``, ``0 <= fraction < 0.5``
        (particles stay inside their cell, so inside the domain and at
        ``xi_1 > 0`` in radial systems).
    seed : int or numpy.random.Generator, optional
        Random seed.
    coords : str, optional
        Coordinate system.

    Returns
    -------
    Particles
        No ghosts; volumes are the nominal ``h^d`` (pass ``volumes=None`` to
        :class:`~sparse_meshfree.operators.Operators` to estimate them).

    Examples
    --------
    >>> p = jittered_lattice([0.0], [1.0], 0.25, 0.2, seed=0)
    >>> p.n, bool(((p.points > 0) & (p.points < 1)).all())
    (4, True)
    """
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float, np.floating)) \
            or not 0.0 <= fraction < 0.5:
        raise ValueError(f"fraction must be in [0, 0.5), got {fraction!r}")
    h = positive_scalar("h", h)
    base = lattice(lower, upper, h, coords=coords)
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError):
        raise TypeError(f"seed must be None, an integer or a numpy Generator, got "
                        f"{type(seed).__name__}: {seed!r}") from None
    pts = base.points + rng.uniform(-fraction * h, fraction * h, size=base.points.shape)
    return Particles(pts, base.volumes, coords=coords, h=h)
