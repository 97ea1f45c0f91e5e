"""A scene's ``transient_heat`` problem: ``rho_c du/dt = div(lambda grad u) + q``.

The expressions of ``[problem]`` may use the coordinates, the parameters and the
time ``t``; the conductivity and the heat source also the solution ``u``.
What each expression uses decides the work
(:class:`~sparse_meshfree.solvers.coefficients.Coefficient`): a conductivity of
numbers and parameters only is a constant (the Laplacian, no dissipation), one
of the coordinates alone is assembled once, one of ``t`` refilled per time
level, one of ``u`` per nonlinear iteration; boundary values that use ``t``
rebuild the column map per time level, others are built once. The time loop,
the nonlinear iterations and the solver reuse are
:func:`~sparse_meshfree.solvers.transient.integrate`'s.
"""

from __future__ import annotations

import numpy as np

from ..solvers.coefficients import Coefficient
from ..solvers.heat import HeatSystem
from ..solvers.transient import NonlinearConvergenceError, integrate
from .expressions import Expression
from .namespace import Namespace
from .problems import boundary_rules
from .schema import SOLUTION_NAME, TIME_NAME, SceneError

__all__ = ["TimedNamespace", "solve_transient"]

#: Records of the solution a run keeps by default (``time.output_every`` unset).
DEFAULT_RECORDS = 10


class TimedNamespace:
    """A :class:`Namespace` at one time: expressions may use ``t`` (and ``u`` if given).

    Parameters
    ----------
    scene : Scene
    points : (P, d) float array
    t : float
    """

    def __init__(self, scene, points, t: float, u=None):
        self._ns = Namespace(scene, points)
        self.values = {**self._ns.values, TIME_NAME: float(t)}
        if u is not None:
            self.values[SOLUTION_NAME] = u
        self.names = (*self._ns.names, TIME_NAME, SOLUTION_NAME)
        self.n = self._ns.n

    def evaluate(self, text, where) -> np.ndarray:
        """Evaluate ``text`` (for the scene key ``where``) at the points.

        Returns
        -------
        (P,) float array
        """
        return Expression(text, self.names, where=where).evaluate(self.values, shape=(self.n,))


def _coefficient(scene, text, where) -> Coefficient:
    """An expression of ``u``, the coordinates and ``t`` as a Coefficient (parsed once)."""
    names = (*scene.coordinate_names, *scene.parameters, TIME_NAME, SOLUTION_NAME)
    expr = Expression(text, names, where=where)
    used = expr.used
    if not used - set(scene.parameters):
        return Coefficient(float(expr.evaluate(dict(scene.parameters), shape=(1,))[0]))
    coordinate_names = scene.coordinate_names

    def function(u, x, t):
        values = dict(scene.parameters)
        for a, name in enumerate(coordinate_names):
            values[name] = x[:, a % scene.dim]
        values[TIME_NAME], values[SOLUTION_NAME] = t, u
        return expr.evaluate(values, shape=(len(x),))

    return Coefficient(function, uses_u=SOLUTION_NAME in used, uses_t=TIME_NAME in used,
                       uses_x=bool(used & set(coordinate_names)))


def _uses_time(texts, scene) -> bool:
    names = (*scene.coordinate_names, *scene.parameters, TIME_NAME)
    return any(TIME_NAME in Expression(t, names).used for t in texts if t is not None)


def solve_transient(scene, ops, particles, fields, namespace) -> dict:
    """Integrate the scene's ``transient_heat`` problem on one level.

    The arguments are those of :func:`~sparse_meshfree.scenes.problems.solve_problem`
    (``fields`` may hold the conductivity, by name).

    Returns
    -------
    dict
        ``solution`` (M,) at ``time.end``, ``exact`` (M,) or None, ``error`` (mean
        absolute, Eq. 36) and ``max_error`` or None, ``times`` (K,), ``series`` (K, M)
        and ``series_error`` (K,) or None, and the counts of
        :meth:`~sparse_meshfree.solvers.transient.TransientReport.summary`
        (``time_steps``, ``nonlinear_iterations``, ``solver_setups``, ``refills``, ...).
    """
    pr = scene.problem
    tm = pr["time"]
    pts_all = np.asarray(particles.points)
    inner = pts_all[ops.targets]
    key = pr["conductivity"]
    lam = Coefficient.field(fields[key]) if key in fields else \
        _coefficient(scene, key, "problem.conductivity")
    source = _coefficient(scene, pr["heat_source"] or "0", "problem.heat_source")
    capacity = 1.0 if pr["capacity"] is None else \
        Namespace(scene, inner).evaluate(pr["capacity"], "problem.capacity")
    bnd = pr["boundary"]
    texts = [bnd["dirichlet"] or pr["exact"], *[w["flux"] for w in bnd["neumann"] or []],
             *[row["value"] for row in pr.get("rows") or []]]
    first = []  # the column map of the first call: its boundary rows serve every t

    def boundary(t):
        bc = boundary_rules(scene, particles, lambda p: TimedNamespace(scene, p, t))
        if not len(bc.boundary_particles):
            return bc
        cmap = bc.column_map(operators=ops, rows_from=first[0] if first else None)
        first[:1] = [cmap]
        return cmap

    if not _uses_time(texts, scene):
        boundary = boundary(tm["start"])
    try:
        system = HeatSystem(ops, boundary, lam, heat_source=source, capacity=capacity)
    except ValueError as exc:
        raise SceneError(f"problem: {exc}") from None
    if pr["initial"] is not None:
        u0 = Namespace(scene, inner).evaluate(pr["initial"], "problem.initial")
    else:
        u0 = TimedNamespace(scene, inner, tm["start"]).evaluate(pr["exact"], "problem.exact")
    every = tm["output_every"] or (max(1, tm["steps"] // DEFAULT_RECORDS) if tm["steps"]
                                   and not tm["adaptive"] else DEFAULT_RECORDS)
    try:
        res = integrate(system, u0, end=tm["end"], start=tm["start"], steps=tm["steps"],
                        scheme=tm["scheme"], nonlinear=tm["nonlinear"], adaptive=tm["adaptive"],
                        rtol=tm["rtol"], atol=tm["atol"], tol=tm["tol"],
                        max_iterations=tm["max_iterations"], method=pr["solver"]["method"],
                        record_every=every)
    except NonlinearConvergenceError as exc:
        hints = ["a larger max_iterations"] if tm["adaptive"] else \
            ["more steps", "adaptive = true"]
        if tm["nonlinear"] != "newton":  # not a hint to those already using it
            hints.append("nonlinear = 'newton'")
        raise SceneError(f"problem.time: {exc}; try {' or '.join(hints)}") from None
    except ValueError as exc:  # a singular system: name the scene's table
        raise SceneError(f"problem: {exc}") from None
    out = {"solution": res.u, "exact": None, "error": None, "max_error": None,
           "times": res.times, "series": res.solutions, "series_error": None,
           "converged": True, "method": pr["solver"]["method"], **res.report.summary()}
    if pr["exact"] is not None:
        exact = [TimedNamespace(scene, inner, t).evaluate(pr["exact"], "problem.exact")
                 for t in res.times]
        errors = np.abs(res.solutions - np.asarray(exact))
        out.update(exact=exact[-1], error=float(errors[-1].mean()),
                   max_error=float(errors[-1].max()), series_error=errors.mean(axis=1))
    return out
