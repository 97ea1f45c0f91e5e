"""Solving a scene's ``[problem]``: Poisson or steady heat on the assembled matrices.

``poisson``: ``-Lap u = source`` with the Laplacian of Eq. 8; ``heat``:
``-div(lambda grad T) = heat_source`` with the dissipation of Eq. 9
(``transient_heat``: :mod:`~sparse_meshfree.scenes.transient`). The
boundary rules of :class:`~sparse_meshfree.solvers.boundary.BoundaryConditions` are
applied in this order: zero flux at the axis (radial systems, mirror ghosts),
Neumann walls (mirror ghosts), then Dirichlet values on every remaining ghost
(``boundary.dirichlet``, default the exact solution). The unknowns are the
in-domain particles; the system is solved by the backend ``[problem.solver] method`` names
(:func:`~sparse_meshfree.solvers.make_solver`; pyamg by default).
"""

from __future__ import annotations

import numpy as np

from ..registry import get_operator
from ..solvers.base import ConvergenceError, make_solver
from ..solvers.boundary import BoundaryConditions
from .namespace import Namespace
from .schema import SceneError

__all__ = ["boundary_rules", "problem_result", "problem_terms", "solve_problem"]


def _point_function(ns_factory, text, where):
    """``values(points)`` for the boundary rules, from an expression."""

    def values(points):
        return ns_factory(points).evaluate(text, where)

    return values


def boundary_rules(scene, particles, ns_at, *, bc=None) -> BoundaryConditions:
    """The scene's rules: ``[[boundary]]`` entries, then ``[problem.boundary]``'s axis,
    Neumann walls and Dirichlet ghosts.

    The ``[[boundary]]`` entries (in order; the first that claims a particle wins) are the
    rules of boundary particles without ghosts: ``dirichlet`` (identity rows at in-domain
    particles, known values at ghosts), ``flux`` (``n . grad u = value``) and ``robin``
    (``alpha u + beta n . grad u = value``), on the particles where the expression
    ``where`` is non-zero, with the normals of ``normal`` or the particles' own.

    Parameters
    ----------
    scene : Scene
    particles : Particles
    ns_at : callable
        ``ns_at(points)``: the :class:`Namespace` the boundary expressions see there.
    bc : BoundaryConditions, optional
        Rules to add to (of ``particles``; e.g. the distributed column map's, which
        checks the walls over every rank); default new ones.

    Returns
    -------
    BoundaryConditions
    """
    pr = scene.problem
    bnd = pr["boundary"]
    bc = BoundaryConditions(particles) if bc is None else bc
    for k, row in enumerate(pr.get("rows") or []):
        _boundary_row(bc, row, ns_at, f"boundary[{k}]")
    if bnd["axis"] == "symmetry":
        try:
            bc.symmetry_axis()
        except ValueError as exc:
            raise SceneError(f"problem.boundary.axis: {exc}") from None
    for k, wall in enumerate(bnd["neumann"] or []):
        flux = 0.0 if wall["flux"] is None else \
            _point_function(ns_at, wall["flux"], f"problem.boundary.neumann[{k}].flux")
        try:
            bc.neumann(axis=wall["axis"], position=wall["position"], flux=flux)
        except SceneError:
            raise
        except ValueError as exc:  # e.g. a wall with no ghost beyond it
            raise SceneError(f"problem.boundary.neumann[{k}]: {exc}") from None
    dirichlet = bnd["dirichlet"] or pr["exact"]
    if bc.unclaimed.any():
        bc.dirichlet(_point_function(ns_at, dirichlet, "problem.boundary.dirichlet"))
    return bc


def _boundary_row(bc, row, ns_at, where):
    """One ``[[boundary]]`` entry as a rule of ``bc``."""

    def mask(points):
        return ns_at(points).evaluate(row["where"], f"{where}.where") != 0

    value = _point_function(ns_at, row["value"], f"{where}.value")
    normals = None
    if row["normal"] is not None:
        def normals(points):
            return np.stack([ns_at(points).evaluate(text, f"{where}.normal[{c}]")
                             * np.ones(len(points)) for c, text in enumerate(row["normal"])],
                            axis=1)
    try:
        if row["type"] == "dirichlet":
            bc.dirichlet(value, where=mask)
        elif row["type"] == "flux":
            bc.flux(value, where=mask, normals=normals)
        else:
            bc.robin(_point_function(ns_at, row["alpha"], f"{where}.alpha"),
                     _point_function(ns_at, row["beta"], f"{where}.beta"), value, where=mask,
                     normals=normals)
    except SceneError:
        raise
    except ValueError as exc:  # no particle selected, no normals, ...
        raise SceneError(f"{where}: {exc}") from None


def problem_terms(scene, fields, namespace):
    """The operator of the scene's problem, its conductivity, and the source expression.

    Parameters
    ----------
    scene : Scene
    fields : dict of str to array
        The scene's fields at the particles ``namespace`` describes.
    namespace : Namespace
        Coordinates and parameters at those particles.

    Returns
    -------
    name : str
        ``"laplacian"`` or ``"dissipation"`` (the system is ``-operator u = source``).
    lam : array or None
        The conductivity at those particles (heat).
    source : tuple of str
        ``(expression, scene key)`` of the right-hand side.
    """
    pr = scene.problem
    if pr["type"] == "poisson":
        return "laplacian", None, (pr["source"], "problem.source")
    lam_key = pr["conductivity"]
    lam = fields[lam_key] if lam_key in fields else \
        namespace.evaluate(lam_key, "problem.conductivity")
    return "dissipation", lam, (pr["heat_source"], "problem.heat_source")


def problem_result(scene, u, report, target_points) -> dict:
    """What :func:`solve_problem` returns, from a solution at the targets and its report.

    Parameters
    ----------
    scene : Scene
    u : (M,) float array
    report : SolveReport
    target_points : (M, d) float array

    Returns
    -------
    dict
    """
    pr = scene.problem
    out = {"solution": u, "exact": None, "error": None, "max_error": None,
           "iterations": report.iterations, "converged": bool(report.converged),
           "relative_residual": float(report.relative_residual), "method": report.method,
           "setup_seconds": float(report.setup_time), "solve_seconds": float(report.solve_time)}
    if pr["exact"] is not None:
        exact = Namespace(scene, target_points).evaluate(pr["exact"], "problem.exact")
        err = np.abs(u - exact)
        out.update(exact=exact, error=float(err.mean()), max_error=float(err.max()))
    return out


def solve_problem(scene, ops, particles, fields, namespace) -> dict:
    """Solve the scene's problem on one level.

    Parameters
    ----------
    scene : Scene
    ops : Operators
        With targets = the in-domain particles.
    particles : Particles
    fields : dict of str to (N,) or (N, d) float array
        The scene's fields at every particle.
    namespace : Namespace
        Coordinates and parameters at every particle.

    Returns
    -------
    dict
        ``solution (M,)``, ``exact (M,)`` or None, ``error`` (Eq. 36) and ``max_error`` or
        None, ``iterations``, ``converged``, ``relative_residual``, ``method``,
        ``setup_seconds``, ``solve_seconds``.
    """
    name, lam, (rhs_text, rhs_where) = problem_terms(scene, fields, namespace)
    spec = get_operator(name)
    try:  # a negative conductivity (lam) is an error naming its first particle
        matrix = -(ops.assemble(name)[name] if spec.parameter is None else
                   getattr(ops, name)(lam))  # Operators.dissipation(lam)
    except ValueError as exc:
        raise SceneError(f"problem.conductivity: {exc}") from None
    inner = np.asarray(particles.points)[ops.targets]
    rhs = Namespace(scene, inner).evaluate(rhs_text, rhs_where)
    bc = boundary_rules(scene, particles, lambda points: Namespace(scene, points))
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(matrix, rhs)
    sol = scene.problem["solver"]
    try:
        solver = make_solver(a, sol["method"])
    except ValueError as exc:  # singular, or not solvable by AMG: name the scene's table
        raise SceneError(f"problem: {exc}") from None
    try:
        u, report = solver.solve(b, tol=sol["tol"], maxiter=sol["maxiter"], on_failure="warn")
    except (ValueError, ConvergenceError) as exc:  # e.g. a right-hand side that overflows
        raise SceneError(f"problem: {exc}") from None
    return problem_result(scene, u, report, inner)
