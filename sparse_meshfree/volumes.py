"""Particle volumes estimated from the particles themselves.

Two estimators of the volumes ``b_j`` (coordinate volumes, ``d xi_1 ... d xi_d``,
as the paper's ``b_j = h^d``):

* ``"voronoi"``: the volume of each particle's Voronoi cell clipped to a box
  (``scipy.spatial.Voronoi`` with the particles near each face mirrored across
  it, so the cells of boundary particles end at the face). The volumes add up
  to the box volume and are exact (``h^d``) on cell-centred lattices.
* ``"number_density"``: ``b_i = 1 / sum_j W(x_i - x_j, l)`` (Monaghan 1992),
  with the kernel and smoothing length of the operators. Cheap and local, but
  near a boundary without ghosts the truncated sum overestimates the volume
  (by about 2 at a face).

* ``"voronoi"`` with ``domain=`` (a :mod:`~sparse_meshfree.geometry` domain): the cells
  clipped to the domain instead of a box. A particle farther than
  :data:`CLIPPED_REACH` spacings from the boundary keeps its exact cell; the cells of the
  others are measured on a lattice of probes (:data:`CLIPPED_PROBES` a side) over the
  box of half-side ``CLIPPED_REACH h_i`` about them, each probe inside the domain counted
  for its nearest particle. On a maximal sampling (every point within a spacing of a
  particle, as :func:`~sparse_meshfree.fill` makes) a cell lies within that box.

``Operators(points, None, ...)`` uses ``"voronoi"`` in the box of the particles
padded by ``h / 2`` (the cell-centred convention of :func:`~sparse_meshfree.lattice`);
``docs/corrections.md`` measures the effect of each estimator on the operators.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import QhullError, Voronoi, cKDTree

from .kernels import get_kernel
from .neighbours import find_neighbours
from .validation import as_float_array, positive_scalar

__all__ = ["CLIPPED_PROBES", "CLIPPED_REACH", "VOLUME_METHODS", "estimate_volumes",
           "nominal_spacing"]

VOLUME_METHODS = ("voronoi", "number_density")
#: Domain-clipped Voronoi cells: the reach of the probes (in spacings) and their count a side.
CLIPPED_REACH = 1.25
CLIPPED_PROBES = {2: 40, 3: 14}


def nominal_spacing(points) -> float:
    """Median distance from each particle to its nearest other particle.

    Parameters
    ----------
    points : (N, d) float array

    Returns
    -------
    float
        ``h`` of a lattice; about ``0.8 h`` to ``h`` for jittered ones.
    """
    pts = as_float_array("points", points, ndim=2)
    if len(pts) < 2:
        raise ValueError(f"need at least 2 particles to estimate a spacing, got {len(pts)}")
    dist, _ = cKDTree(pts).query(pts, k=2)
    h = float(np.median(dist[:, 1]))
    if h <= 0.0:
        raise ValueError("points: more than half of the particles coincide with another one")
    return h


def _box(points, bounds, h):
    d = points.shape[1]
    if bounds is None:
        lower = points.min(axis=0) - 0.5 * h
        upper = points.max(axis=0) + 0.5 * h
    else:
        try:
            lower, upper = (np.broadcast_to(np.asarray(b, dtype=float), (d,)) for b in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"bounds must be (lower, upper) with {d} entries each, "
                             f"got {bounds!r}") from None
        if not (np.isfinite(lower).all() and np.isfinite(upper).all()) or (upper <= lower).any():
            raise ValueError(f"bounds must be finite with lower < upper, got {bounds!r}")
        outside = ((points < lower) | (points > upper)).any(axis=1)
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            raise ValueError(f"points[{k}] = {points[k].tolist()!r} is outside bounds "
                             f"{lower.tolist()!r} - {upper.tolist()!r}")
    return lower, upper


def _voronoi_1d(x, lower, upper):
    order = np.argsort(x, kind="stable")
    xs = x[order]
    edges = np.concatenate([[lower], 0.5 * (xs[1:] + xs[:-1]), [upper]])
    out = np.empty_like(x)
    out[order] = np.diff(edges)
    return out


def _mirrored(points, lower, upper, margin):
    """The points plus their mirror images across every box face they are within ``margin`` of."""
    parts = [points]
    for a in range(points.shape[1]):
        for bound, near in ((lower[a], points[:, a] - lower[a] < margin),
                            (upper[a], upper[a] - points[:, a] < margin)):
            m = points[near].copy()
            m[:, a] = 2.0 * bound - m[:, a]
            parts.append(m)
    return np.concatenate(parts)


def _cell_volumes(vor, n):
    """Volumes of the Voronoi cells of the first ``n`` generators (2D or 3D), vectorised."""
    d = vor.points.shape[1]
    rp = vor.ridge_points
    mine = (rp < n).any(axis=1)
    rp = rp[mine]
    ridges = list(itertools.compress(vor.ridge_vertices, mine))
    lengths = np.fromiter(map(len, ridges), dtype=np.int64, count=len(ridges))
    flat = np.fromiter(itertools.chain.from_iterable(ridges), dtype=np.int64,
                       count=int(lengths.sum()))
    start = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    open_ridge = np.add.reduceat(flat < 0, start) > 0 if len(flat) else np.zeros(0, bool)
    if open_ridge.any():
        return None
    verts = vor.vertices
    out = np.zeros(n)
    if d == 2:
        a, b = verts[flat[start]], verts[flat[start + 1]]
        for side in (0, 1):
            p = vor.points[rp[:, side]]
            area = 0.5 * np.abs((a[:, 0] - p[:, 0]) * (b[:, 1] - p[:, 1])
                                - (a[:, 1] - p[:, 1]) * (b[:, 0] - p[:, 0]))
            own = rp[:, side] < n
            np.add.at(out, rp[own, side], area[own])
        return out
    # 3D: order each ridge polygon by angle about its centroid, then fan-triangulate
    ridge = np.repeat(np.arange(len(ridges)), lengths)
    xyz = verts[flat]
    centre = np.add.reduceat(xyz, start, axis=0) / lengths[:, None]
    normal = vor.points[rp[:, 1]] - vor.points[rp[:, 0]]
    helper = np.where(np.abs(normal[:, :1]) < 0.9 * np.linalg.norm(normal, axis=1)[:, None],
                      [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(normal, helper)
    v = np.cross(normal, u)
    rel = xyz - centre[ridge]
    angle = np.arctan2(np.einsum("pa,pa->p", rel, v[ridge]), np.einsum("pa,pa->p", rel, u[ridge]))
    flat = flat[np.lexsort((angle, ridge))]
    n_tri = lengths - 2
    tri_ridge = np.repeat(np.arange(len(ridges)), n_tri)
    k = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    v0 = verts[flat[start[tri_ridge]]]
    v1 = verts[flat[start[tri_ridge] + k]]
    v2 = verts[flat[start[tri_ridge] + k + 1]]
    for side in (0, 1):
        gen = rp[tri_ridge, side]
        p = vor.points[gen]
        vol = np.abs(np.einsum("pa,pa->p", v0 - p, np.cross(v1 - p, v2 - p))) / 6.0
        own = gen < n
        np.add.at(out, gen[own], vol[own])
    return out


def _voronoi(points, lower, upper, h):
    n = len(points)
    if len(np.unique(points, axis=0)) != n:
        raise ValueError("points: coincident particles have no Voronoi cell; remove duplicates "
                         "or use method='number_density'")
    box = float(np.prod(upper - lower))
    for margin in (2.0 * h, np.inf):
        try:
            vor = Voronoi(_mirrored(points, lower, upper, margin))
        except QhullError as exc:
            raise ValueError(f"points: the Voronoi diagram failed ({str(exc).splitlines()[0]}); "
                             f"use method='number_density'") from None
        vol = _cell_volumes(vor, n)
        if vol is not None and abs(vol.sum() - box) <= 1e-9 * box:
            return vol
    raise ValueError("points: the clipped Voronoi cells do not fill the box; check bounds= "
                     "or use method='number_density'")


def _number_density(points, h, kernel, delta):
    kern = get_kernel(kernel)
    l = delta * h
    n, d = points.shape
    pat = find_neighbours(points, np.arange(n), kern.radius * l)
    row = np.repeat(np.arange(n), pat.counts)
    q = np.linalg.norm(points[row] - points[pat.indices], axis=1) / l
    w = kern.sigma(d) / l**d * kern.shape(q)
    return 1.0 / np.add.reduceat(w, pat.indptr[:-1])


def _clipped(points, domain, h):
    """Voronoi cells clipped to ``domain`` (see the module docstring); h is (N,)."""
    d = points.shape[1]
    lower, upper = domain.bounds
    pad = 2.0 * float(h.max())
    vol = _voronoi(points, lower - pad, upper + pad, float(np.median(h)))
    near = np.flatnonzero(domain.distance(points) > -CLIPPED_REACH * h * 1.05)
    if not len(near):
        return vol
    k = CLIPPED_PROBES[d]
    unit = (np.arange(k) + 0.5) / k * 2.0 - 1.0
    offsets = np.stack([g.ravel() for g in np.meshgrid(*[unit] * d, indexing="ij")], axis=1)
    tree = cKDTree(points)
    out = np.zeros(len(near))
    block = max(1, (1 << 21) // len(offsets))
    for s in range(0, len(near), block):
        idx = near[s:s + block]
        reach = CLIPPED_REACH * h[idx]
        probes = (points[idx, None, :] + reach[:, None, None] * offsets[None]).reshape(-1, d)
        owner = np.repeat(np.arange(len(idx)), len(offsets))
        _, nearest = tree.query(probes)
        hit = (nearest == idx[owner]) & domain.contains(probes)
        weight = (2.0 * reach / k) ** d
        out[s:s + block] = np.bincount(owner[hit], minlength=len(idx)) * weight
    vol[near] = out
    return vol


def estimate_volumes(points, *, method: str = "voronoi", h=None, bounds=None,
                     kernel="cubic_spline", delta: float = 1.5, domain=None) -> np.ndarray:
    """Estimate particle volumes ``b_j`` from the positions.

    Parameters
    ----------
    points : (N, d) float array
        All particles (ghosts included: they need volumes too).
    method : {"voronoi", "number_density"}, optional
        See the module docstring.
    h : float or (N,) float array, optional
        Nominal spacing; default :func:`nominal_spacing` of the points. With
        ``domain``, each particle's spacing may be given (as
        :attr:`Particles.h <sparse_meshfree.Particles>` of a fill).
    bounds : (lower, upper) of (d,) float arrays, optional
        ``"voronoi"``: the box the cells are clipped to; default the box of the
        points padded by ``h / 2`` on every side.
    kernel : str or Kernel, optional
        ``"number_density"``: the kernel.
    delta : float, optional
        ``"number_density"``: smoothing length ``l = delta * h``.
    domain : Domain, optional
        ``"voronoi"``: clip the cells to this domain (2D or 3D; it needs ``bounds``,
        ``contains`` and ``distance``) instead of a box.

    Returns
    -------
    (N,) float array
        Positive volumes.

    Examples
    --------
    >>> from sparse_meshfree import lattice
    >>> p = lattice([0.0, 0.0], [1.0, 0.5], 0.1)
    >>> b = estimate_volumes(p.points)
    >>> bool(np.allclose(b, 0.01)), round(float(b.sum()), 12)
    (True, 0.5)
    """
    pts = as_float_array("points", points, ndim=2)
    if method not in VOLUME_METHODS:
        raise ValueError(f"method={method!r} is not a volume estimator; choose from "
                         f"{list(VOLUME_METHODS)}")
    if domain is not None:
        if method != "voronoi" or bounds is not None:
            raise ValueError(f"domain= clips the Voronoi cells: it takes method='voronoi' and "
                             f"no bounds, got method={method!r}, bounds={bounds!r}")
        if getattr(domain, "dim", None) != pts.shape[1] or pts.shape[1] == 1:
            raise ValueError(f"domain must be a 2D or 3D domain of the points' dimension "
                             f"{pts.shape[1]}, got {domain!r}")
        if h is None:
            hh = np.full(len(pts), nominal_spacing(pts))
        elif np.ndim(h) == 0:
            hh = np.full(len(pts), positive_scalar("h", h))
        else:
            hh = as_float_array("h", h, ndim=1, shape=(len(pts),))
            if (hh <= 0).any():
                raise ValueError(f"h must be > 0, got min(h) = {float(hh.min())!r}")
        vol = _clipped(pts, domain, hh)
        if (vol <= 0).any():
            k = int(np.flatnonzero(vol <= 0)[0])
            raise ValueError(f"points[{k}] = {pts[k].tolist()!r} got no clipped Voronoi volume "
                             f"(outside the domain, or h too small?)")
        return vol
    h = nominal_spacing(pts) if h is None else positive_scalar("h", h)
    if len(pts) < 2:
        raise ValueError(f"need at least 2 particles to estimate volumes, got {len(pts)}")
    if method == "number_density":
        return _number_density(pts, h, kernel, positive_scalar("delta", delta))
    lower, upper = _box(pts, bounds, h)
    if pts.shape[1] == 1:
        vol = _voronoi_1d(pts[:, 0], lower[0], upper[0])
    else:
        vol = _voronoi(pts, lower, upper, h)
    if (vol <= 0).any():
        k = int(np.flatnonzero(vol <= 0)[0])
        raise ValueError(f"points[{k}] got a Voronoi volume {vol[k]!r} <= 0 (coincident "
                         f"particles?); use method='number_density'")
    return vol
