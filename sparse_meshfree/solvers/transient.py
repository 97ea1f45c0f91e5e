"""Time integration of ``rho_c du/dt = div(lambda(u, x, t) grad u) + q(u, x, t)``.

:func:`integrate` advances a :class:`~.heat.HeatSystem` (the operators, the
boundary rules, the conductivity and the source) from ``start`` to ``end``
with an implicit scheme (:mod:`.schemes`: backward Euler, Crank-Nicolson,
BDF2), fixed steps or, for BDF2, steps chosen by an embedded estimate of the
local error. Each step solves its stage equation by Picard or Newton
iterations (:mod:`.nonlinear`); every iteration refills the dissipation
matrix in place (Eq. 9: no neighbour search, no new matrix), and one solver
set-up (an AMG hierarchy) is kept across iterations and steps while it still
converges fast (:mod:`.reuse`, whose rule the report's counts follow).

Adaptive steps (``adaptive=True``, BDF2 only): the first two steps take
``dt0``; from the third on, the local error estimate ``e`` of
:class:`~.schemes.BDF2` is measured in the weighted RMS norm
``sqrt(mean((e / (atol + rtol |u|))^2))``; a step with norm ``<= 1`` is
accepted, and the next step size is ``dt * min(2, max(0.2, 0.9 / norm^(1/3)))``
(a rejected step is retried with that size; the growth limit 2 keeps the
variable-step BDF2 zero-stable, which needs ratios below ``1 + sqrt 2``). A step
whose nonlinear iterations fail is retried with a quarter of its size.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..memory import check_available
from ..validation import as_float_array, finite_scalar, positive_scalar
from .base import ConvergenceWarning
from .heat import HeatSystem
from .nonlinear import METHODS, solve_stage
from .reuse import ReusingSolver
from .schemes import BDF2, BackwardEuler, extrapolate, get_scheme

__all__ = ["NonlinearConvergenceError", "TransientReport", "TransientResult", "integrate"]

#: Bounds of the step-size factor of the adaptive steps, and its safety factor.
GROWTH_LIMITS = (0.2, 2.0)
SAFETY = 0.9

#: Smallest adaptive step, relative to the interval, before giving up.
MIN_STEP = 1e-12

#: Smallest ``rtol`` of the adaptive steps: below it the local error estimate (a difference
#: of two solutions, each rounded to float64) cannot reach the tolerance.
MIN_RTOL = 1e-13

#: ``rtol`` must be at least this times ``tol``: the nonlinear iterations leave errors of
#: about ``tol`` in each step, which the local error estimate sees (at ``rtol = tol`` a 1D
#: problem took 100,000 steps to reach 0.3 % of its interval; at 10 tol, 365 steps).
TOLERANCE_MARGIN = 10.0

#: Most adaptive steps (accepted and rejected) before tolerances are called too tight.
MAX_ADAPTIVE_STEPS = 100_000


class NonlinearConvergenceError(RuntimeError):
    """The nonlinear iterations of a step did not converge (``on_failure="raise"``).

    Attributes
    ----------
    report : NonlinearReport
    t : float
        The time of the step.
    """

    def __init__(self, message, report, t):
        super().__init__(message)
        self.report, self.t = report, t


@dataclass
class TransientReport:
    """What a time integration did.

    Attributes
    ----------
    scheme, nonlinear : str
    adaptive : bool
    steps : int
        Accepted steps.
    rejected : int
        Steps retried (error too large, or nonlinear iterations that failed).
    step_sizes : (steps,) float array
    iterations : (steps,) int array
        Nonlinear iterations (linear solves) of each accepted step.
    nonlinear_iterations : int
        All of them, rejected steps included.
    linear_iterations : int
        Krylov iterations of all solves.
    backtracks : int
        Halvings of Newton steps by the line search.
    solver : dict
        :class:`~.reuse.ReuseCounts` of the solver: ``setups``, ``reuses``,
        ``rebuilds_growth``, ``rebuilds_failure``, ...
    refills : dict
        ``dissipation``, ``dissipation_jacobian``, ``fold``, ``boundary`` counts.
    seconds : dict
        Time in each of those, in ``setup`` and ``solve``, and ``total``.
    operators : tuple of str
        The operators the system assembled (``laplacian`` or ``dissipation``).
    residuals : list of (k,) float arrays
        The nonlinear residual history of each accepted step.
    """

    scheme: str
    nonlinear: str
    adaptive: bool
    steps: int = 0
    rejected: int = 0
    step_sizes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    nonlinear_iterations: int = 0
    linear_iterations: int = 0
    backtracks: int = 0
    solver: dict = field(default_factory=dict)
    refills: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    operators: tuple = ()
    residuals: list = field(default_factory=list, repr=False)

    def summary(self) -> dict:
        """JSON-ready counts (no arrays but the step-size range)."""
        sizes = self.step_sizes
        return {"scheme": self.scheme, "nonlinear": self.nonlinear, "adaptive": self.adaptive,
                "time_steps": self.steps, "rejected_steps": self.rejected,
                "step_size": {"min": float(sizes.min()), "max": float(sizes.max())}
                if len(sizes) else None,
                "nonlinear_iterations": self.nonlinear_iterations,
                "linear_iterations": self.linear_iterations, "backtracks": self.backtracks,
                "solver_setups": self.solver.get("setups", 0),
                "solver_reuses": self.solver.get("reuses", 0),
                "solver": dict(self.solver), "refills": dict(self.refills),
                "seconds": dict(self.seconds), "operators": list(self.operators)}


@dataclass
class TransientResult:
    """The solution of :func:`integrate`.

    Attributes
    ----------
    t : float
        The final time (``end``).
    u : (M,) float array
        The solution there, at the unknowns.
    times : (K,) float array
        Times recorded (the start, every ``record_every`` steps, the end).
    solutions : (K, M) float array
        The solution at those times.
    report : TransientReport
    """

    t: float
    u: np.ndarray
    times: np.ndarray
    solutions: np.ndarray
    report: TransientReport


def _initial(system: HeatSystem, initial, t0) -> np.ndarray:
    m = system.n_unknowns
    if callable(initial):
        initial = initial(system.points)
    if np.ndim(initial) == 0 and not isinstance(initial, (str, bytes)) and initial is not None:
        return np.full(m, finite_scalar("initial", initial))
    return as_float_array("initial", initial, ndim=1, shape=(m,))


def _wrms(error, u_old, u_new, rtol, atol) -> float:
    weight = atol + rtol * np.maximum(np.abs(u_old), np.abs(u_new))
    with np.errstate(over="ignore"):  # an error far above the tolerance is inf: a rejection
        return float(np.sqrt(np.mean((error / weight) ** 2)))


def integrate(system: HeatSystem, initial, *, end: float, start: float = 0.0,
              steps: int | None = None, scheme: str = "bdf2", nonlinear: str = "newton",
              adaptive: bool = False, rtol: float = 1e-4, atol: float = 1e-8,
              dt0: float | None = None, tol: float = 1e-8, max_iterations: int = 25,
              method: str = "auto", record_every: int = 1, callback=None,
              on_failure: str = "raise") -> TransientResult:
    """Integrate ``rho_c du/dt = F(u, t)`` from ``start`` to ``end``.

    Parameters
    ----------
    system : HeatSystem
    initial : (M,) float array, float or callable
        ``u`` at ``start`` at the unknowns, or ``initial(points)`` of the
        ``(M, d)`` unknowns' coordinates.
    end : float
        Final time (``> start``).
    start : float, optional
    steps : int, optional
        Fixed steps: this many of size ``(end - start) / steps`` (required
        unless ``adaptive``).
    scheme : {"backward_euler", "crank_nicolson", "bdf2"}, optional
    nonlinear : {"newton", "picard"}, optional
        The iteration of each step (a problem linear in ``u`` takes one solve).
    adaptive : bool, optional
        Steps chosen by BDF2's error estimate (``scheme="bdf2"`` only; see the
        module docstring).
    rtol, atol : float, optional
        Local error tolerances of the adaptive steps.
    dt0 : float, optional
        First step of the adaptive steps (default ``(end - start) / steps`` if
        ``steps`` is given, else ``1e-3 (end - start)``).
    tol : float, optional
        Relative residual of the nonlinear iterations.
    max_iterations : int, optional
        Nonlinear iterations per step.
    method : str, optional
        Solver backend (:func:`~sparse_meshfree.solvers.base.make_solver`).
    record_every : int, optional
        Keep the solution every this many steps (and at the start and end).
    callback : callable, optional
        ``callback(t, u)`` after each accepted step.
    on_failure : {"raise", "warn"}, optional
        Fixed steps whose nonlinear iterations fail: raise
        :class:`NonlinearConvergenceError`, or warn (``ConvergenceWarning``) and go on.

    Returns
    -------
    TransientResult

    Examples
    --------
    ``u_t = u_xx`` on ``[0, 1]``, ``u = 0`` beyond both ends, ``u(x, 0) = sin(pi x)``:

    >>> import numpy as np
    >>> from sparse_meshfree import Operators, lattice
    >>> from sparse_meshfree.solvers import BoundaryConditions, HeatSystem, integrate
    >>> p = lattice([0.0], [1.0], 1 / 64, ghost_layers=2)
    >>> def boundary(t):  # the exact solution's values on the ghosts
    ...     return BoundaryConditions(p).dirichlet(
    ...         lambda x: np.sin(np.pi * x[:, 0]) * np.exp(-np.pi**2 * t))
    >>> system = HeatSystem(Operators.from_particles(p, delta=1.0), boundary, 1.0)
    >>> res = integrate(system, lambda x: np.sin(np.pi * x[:, 0]), end=0.1, steps=20)
    >>> exact = np.sin(np.pi * system.points[:, 0]) * np.exp(-0.1 * np.pi**2)
    >>> bool(np.abs(res.u - exact).max() < 1e-3), res.report.operators
    (True, ('laplacian',))
    """
    t_start = time.perf_counter()
    if not isinstance(system, HeatSystem):
        raise TypeError(f"system must be a HeatSystem, got {type(system).__name__}")
    start, end = finite_scalar("start", start), finite_scalar("end", end)
    if not end > start:
        raise ValueError(f"end must be after start, got start={start!r}, end={end!r}")
    span = end - start
    sch = get_scheme(scheme)
    if nonlinear not in METHODS:
        raise ValueError(f"nonlinear must be one of {METHODS}, got {nonlinear!r}")
    if on_failure not in ("raise", "warn"):
        raise ValueError(f"on_failure must be 'raise' or 'warn', got {on_failure!r}")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be a positive integer, got {record_every!r}")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int)
                              or steps < 1):
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if adaptive:
        if not isinstance(sch, BDF2):
            raise ValueError(f"adaptive steps need scheme='bdf2' (its embedded error "
                             f"estimate), got scheme={scheme!r}")
        rtol, atol = positive_scalar("rtol", rtol), positive_scalar("atol", atol)
        if rtol < MIN_RTOL:
            raise ValueError(f"rtol={rtol!r} cannot be met in float64 (the error estimate "
                             f"carries rounding errors of about 1e-16 relative); use at least "
                             f"{MIN_RTOL:g}")
        if rtol < TOLERANCE_MARGIN * positive_scalar("tol", tol):
            raise ValueError(f"rtol={rtol!r} is below {TOLERANCE_MARGIN:g} tol = "
                             f"{TOLERANCE_MARGIN * tol:g} (tol: each step's nonlinear "
                             f"iterations): the local error estimate cannot resolve it (the "
                             f"steps would shrink without end); raise rtol or lower tol")
        dt = positive_scalar("dt0", dt0) if dt0 is not None else \
            span / steps if steps is not None else 1e-3 * span
    elif steps is None:
        raise ValueError("steps is required for fixed steps (or pass adaptive=True)")
    else:
        dt = span / steps
    if steps is not None:  # the records kept (and their stacked copy at the end)
        records = steps // record_every + 2
        check_available(2 * 8 * records * system.operators.n_targets,
                        f"keeping {records:.3g} records of the solution (steps={steps}, "
                        f"record_every={record_every})", "record fewer (a larger record_every)")
    solver = ReusingSolver(method)
    cap = system.capacity
    u = _initial(system, initial, start)
    needs_flux = sch.stage([dt]).gamma and getattr(sch, "startup", 1) <= 1
    flux = system.evaluate(u, start).flux if needs_flux else None  # F(u^n) of the next step
    times, values, sizes = [start], [u], []  # the last three accepted solutions
    record_t, record_u = [start], [u.copy()]
    report = TransientReport(scheme, nonlinear, bool(adaptive), operators=system.operators_used)
    its, residuals, t, n = [], [], start, 0
    while t < end and (adaptive or n < steps):
        if adaptive and n + report.rejected >= MAX_ADAPTIVE_STEPS:
            raise ValueError(f"adaptive steps: {n} steps and {report.rejected} rejections reached "
                             f"only t = {t:.6g} of {end:.6g} (at most {MAX_ADAPTIVE_STEPS}): "
                             f"rtol={rtol:g}, atol={atol:g} are too tight for this problem")
        if adaptive:
            dt = min(dt, end - t)
            if end - (t + dt) < 0.1 * dt:
                dt = end - t
            t_new = end if dt == end - t else t + dt
        else:
            # one dt for all steps (t_new - t differs from it in the last bits only): a
            # fixed stage matrix stays the same matrix
            t_new = start + (n + 1) * dt if n + 1 < steps else end
        k = min(len(values), 3 if adaptive else 2)
        guess = extrapolate(times[-k:], values[-k:], t_new)
        # the stages of this step: one, or the scheme's start-up substeps on the first
        parts = getattr(sch, "startup", 1) if n == 0 else 1
        u_from, iterations = values[-1], 0
        for j in range(parts):
            sub = dt / parts
            t_to = t_new if j == parts - 1 else t + (j + 1) * sub
            stage = BackwardEuler().stage([sub]) if parts > 1 else sch.stage([*sizes, dt])
            rhs = (cap / sub) * (stage.weights[0] * u_from if parts > 1 else
                                 sum(w * values[-1 - i] for i, w in enumerate(stage.weights)))
            if stage.gamma:
                rhs = rhs + stage.gamma * flux
            if system.algebraic is not None:  # boundary rows: B u = g at t_to, whatever the scheme
                rhs = np.where(system.algebraic, 0.0, rhs)
            state, nl = solve_stage(system, t_to, stage.alpha * cap / sub, stage.beta, rhs,
                                    guess if parts == 1 else u_from, method=nonlinear, tol=tol,
                                    max_iterations=max_iterations, solver=solver)
            report.nonlinear_iterations += nl.iterations
            report.linear_iterations += nl.linear_iterations
            report.backtracks += nl.backtracks
            iterations += nl.iterations
            u_from = state.u
            if not nl.converged:
                break
        if not nl.converged:
            message = f"step to t = {t_new:.6g} (dt = {dt:.3g}): {nl.method} {nl.message}"
            if adaptive:
                report.rejected += 1
                dt *= 0.25
                if dt < MIN_STEP * span:
                    raise NonlinearConvergenceError(message + "; step size below "
                                                    f"{MIN_STEP:g} of the interval", nl, t_new)
                continue
            if on_failure == "raise":
                raise NonlinearConvergenceError(message, nl, t_new)
            warnings.warn(message, ConvergenceWarning, stacklevel=2)
        next_dt = dt
        if adaptive and len(values) >= 3:
            steps3 = [*sizes[-2:], dt]
            err = _wrms(BDF2.error_weight(steps3) * (state.u - guess), values[-1], state.u,
                        rtol, atol)
            factor = GROWTH_LIMITS[1] if err == 0 else \
                min(GROWTH_LIMITS[1], max(GROWTH_LIMITS[0], SAFETY * err ** (-1.0 / 3.0)))
            next_dt = dt * factor
            if err > 1.0:
                report.rejected += 1
                if next_dt < MIN_STEP * span:
                    raise ValueError(
                        f"adaptive steps: the local error estimate stays above rtol={rtol:g}, "
                        f"atol={atol:g} down to dt = {next_dt:.3g} (below {MIN_STEP:g} of the "
                        f"interval) at t = {t:.6g}: the tolerances cannot be met; raise them")
                dt = next_dt
                continue
        t, n, u = t_new, n + 1, state.u
        flux = state.flux
        times, values, sizes = [*times[-2:], t], [*values[-2:], u], [*sizes[-2:], dt]
        report.step_sizes = np.append(report.step_sizes, dt)
        its.append(iterations)
        residuals.append(nl.residuals)
        if n % record_every == 0 or t >= end:
            record_t.append(t)
            record_u.append(u.copy())
        if callback is not None:
            callback(t, u)
        dt = next_dt
    report.steps = n
    report.iterations = np.asarray(its, dtype=int)
    report.residuals = residuals
    report.solver = solver.counts.as_dict()
    report.refills = dict(system.refills)
    report.seconds = {**system.seconds, "setup": solver.counts.setup_seconds,
                      "solve": solver.counts.solve_seconds,
                      "total": time.perf_counter() - t_start}
    return TransientResult(t, u, np.asarray(record_t), np.asarray(record_u), report)
