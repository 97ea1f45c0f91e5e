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

**Boundary particles without ghosts.** Rules can also claim in-domain
particles (the unknowns), typically the particles on a boundary: their rows of
the operator equation are replaced by boundary rows,

``alpha_i u_i + beta_i n_i . <grad u>_i = g_i``,

with ``<grad u>_i`` the operators' gradient row (Eq. 5, corrected) and ``n_i``
the outward unit normal: :meth:`BoundaryConditions.dirichlet` (``alpha = 1,
beta = 0``: an identity row), :meth:`BoundaryConditions.flux` (``alpha = 0,
beta = 1``) and :meth:`BoundaryConditions.robin`. The column map carries these
rows (``boundary_rows``, in the columns of every particle, so they are folded
by ``P`` like the operator), and :meth:`ColumnMap.reduce` puts them in place of
the operator's rows, scaled so that their diagonal matches the operator's (see
``docs/boundaries.md`` for the measurements behind that choice).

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
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..operators import Operators
from ..particles import Particles
from ..validation import as_float_array, finite_scalar, index_array, positive_scalar

__all__ = ["BOUNDARY_DELTA_FACTOR", "BOUNDARY_SCALES", "BoundaryConditions", "ColumnMap",
           "mirror_images", "values_at"]

log = logging.getLogger(__name__)

#: Longest chain of mirror rules (ghost -> ghost image -> ...) resolved before a
#: cycle is reported; a corner of d mirror walls needs d steps.
_MAX_CHAIN = 8

#: Scalings of the boundary rows that :meth:`ColumnMap.reduce` accepts by name:
#: ``"diagonal"`` (the default) multiplies each boundary row by the median diagonal
#: of the operator's rows over the row's own diagonal (so every diagonal entry of
#: the square system is the operator's typical one, of its sign); ``"none"`` keeps
#: the rows as built. A number scales every boundary row by it.
BOUNDARY_SCALES = ("diagonal", "none")

#: A boundary row whose diagonal is below this fraction of its largest entry is
#: scaled by that largest entry instead (``boundary_scale="diagonal"``).
_SMALL_DIAGONAL = 1e-3

_EMPTY_ROWS = np.zeros(0, dtype=np.int64)

#: Default support of the flux and Robin rows relative to the operators' ``delta``:
#: a boundary particle sees about half a support, and its gradient of degree ``p``
#: is erratic at the interior's ``delta`` (measured in ``docs/boundaries.md``:
#: correction 3 at delta 1.75 on the annulus, max error 6e-5 at h = 1/64 and order
#: 1.5 with the rows at 1.75, 7.7e-6 and order 3.2 with the rows at 2.0).
BOUNDARY_DELTA_FACTOR = 8.0 / 7.0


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
    boundary_rows : (K, N) csr_array or None
        The rows ``alpha u + beta n . G`` of the in-domain particles claimed by a
        rule (none: ``None``), in the columns of every particle, unscaled.
    boundary_values : (K,) float array or None
        Their right-hand sides ``g``.
    boundary_particles : (K,) int array
        Particle index of each boundary row (sorted; a subset of ``unknowns``).

    Notes
    -----
    ``operator_targets`` are the unknowns whose rows the operator supplies (the
    unknowns without a boundary row): an operator assembled with
    ``targets=operator_targets`` has no row at the boundary particles.
    """

    matrix: sparse.csr_array
    offset: np.ndarray
    unknowns: np.ndarray
    boundary_rows: sparse.csr_array | None = None
    boundary_values: np.ndarray | None = None
    boundary_particles: np.ndarray = field(default_factory=lambda: _EMPTY_ROWS.copy())

    @property
    def n_particles(self) -> int:
        """Number of particles N (columns of the operators)."""
        return self.matrix.shape[0]

    @property
    def n_unknowns(self) -> int:
        """Number of unknowns M."""
        return self.matrix.shape[1]

    @property
    def n_boundary_rows(self) -> int:
        """Number of boundary rows K (in-domain particles claimed by a rule)."""
        return len(self.boundary_particles)

    @property
    def boundary_positions(self) -> np.ndarray:
        """(K,) int array: position of each boundary particle among the unknowns."""
        return np.searchsorted(self.unknowns, self.boundary_particles)

    @property
    def operator_positions(self) -> np.ndarray:
        """(M - K,) int array: positions among the unknowns of the operator's rows."""
        keep = np.ones(self.n_unknowns, dtype=bool)
        keep[self.boundary_positions] = False
        return np.flatnonzero(keep)

    @property
    def operator_targets(self) -> np.ndarray:
        """(M - K,) int array: particles whose operator rows the square system keeps.

        Assemble the operator with ``targets=operator_targets`` to skip the
        replaced rows (no work and no warnings there).
        """
        return self.unknowns[self.operator_positions]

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

    def reduce(self, operator, rhs, *, boundary_scale="diagonal"
               ) -> tuple[sparse.csr_array, np.ndarray]:
        """The square system of ``operator @ u_all = rhs`` in the unknowns.

        Rows at particles with a boundary row (:attr:`boundary_particles`) are
        replaced by that row, scaled by ``boundary_scale``, and its value.

        Parameters
        ----------
        operator : (R, N) sparse matrix
            Columns at every particle; rows either at every unknown (``R = M``,
            the rows at boundary particles are not used) or at
            :attr:`operator_targets` only (``R = M - K``).
        rhs : (R,) float array or float
            The right-hand side at the operator's rows.
        boundary_scale : {"diagonal", "none"} or float, optional
            How the boundary rows are scaled (with their values), see
            :data:`BOUNDARY_SCALES`.

        Returns
        -------
        A : (M, M) csr_array
            ``operator @ matrix`` with the boundary rows in place.
        b : (M,) float array
            ``rhs - operator @ offset``, likewise.
        """
        op = self._check_operator(operator)
        m, k = self.n_unknowns, self.n_boundary_rows
        if op.shape[0] not in (m, m - k):
            targets = f", or one per operator target ({m - k})" if k else ""
            raise ValueError(f"operator must have one row per unknown ({m}){targets} for a "
                             f"square system, got shape {op.shape}")
        if np.ndim(rhs) == 0:
            rhs = np.full(op.shape[0], finite_scalar("rhs", rhs))
        rhs = as_float_array("rhs", rhs, ndim=1, shape=(op.shape[0],))
        if k == 0:
            return self.fold(op), rhs - op @ self.offset
        keep = self.operator_positions
        if op.shape[0] == m:
            op, rhs = sparse.csr_array(op[keep]), rhs[keep]
        a_op, b_op = self.fold(op), rhs - op @ self.offset
        a_bc = self.fold(self.boundary_rows)
        b_bc = self.boundary_values - self.boundary_rows @ self.offset
        scale = self._row_scale(a_op, keep, a_bc, boundary_scale)
        a_bc = sparse.csr_array(sparse.diags_array(scale) @ a_bc)
        order = np.argsort(np.concatenate([keep, self.boundary_positions]), kind="stable")
        a = sparse.csr_array(sparse.vstack([a_op, a_bc], format="csr")[order])
        a.sort_indices()
        return a, np.concatenate([b_op, scale * b_bc])[order]

    def _row_scale(self, a_op, keep, a_bc, boundary_scale, reference=None) -> np.ndarray:
        """(K,) factors of the boundary rows (see :data:`BOUNDARY_SCALES`); ``reference``:
        the median of the operator's diagonal if known (over every rank's rows)."""
        k = self.n_boundary_rows
        if isinstance(boundary_scale, str):
            if boundary_scale not in BOUNDARY_SCALES:
                raise ValueError(f"boundary_scale must be one of {BOUNDARY_SCALES} or a number, "
                                 f"got {boundary_scale!r}")
            if boundary_scale == "none":
                return np.ones(k)
            if reference is None:
                reference = median_reference(operator_diagonal(a_op, keep))
            own = _entries_at(a_bc, self.boundary_positions)
            largest = np.zeros(k)
            counts = np.diff(a_bc.indptr)
            if a_bc.nnz:
                np.maximum.at(largest, np.repeat(np.arange(k), counts), np.abs(a_bc.data))
            small = np.abs(own) < _SMALL_DIAGONAL * largest
            own = np.where(small, np.where(own < 0, -largest, largest), own)
            if (own == 0.0).any():
                j = int(np.flatnonzero(own == 0.0)[0])
                raise ValueError(f"the boundary row of particle {self.boundary_particles[j]} is "
                                 f"zero on the unknowns (alpha = beta = 0, or only known "
                                 f"columns): it cannot hold an equation")
            return reference / own
        return np.full(k, finite_scalar("boundary_scale", boundary_scale))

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


def operator_diagonal(a_op: sparse.csr_array, keep: np.ndarray) -> np.ndarray:
    """The nonzero entries ``a_op[i, keep[i]]`` (an operator's own-unknown coefficients)."""
    diag = _entries_at(a_op, keep)
    return diag[diag != 0.0]


def median_reference(diagonal: np.ndarray) -> float:
    """The scale of the boundary rows under ``boundary_scale="diagonal"``: the median of the
    operator's nonzero diagonal entries (1 if there are none)."""
    reference = float(np.median(diagonal)) if diagonal.size else 1.0
    return 1.0 if reference == 0.0 else reference


def _entries_at(a: sparse.csr_array, columns: np.ndarray) -> np.ndarray:
    """``a[i, columns[i]]`` for every row ``i`` of a canonical CSR matrix (0 if absent)."""
    rows = np.repeat(np.arange(a.shape[0]), np.diff(a.indptr))
    hit = a.indices == columns[rows]
    out = np.zeros(a.shape[0])
    np.add.at(out, rows[hit], a.data[hit])
    return out


def _select(name: str, where, points: np.ndarray) -> np.ndarray:
    """``where`` (bool mask, index array or callable of the points) as an (N,) bool mask."""
    n = points.shape[0]
    if callable(where):
        mask = np.asarray(where(points))
        if mask.dtype != bool or mask.shape != (n,):
            raise ValueError(f"{name} must return one bool per point, shape ({n},), got dtype "
                             f"{mask.dtype} shape {mask.shape}")
        return mask
    a = np.asarray(where)
    if a.dtype == bool:
        return _mask(name, a, n)
    out = np.zeros(n, dtype=bool)
    out[index_array(name, a, n)] = True
    return out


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
    """Rules for the ghost and boundary particles of a particle set, giving a :class:`ColumnMap`.

    Each ghost takes the first rule (in the order the rules were added) that
    claims it; :meth:`column_map` raises if a ghost is left unclaimed. The
    unknowns are the in-domain particles (``particles.interior``). In-domain
    particles selected by a ``where`` of :meth:`dirichlet`, :meth:`flux` or
    :meth:`robin` (boundary particles without ghosts) stay unknowns whose
    operator rows are replaced by boundary rows; each takes the first such rule
    too. Methods return ``self``, so rules chain.

    Parameters
    ----------
    particles : Particles
        E.g. from :func:`~sparse_meshfree.particles.lattice` with ghost layers.
    check_walls : bool, optional
        A mirror, Neumann or symmetry rule whose plane has no ghost beyond it is a
        ``ValueError`` (default). ``False`` records it in :attr:`walls` instead, for
        callers that see a part of the particles only and decide over all parts
        (the distributed column map).
    normals : (N, d) float array, optional
        Outward normals of the boundary particles (only the rows that a flux or
        Robin rule claims are read; they are normalised). Default: the
        particles' own ``normals`` when they carry them. A rule's ``normals=``
        overrides both.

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

    def __init__(self, particles: Particles, *, check_walls: bool = True, normals=None):
        if not isinstance(particles, Particles):
            raise TypeError(f"particles must be a Particles set, got {type(particles).__name__}")
        self.particles = particles
        self.check_walls = bool(check_walls)
        self.walls: list[tuple[bool, str | None]] = []
        n, d = particles.n, particles.dim
        if normals is None:  # a fill's normals (a set without them carries zeros)
            normals = getattr(particles, "normals", None)
            if normals is not None and not np.any(normals):
                normals = None
        self._normals = None if normals is None else \
            as_float_array("normals", normals, ndim=2, shape=(n, d))
        # the unknowns: the in-domain particles, and the boundary particles (of a fill:
        # not interior, they carry Dirichlet values by default) that a flux or Robin rule
        # gives a row
        self._unknown = np.array(particles.interior, dtype=bool)
        self._claimed = self._unknown.copy()  # unknowns are never claimed by a ghost rule
        self._image = np.full(n, -1, dtype=np.int64)
        self._parity = np.zeros(n)
        self._offset = np.zeros(n)
        self._rules: list[tuple[str, int]] = []
        # boundary rows of in-domain particles: alpha u + beta n . grad u = value
        self._row = np.zeros(n, dtype=bool)
        self._alpha = np.zeros(n)
        self._beta = np.zeros(n)
        self._value = np.zeros(n)
        self._normal = np.zeros((n, d))

    @property
    def unclaimed(self) -> np.ndarray:
        """(N,) bool array: ghosts no rule has claimed yet."""
        return ~self._claimed

    @property
    def boundary_particles(self) -> np.ndarray:
        """(K,) int array: in-domain particles a rule has claimed (their rows are replaced)."""
        return np.flatnonzero(self._row)

    @property
    def operator_targets(self) -> np.ndarray:
        """(M - K,) int array: in-domain particles without a boundary row.

        The rows the operator must supply: ``Operators.from_particles(p, ...,
        targets=bc.operator_targets)`` assembles nothing at the boundary rows.
        """
        return np.flatnonzero(self._unknown & ~self._row)

    def dirichlet(self, values, where=None) -> BoundaryConditions:
        """Known values: ghosts carry them, in-domain particles get the row ``u_i = g_i``.

        Ghosts' values are moved to the right-hand side (eliminated); an
        in-domain particle (a boundary particle without ghosts) that ``where``
        selects keeps its unknown, and its operator row is replaced by the
        identity row.

        Parameters
        ----------
        values : float, (N,) float array, or callable
            The value at each claimed particle: a number, one entry per particle
            (only the claimed particles' entries are read), or ``values(points)``
            with ``points`` the ``(G, d)`` coordinates of the claimed particles.
        where : (N,) bool array, index array or callable, optional
            Particles this rule may claim (a callable of the ``(N, d)`` points
            returns the ``(N,)`` mask); default every unclaimed ghost.

        Returns
        -------
        BoundaryConditions
        """
        p = self.particles
        if where is None:
            take, rows = self.unclaimed, np.zeros(p.n, dtype=bool)
        else:
            chosen = _select("where", where, p.points)
            take, rows = self.unclaimed & chosen, chosen & self._unknown & ~self._row
        if take.any():
            self._offset[take] = self._values("values", values, take)
        self._claim(take, "dirichlet")
        if rows.any():
            self._set_rows(rows, 1.0, 0.0, values, None, "dirichlet rows")
        return self

    def flux(self, values, where=None, *, normals=None) -> BoundaryConditions:
        """The outward normal derivative at boundary particles: ``n . grad u = g``.

        The operator rows of the claimed in-domain particles are replaced by
        ``n_i . <grad u>_i = g_i`` (:meth:`robin` with ``alpha = 0, beta = 1``),
        with the operators' gradient given to :meth:`column_map`.

        Parameters
        ----------
        values : float, (N,) float array, or callable
            ``g``: a number, one entry per particle, or ``values(points)``.
        where : (N,) bool array, index array or callable, optional
            In-domain particles this rule may claim; default the particles'
            ``boundary`` mask (when they carry one) less those already claimed.
        normals : (N, d) float array or callable, optional
            Outward normals (``normals(points)`` returns ``(G, d)``); default the
            ones given to the constructor or carried by the particles.

        Returns
        -------
        BoundaryConditions
        """
        return self._boundary_rule("flux", 0.0, 1.0, values, where, normals)

    def robin(self, alpha, beta, values, where=None, *, normals=None) -> BoundaryConditions:
        """A Robin condition at boundary particles: ``alpha u + beta n . grad u = g``.

        Parameters
        ----------
        alpha, beta : float, (N,) float array, or callable
            The coefficients (numbers, one entry per particle, or callables of the
            points), not both zero at any claimed particle.
        values : float, (N,) float array, or callable
            ``g``.
        where : (N,) bool array, index array or callable, optional
            As :meth:`flux`.
        normals : (N, d) float array or callable, optional
            As :meth:`flux`.

        Returns
        -------
        BoundaryConditions
        """
        return self._boundary_rule("robin", alpha, beta, values, where, normals)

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

    def column_map(self, operators=None, *, boundary_delta=None, rows_from=None,
                   rows_at=None) -> ColumnMap:
        """Resolve the rules into ``u_all = P @ u + c`` and the boundary rows.

        Parameters
        ----------
        operators : Operators, optional
            Needed when a flux or Robin rule claims particles: their rows
            ``n . G`` come from its gradient (Eq. 5) at those particles, taken
            from ``operators.gradient()`` when its targets hold them all, else
            assembled at those particles only by operators of the same settings.
        boundary_delta : float, optional
            Support scale factor of the flux and Robin rows' gradient; default
            ``operators.delta * BOUNDARY_DELTA_FACTOR`` (a one-sided support needs
            a wider one; ``operators.delta`` reuses the operators' own gradient).
        rows_from : ColumnMap, optional
            An earlier column map of the same rules (the same particles, alpha,
            beta and normals; other values): its boundary rows are reused and only
            the values are new, e.g. for boundary values that depend on time
            (``boundary(t)`` of :class:`~sparse_meshfree.solvers.heat.HeatSystem`).
        rows_at : (K',) int array, optional
            Build the boundary rows at these boundary particles only (sorted, a subset of
            :attr:`boundary_particles`); the others stay unknowns without a row. For the
            distributed column map, where each rank builds the rows it owns.

        Returns
        -------
        ColumnMap

        Raises
        ------
        ValueError
            If a ghost has no rule, mirror rules form a cycle, or a flux or Robin
            rule has no operators to take the gradient from.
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
        unknowns = np.flatnonzero(self._unknown)
        # One substitution step u <- T u + c: identity on unknowns, images on mirrors.
        mirror = self._image >= 0
        rows = np.concatenate([unknowns, np.flatnonzero(mirror)])
        cols = np.concatenate([unknowns, self._image[mirror]])
        vals = np.concatenate([np.ones(len(unknowns)), self._parity[mirror]])
        step = sparse.csr_array((vals, (rows, cols)), shape=(n, n))
        full, offset = step, self._offset.copy()
        ghost_cols = ~self._unknown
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
        if not self._row.any():
            return ColumnMap(matrix, offset, unknowns)
        at = self.boundary_particles
        if rows_at is not None:
            at = np.asarray(rows_at, dtype=np.int64)
            if at.ndim != 1 or not np.isin(at, self.boundary_particles).all() or \
                    (np.diff(at) <= 0).any():
                raise ValueError(f"rows_at must be sorted boundary particles of these rules "
                                 f"(a subset of the {len(self.boundary_particles)}), got "
                                 f"{at.size} indices")
        if rows_from is not None:
            if not isinstance(rows_from, ColumnMap):
                raise TypeError(f"rows_from must be a ColumnMap, got {type(rows_from).__name__}")
            if not np.array_equal(rows_from.boundary_particles, at) or \
                    rows_from.n_particles != p.n:
                raise ValueError(f"rows_from holds boundary rows at {rows_from.n_boundary_rows} "
                                 f"particles, these rules at {len(at)} others: it must come "
                                 f"from the same rules")
            rows, values = rows_from.boundary_rows, self._value[at].copy()
        else:
            rows, values = self._boundary_rows(operators, boundary_delta, at)
        return ColumnMap(matrix, offset, unknowns, rows, values, at)

    # -- helpers -----------------------------------------------------------
    def _values(self, name, value, take) -> np.ndarray:
        """A number, an (N,) array or a callable of the points, at the particles ``take``."""
        n = self.particles.n
        if not callable(value) and np.ndim(value) == 1:
            return as_float_array(name, value, ndim=1, shape=(n,))[take]
        return values_at(name, value, self.particles.points[take])

    def _boundary_rule(self, kind, alpha, beta, values, where, normals):
        p = self.particles
        if where is None:
            mask = getattr(p, "boundary", None)
            if mask is None or not np.any(mask):
                raise ValueError(f"{kind}: where is required, these particles carry no "
                                 f"boundary mask (pass a bool mask, indices or a callable of "
                                 f"the points)")
            chosen = _mask("particles.boundary", np.asarray(mask), p.n)
        else:
            chosen = _select("where", where, p.points)
        on_boundary = getattr(p, "boundary", None)
        on_boundary = np.zeros(p.n, dtype=bool) if on_boundary is None else \
            np.asarray(on_boundary, dtype=bool)
        ghosts = chosen & ~self._unknown & ~on_boundary
        if ghosts.any():
            k = int(np.flatnonzero(ghosts)[0])
            raise ValueError(f"{kind}: where selects {int(ghosts.sum())} ghost particles (the "
                             f"first is particle {k} at {p.points[k].tolist()}); flux and Robin "
                             f"rules hold at in-domain particles, ghosts take dirichlet() or "
                             f"mirror rules")
        promote = chosen & ~self._unknown & ~self._claimed  # a fill's boundary particles
        self._unknown |= promote
        self._claimed |= promote
        rows = chosen & self._unknown & ~self._row
        if not rows.any():
            raise ValueError(f"{kind}: where selects no in-domain particle that is not claimed "
                             f"by an earlier rule ({int(chosen.sum())} selected)")
        self._set_rows(rows, alpha, beta, values, normals, kind)
        return self

    def _set_rows(self, rows, alpha, beta, values, normals, name) -> None:
        a = self._values("alpha", alpha, rows)
        b = self._values("beta", beta, rows)
        both = (a == 0.0) & (b == 0.0)
        if both.any():
            k = int(np.flatnonzero(rows)[np.flatnonzero(both)[0]])
            raise ValueError(f"{name}: alpha and beta are both zero at particle {k} at "
                             f"{self.particles.points[k].tolist()}: no equation")
        self._alpha[rows], self._beta[rows] = a, b
        self._value[rows] = self._values("values", values, rows)
        if (b != 0.0).any():
            self._normal[rows] = self._unit_normals(normals, rows, name)
        self._row |= rows
        self._rules.append((name, int(rows.sum())))

    def _unit_normals(self, normals, rows, name) -> np.ndarray:
        p = self.particles
        g, d = int(rows.sum()), p.dim
        if normals is None:
            if self._normals is None:
                raise ValueError(f"{name}: the particles carry no normals; pass normals= "
                                 f"((N, d) array or a callable of the points) to the rule or to "
                                 f"BoundaryConditions")
            nrm = self._normals[rows]
        elif callable(normals):
            nrm = as_float_array("normals", normals(p.points[rows]), ndim=2, shape=(g, d))
        else:
            nrm = as_float_array("normals", normals, ndim=2, shape=(p.n, d))[rows]
        length = np.linalg.norm(nrm, axis=1)
        if (length <= 1e-12).any():
            k = int(np.flatnonzero(rows)[np.flatnonzero(length <= 1e-12)[0]])
            raise ValueError(f"{name}: the normal of particle {k} at {p.points[k].tolist()} is "
                             f"zero: normals must have a direction")
        return nrm / length[:, None]

    def _boundary_rows(self, operators, boundary_delta, idx):
        """(K, N) rows ``alpha e_i + beta n . G_i`` at the particles ``idx`` and their (K,)
        values."""
        alpha, beta = self._alpha[idx], self._beta[idx]
        n, k = self.particles.n, len(idx)
        rows = sparse.csr_array((alpha, (np.arange(k), idx)), shape=(k, n))
        if (beta != 0.0).any():
            weights = beta[:, None] * self._normal[idx]
            blocks = _gradient_blocks(operators, self.particles, idx, boundary_delta)
            for axis, block in enumerate(blocks):
                rows = rows + sparse.diags_array(weights[:, axis]) @ block
        rows = sparse.csr_array(rows)
        rows.sum_duplicates()
        rows.eliminate_zeros()
        rows.sort_indices()
        return rows, self._value[idx].copy()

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


def _gradient_blocks(operators, particles, idx, delta=None):
    """The d ``(K, N)`` blocks of the operators' gradient at the particles ``idx``.

    ``delta``: the support scale factor (default ``operators.delta`` times
    :data:`BOUNDARY_DELTA_FACTOR`); the operators' own gradient rows are used when
    it is the operators' and their targets hold ``idx``.
    """
    if operators is None:
        raise ValueError("column_map needs operators= (an Operators of these particles) for "
                         "the flux and Robin rows: their gradient gives n . grad u")
    if not isinstance(operators, Operators):
        raise TypeError(f"operators must be an Operators object, got "
                        f"{type(operators).__name__}")
    pts = operators.particles.points
    if pts.shape != particles.points.shape or not np.array_equal(pts, particles.points):
        raise ValueError(f"operators must be built on these particles ({particles.n} points), "
                         f"got operators of {operators.n_particles} points that differ")
    delta = operators.delta * BOUNDARY_DELTA_FACTOR if delta is None else \
        positive_scalar("boundary_delta", delta)
    where = np.full(particles.n, -1, dtype=np.int64)
    where[operators.targets] = np.arange(operators.n_targets)
    if (where[idx] < 0).any() or delta != operators.delta:  # at the boundary particles only
        operators = Operators(pts, operators.particles.volumes, h=operators.h,
                              delta=delta, coords=operators.coords.name,
                              kernel=operators.kernel, correction=operators.correction,
                              targets=idx, dtype=operators.dtype, search=operators.search)
        pos = np.arange(len(idx))
    else:
        pos = where[idx]
    grad = operators.gradient()
    m = operators.n_targets
    return [sparse.csr_array(grad[axis * m + pos]) for axis in range(particles.dim)]
