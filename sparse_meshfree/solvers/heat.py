"""The semi-discrete heat equation on the unknowns of a particle set, and its stage matrices.

``rho_c du/dt = F(u, t)`` with

``F(u, t) = D(lambda) (P u + c(t)) + q(u, x, t)``,  ``lambda = lambda(u_all, x, t)``

at every particle (ghosts included: their values ``u_all = P u + c(t)`` come
from the boundary rules, :class:`~sparse_meshfree.solvers.boundary.ColumnMap`),
``D`` the dissipation of Eq. 9 and ``q`` the heat source at the unknowns. An
implicit step solves ``diag(a) u - beta F(u, t) = r`` (:mod:`.schemes`), by
Picard or Newton iterations (:mod:`.nonlinear`) whose matrices are

* Picard: ``S = diag(a) - beta D(lambda(u_k)) P``,
* Newton: ``S = diag(a) - beta [(D(lambda(u_k)) + J) P + diag(dq/du)]``, with
  ``J = d(D(lam) u)/d lam diag(lambda'(u_k))`` on the Laplacian's pattern
  (:meth:`~sparse_meshfree.operators.Operators.dissipation_jacobian`).

:class:`HeatSystem` does only the work a coefficient's dependences call for
(:class:`~sparse_meshfree.solvers.coefficients.Coefficient`): a constant
conductivity uses the Laplacian (Eq. 8) and no dissipation; one of ``x`` alone a
dissipation assembled once; one of ``t`` a refill per time level; one of ``u``
a refill per nonlinear iteration. Every refill is in place
(``dissipation(lam, out=D)``: no neighbour search, no new matrix), and the
stage matrix is folded into one matrix it owns (:class:`.folding.FoldPlan`).

Boundary rows without ghosts (flux, Robin and Dirichlet rows of
:class:`~sparse_meshfree.solvers.boundary.BoundaryConditions` at in-domain
particles) are algebraic: at those unknowns the capacity is zero and
``F_k = s_k (g_k(t) - B_k u_all)`` (``B_k`` the boundary row, ``s_k`` the
scaling of :meth:`~sparse_meshfree.solvers.boundary.ColumnMap.reduce`), so every
implicit stage solves ``B_k u_all^{n+1} = g_k(t^{n+1})`` exactly: the system is a
DAE of index 1, whose algebraic rows backward Euler, Crank-Nicolson (after its
backward-Euler start) and BDF2 satisfy at every step, keeping their orders. The
boundary rows are spliced into the operator's rows once (the matrix ``K`` that
the fold plan folds), and refills rewrite the operator's entries only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from ..operators import Operators
from ..validation import as_float_array, finite_scalar
from .boundary import BoundaryConditions, ColumnMap
from .coefficients import as_coefficient
from .folding import FoldPlan
from .properties import SYMMETRY_TOL

__all__ = ["HeatState", "HeatSystem"]


@dataclass(frozen=True, eq=False)
class HeatState:
    """The solution at one time with what the system computed from it.

    Valid for :meth:`HeatSystem.stage_matrix` until the next
    :meth:`HeatSystem.evaluate` (the dissipation is refilled in place).

    Attributes
    ----------
    u : (M,) float array
        At the unknowns.
    t : float
    u_all : (N,) float array
        At every particle, ``P u + c(t)``.
    lam : (N,) float array or float
        The conductivity (a float when it is constant).
    source : (M,) float array
        The heat source ``q`` at the unknowns.
    flux : (M,) float array
        ``F(u, t) = D(lambda) u_all + q``.
    version : int
        Which refill of the dissipation ``flux`` was computed with.
    """

    u: np.ndarray
    t: float
    u_all: np.ndarray
    lam: np.ndarray | float
    source: np.ndarray
    flux: np.ndarray
    version: int


class HeatSystem:
    """``rho_c du/dt = div(lambda(u, x, t) grad u) + q(u, x, t)`` on the unknowns (Eq. 9).

    Parameters
    ----------
    operators : Operators
        Rows at the unknowns (``targets``), e.g. ``Operators.from_particles(p, delta=...)``,
        or, with boundary rows, at the unknowns without one (``bc.operator_targets``).
    boundary : ColumnMap, BoundaryConditions or callable
        The ghost rules; a callable ``boundary(t)`` returning either, for
        boundary values that depend on time (it must keep the same rules, so
        the same ``P`` and boundary rows, and change only the values; it is called
        once at ``t = 0`` here to learn the rules). Boundary rows (flux, Robin,
        Dirichlet rows at in-domain particles) need a ColumnMap
        (``bc.column_map(operators=...)``; for ``boundary(t)``, ``rows_from=`` the
        first map); their unknowns are algebraic (:attr:`algebraic`).
    conductivity : float, (N,) float array, callable or Coefficient
        ``lambda`` at every particle: a number (uses the Laplacian), a fixed
        field, or ``lambda(u, x, t)`` (see
        :class:`~sparse_meshfree.solvers.coefficients.Coefficient` to declare
        which of ``u``, ``x``, ``t`` it uses and its derivative ``d lambda / du``).
    heat_source : float, (M,) float array, callable or Coefficient, optional
        ``q`` at the unknowns.
    capacity : float or (M,) float array, optional
        ``rho_c > 0`` at the unknowns.

    Attributes
    ----------
    operators_used : tuple of str
        ``("laplacian",)`` for a constant conductivity, else ``("dissipation",)``.
    linear : bool
        Neither the conductivity nor the source depends on ``u``.
    refills : dict of str to int
        ``dissipation`` and ``dissipation_jacobian`` refills (the first
        assembly of the dissipation's entries included), ``fold`` (stage matrices
        written), ``boundary`` (column maps built).
    seconds : dict of str to float
        Time spent in each of those.

    Examples
    --------
    One backward-Euler step of ``u_t = u_xx`` with a conductivity ``1 + u``:

    >>> import numpy as np
    >>> from sparse_meshfree import Operators, lattice
    >>> from sparse_meshfree.solvers import BoundaryConditions, Coefficient
    >>> p = lattice([0.0], [1.0], 0.05, ghost_layers=2)
    >>> bc = BoundaryConditions(p).dirichlet(0.0)
    >>> lam = Coefficient(lambda u, x, t: 1.0 + u, lambda u, x, t: np.ones_like(u), uses_t=False)
    >>> system = HeatSystem(Operators.from_particles(p, delta=1.0), bc, lam)
    >>> system.operators_used, system.linear
    (('dissipation',), False)
    """

    def __init__(self, operators: Operators, boundary, conductivity, *, heat_source=0.0,
                 capacity=1.0):
        if not isinstance(operators, Operators):
            raise TypeError(f"operators must be an Operators object, got "
                            f"{type(operators).__name__}")
        self.operators = operators
        self._map = None
        self._splice: _Splice | None = None
        self._spliced_version = -1
        if callable(boundary) and not isinstance(boundary, (ColumnMap, BoundaryConditions)):
            self._boundary, self.time_dependent_boundary = boundary, True
            self._map = self._check_map(boundary(0.0))  # the rules (the values follow t)
        else:
            self._boundary, self.time_dependent_boundary = None, False
            self._map = self._check_map(boundary)
        n, m = operators.n_particles, self._map.n_unknowns
        #: Number of unknowns M (the operators' targets, and the boundary rows' particles).
        self.n_unknowns = m
        self.points_all = np.asarray(operators.particles.points)
        self.points = self.points_all[self._map.unknowns]
        self.conductivity = as_coefficient("conductivity", conductivity, n)
        self.heat_source = as_coefficient("heat_source", heat_source, m)
        if np.ndim(capacity) == 0:
            cap = finite_scalar("capacity", capacity)
            bad = cap <= 0
        else:
            cap = as_float_array("capacity", capacity, ndim=1, shape=(m,))
            bad = bool((cap <= 0).any())
        if bad:
            raise ValueError(f"capacity (rho c) must be > 0 everywhere, got minimum "
                             f"{float(np.min(cap))!r}")
        self.capacity = cap
        if self.conductivity.kind == "constant":
            self._check_conductivity(self.conductivity.value, None)
        self.linear = not (self.conductivity.uses_u or self.heat_source.uses_u)
        constant = self.conductivity.kind == "constant"
        self.operators_used = ("laplacian",) if constant else ("dissipation",)
        self._map_t: float | None = None
        self.refills = {"dissipation": 0, "dissipation_jacobian": 0, "fold": 0, "boundary": 0}
        self.seconds = dict.fromkeys(self.refills, 0.0)
        #: (M,) bool array or None: the unknowns whose rows are algebraic (boundary rows).
        self.algebraic = None
        if self._map.n_boundary_rows:
            self.algebraic = np.zeros(m, dtype=bool)
            self.algebraic[self._map.boundary_positions] = True
            cap = np.where(self.algebraic, 0.0, np.broadcast_to(cap, (m,)))
            self.capacity = cap
        self._matrix = operators.laplacian() if constant else None  # L, or D once filled
        self._jac = None
        self._version = 0
        self._filled_at: float | None = None  # time of the last refill ("time" kind)
        self._plan: FoldPlan | None = None
        self._stage = None
        self._stage_key = None

    # -- boundary --------------------------------------------------------------------
    def _check_map(self, boundary) -> ColumnMap:
        cmap = boundary.column_map() if isinstance(boundary, BoundaryConditions) else boundary
        if not isinstance(cmap, ColumnMap):
            raise TypeError(f"boundary must be a ColumnMap, BoundaryConditions or a callable of "
                            f"t returning one, got {type(cmap).__name__}")
        targets = self.operators.targets
        if not (np.array_equal(cmap.unknowns, targets)
                or (cmap.n_boundary_rows and np.array_equal(cmap.operator_targets, targets))):
            rows = f" or its {len(cmap.operator_targets)} operator targets" \
                if cmap.n_boundary_rows else ""
            raise ValueError(f"boundary: the column map's {cmap.n_unknowns} unknowns{rows} must "
                             f"be the operators' {self.operators.n_targets} targets (build both "
                             f"from one particle set, targets = its interior, or "
                             f"bc.operator_targets)")
        if self._map is not None:
            if not (_same_matrix(cmap.matrix, self._map.matrix)
                    and _same_matrix(cmap.boundary_rows, self._map.boundary_rows)):
                raise ValueError("boundary(t) changed the rules (the column map's matrix P or "
                                 "its boundary rows); only the boundary values may depend on t")
        return cmap

    def column_map(self, t: float) -> ColumnMap:
        """The column map at time ``t`` (built anew only for time-dependent boundaries).

        Returns
        -------
        ColumnMap
        """
        if not self.time_dependent_boundary or self._map_t == t:
            return self._map
        t0 = time.perf_counter()
        self._map = self._check_map(self._boundary(t))
        self._map_t = t
        self.refills["boundary"] += 1
        self.seconds["boundary"] += time.perf_counter() - t0
        return self._map

    # -- evaluation --------------------------------------------------------------------
    def evaluate(self, u, t: float) -> HeatState:
        """``F(u, t)`` and what it needs: ghost values, conductivity, source.

        Refills the dissipation in place when the conductivity's dependences
        ask for it (a new ``u``, or a new ``t``).

        Parameters
        ----------
        u : (M,) float array
        t : float

        Returns
        -------
        HeatState
        """
        u = as_float_array("u", u, ndim=1, shape=(self.n_unknowns,))
        t = finite_scalar("t", t)
        cmap = self.column_map(t)
        u_all = cmap.extend(u)
        kind = self.conductivity.kind
        if kind == "constant":
            lam = self.conductivity.value
            flux = lam * (self._spliced() @ u_all)
        else:
            lam = self.conductivity(u_all, self.points_all, t)
            self._check_conductivity(lam, t)
            stale = self._matrix is None or kind == "solution" or \
                (kind == "time" and self._filled_at != t)
            if stale:
                t0 = time.perf_counter()
                # lam > 0 was checked at the unknowns; the ghosts' values extend it
                # beyond the domain and may change sign (e.g. the exact solution's)
                self._matrix = self.operators.dissipation(lam, out=self._matrix,
                                                          allow_negative=True)
                self.seconds["dissipation"] += time.perf_counter() - t0
                self.refills["dissipation"] += 1
                self._version += 1
                self._filled_at = t
            flux = self._spliced() @ u_all
        source = self.heat_source(u, self.points, t)
        if self.algebraic is not None:  # F_k = s_k (g_k - B_k u_all) on the boundary rows
            source = np.where(self.algebraic, 0.0, source)
            flux[self.algebraic] += self._splice.rhs(cmap, lam)
        flux += source
        return HeatState(u, t, u_all, lam, source, flux, self._version)

    def _spliced(self):
        """The operator's matrix with the boundary rows in place (itself when there are none)."""
        if self.algebraic is None:
            return self._matrix
        if self._splice is None:
            self._splice = _Splice(self._matrix, self._map, self.conductivity)
            self._spliced_version = self._version
        elif self._spliced_version != self._version:  # the dissipation was refilled
            self._splice.refill(self._matrix)
            self._spliced_version = self._version
        return self._splice.matrix

    def _check_conductivity(self, lam, t) -> None:
        """``ValueError`` naming the first unknown where ``lam <= 0`` (one vectorised min).

        A conductivity that is zero or negative in the domain makes ``-D(lam)`` singular
        or indefinite: the implicit solve would converge to a meaningless answer, or not
        at all. Ghost particles are not checked (their values extend the field beyond
        the domain).
        """
        if np.ndim(lam) == 0:
            if not lam > 0:
                raise ValueError(f"conductivity: lambda = {float(lam)!r} must be > 0")
            return
        inside = lam[self.operators.targets]
        if inside.size and float(inside.min()) > 0:
            return
        k = int(self.operators.targets[np.argmax(inside <= 0)])
        at = "" if t is None else f" at t = {t:g}"
        where = ", ".join(f"{c:.6g}" for c in self.points_all[k])
        raise ValueError(f"conductivity: lambda = {float(lam[k])!r} at particle {k} (x = "
                         f"({where})){at}: it must be > 0 in the domain "
                         f"({int((inside <= 0).sum())} of {inside.size} unknowns are not)")

    def residual(self, state: HeatState, diagonal, beta: float, rhs) -> np.ndarray:
        """``G(u) = diag(a) u - beta F(u, t) - r``, the equation of an implicit stage.

        Returns
        -------
        (M,) float array
        """
        return diagonal * state.u - beta * state.flux - rhs

    def stage_matrix(self, state: HeatState, diagonal, beta: float, *, newton: bool):
        """The matrix of a Picard or Newton iteration at ``state``, refilled in place.

        ``diag(a) - beta D P`` (Picard), ``diag(a) - beta [(D + J) P + diag(dq/du)]``
        (Newton; ``J`` and ``dq/du`` only where the coefficients use ``u``).

        Parameters
        ----------
        state : HeatState
            From the last :meth:`evaluate`.
        diagonal : float or (M,) float array
            ``a`` (e.g. ``alpha rho_c / dt``).
        beta : float
        newton : bool

        Returns
        -------
        matrix : (M, M) csr_array
            Owned by the system, overwritten by the next call.
        changed : bool
            False when it equals the matrix of the previous call (no refill done).
        """
        if state.version != self._version:
            raise ValueError("state is stale: the dissipation was refilled since (evaluate the "
                             "state again)")
        lam_u = newton and self.conductivity.uses_u
        q_u = newton and self.heat_source.uses_u
        key = (self._version, np.array(diagonal, dtype=float).tobytes(), float(beta), lam_u)
        if self._stage is not None and not (lam_u or q_u) and key == self._stage_key:
            return self._stage, False
        cmap = self.column_map(state.t)
        matrix = self._spliced()
        if self._plan is None:
            self._plan = FoldPlan(matrix, cmap)
            self._stage = self._plan.matrix()
        entries, plus, scale = matrix.data, None, -float(beta)
        if self.conductivity.kind == "constant":
            scale *= self.conductivity.value
        if lam_u:
            t0 = time.perf_counter()
            lam_prime = self.conductivity.derivative(state.u_all, self.points_all, state.t)
            self._jac = self.operators.dissipation_jacobian(lam_prime, state.u_all,
                                                            out=self._jac)
            self.seconds["dissipation_jacobian"] += time.perf_counter() - t0
            self.refills["dissipation_jacobian"] += 1
            plus = self._jac.data if self._splice is None else self._splice.entries(self._jac)
        diag = diagonal
        if q_u:
            dq = self.heat_source.derivative(state.u, self.points, state.t)
            if self.algebraic is not None:
                dq = np.where(self.algebraic, 0.0, dq)
            diag = diagonal - beta * dq
        t0 = time.perf_counter()
        self._plan.fold(entries, plus=plus, scale=scale, diagonal=diag, out=self._stage)
        self.seconds["fold"] += time.perf_counter() - t0
        self.refills["fold"] += 1
        self._stage_key = key
        return self._stage, True

    def symmetric(self, matrix, *, newton: bool) -> bool:
        """Whether a stage matrix is symmetric (``asymmetry <= SYMMETRY_TOL``), cheaply.

        Newton matrices with a conductivity of ``u`` are not (``J`` is not).
        """
        if newton and self.conductivity.uses_u:
            return False
        return self._plan.asymmetry(matrix) <= SYMMETRY_TOL


def _same_matrix(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return (a.shape == b.shape and np.array_equal(a.indptr, b.indptr)
            and np.array_equal(a.indices, b.indices) and np.array_equal(a.data, b.data))


class _Splice:
    """The operator's ``(M, N)`` rows with the boundary rows ``-s B`` in their place.

    ``K`` has the operator's pattern on its rows and the boundary rows' on theirs;
    :meth:`refill` rewrites the operator's entries in place (a refilled dissipation),
    the boundary entries stay. ``s`` is :meth:`ColumnMap.reduce`'s diagonal scaling
    against ``-operator`` at the first fill (divided by a constant conductivity,
    which scales the whole matrix).
    """

    def __init__(self, operator, cmap: ColumnMap, conductivity):
        m = cmap.n_unknowns
        keep = cmap.operator_positions
        op = sparse.csr_array(operator)
        lam = conductivity.value if conductivity.kind == "constant" else 1.0
        whole = op.shape[0] == m  # rows at every unknown, or at the operator targets only
        split = op[keep] if whole else op
        a_op = cmap.fold(sparse.csr_array(-lam * split))
        a_bc = cmap.fold(cmap.boundary_rows)
        self.scale = cmap._row_scale(a_op, keep, a_bc, "diagonal")
        rows_b = sparse.csr_array(sparse.diags_array(-self.scale / lam) @ cmap.boundary_rows)
        rows_b.sort_indices()
        self._lam = lam
        # the operator's entries of the kept rows, in order
        if whole:
            row_of = np.repeat(np.arange(m), np.diff(op.indptr))
            kept_row = np.zeros(m, dtype=bool)
            kept_row[keep] = True
            self._source = np.flatnonzero(kept_row[row_of])
        else:
            self._source = np.arange(op.nnz)
        order = np.argsort(np.concatenate([keep, cmap.boundary_positions]), kind="stable")
        stacked = sparse.vstack([split, rows_b], format="csr")
        # where each stacked entry lands in K (rows permuted)
        lengths = np.diff(stacked.indptr)[order]
        indptr = np.concatenate([[0], np.cumsum(lengths)])
        starts = stacked.indptr[order]
        pos = np.repeat(starts - indptr[:-1], lengths) + np.arange(indptr[-1])
        self.matrix = sparse.csr_array((stacked.data[pos].copy(), stacked.indices[pos].copy(),
                                        indptr), shape=(m, op.shape[1]))
        inverse = np.empty_like(pos)
        inverse[pos] = np.arange(len(pos))
        self._op_slots = inverse[: split.nnz]
        self._bc_data = stacked.data[split.nnz:]
        self._bc_slots = inverse[split.nnz:]

    def refill(self, operator) -> sparse.csr_array:
        """``K`` with the operator's current entries (in place)."""
        self.matrix.data[self._op_slots] = operator.data[self._source]
        return self.matrix

    def entries(self, operator) -> np.ndarray:
        """Entries of another matrix on the operator's pattern spliced onto ``K``'s (zeros
        on the boundary rows): the Newton term."""
        out = np.zeros(self.matrix.nnz)
        out[self._op_slots] = operator.data[self._source]
        return out

    def rhs(self, cmap: ColumnMap, lam) -> np.ndarray:
        """``s g`` of the boundary rows at the values of ``cmap`` (``lam`` times ``K``'s
        boundary rows make ``-s B``)."""
        return self.scale * cmap.boundary_values
