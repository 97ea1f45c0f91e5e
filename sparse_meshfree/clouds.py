"""Irregular particle sets: jittered lattices (for tests, comparisons and users' studies)."""

from __future__ import annotations

import numpy as np

from .particles import Particles, lattice
from .validation import positive_scalar

__all__ = ["jittered_lattice"]


def jittered_lattice(lower, upper, h, fraction, *, seed=None, coords: str = "cartesian",
                     ghost_layers: int = 0, boundary: bool = False) -> Particles:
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
    ghost_layers : int, optional
        Layers of ghost particles beyond every face (as :func:`lattice`), jittered
        like the rest; ``interior`` marks the in-domain particles.
    boundary : bool, optional
        Also put particles on the faces of the domain, for Dirichlet values without
        ghosts: every point of the lattice extended by the faces (``lower``, the cell
        centres, ``upper`` on each axis) with at least one coordinate on a face,
        jittered along the face (``4 n + 4`` in 2D: the faces and the corners;
        in radial systems the axis ``xi_1 = lower`` is a face too). They are not
        ``interior``; their volumes are ``h^d`` halved for each coordinate on a face.

    Returns
    -------
    Particles
        Volumes are the nominal ``h^d`` (pass ``volumes=None`` to
        :class:`~sparse_meshfree.operators.Operators` to estimate them).

    Examples
    --------
    >>> p = jittered_lattice([0.0], [1.0], 0.25, 0.2, seed=0)
    >>> p.n, bool(((p.points > 0) & (p.points < 1)).all())
    (4, True)
    >>> q = jittered_lattice([0.0, 0.0], [1.0, 1.0], 0.25, 0.3, seed=0, boundary=True)
    >>> int(q.interior.sum()), int((~q.interior).sum())
    (16, 20)
    """
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float, np.floating)) \
            or not 0.0 <= fraction < 0.5:
        raise ValueError(f"fraction must be in [0, 0.5), got {fraction!r}")
    if not isinstance(boundary, (bool, np.bool_)):
        raise TypeError(f"boundary must be True or False, got {boundary!r}")
    if boundary and ghost_layers:
        raise ValueError(f"boundary=True puts the Dirichlet particles on the faces; it does not "
                         f"combine with ghost layers (got ghost_layers={ghost_layers!r})")
    h = positive_scalar("h", h)
    base = lattice(lower, upper, h, coords=coords, ghost_layers=ghost_layers)
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError):
        raise TypeError(f"seed must be None, an integer or a numpy Generator, got "
                        f"{type(seed).__name__}: {seed!r}") from None
    pts = base.points + rng.uniform(-fraction * h, fraction * h, size=base.points.shape)
    inside = np.asarray(base.interior)
    vol = np.broadcast_to(np.asarray(base.volumes, dtype=float), (base.n,))
    if boundary:
        d = base.points.shape[1]
        face, face_vol = _faces(np.broadcast_to(np.asarray(lower, dtype=float), (d,)),
                                np.broadcast_to(np.asarray(upper, dtype=float), (d,)), h, rng,
                                fraction)
        pts = np.concatenate([pts, face])
        vol = np.concatenate([vol, face_vol])
        inside = np.concatenate([inside, np.zeros(len(face), dtype=bool)])
    return Particles(pts, np.array(vol), coords=coords, h=h,
                     interior=inside if (ghost_layers or boundary) else None)


def _faces(lo, hi, h, rng, fraction):
    """Points on the faces of the box ``[lo, hi]`` of a cell-centred lattice, their volumes."""
    d = len(lo)
    counts = np.rint((hi - lo) / h).astype(int)  # cells per axis (whole, checked by lattice)
    axes = [np.concatenate([[lo[a]], lo[a] + (np.arange(counts[a]) + 0.5) * h,
                            [lo[a] + counts[a] * h]]) for a in range(d)]
    index = np.stack(np.meshgrid(*[np.arange(len(x)) for x in axes], indexing="ij"),
                     axis=-1).reshape(-1, d)
    on_face = (index == 0) | (index == (counts + 1))
    index, on_face = index[on_face.any(axis=1)], on_face[on_face.any(axis=1)]
    pts = np.stack([axes[a][index[:, a]] for a in range(d)], axis=1)
    pts = pts + np.where(on_face, 0.0, rng.uniform(-fraction * h, fraction * h, pts.shape))
    return pts, h**d * 0.5 ** on_face.sum(axis=1)
