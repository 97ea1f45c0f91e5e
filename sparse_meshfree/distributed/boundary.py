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
"""

from __future__ import annotations

import numpy as np

from ..particles import Particles
from ..solvers.boundary import BoundaryConditions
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

    Attributes
    ----------
    local : ColumnMap or None
        This rank's map (None on a rank without targets).
    columns : (k,) int array
        The local particles the map covers (columns of this rank's rows).
    """

    def __init__(self, ops, rules):
        self.ops = ops
        local = ops.local
        if local is None:
            self.columns = np.zeros(0, dtype=np.int64)
            collective(ops.comm, "the boundary rules", lambda: None)
            self.local = None
            _check_walls(ops.comm, None)
            self._unknown_numbers = np.zeros(0, dtype=np.int64)
            return
        self.columns = np.unique(np.asarray(local.pattern.indices))
        rec = ops._local_records[self.columns]
        particles = Particles(rec["x"], rec["b"], coords=ops.coords_name,
                              interior=rec["row"] >= 0, h=ops.h)
        self.local, walls = collective(ops.comm, "the boundary rules",
                                       lambda: _resolve(rules, particles))
        _check_walls(ops.comm, walls)
        self._unknown_numbers = rec["t"][self.local.unknowns]

    def reduce(self, name: str, rhs, *, lam=None, scale: float = 1.0):
        """The square system of ``scale * operator @ u_all = rhs`` in the unknowns (collective).

        Parameters
        ----------
        name : {"laplacian", "dissipation", "interpolation"}
            A scalar operator of the distributed set (``(M, N)``).
        rhs : float or (n_owned_targets,) float array
            At the owned targets, in row order.
        lam : float, (n_owned,) float array or petsc4py.PETSc.Vec, optional
            The dissipation's lambda (one halo update, as in
            :meth:`DistributedOperators.dissipation`).
        scale : float, optional
            E.g. ``-1.0`` for ``-Lap u = f``.

        Returns
        -------
        A : (M, M) petsc4py.PETSc.Mat
            Rows and columns in the target layout, preallocated exactly.
        b : (M,) petsc4py.PETSc.Vec
        """
        ops = self.ops
        block = ops.local_block(name, lam=lam)
        m = ops.n_owned_targets
        if np.ndim(rhs) == 0:
            rhs = np.full(m, float(rhs))
        if block is None:
            a_data, indptr, indices, b = np.zeros(0), np.zeros(1, np.int64), \
                np.zeros(0, np.int64), np.zeros(0)
        else:
            # ColumnMap.reduce for rows that are a part of the unknowns: fold and lift
            op = scale * block[:, self.columns]
            a, b = self.local.fold(op), np.asarray(rhs, dtype=float) - self.local.lift(op)
            a_data, indptr, indices = a.data, a.indptr, a.indices
        rows = ops.target_range
        pattern = BlockPattern(indptr, indices, Layout(1, 1, "targets"), self._unknown_numbers,
                               rows, rows, (ops.n_targets, ops.n_targets), ops.petsc_comm)
        return pattern.create(a_data), ops.vector(b, kind="targets")


def _resolve(rules, particles) -> tuple:
    """This rank's column map, and its walls (checked over every rank by :func:`_check_walls`)."""
    bc = rules(BoundaryConditions(particles, check_walls=False))
    if not isinstance(bc, BoundaryConditions):
        raise TypeError(f"rules must return the BoundaryConditions they were given, got "
                        f"{type(bc).__name__}")
    return bc.column_map(), bc.walls


def _check_walls(comm, walls) -> None:
    """A wall with no ghost beyond it on any rank is an error on every rank (collective).

    A rank sees its own and halo particles only, so one rank finding no ghost beyond a
    wall says nothing; no rank finding one is the serial error.
    """
    every = [w for w in comm.allgather(walls) if w is not None]
    for k in range(len(every[0]) if every else 0):
        if not any(w[k][0] for w in every):
            raise ValueError(every[0][k][1])
