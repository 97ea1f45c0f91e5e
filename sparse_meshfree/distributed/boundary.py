"""Boundary conditions on distributed operators: the serial rules on each rank's columns.

A rank's rows (its own targets) reach the particles within the support radius
of them: its own and halo particles. The rules of
:class:`~sparse_meshfree.solvers.boundary.BoundaryConditions` are applied, on
every rank, to that set (a :class:`~sparse_meshfree.particles.Particles` whose
in-domain particles are the targets), giving a local
:class:`~sparse_meshfree.solvers.boundary.ColumnMap`; ``ColumnMap.reduce``
then folds the rank's block exactly as the serial code folds the whole matrix
(``fold``, ``lift``) and the rows go to PETSc with the unknowns (the targets) as
columns.

Every image a mirror rule needs is in that set: a ghost ``g`` within the support
radius ``R`` of a target ``i`` has its image ``j`` (across a plane with ``i`` on
the far side from ``g``) no farther from ``i`` than ``g`` is, so ``|x_i - x_j| < R``;
the same holds for a corner's chain of images.

Flux and Robin rules (and Dirichlet rules at targets) hold at targets: their rows
``alpha e_i + beta n . G_i`` replace the operator's rows there. The rank that owns such a
target builds its row from the gradient at ``boundary_delta`` (the serial default, ``8/7``
of ``delta``), on its local particles within that wider support: the halo is sized for
it (``DistributedOperators(normals=..., boundary_delta=...)``). The rows are scaled as the
serial ones, to the median of the operator's diagonal over every rank.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..operators import Operators
from ..particles import Particles
from ..solvers.boundary import (
    BOUNDARY_DELTA_FACTOR,
    BoundaryConditions,
    median_reference,
    operator_diagonal,
)
from ..solvers.petsc import mpi_module as mpi
from .exchange import collective
from .matrices import BlockPattern, Layout

__all__ = ["DistributedColumnMap"]


class DistributedColumnMap:
    """The column map ``u_all = P u + c`` of each rank's columns, for distributed solves.

    Made by :meth:`DistributedOperators.column_map`; collective.

    Parameters
    ----------
    ops : DistributedOperators
        Its targets are the unknowns (every non-target a rule must claim is a ghost).
    rules : callable
        ``rules(bc)`` adds rules to a :class:`BoundaryConditions` ``bc`` and returns
        it (e.g. ``lambda bc: bc.symmetry_axis().dirichlet(0.0)``). Values are
        numbers or callables of the ``(G, d)`` ghost points (arrays of one value per
        particle are not available: each rank sees its own particles only).

    rows_from : DistributedColumnMap, optional
        An earlier map of the same rules on the same operators (other values, e.g. at
        another time): its columns and boundary rows are reused, only the values are new.

    Attributes
    ----------
    local : ColumnMap or None
        This rank's map (None on a rank without targets).
    columns : (k,) int array
        The local particles the map covers (columns of this rank's rows).
    boundary_rows : (n_owned_targets,) bool array
        The owned rows (row order) that are boundary rows.
    """

    def __init__(self, ops, rules, rows_from=None):
        self.ops = ops
        if rows_from is not None and (not isinstance(rows_from, DistributedColumnMap) or
                                      rows_from.ops is not ops):
            raise ValueError("rows_from must be a DistributedColumnMap of the same "
                             "DistributedOperators")
        self._rows_from = rows_from
        self._factor = None if rows_from is None else rows_from._factor
        local = ops.local
        if local is None:
            self.columns = np.zeros(0, dtype=np.int64)
            collective(ops.comm, "the boundary rules", lambda: None)
            self.local = None
            _check_walls(ops.comm, None)
            self._unknown_numbers = np.zeros(0, dtype=np.int64)
            self._row_positions = np.zeros(0, dtype=np.int64)
            self._has_rows = ops.comm.allreduce(0, op=mpi().MAX) > 0
            self.boundary_rows = np.zeros(0, dtype=bool)
            return
        self.columns = np.unique(np.asarray(local.pattern.indices)) if rows_from is None \
            else rows_from.columns
        self.local, walls = collective(ops.comm, "the boundary rules",
                                       lambda: self._resolve(rules))
        _check_walls(ops.comm, walls)
        rec = ops._local_records[self.columns]
        self._unknown_numbers = rec["t"][self.local.unknowns]
        # each owned row's position among the local unknowns
        owned = np.searchsorted(self.columns, ops._local_targets)
        self._row_positions = np.searchsorted(self.local.unknowns, owned)
        self._has_rows = ops.comm.allreduce(self.local.n_boundary_rows, op=mpi().MAX) > 0
        self.boundary_rows = np.isin(self._row_positions, self.local.boundary_positions)

    def _particles(self, columns) -> Particles:
        """The local particles ``columns`` as a :class:`Particles` (targets in-domain)."""
        ops = self.ops
        rec = ops._local_records[columns]
        h = rec["h"] if np.ndim(ops.h) > 0 else ops.h
        normals = rec["n"] if ops.boundary_delta is not None else None
        boundary = None if normals is None else np.any(normals != 0.0, axis=1)
        return Particles(rec["x"], rec["b"], coords=ops.coords_name, interior=rec["row"] >= 0,
                         h=h, boundary=boundary, normals=normals)

    def _resolve(self, rules):
        """This rank's :class:`ColumnMap` (boundary rows at its owned targets) and walls."""
        ops = self.ops
        bc = _apply(rules, self._particles(self.columns))
        rows = bc.boundary_particles
        if self._rows_from is not None:  # the same columns and rows, new values
            earlier = self._rows_from.local
            return bc.column_map(rows_from=earlier, rows_at=earlier.boundary_particles), \
                bc.walls
        if len(rows):
            # the flux and Robin rows reach farther (boundary_delta): add their columns
            radius = self._boundary_radius()
            rec = ops._local_records
            owned = np.searchsorted(self.columns, ops._local_targets)
            mine = self.columns[np.intersect1d(rows, owned)]
            if len(mine):
                hi = radius if np.ndim(radius) == 0 else radius[mine]
                tree = cKDTree(rec["x"])
                near = tree.query_ball_point(rec["x"][mine], hi)
                extra = np.concatenate([np.asarray(n, dtype=np.int64) for n in near])
                wider = np.union1d(self.columns, extra)
                if len(wider) > len(self.columns):
                    self.columns = wider
                    bc = _apply(rules, self._particles(self.columns))
                    rows = bc.boundary_particles
        walls = bc.walls
        rec = ops._local_records[self.columns]
        targets = np.flatnonzero(rec["row"] >= 0)
        stray = np.setdiff1d(np.union1d(bc.operator_targets, rows), targets)
        if len(stray):  # a flux or Robin rule made a non-target an unknown
            k = int(stray[0])
            raise ValueError(f"a flux or Robin rule selects particles that are not targets of "
                             f"the DistributedOperators (the first at {rec['x'][k].tolist()}): "
                             f"the boundary rows replace the operator's rows there, so make "
                             f"them targets (targets=)")
        if not len(rows):
            return bc.column_map(), walls
        owned = np.searchsorted(self.columns, ops._local_targets)
        at = np.intersect1d(rows, owned)
        # the gradient at the owned boundary rows only (the halo's are other ranks' rows)
        grad = None if not len(at) else Operators(
            rec["x"], rec["b"], h=rec["h"] if np.ndim(ops.h) > 0 else ops.h,
            delta=self._delta(), coords=ops.coords_name, kernel=ops.kernel,
            correction=ops.local.correction, targets=at)
        return bc.column_map(operators=grad, boundary_delta=self._delta(), rows_at=at), walls

    def _delta(self) -> float:
        ops = self.ops
        return ops.boundary_delta if ops.boundary_delta is not None else \
            ops.delta * BOUNDARY_DELTA_FACTOR

    def _boundary_radius(self):
        """Support radius of the boundary rows per local particle (or one number)."""
        ops = self.ops
        radius = ops.kernel.radius * self._delta() * (
            ops._local_records["h"] if np.ndim(ops.h) > 0 else ops.h)
        if float(np.max(radius)) > ops.radius * (1 + 1e-12):
            raise ValueError(f"the flux and Robin rows reach {float(np.max(radius))!r} (boundary "
                             f"delta {self._delta()!r}), beyond the halo ({ops.radius!r}): pass "
                             f"normals= or boundary_delta= to DistributedOperators so that the "
                             f"halo is sized for them")
        return radius

    def reduce(self, name: str, rhs, *, lam=None, scale: float = 1.0,
               boundary_scale="diagonal", matrix: bool = True):
        """The square system of ``scale * operator @ u_all = rhs`` in the unknowns (collective).

        At targets with a boundary row (flux, Robin, Dirichlet at a target) that row
        replaces the operator's, scaled as in
        :meth:`~sparse_meshfree.solvers.boundary.ColumnMap.reduce` (``"diagonal"``: to
        the median of the operator's diagonal over every rank).

        Parameters
        ----------
        name : {"laplacian", "dissipation", "interpolation"}
            A scalar operator of the distributed set (``(M, N)``).
        rhs : float or (n_owned_targets,) float array
            At the owned targets, in row order (the entries at boundary rows are not used).
        lam : float, (n_owned,) float array or petsc4py.PETSc.Vec, optional
            The dissipation's lambda (one halo update, as in
            :meth:`DistributedOperators.dissipation`).
        scale : float, optional
            E.g. ``-1.0`` for ``-Lap u = f``.
        boundary_scale : {"diagonal", "none"} or float, optional
        matrix : bool, optional
            False: the right-hand side only (the matrix of an earlier reduce, or of the
            map given as ``rows_from``, stays valid while only the values change). The
            boundary rows' scale factors are those of that earlier reduce.

        Returns
        -------
        A : (M, M) petsc4py.PETSc.Mat
            Rows and columns in the target layout, preallocated exactly (not with
            ``matrix=False``).
        b : (M,) petsc4py.PETSc.Vec
        """
        ops = self.ops
        block = ops.local_block(name, lam=lam)
        m = ops.n_owned_targets
        if np.ndim(rhs) == 0:
            rhs = np.full(m, float(rhs))
        factor_known = self._factor is not None and self._factor[0] == boundary_scale
        if not matrix and not factor_known and ops.comm.allreduce(
                int(self._has_rows), op=mpi().MAX):
            raise ValueError("reduce(matrix=False) needs the scale factors of an earlier "
                             "reduce of this map (or of rows_from) with the same "
                             "boundary_scale")
        if block is None:
            a = sparse.csr_array((0, 0))
            b = np.zeros(0)
            if self._has_rows and (matrix or not factor_known) and \
                    isinstance(boundary_scale, str) and boundary_scale == "diagonal":
                _global_median(ops.comm, np.zeros(0))
        else:
            op = sparse.csr_array(scale * block[:, self.columns])
            rhs = np.asarray(rhs, dtype=float)
            a, b = self._fold_rows(op, rhs, boundary_scale, matrix)
        if not matrix:
            return ops.vector(b, kind="targets")
        rows = ops.target_range
        pattern = BlockPattern(a.indptr if block is not None else np.zeros(1, np.int64),
                               a.indices if block is not None else np.zeros(0, np.int64),
                               Layout(1, 1, "targets"), self._unknown_numbers, rows, rows,
                               (ops.n_targets, ops.n_targets), ops.petsc_comm)
        return pattern.create(a.data if block is not None else np.zeros(0)), \
            ops.vector(b, kind="targets")

    def _fold_rows(self, op, rhs, boundary_scale, matrix=True):
        """This rank's rows of the square system (CSR in the local unknowns; None without
        ``matrix``) and right-hand side."""
        cm = self.local
        if not self._has_rows:
            return (cm.fold(op) if matrix else None), rhs - cm.lift(op)
        pos = self._row_positions
        bpos = cm.boundary_positions  # owned boundary rows, among the local unknowns
        is_row = self.boundary_rows
        keep = np.flatnonzero(~is_row)
        kept = sparse.csr_array(op[keep])
        b_op = rhs[keep] - cm.lift(kept)
        if cm.n_boundary_rows:
            b_bc = cm.boundary_values - cm.boundary_rows @ cm.offset
        else:
            b_bc = np.zeros(0)
        a_op = a_bc = None
        # a new matrix: new factors (on every rank, as the rank without targets does)
        if matrix or self._factor is None or self._factor[0] != boundary_scale:
            a_op = cm.fold(kept)
            a_bc = cm.fold(cm.boundary_rows) if cm.n_boundary_rows else \
                sparse.csr_array((0, cm.n_unknowns))
            reference = None
            if isinstance(boundary_scale, str) and boundary_scale == "diagonal":
                reference = _global_median(self.ops.comm, operator_diagonal(a_op, pos[keep]))
            factor = cm._row_scale(a_op, pos[keep], a_bc, boundary_scale,
                                   reference=reference) if cm.n_boundary_rows else np.zeros(0)
            self._factor = (boundary_scale, factor)
        factor = self._factor[1]
        # owned rows in row order: the operator's where kept, the boundary row elsewhere
        where = np.empty(len(pos), dtype=np.int64)
        where[keep] = np.arange(len(keep))
        rows_b = np.flatnonzero(is_row)
        where[rows_b] = len(keep) + np.searchsorted(bpos, pos[rows_b])
        b = np.concatenate([b_op, factor * b_bc])[where]
        if not matrix:
            return None, b
        a_bc = sparse.csr_array(sparse.diags_array(factor) @ a_bc) if cm.n_boundary_rows \
            else a_bc
        a = sparse.csr_array(sparse.vstack([a_op, a_bc], format="csr")[where])
        a.sort_indices()
        return a, b


def _global_median(comm, values: np.ndarray) -> float:
    """:func:`median_reference` of every rank's ``values`` (collective; gathers to rank 0)."""
    every = comm.gather(np.asarray(values, dtype=float), root=0)
    reference = median_reference(np.concatenate(every)) if comm.rank == 0 else None
    return comm.bcast(reference, root=0)


def _apply(rules, particles) -> BoundaryConditions:
    bc = rules(BoundaryConditions(particles, check_walls=False))
    if not isinstance(bc, BoundaryConditions):
        raise TypeError(f"rules must return the BoundaryConditions they were given, got "
                        f"{type(bc).__name__}")
    return bc


def _check_walls(comm, walls) -> None:
    """A wall with no ghost beyond it on any rank is an error on every rank (collective).

    A rank sees its own and halo particles only, so one rank finding no ghost beyond a
    wall says nothing; no rank finding one is the serial error.
    """
    every = [w for w in comm.allgather(walls) if w is not None]
    for k in range(len(every[0]) if every else 0):
        if not any(w[k][0] for w in every):
            raise ValueError(every[0][k][1])
