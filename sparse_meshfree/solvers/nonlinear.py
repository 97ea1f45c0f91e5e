"""Picard and Newton iterations for the equation of one implicit stage.

An implicit step of ``rho_c du/dt = F(u, t)`` (:mod:`.schemes`) solves

``G(u) = diag(a) u - beta F(u, t) - r = 0``

for ``u`` at the new time. Both methods iterate ``u <- u + du`` with
``S(u_k) du = -G(u_k)``:

* **Picard**: ``S = diag(a) - beta D(lambda(u_k)) P``, the conductivity (and
  the source) lagged at the last iterate: linear convergence, symmetric
  matrices where the dissipation is;
* **Newton**: ``S`` the Jacobian of ``G``, ``D P`` plus the term
  ``J P = d(D(lam) u)/d lam diag(lambda'(u_k)) P`` on the Laplacian's pattern
  (and ``diag(dq/du)``): quadratic convergence near the solution, with a
  backtracking line search on ``||G||`` far from it.

The iteration stops when ``||G(u_k)|| <= tol * scale`` with ``scale =
max(||a u_k||, ||beta F(u_k)||, ||r||)`` (the size of the terms of the equation). Every
iteration refills the dissipation in place (no neighbour search, no new
matrix) and solves through a :class:`~.reuse.ReusingSolver` (one AMG
hierarchy kept across iterations and steps). The linear solves are inexact
with the forcing term ``eta_k = min(eta_max, ||G_k|| / scale)`` (which keeps
Newton's convergence quadratic), never tighter than the ``tol`` of this
iteration needs; a linear problem is solved once to that accuracy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .reuse import ReusingSolver

__all__ = ["METHODS", "NonlinearReport", "solve_stage"]

#: The iterations: ``picard`` (lagged conductivity) and ``newton`` (with the Jacobian term).
METHODS = ("picard", "newton")

#: Largest linear-solve tolerance of the inexact iterations.
ETA_MAX = 0.1

#: Tightest linear-solve tolerance asked of a Krylov method.
ETA_MIN = 1e-13

#: Halvings of the Newton step the line search tries before taking the step as it is.
BACKTRACKS = 6


@dataclass
class NonlinearReport:
    """What the iterations of one stage did.

    Attributes
    ----------
    method : str
        ``"picard"``, ``"newton"``, or ``"linear"`` (a problem linear in ``u``).
    converged : bool
    iterations : int
        Linear solves (matrix refills).
    residuals : (iterations + 1,) float array
        ``||G(u_k)|| / scale`` from the initial guess on.
    linear_iterations : int
        Krylov iterations of all solves.
    backtracks : int
        Halvings of the Newton step.
    message : str
    """

    method: str
    converged: bool
    iterations: int
    residuals: np.ndarray = field(repr=False)
    linear_iterations: int = 0
    backtracks: int = 0
    message: str = ""


def _scale(state, diagonal, beta, rhs) -> float:
    return max(float(np.linalg.norm(diagonal * state.u)), abs(beta) * float(
        np.linalg.norm(state.flux)), float(np.linalg.norm(rhs)), np.finfo(float).tiny)


def solve_stage(system, t: float, diagonal, beta: float, rhs, guess, *, method: str = "newton",
                tol: float = 1e-8, max_iterations: int = 25, solver: ReusingSolver | None = None):
    """Solve ``diag(a) u - beta F(u, t) = r`` by Picard or Newton iterations.

    Parameters
    ----------
    system : HeatSystem
    t : float
        The time of the stage.
    diagonal : float or (M,) float array
        ``a``.
    beta : float
        Weight of ``F`` at the new time.
    rhs : (M,) float array
        ``r``.
    guess : (M,) float array
        Initial iterate (e.g. extrapolated from earlier steps).
    method : {"picard", "newton"}, optional
    tol : float, optional
        Relative residual to reach.
    max_iterations : int, optional
    solver : ReusingSolver, optional
        Keeps the preconditioner across calls (a new one otherwise).

    Returns
    -------
    state : HeatState
        At the last iterate (its ``flux`` is ``F(u, t)``).
    report : NonlinearReport
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) \
            or max_iterations < 1:
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    solver = solver if solver is not None else ReusingSolver()
    newton = method == "newton"
    label = "linear" if system.linear else method
    state = system.evaluate(guess, t)
    g = system.residual(state, diagonal, beta, rhs)
    norm, scale = float(np.linalg.norm(g)), _scale(state, diagonal, beta, rhs)
    history, linear_its, backtracks = [norm / scale], 0, 0
    message = ""
    for _ in range(max_iterations):
        if history[-1] <= tol:
            break
        if not np.isfinite(history[-1]) or history[-1] > 1e8 * max(history[0], tol):
            message = "diverged"
            break
        matrix, changed = system.stage_matrix(state, diagonal, beta, newton=newton)
        need = 0.5 * tol * scale / norm  # what reaches tol in this iteration
        eta = need if system.linear else min(ETA_MAX, max(history[-1], need))
        du, lin = solver.solve(matrix, -g, changed=changed, tol=max(eta, ETA_MIN),
                               symmetric=system.symmetric(matrix, newton=newton),
                               on_failure="ignore")
        linear_its += lin.iterations
        step = 1.0
        for _k in range(BACKTRACKS + 1):
            trial = system.evaluate(state.u + step * du, t)
            g_trial = system.residual(trial, diagonal, beta, rhs)
            n_trial = float(np.linalg.norm(g_trial))
            if not newton or system.linear or n_trial <= (1.0 - 1e-4 * step) * norm \
                    or _k == BACKTRACKS:
                break
            step *= 0.5
            backtracks += 1
        state, g, norm = trial, g_trial, n_trial
        scale = _scale(state, diagonal, beta, rhs)
        history.append(norm / scale)
    converged = bool(history[-1] <= tol)
    if not message:
        message = (f"reached {history[-1]:.1e} <= tol {tol:.0e}" if converged else
                   f"did not reach tol {tol:.0e}: residual {history[-1]:.1e} after "
                   f"{len(history) - 1} iterations")
    return state, NonlinearReport(label, converged, len(history) - 1, np.asarray(history),
                                  linear_its, backtracks, message)
