"""Fill a domain with particles at a given (variable) spacing: :func:`fill`.

1. The boundary: end points in 1D; each curve walked at the local spacing with particles
   on its corners (:func:`~.pieces.walk`); in 3D the edges first, then every surface by an
   advancing front on the surface, started from the particles already on it.
2. The interior: the advancing front of Slak & Kosec ("On generation of node
   distributions for meshless PDE discretizations", SIAM J. Sci. Comput. 41(5), 2019),
   started from every boundary particle. Each round, every particle ``p`` of the front
   proposes candidates on the sphere of radius ``s(p)`` around it (15 on a circle in 2D,
   :data:`SPHERE_CANDIDATES` directions, randomly turned, in 3D); those inside the domain are
   tested in order against the particles placed so far (:mod:`._front`, compiled, with a
   background grid), and a candidate with no particle closer than ``s(p)`` joins the
   particles and the next front.

3. 2D: the gap pass (:func:`_close_gaps`): the front's discrete candidates can leave holes
   a few per cent wider than the spacing; the crossings of two particles' circles that no
   third covers are their corners, and each one inside the domain becomes a particle.

Particles are then at least ``s`` apart (the spacing of the one that proposed them), and
every point of a 2D domain is within the spacing of a particle (in 3D within about 1.05
of it: there is no gap pass).
"""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..coordinates import get_coordinate_system
from ..particles import Particles
from ..validation import positive_scalar
from .base import Domain
from .pieces import Curve, Surface, walk
from .store import Store

__all__ = ["CIRCLE_CANDIDATES", "SPHERE_CANDIDATES", "VOLUME_SOURCES", "fill",
           "spacing_function"]

logger = logging.getLogger(__name__)

#: Candidates a front particle proposes: on a circle (2D, and on surfaces) and on a sphere (3D).
CIRCLE_CANDIDATES = 15
SPHERE_CANDIDATES = 40
#: A candidate is refused if a particle lies closer than ``ZETA * s`` (Slak & Kosec's
#: ``zeta``, just below 1 so that the proposing particle itself does not refuse it); on a
#: curved surface the projected candidates are not exactly ``s`` away, hence the looser one.
ZETA = 1.0 - 1e-10
SURFACE_ZETA = 0.99
#: Random probe points of a surface piece that must end up within a spacing of a particle.
PROBES = 4096
#: Most rounds of the 2D gap pass (:func:`_close_gaps`), and how much closer than the
#: spacing a particle placed there may come to another.
GAP_ROUNDS = 8
GAP_ZETA = 0.98
#: Boundary particles of two pieces closer than this times the smallest spacing, or than
#: ``MERGE_SIZE`` times the domain's size, are one (a corner: the ends of two curves, found
#: each on its own curve).
MERGE = 1e-6
#: A corner where two boundaries meet tangentially to round-off (a circle ending where a
#: box's corner is) is found only to ``sqrt(eps) ~ 1e-8`` relative: the signed distance is
#: flat there. A spacing-relative tolerance alone missed it below h = 1/100.
MERGE_SIZE = 1e-7
#: Most particles :func:`fill` places (an estimate from the spacing, before it starts).
MAX_PARTICLES = 200_000_000
#: Where :func:`fill` takes the volumes from.
VOLUME_SOURCES = ("spacing", "voronoi")


def spacing_function(spacing, dim: int):
    """``spacing`` (a number or a callable ``s(points (P, d)) -> (P,)``) as a checked callable.

    Parameters
    ----------
    spacing : float or callable
    dim : int

    Returns
    -------
    callable (P, >= dim) -> (P,) float array
        Reads the first ``dim`` columns; raises ``ValueError`` naming ``spacing`` when a
        value is not finite and positive or the shape is wrong.
    """
    if callable(spacing):
        def s(x):
            x = np.ascontiguousarray(x[:, :dim])
            v = np.asarray(spacing(x), dtype=float)
            if v.shape != (len(x),):
                v = np.broadcast_to(v, (len(x),)) if v.ndim == 0 else v
            if v.shape != (len(x),):
                raise ValueError(f"spacing(points) must return shape ({len(x)},) for points "
                                 f"of shape {x.shape}, got {v.shape}")
            bad = ~(np.isfinite(v) & (v > 0.0))
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ValueError(f"spacing must be finite and > 0, got spacing("
                                 f"{x[k].tolist()!r}) = {float(v[k])!r}")
            return np.array(v, dtype=float)
        return s
    value = positive_scalar("spacing", spacing)
    return lambda x: np.full(len(x), value)


def _probe_spacing(domain: Domain, s) -> tuple[float, float]:
    """Smallest spacing on a probe grid of the domain, and the particles to expect."""
    lower, upper = domain.bounds
    d = domain.dim
    n = {1: 4096, 2: 96, 3: 24}[d]
    axes = [lower[a] + (np.arange(n) + 0.5) * (upper[a] - lower[a]) / n for a in range(d)]
    grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    inside = domain._contains(grid)
    probes = grid[inside] if inside.any() else grid
    v = s(probes)
    cell = float(np.prod(upper - lower)) / len(grid)
    return float(v.min()), float(np.sum(cell / v**d))


def _merge(points, normals, axis, tol):
    """One particle for every group of ones closer than ``tol`` (the corners shared by two
    pieces), the first of each group kept.

    The merged normal is the normalised sum of the group's non-axis normals (the bisector
    at a corner); a particle is on the axis if any of its group is, on the boundary if any
    of its group is not.
    """
    n = len(points)
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    graph = coo_array((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    first = np.full(label.max() + 1, n)
    np.minimum.at(first, label, np.arange(n))
    weight = (~axis).astype(float)
    summed = np.zeros((len(first), points.shape[1]))
    np.add.at(summed, label, normals * weight[:, None])
    on_axis = np.zeros(len(first), dtype=bool)
    np.logical_or.at(on_axis, label, axis)
    on_boundary = np.zeros(len(first), dtype=bool)
    np.logical_or.at(on_boundary, label, ~axis)
    norm = np.linalg.norm(summed, axis=1)
    summed[norm > 0] /= norm[norm > 0, None]
    order = np.argsort(first, kind="stable")
    return points[first[order]], summed[order], on_boundary[order], on_axis[order]


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (P, 3) orthogonal to the unit normals ``n`` (P, 3) and each other."""
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    return t1, np.cross(n, t1)


def _sphere_directions(m: int) -> np.ndarray:
    """``m`` nearly evenly spread unit vectors (m, 3) (a Fibonacci sphere)."""
    k = np.arange(m) + 0.5
    z = 1.0 - 2.0 * k / m
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def _rotations(rng, count: int) -> np.ndarray:
    """``count`` random rotation matrices (count, 3, 3) (unit quaternions)."""
    q = rng.standard_normal((count, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    w, x, y, z = q.T
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=1).reshape(count, 3, 3)


def _circle(rng, front: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin (F, m) of ``m = CIRCLE_CANDIDATES`` equally spaced angles, turned at
    random per particle."""
    m = CIRCLE_CANDIDATES
    phi = rng.uniform(0.0, 2.0 * math.pi, front)[:, None] + 2.0 * math.pi / m * np.arange(m)
    return np.cos(phi), np.sin(phi)


def _volume_front(store: Store, front: np.ndarray, domain: Domain, s, rng, *,
                  radial: bool) -> None:
    """Advance the front ``front`` (store indices) through the domain's interior."""
    d = domain.dim
    directions = _sphere_directions(SPHERE_CANDIDATES) if d == 3 else None
    while front.size:
        p = store.points[front, :d]
        r = store.spacing[front]
        if d == 2:
            c, sn = _circle(rng, len(front))
            offsets = np.stack([c, sn], axis=2)
        else:
            offsets = np.matmul(_rotations(rng, len(front)), directions.T).transpose(0, 2, 1)
        cand = (p[:, None, :] + r[:, None, None] * offsets).reshape(-1, d)
        parent = np.repeat(np.arange(len(front)), offsets.shape[1])
        ok = domain._contains(cand)
        if radial:
            ok &= cand[:, 0] > 0.0
        start = store.n
        store.accept(cand[ok], ZETA * r[parent[ok]])
        front = np.arange(start, store.n)
        store.spacing[front] = s(store.points[front])


def _close_gaps(store: Store, domain: Domain, s, rng, *, radial: bool) -> int:
    """2D: make the sampling maximal; the particles placed.

    A point the discs ``|x - x_k| < s_k`` leave uncovered is a hole the front's discrete
    candidates missed; the corners of such a region are crossings of two particles'
    circles that no third disc covers (:func:`._front.uncovered_vertices`). Each one
    inside the domain becomes a particle (refused within ``0.98 min(s_p, s_q)`` of
    another, the two circles' own spacings), the front runs on from them, and again
    until no such corner is left: then every point of the domain is within its
    nearest particles' spacing of one.
    """
    placed = 0
    for _ in range(GAP_ROUNDS):
        out = np.zeros((8 * store.n + 16, 3))
        parent = np.zeros((len(out), 2), dtype=np.int64)
        m = store.uncovered(out, parent)
        z, parent = out[:m, :2], parent[:m]
        inside = domain._contains(z)
        if radial:
            inside &= z[:, 0] > 0.0
        z, parent = z[inside], parent[inside]
        if not len(z):
            break
        radius = GAP_ZETA * np.minimum(store.spacing[parent[:, 0]], store.spacing[parent[:, 1]])
        start = store.n
        store.accept(z, radius)
        new = np.arange(start, store.n)
        if not len(new):
            break
        store.spacing[new] = s(store.points[new])
        _volume_front(store, new, domain, s, rng, radial=radial)
        placed += store.n - start
    return placed


def _surface_front(store: Store, surface: Surface, s, rng, bounds, scale: float,
                   found: list) -> None:
    """Cover one surface piece by the advancing front on it; appends (indices, normals).

    The front starts from the particles already on the piece (its edges); then, while a
    probe point of the piece has no particle within its spacing (a piece without edges,
    or a part the front did not reach), from that probe.
    """
    pts = store.points[:store.n]
    near, _ = surface.nearest(pts)
    front = np.flatnonzero(np.linalg.norm(near - pts, axis=1) <= 1e-9 * scale)
    probes = np.concatenate([surface.start[None], rng.uniform(*bounds, (PROBES, 3))])
    probes, _ = surface.nearest(probes)
    probes = probes[surface.kept(probes)]
    while True:
        _advance_on_surface(store, front, surface, s, rng, found)
        if not len(probes):
            return
        free = store.free(probes, ZETA * s(probes))
        if not free.any():
            return
        start = probes[free][:1]
        front = store.add(start, s(start))
        found.append((front, surface.nearest(start)[1]))


def _advance_on_surface(store, front, surface, s, rng, found):
    while front.size:
        p = store.points[front]
        r = store.spacing[front]
        _, n = surface.nearest(p)
        t1, t2 = _tangents(n)
        c, sn = _circle(rng, len(front))
        cand = p[:, None, :] + r[:, None, None] * (c[..., None] * t1[:, None, :]
                                                   + sn[..., None] * t2[:, None, :])
        cand = cand.reshape(-1, 3)
        parent = np.repeat(np.arange(len(front)), CIRCLE_CANDIDATES)
        for _ in range(2):  # back to the distance s on the surface
            x, _ = surface.nearest(cand)
            v = x - p[parent]
            length = np.linalg.norm(v, axis=1)
            good = length > 0.0
            cand = np.where(good[:, None],
                            p[parent] + r[parent, None] * v / np.where(good, length, 1.0)[:, None],
                            x)
        x, normal = surface.nearest(cand)
        ok = surface.kept(x)
        start = store.n
        taken = store.accept(x[ok], SURFACE_ZETA * r[parent[ok]])
        front = np.arange(start, store.n)
        store.spacing[front] = s(store.points[front])
        found.append((front, normal[ok][taken]))


def _interval_fill(domain, s, scale, radial):
    """1D: the end points, and each inside gap walked at the spacing."""
    pieces = domain.boundary_pieces()
    ends = np.array([p.point[0] for p in pieces])
    normals = np.array([p.normal[0] for p in pieces])
    order = np.argsort(ends, kind="stable")
    ends, normals = ends[order], normals[order]
    inner = []
    for a, b in itertools.pairwise(ends):
        if b > a and domain._contains(np.array([[0.5 * (a + b)]]))[0]:
            seg = Curve(lambda t, a=a, b=b: (a + (b - a) * np.asarray(t))[:, None],
                        lambda t: np.zeros((np.size(t), 1)), 0.0, 1.0)
            inner.append(walk(seg, s, scale=scale)[1][1:-1, 0])
    axis = radial & (np.abs(ends) <= 1e-12 * max(scale, np.abs(ends).max()))
    interior = np.concatenate(inner) if inner else np.zeros(0)
    points = np.concatenate([ends, interior])[:, None]
    nrm = np.concatenate([np.where(axis, 0.0, normals), np.zeros(len(interior))])[:, None]
    boundary = np.concatenate([~axis, np.zeros(len(interior), dtype=bool)])
    on_axis = np.concatenate([axis, np.zeros(len(interior), dtype=bool)])
    return points, nrm, boundary, on_axis


def fill(domain: Domain, spacing, *, coords: str = "cartesian", seed=None,
         volumes: str = "spacing") -> Particles:
    """Particles in a domain at a given, possibly varying, spacing.

    Parameters
    ----------
    domain : Domain
        E.g. ``Ball([0, 0], 1) - Box([-0.2, -0.2], [0.2, 0.2])``.
    spacing : float or callable
        The particle spacing ``s``: a number, or ``s(points (P, d)) -> (P,)`` positive.
    coords : str, optional
        ``"cartesian"``, or ``"cylindrical"`` (the domain lies in the (r, z) half-plane
        ``r >= 0``) or ``"spherical"`` (1D: r): the particles on ``r = 0`` are marked
        ``axis`` and not ``boundary`` (the axis needs no boundary condition).
    seed : int or numpy Generator, optional
        The same seed gives the same particles.
    volumes : {"spacing", "voronoi"}, optional
        ``"spacing"``: ``b = s^d`` scaled so that the volumes add up to the domain's
        measure; ``"voronoi"``: the Voronoi cells clipped to the domain
        (:func:`~sparse_meshfree.estimate_volumes` with ``domain=``). ``docs/geometry.md``
        compares their operators.

    Returns
    -------
    Particles
        Boundary particles first, with ``h`` (N,) the local spacing, ``boundary`` (N,),
        ``normals`` (N, d) (outward unit vectors on the boundary, bisectors at corners
        and edges, zero inside and on the axis) and ``axis`` (N,). As with
        ``jittered_lattice(..., boundary=True)``, the boundary particles are not
        ``interior``: they carry Dirichlet values (``BoundaryConditions(p).dirichlet``)
        and ``Operators.from_particles`` gives rows to the others (``targets=None``: to
        all). The axis particles are interior (they need no condition).

    Examples
    --------
    >>> from sparse_meshfree.geometry import Ball
    >>> p = fill(Ball([0.0, 0.0], 1.0), 0.1, seed=1)
    >>> p.dim, int(p.boundary.sum()), round(float(p.volumes.sum()), 6)
    (2, 63, 3.141593)
    """
    if not isinstance(domain, Domain):
        raise TypeError(f"domain must be a geometry Domain (Box, Ball, Polygon, from_mesh, ...),"
                        f" got {type(domain).__name__}: {domain!r}")
    if volumes not in VOLUME_SOURCES:
        raise ValueError(f"volumes={volumes!r} is not a volume source; choose from "
                         f"{list(VOLUME_SOURCES)}")
    cs = get_coordinate_system(coords)
    d = domain.dim
    cs.check_dim(d)
    lower, upper = domain.bounds
    size = float(np.max(upper - lower))
    radial = cs.is_radial
    if radial and lower[0] < -1e-12 * size:
        raise ValueError(f"coords={coords!r}: the domain must lie in r >= 0, but its bounds "
                         f"reach r = {float(lower[0])!r}")
    s = spacing_function(spacing, d)
    rng = np.random.default_rng(seed)
    smallest, expected = _probe_spacing(domain, s)
    if expected > MAX_PARTICLES:
        raise ValueError(f"spacing gives about {expected:.3g} particles, more than "
                         f"{MAX_PARTICLES}: use a larger spacing")
    if d == 1:
        points, normals, boundary, axis = _interval_fill(domain, s, smallest, radial)
        return _particles(points, normals, boundary, axis, s(points), domain, cs, volumes)

    pts, nrm, ax = [], [], []
    surfaces = []
    for piece in domain.boundary_pieces():
        if isinstance(piece, Surface):
            surfaces.append(piece)
            continue
        t, x = walk(piece, s, scale=smallest)
        n = piece.normal(t)
        on_axis = radial and bool(np.all(np.abs(x[:, 0]) <= 1e-12 * size))
        pts.append(x)
        nrm.append(n)
        ax.append(np.full(len(x), on_axis))
    dims = 3 if d == 3 else 2
    store = Store(lower, upper, smallest)
    if pts:
        x, n, boundary, axis = _merge(np.concatenate(pts), np.concatenate(nrm),
                                      np.concatenate(ax),
                                      max(MERGE * smallest, MERGE_SIZE * size))
        if radial:  # corners on the axis: exactly r = 0
            x[axis, 0] = 0.0
        store.add(x, s(x))
    else:
        x, n = np.zeros((0, dims)), np.zeros((0, dims))
        boundary = axis = np.zeros(0, dtype=bool)
    found = []
    for surface in surfaces:
        _surface_front(store, surface, s, rng, (lower, upper), size, found)
    nb = store.n
    normals = np.zeros((nb, 3))
    normals[:len(x), :dims] = n
    for idx, nr in found:
        normals[idx] = nr
    boundary = np.concatenate([boundary, np.ones(nb - len(x), dtype=bool)])
    axis = np.concatenate([axis, np.zeros(nb - len(x), dtype=bool)])
    logger.info("fill: %d boundary particles", nb)
    _volume_front(store, np.arange(nb), domain, s, rng, radial=radial)
    if d == 2:
        logger.info("fill: %d particles placed in gaps", _close_gaps(
            store, domain, s, rng, radial=radial))
    n_all = store.n
    points = store.points[:n_all, :d].copy()
    nrm_all = np.zeros((n_all, d))
    nrm_all[:nb] = normals[:, :d]
    pad = np.zeros(n_all - nb, dtype=bool)
    return _particles(points, nrm_all, np.concatenate([boundary, pad]),
                      np.concatenate([axis, pad]), store.spacing[:n_all].copy(), domain, cs,
                      volumes)


def _particles(points, normals, boundary, axis, h, domain, cs, volumes) -> Particles:
    d = points.shape[1]
    if volumes == "spacing":
        b = h**d
        b = b * (domain.measure / b.sum())
    else:
        from ..volumes import estimate_volumes

        b = estimate_volumes(points, domain=domain, h=h)
    return Particles(points, b, coords=cs.name, interior=~boundary, h=h, boundary=boundary,
                     normals=normals, axis=axis if cs.is_radial else None)
