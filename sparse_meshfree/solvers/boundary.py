"""Boundary conditions on assembled operator matrices, by ghost particles.

The operators are ``(M, N)``: rows are the in-domain particles (the unknowns of
a solve), columns every particle, ghosts included. A boundary condition says
how the value at each ghost follows from the unknowns ``u`` (shape ``(M,)``),
as one affine column map of all particles,

``u_all = P @ u + c``,  ``P`` of shape ``(N, M)``, ``c`` of shape ``(N,)``:

* **Dirichlet** (values carried by ghost particles): a zero row of ``P`` and
  ``c_g`` the value at the ghost;
* **mirror** across a plane ``xi_a = w`` (the axis ``r = 0`` of a
  cylindrical/spherical problem, or a wall): the ghost takes the value of its
  mirror image ``j``, ``u_g = s u_j + c_g`` with parity ``s = +1`` (even
  reflection: zero flux, the symmetry axis; with ``c_g = 2 d q`` a prescribed
  outward flux ``q = du/dn`` at distance ``d`` beyond the wall) or ``s = -1``
  (odd reflection: ``c_g = 2 g``, a Dirichlet value ``g`` on the wall). An
  image that is itself a ghost (a corner) is resolved through its own rule.

An operator equation ``L u_all = f`` then becomes the square system
``A u = b`` with ``A = L @ P`` (mirror columns folded onto their images, ghost
columns dropped) and ``b = f - L @ c`` (the known ghost values moved to the
right-hand side); see :meth:`ColumnMap.reduce`. The map is built once per
particle set and applied to any operator with the same columns (Laplacian,
dissipation for any ``lambda``) as one sparse product: nothing is re-assembled.

Examples
--------
Poisson's equation ``-u'' = 2`` on ``[0, 1]`` with ``u = 1 - x^2`` (so
``u'(0) = 0``: a mirror at ``x = 0``, and Dirichlet values beyond ``x = 1``):

>>> import numpy as np
>>> from sparse_meshfree import Operators, lattice
>>> from sparse_meshfree.solvers import BoundaryConditions
>>> p = lattice([0.0], [1.0], 0.1, ghost_layers=2)
>>> bc = BoundaryConditions(p).mirror(axis=0, position=0.0)
>>> bc = bc.dirichlet(lambda x: 1.0 - x[:, 0] ** 2)
>>> cmap = bc.column_map()
>>> L = Operators.from_particles(p, delta=1.0).laplacian()
>>> A, b = cmap.reduce(-L, np.full(10, 2.0))
>>> A.shape
(10, 10)
>>> u = np.linalg.solve(A.toarray(), b)
>>> bool(np.allclose(u, 1.0 - p.points[p.interior, 0] ** 2))
True
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..particles import Particles
from ..validation import as_float_array, finite_scalar

__all__ = ["BoundaryConditions", "ColumnMap", "mirror_images", "values_at"]

log = logging.getLogger(__name__)

#: Longest chain of mirror rules (ghost -> ghost image -> ...) resolved before a
#: cycle is reported; a corner of d mirror walls needs d steps.
_MAX_CHAIN = 8


@dataclass(frozen=True, eq=False)
class ColumnMap:
    """Affine map from the unknowns to every particle: ``u_all = matrix @ u + offset``.

    Attributes
    ----------
    matrix : (N, M) csr_array
        Identity on the unknowns, the folded image (times its parity) on
        mirror ghosts, zero rows on Dirichlet ghosts.
    offset : (N,) float array
        Known values: Dirichlet values, mirror offsets; zero on the unknowns.
    unknowns : (M,) int array
        Particle index of each unknown (the in-domain particles, in order).
    """

    matrix: sparse.csr_array
    offset: np.ndarray
    unknowns: np.ndarray

    @property
    def n_particles(self) -> int:
        """Number of particles N (columns of the operators)."""
        return self.matrix.shape[0]

    @property
    def n_unknowns(self) -> int:
        """Number of unknowns M."""
        return self.matrix.shape[1]

    def extend(self, u) -> np.ndarray:
        """Values at every particle from values at the unknowns.

        Parameters
        ----------
        u : (M,) float array

        Returns
        -------
        (N,) float array
            ``matrix @ u + offset``.
        """
        u = as_float_array("u", u, ndim=1, shape=(self.n_unknowns,))
        return self.matrix @ u + self.offset

    def fold(self, operator) -> sparse.csr_array:
        """The operator acting on the unknowns: ``operator @ matrix``.

        Mirror columns are added onto their images' columns (times the parity),
        Dirichlet ghost columns are dropped.

        Parameters
        ----------
        operator : (R, N) sparse matrix
            E.g. a Laplacian or dissipation matrix, ``R = M`` for a square system.

        Returns
        -------
        (R, M) csr_array
            Canonical (sorted indices, no duplicates, explicit zeros removed).
        """
        op = self._check_operator(operator)
        out = sparse.csr_array(op @ self.matrix)
        out.sum_duplicates()
        out.eliminate_zeros()
        out.sort_indices()
        return out

    def lift(self, operator) -> np.ndarray:
        """Contribution of the known ghost values: ``operator @ offset``.

        Parameters
        ----------
        operator : (R, N) sparse matrix

        Returns
        -------
        (R,) float array
        """
        return self._check_operator(operator) @ self.offset

    def reduce(self, operator, rhs) -> tuple[sparse.csr_array, np.ndarray]:
        """The square system of ``operator @ u_all = rhs`` in the unknowns.

        Parameters
        ----------
        operator : (M, N) sparse matrix
            Rows at the unknowns, columns at every particle.
        rhs : (M,) float array or float

        Returns
        -------
        A : (M, M) csr_array
            ``operator @ matrix``.
        b : (M,) float array
            ``rhs - operator @ offset``.
        """
        op = self._check_operator(operator)
        if op.shape[0] != self.n_unknowns:
            raise ValueError(f"operator must have one row per unknown ({self.n_unknowns}) for a "
                             f"square system, got shape {op.shape}")
        if np.ndim(rhs) == 0:
            rhs = np.full(self.n_unknowns, rhs, dtype=float)
        rhs = as_float_array("rhs", rhs, ndim=1, shape=(self.n_unknowns,))
        return self.fold(op), rhs - op @ self.offset

    def _check_operator(self, operator):
        if not sparse.issparse(operator):
            raise TypeError(f"operator must be a scipy.sparse matrix, got "
                            f"{type(operator).__name__}")
        if operator.ndim != 2 or operator.shape[1] != self.n_particles:
            raise ValueError(f"operator must have one column per particle ({self.n_particles}), "
                             f"got shape {operator.shape}")
        return sparse.csr_array(operator)


def mirror_images(points, axis: int, position: float, candidates=None, *,
                  tol: float = 1e-9) -> np.ndarray:
    """Index of the mirror image of each particle across the plane ``xi_axis = position``.

    Parameters
    ----------
    points : (N, d) float array
    axis : int
        Coordinate normal to the plane.
    position : float
        ``w`` in ``xi_axis = w``.
    candidates : (N,) bool array, optional
        Particles whose image is wanted; default all.
    tol : float, optional
        Largest distance between the reflected point and a particle that still
        counts as its image, relative to the nearest-neighbour spacing.

    Returns
    -------
    (N,) int array
        Image index, ``-1`` for non-candidates and particles without an image.

    Examples
    --------
    >>> mirror_images([[-0.5], [0.5], [1.5]], axis=0, position=0.0).tolist()
    [1, 0, -1]
    """
    pts = as_float_array("points", points, ndim=2)
    n, d = pts.shape
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not 0 <= axis < d:
        raise ValueError(f"axis must be an integer in [0, {d}), got {axis!r}")
    w = finite_scalar("position", position)
    want = np.ones(n, dtype=bool) if candidates is None else _mask("candidates", candidates, n)
    tree = cKDTree(pts)
    # nearest-neighbour spacing, from a sample of the particles (scales the tolerance)
    spacing = tree.query(pts[:: max(n // 64, 1)], k=2)[0][:, 1].min() if n > 1 else 1.0
    reflected = pts[want].copy()
    reflected[:, axis] = 2.0 * w - reflected[:, axis]
    dist, idx = tree.query(reflected, k=1)
    found = dist <= tol * max(spacing, np.finfo(float).tiny)
    out = np.full(n, -1, dtype=np.int64)
    out[np.flatnonzero(want)[found]] = idx[found]
    return out


def _mask(name: str, value, n: int) -> np.ndarray:
    m = np.asarray(value)
    if m.dtype != bool or m.shape != (n,):
        raise ValueError(f"{name} must be a boolean array of shape ({n},), got dtype {m.dtype} "
                         f"shape {m.shape}")
    return m


def values_at(name: str, value, points: np.ndarray) -> np.ndarray:
    """A scalar, or a callable of ``(G, d)`` points returning ``(G,)``, evaluated at points.

    Raises ``ValueError`` naming ``name`` for a wrong shape or a value that is not finite.
    """
    g = points.shape[0]
    if callable(value):
        out = np.asarray(value(points), dtype=float)
        if out.shape == ():
            out = np.full(g, float(out))
        if out.shape != (g,):
            raise ValueError(f"{name} must return one value per point, shape ({g},), "
                             f"got {out.shape}")
    elif np.ndim(value) == 0 and not isinstance(value, (str, bytes)) and value is not None:
        out = np.full(g, float(value))
    else:
        raise TypeError(f"{name} must be a number or a callable of (G, d) points, got "
                        f"{type(value).__name__}: {value!r}")
    if not np.isfinite(out).all():
        k = int(np.flatnonzero(~np.isfinite(out))[0])
        raise ValueError(f"{name} must be finite, got {out[k]!r} at point {points[k].tolist()}")
    return out


class BoundaryConditions:
    """Rules for the ghost particles of a particle set, resolved into a :class:`ColumnMap`.

    Each ghost takes the first rule (in the order the rules were added) that
    claims it; :meth:`column_map` raises if a ghost is left unclaimed. The
    unknowns are the in-domain particles (``particles.interior``). Methods
    return ``self``, so rules chain.

    Parameters
    ----------
    particles : Particles
        E.g. from :func:`~sparse_meshfree.particles.lattice` with ghost layers.
    check_walls : bool, optional
        A mirror, Neumann or symmetry rule whose plane has no ghost beyond it is a
        ``ValueError`` (default). ``False`` records it in :attr:`walls` instead, for
        callers that see a part of the particles only and decide over all parts
        (the distributed column map).

    Attributes
    ----------
    walls : list of (bool, str or None)
        For each mirror-type rule: whether ghosts lie beyond its plane, and the
        error message when none do (None when some do).

    Examples
    --------
    Axis symmetry and a Dirichlet outer boundary in 1D cylindrical coordinates:

    >>> from sparse_meshfree import lattice
    >>> p = lattice([0.0], [1.0], 0.25, ghost_layers=2, coords="cylindrical")
    >>> cmap = BoundaryConditions(p).symmetry_axis().dirichlet(0.0).column_map()
    >>> cmap.matrix.shape
    (8, 4)
    >>> cmap.matrix.toarray()[:2].tolist()   # ghosts at r = -0.375, -0.125
    [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
    """

    def __init__(self, particles: Particles, *, check_walls: bool = True):
        if not isinstance(particles, Particles):
            raise TypeError(f"particles must be a Particles set, got {type(particles).__name__}")
        self.particles = particles
        self.check_walls = bool(check_walls)
        self.walls: list[tuple[bool, str | None]] = []
        n = particles.n
        self._claimed = ~particles.ghost  # unknowns are never claimed by a rule
        self._image = np.full(n, -1, dtype=np.int64)
        self._parity = np.zeros(n)
        self._offset = np.zeros(n)
        self._rules: list[tuple[str, int]] = []

    @property
    def unclaimed(self) -> np.ndarray:
        """(N,) bool array: ghosts no rule has claimed yet."""
        return ~self._claimed

    def dirichlet(self, values, where=None) -> BoundaryConditions:
        """Ghosts carry known values (moved to the right-hand side).

        Parameters
        ----------
        values : float, (N,) float array, or callable
            The value at each ghost: a number, one entry per particle (only
            the claimed ghosts' entries are read), or ``values(points)`` with
            ``points`` the ``(G, d)`` coordinates of the claimed ghosts.
        where : (N,) bool array, optional
            Ghosts this rule may claim; default every unclaimed ghost.

        Returns
        -------
        BoundaryConditions
        """
        n = self.particles.n
        take = self.unclaimed if where is None else self.unclaimed & _mask("where", where, n)
        if not callable(values) and np.ndim(values) == 1:
            vals = as_float_array("values", values, ndim=1, shape=(n,))[take]
        else:
            vals = values_at("values", values, self.particles.points[take])
        self._offset[take] = vals
        self._claim(take, "dirichlet")
        return self

    def mirror(self, axis: int, position: float, *, parity: int = 1,
               offset=0.0) -> BoundaryConditions:
        """Ghosts beyond the plane ``xi_axis = position`` mirror their images.

        ``u_g = parity * u_image + offset_g``. The plane must have every
        unknown on one side; the rule claims the unclaimed ghosts strictly on
        the other side, each of which must have a particle at its mirror
        image (an unknown or a ghost with its own rule).

        Parameters
        ----------
        axis : int
            Coordinate normal to the plane (0 is the radius in radial systems).
        position : float
            Plane position ``w``.
        parity : {1, -1}, optional
            ``+1``: even reflection (zero flux, symmetry); ``-1``: odd reflection.
        offset : float or callable, optional
            ``offset(points)`` of the ``(G, d)`` ghost points, or a number.

        Returns
        -------
        BoundaryConditions

        Raises
        ------
        ValueError
            If no ghost lies beyond the plane (a wall away from the domain's faces,
            which would be silently ignored); ghosts there that an earlier rule claimed
            are fine (the first rule wins).
        """
        if parity not in (1, -1):
            raise ValueError(f"parity must be 1 or -1, got {parity!r}")
        pts = self.particles.points
        side = self._domain_side(axis, position)
        beyond = self.unclaimed & ((pts[:, axis] - position) * side < 0.0)
        found = bool((self.particles.ghost & ((pts[:, axis] - position) * side < 0.0)).any())
        message = None
        if not found:
            ghosts = pts[self.particles.ghost, axis]
            span = (f"ghosts span xi_{axis} from {float(ghosts.min())!r} to "
                    f"{float(ghosts.max())!r}" if ghosts.size else "there are no ghosts")
            message = (f"the wall xi_{axis} = {position!r} has no ghost particle beyond it "
                       f"({span}): a wall must lie on a face of the domain, where the ghosts "
                       f"carry its condition")
        self.walls.append((found, message))
        if message is not None and self.check_walls:
            raise ValueError(message)
        images = mirror_images(pts, axis, position, beyond)
        missing = beyond & (images < 0)
        if missing.any():
            k = int(np.flatnonzero(missing)[0])
            raise ValueError(
                f"ghost particle {k} at {pts[k].tolist()} has no mirror image across "
                f"xi_{axis} = {position!r}; mirror ghosts need a layout symmetric about the "
                f"plane ({int(missing.sum())} ghosts without an image)"
            )
        self._image[beyond] = images[beyond]
        self._parity[beyond] = parity
        self._offset[beyond] = values_at("offset", offset, pts[beyond])
        self._claim(beyond, f"mirror(axis={axis}, position={position!r}, parity={parity})")
        return self

    def symmetry_axis(self) -> BoundaryConditions:
        """Zero flux at the axis ``r = 0`` of a cylindrical/spherical problem (even mirror).

        Ghosts at negative radius take the value of the in-domain particle at
        the opposite radius (the same ``z`` in 2D r-z).

        Returns
        -------
        BoundaryConditions
        """
        cs = self.particles.coords
        if not cs.is_radial:
            raise ValueError(f"symmetry_axis needs cylindrical or spherical coordinates, got "
                             f"coords={cs.name!r}; use mirror() or neumann() for a wall")
        return self.mirror(0, 0.0, parity=1)

    def neumann(self, axis: int, position: float, flux=0.0) -> BoundaryConditions:
        """A prescribed outward normal derivative ``du/dn = flux`` at a wall, by even mirrors.

        A ghost at distance ``d`` beyond the wall takes ``u_image + 2 d flux``
        (the Taylor expansion across the wall, exact for linear ``u``).

        Parameters
        ----------
        axis : int
            Coordinate normal to the wall.
        position : float
            Wall position.
        flux : float or callable, optional
            ``du/dn`` (outward normal), a number or ``flux(points)`` evaluated at
            the wall points (the ghosts projected onto the wall), ``(G, d) -> (G,)``.

        Returns
        -------
        BoundaryConditions
        """
        return self.mirror(axis, position, parity=1,
                           offset=self._wall_term(axis, position, flux, "flux", distance=True))

    def dirichlet_wall(self, axis: int, position: float, value=0.0) -> BoundaryConditions:
        """A Dirichlet value ``u = value`` on a wall, by odd mirrors: ``u_g = 2 value - u_image``.

        For when the solution beyond the wall is not known (compare
        :meth:`dirichlet`, where ghosts carry values).

        Parameters
        ----------
        axis : int
            Coordinate normal to the wall.
        position : float
            Wall position.
        value : float or callable, optional
            ``u`` on the wall, a number or ``value(points)`` at the wall points.

        Returns
        -------
        BoundaryConditions
        """
        return self.mirror(axis, position, parity=-1,
                           offset=self._wall_term(axis, position, value, "value", distance=False))

    def column_map(self) -> ColumnMap:
        """Resolve the rules into ``u_all = P @ u + c``.

        Returns
        -------
        ColumnMap

        Raises
        ------
        ValueError
            If a ghost has no rule, or mirror rules form a cycle.
        """
        p = self.particles
        if self.unclaimed.any():
            k = int(np.flatnonzero(self.unclaimed)[0])
            raise ValueError(
                f"{int(self.unclaimed.sum())} ghost particles have no boundary rule, the first "
                f"is particle {k} at {p.points[k].tolist()}; add a dirichlet(), mirror(), "
                f"neumann() or symmetry_axis() rule that claims it"
            )
        n = p.n
        unknowns = np.flatnonzero(p.interior)
        # One substitution step u <- T u + c: identity on unknowns, images on mirrors.
        mirror = self._image >= 0
        rows = np.concatenate([unknowns, np.flatnonzero(mirror)])
        cols = np.concatenate([unknowns, self._image[mirror]])
        vals = np.concatenate([np.ones(len(unknowns)), self._parity[mirror]])
        step = sparse.csr_array((vals, (rows, cols)), shape=(n, n))
        full, offset = step, self._offset.copy()
        ghost_cols = p.ghost
        for _ in range(_MAX_CHAIN):
            if not ghost_cols[full.indices].any():
                break
            full, offset = sparse.csr_array(full @ step), full @ self._offset + offset
        else:
            raise ValueError(f"mirror rules do not resolve to unknowns within {_MAX_CHAIN} "
                             f"steps (a cycle of mirror planes?)")
        matrix = sparse.csr_array(full[:, unknowns])
        matrix.eliminate_zeros()
        matrix.sort_indices()
        log.info("boundary: %d unknowns, %s", len(unknowns),
                 ", ".join(f"{name}: {count}" for name, count in self._rules))
        return ColumnMap(matrix, offset, unknowns)

    # -- helpers -----------------------------------------------------------
    def _claim(self, take: np.ndarray, name: str) -> None:
        self._claimed = self._claimed | take
        self._rules.append((name, int(take.sum())))

    def _domain_side(self, axis: int, position: float) -> int:
        d = self.particles.dim
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not 0 <= axis < d:
            raise ValueError(f"axis must be an integer in [0, {d}), got {axis!r}")
        position = finite_scalar("position", position)
        x = self.particles.points[self.particles.interior, axis] - position
        if (x >= 0).all():
            return 1
        if (x <= 0).all():
            return -1
        raise ValueError(f"the plane xi_{axis} = {position!r} cuts the domain: in-domain "
                         f"particles lie on both sides (xi_{axis} from "
                         f"{float(x.min() + position)!r} to {float(x.max() + position)!r})")

    def _wall_term(self, axis, position, value, name, *, distance):
        """Offset callable ``2 [d] value(foot)`` of ghosts beyond a wall."""

        def term(points):
            foot = points.copy()
            foot[:, axis] = position
            out = 2.0 * values_at(name, value, foot)
            if distance:
                out *= np.abs(points[:, axis] - position)
            return out

        return term

