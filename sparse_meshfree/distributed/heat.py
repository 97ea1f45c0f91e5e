"""Transient heat on distributed operators: backward Euler and BDF2, boundary rows in time.

``rho_c du/dt = k Lap u + q(x, t)`` (constant conductivity ``k`` and capacity ``rho_c``)
at the targets whose rows are operator rows, with the rules of
:meth:`DistributedOperators.column_map` at each time: Dirichlet ghosts carry ``g(t)``, and
the boundary rows (flux, Robin, Dirichlet at targets) hold ``B u_all = g(t)`` at the new
time (algebraic rows, as in the serial :class:`~sparse_meshfree.solvers.heat.HeatSystem`).
Each step solves

    (c_0 rho_c D - k L) u^{n+1} = rho_c (history) + q(t_{n+1})

with ``D`` the identity on the operator rows and zero on the boundary rows, ``c_0 =
1 / dt`` (backward Euler, and BDF2's first step) or ``3 / (2 dt)`` (BDF2). The rows of the
column map are built once (``rows_from``); each step makes the right-hand side only. The
PETSc preconditioner is set up once, for the first step's matrix, and kept for BDF2's
(:meth:`~sparse_meshfree.solvers.petsc.PETScSolver.with_matrix`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..solvers.petsc import PETScSolver
from ..validation import as_float_array, finite_scalar, positive_scalar

__all__ = ["DistributedHeatResult", "integrate_heat"]

#: The schemes of :func:`integrate_heat`.
HEAT_SCHEMES = ("backward_euler", "bdf2")


@dataclass
class DistributedHeatResult:
    """The solution of :func:`integrate_heat` on this rank.

    Attributes
    ----------
    t : float
        The final time.
    u : (n_owned_targets,) float array
        The solution there at this rank's targets (row order).
    times : (K,) float array
        The start and every step's time.
    solutions : (K, n_owned_targets) float array
    iterations : list of int
        Krylov iterations of each step.
    setups : int
        Preconditioner set-ups among the solvers the steps used (those with a set-up time;
        1: kept across the steps).
    """

    t: float
    u: np.ndarray
    times: np.ndarray
    solutions: np.ndarray
    iterations: list = field(default_factory=list)
    setups: int = 1


def integrate_heat(ops, rules, initial, *, end: float, steps: int, start: float = 0.0,
                   conductivity: float = 1.0, capacity: float = 1.0, heat_source=None,
                   scheme: str = "bdf2", preconditioner: str = "gamg", tol: float = 1e-10,
                   boundary_scale="diagonal") -> DistributedHeatResult:
    """Integrate ``rho_c du/dt = k Lap u + q`` on :class:`DistributedOperators` (collective).

    Parameters
    ----------
    ops : DistributedOperators
    rules : callable
        ``rules(bc, t)``: the rules at time ``t`` added to ``bc`` (as for
        :meth:`DistributedOperators.column_map`), the same rules at every ``t`` with
        values that may change.
    initial : callable or (n_owned_targets,) float array
        ``initial(points)`` of the ``(m, d)`` owned target points, or the values.
    end : float
    steps : int
        Fixed steps of ``(end - start) / steps``.
    start : float, optional
    conductivity, capacity : float, optional
        ``k`` and ``rho_c``.
    heat_source : callable, optional
        ``q(points, t)`` at the owned target points, ``(m,)``.
    scheme : {"backward_euler", "bdf2"}, optional
    preconditioner : str, optional
        Of :class:`~sparse_meshfree.solvers.petsc.PETScSolver` (``"gamg"``, ``"hypre"``).
    tol : float, optional
        Relative residual of each step's solve.
    boundary_scale : {"diagonal", "none"} or float, optional

    Returns
    -------
    DistributedHeatResult
    """
    if scheme not in HEAT_SCHEMES:
        raise ValueError(f"scheme must be one of {HEAT_SCHEMES}, got {scheme!r}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    start, end = finite_scalar("start", start), finite_scalar("end", end)
    if not end > start:
        raise ValueError(f"end must be after start ({start!r}), got {end!r}")
    k = positive_scalar("conductivity", conductivity)
    cap = positive_scalar("capacity", capacity)
    dt = (end - start) / int(steps)
    x = ops.target_points
    m = ops.n_owned_targets
    u = np.asarray(initial(x), dtype=float) if callable(initial) else \
        as_float_array("initial", initial, ndim=1, shape=(m,)).copy()
    if u.shape != (m,):
        raise ValueError(f"initial must give one value per owned target, ({m},), got "
                         f"{u.shape}")

    def source(t):
        return np.zeros(m) if heat_source is None else \
            np.asarray(heat_source(x, t), dtype=float).reshape(m)

    first = ops.column_map(lambda bc: rules(bc, start + dt))
    a, _ = first.reduce("laplacian", 0.0, scale=-k, boundary_scale=boundary_scale)
    operator_rows = (~first.boundary_rows).astype(float)

    def stepping(c0):  # c0 rho_c D - k L, boundary rows as they are
        mat = a.copy()
        mat.setDiagonal(ops.vector(c0 * cap * operator_rows, kind="targets"), addv=True)
        return mat

    be = stepping(1.0 / dt)
    solver = PETScSolver(be, preconditioner=preconditioner)
    bdf2 = solver.with_matrix(stepping(1.5 / dt)) if scheme == "bdf2" else None
    times, sols, its = [start], [u.copy()], []
    used = {}  # the solvers the steps ran, by identity
    previous = None
    for n in range(int(steps)):
        t = start + (n + 1) * dt
        cmap = first if n == 0 else ops.column_map(lambda bc, t=t: rules(bc, t),
                                                   rows_from=first)
        if scheme == "bdf2" and previous is not None:
            history, use = cap * (2.0 * u - 0.5 * previous) / dt, bdf2
        else:
            history, use = cap * u / dt, solver
        b = cmap.reduce("laplacian", history + source(t), scale=-k,
                        boundary_scale=boundary_scale, matrix=False)
        xv, report = use.solve(b, tol=tol)
        used[id(use)] = use
        previous, u = u, np.array(xv.getArray(), copy=True)
        its.append(int(report.iterations))
        times.append(t)
        sols.append(u.copy())
    setups = sum(1 for solver in used.values() if solver.setup_time > 0.0)
    return DistributedHeatResult(t=times[-1], u=u, times=np.asarray(times),
                                 solutions=np.asarray(sols), iterations=its, setups=setups)
