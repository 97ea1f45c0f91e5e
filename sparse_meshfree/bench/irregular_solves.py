"""Operator errors and Poisson/heat solves on jittered clouds with the higher orders (issue 18).

``-Lap u = g`` and ``u_t = Lap u + q`` on the unit square with the manufactured
solution ``u = sin(pi x) sin(pi y) + exp(x) y`` (times ``exp(-t)`` for the heat
equation), on ``fraction``-jittered cell-centred clouds in two set-ups:

* ``"ghosts"``: jittered ghost layers beyond every face carry the exact values;
* ``"boundary"``: no ghosts; one layer of boundary particles on the faces (the
  cell centres of each face, jittered along it, and the four corners) carries
  the Dirichlet values, and the rows next to the boundary have one-sided
  supports (where a row cannot carry the requested degree it falls back degree
  by degree, see :class:`~sparse_meshfree.correction.HighOrder`).

The matrices of ``correction >= 1`` are not symmetric; every solve goes through
the solver layer (:func:`~sparse_meshfree.solvers.base.make_solver`) and reports
its iterations, so the study says which settings converge and how the
iterations grow with ``N``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from ..clouds import jittered_lattice
from ..operators import Operators
from ..particles import Particles
from ..solvers.base import make_solver
from ..solvers.boundary import BoundaryConditions
from ..solvers.coefficients import Coefficient
from ..solvers.heat import HeatSystem
from ..solvers.transient import integrate

__all__ = ["SolveRow", "cloud", "exact", "field", "heat", "operator_errors", "poisson", "render",
           "source"]


def exact(x, t=None):
    """``u = sin(pi x) sin(pi y) + exp(x) y`` (times ``exp(-t)`` when ``t`` is given);
    ``x`` of shape ``(P, 2)``."""
    u = field(x)[0]
    return u if t is None else u * np.exp(-t)


def source(x):
    """``g = -Lap u`` of :func:`exact` (at ``t = 0``)."""
    return -field(x)[2]


def field(x):
    """:func:`exact`, its gradient and its Laplacian at ``x`` ``(P, 2)``.

    Returns
    -------
    f : (P,) float array
    grad : (P, 2) float array
    lap : (P,) float array
    """
    s, c, e = np.sin(np.pi * x), np.cos(np.pi * x), np.exp(x[:, 0])
    f = s[:, 0] * s[:, 1] + e * x[:, 1]
    grad = np.stack([np.pi * c[:, 0] * s[:, 1] + e * x[:, 1], np.pi * s[:, 0] * c[:, 1] + e],
                    axis=1)
    return f, grad, -2 * np.pi**2 * s[:, 0] * s[:, 1] + e * x[:, 1]


def operator_errors(correction, delta: float, hs, *, fraction: float = 0.3,
                    seed: int = 3) -> dict:
    """Mean Laplacian and gradient errors of ``correction`` on the ``"ghosts"`` clouds.

    Parameters
    ----------
    correction : int or Correction
    delta : float
    hs : sequence of float
        Spacings, coarsest first.
    fraction, seed : optional
        The clouds (:func:`cloud`; ghost values exact).

    Returns
    -------
    dict
        ``laplacian``, ``gradient``: ``(len(hs),)`` mean absolute errors over the
        in-domain targets; ``laplacian_orders``, ``gradient_orders``: the
        ``log2`` ratios between successive spacings (for halvings of h: the
        observed orders); ``nnz_per_row`` at the finest spacing.
    """
    lap_err, grad_err = [], []
    ops = None
    for h in hs:
        p = cloud(h, "ghosts", fraction=fraction, delta=delta, seed=seed)
        ops = Operators.from_particles(p, delta=delta, correction=correction)
        f, _, _ = field(p.points)
        _, grad, lap = field(p.points[p.interior])
        lap_err.append(float(np.mean(np.abs(ops.laplacian() @ f - lap))))
        grad_err.append(float(np.mean(np.abs(ops.apply("gradient", f) - grad))))
    le, ge = np.array(lap_err), np.array(grad_err)
    return {"laplacian": le, "gradient": ge, "laplacian_orders": np.log2(le[:-1] / le[1:]),
            "gradient_orders": np.log2(ge[:-1] / ge[1:]),
            "nnz_per_row": ops.pattern.nnz / ops.n_targets}


def cloud(h: float, setup: str, *, fraction: float = 0.3, delta: float = 2.0,
          seed: int = 0) -> Particles:
    """The jittered cloud of ``setup`` (``"ghosts"`` or ``"boundary"``) at spacing ``h``.

    Parameters
    ----------
    h : float
        Spacing (``1 / h`` cells per side).
    setup : {"ghosts", "boundary"}
    fraction : float, optional
        Jitter amplitude in units of ``h``.
    delta : float, optional
        Sizes the ghost layers (``ceil(2 delta) + 1``).
    seed : int, optional

    Returns
    -------
    Particles
        :func:`~sparse_meshfree.clouds.jittered_lattice` with ghost layers or with
        boundary particles; ``interior`` marks the unknowns.
    """
    if setup not in ("ghosts", "boundary"):
        raise ValueError(f"setup must be 'ghosts' or 'boundary', got {setup!r}")
    layers = int(np.ceil(2 * delta)) + 1 if setup == "ghosts" else 0
    return jittered_lattice([0.0, 0.0], [1.0, 1.0], h, fraction, seed=seed,
                            ghost_layers=layers, boundary=setup == "boundary")


@dataclass
class SolveRow:
    """One solve of the study."""

    problem: str
    setup: str
    correction: int
    delta: float
    h: float
    unknowns: int
    nnz_per_row: float
    method: str
    converged: bool
    iterations: int
    max_error: float
    mean_error: float
    assembly_seconds: float
    solve_seconds: float
    reduced_rows: int  # rows below the requested Laplacian degree


def _operators(p, correction, delta):
    t0 = time.perf_counter()
    ops = Operators.from_particles(p, delta=delta, correction=correction)
    lap = ops.laplacian()
    reduced = 0
    if correction >= 2:
        reduced = int((ops.diagnostics().degree["laplacian"]
                       < ops.correction.laplacian_degree).sum())
    return ops, lap, time.perf_counter() - t0, reduced


def poisson(h: float, setup: str, correction: int, delta: float, *, method: str = "gmres",
            fraction: float = 0.3, seed: int = 0, tol: float = 1e-10,
            maxiter: int = 500) -> SolveRow:
    """Solve ``-Lap u = g`` (Dirichlet values on the ghosts or boundary particles).

    Parameters
    ----------
    h : float
    setup : {"ghosts", "boundary"}
    correction : int
    delta : float
    method : str, optional
        Solver backend (``"gmres"``: pyamg smoothed aggregation + GMRES,
        ``"direct"``, ``"petsc"``, ...).
    fraction, seed : optional
        The cloud (:func:`cloud`).
    tol, maxiter : optional
        Of the Krylov solve.

    Returns
    -------
    SolveRow
        Errors over the unknowns.
    """
    p = cloud(h, setup, fraction=fraction, delta=delta, seed=seed)
    ops, lap, t_asm, reduced = _operators(p, correction, delta)
    cmap = BoundaryConditions(p).dirichlet(exact).column_map()
    a, b = cmap.reduce(-lap, source(p.points[p.interior]))
    t0 = time.perf_counter()
    solver = make_solver(a, method)
    u, report = solver.solve(b, tol=tol, maxiter=maxiter, on_failure="ignore")
    t_solve = time.perf_counter() - t0
    err = np.abs(u - exact(p.points[p.interior]))
    return SolveRow("poisson", setup, correction, delta, h, a.shape[0],
                    ops.pattern.nnz / ops.n_targets, method, bool(report.converged),
                    int(report.iterations), float(err.max()), float(err.mean()), t_asm,
                    t_solve, reduced)


def heat(h: float, setup: str, correction: int, delta: float, *, method: str = "gmres",
         end: float = 0.1, steps: int = 10, fraction: float = 0.3, seed: int = 0) -> SolveRow:
    """Integrate ``u_t = Lap u + q`` to ``end`` with BDF2 (``u = exp(-t) u_0``, exact data).

    The source is ``q = u_t - Lap u = exp(-t) (g - u_0)`` with ``g`` of
    :func:`source`; the boundary values follow ``exp(-t)``. The error at ``end``
    over the unknowns mixes the time error (BDF2, ``O(dt^2)``) and the space error.

    Parameters
    ----------
    h, setup, correction, delta, method, fraction, seed
        As :func:`poisson`.
    end : float, optional
    steps : int, optional

    Returns
    -------
    SolveRow
        ``iterations``: Krylov iterations of the whole run; ``converged`` is True
        (:func:`~sparse_meshfree.solvers.transient.integrate` raises on a failed step).
    """
    p = cloud(h, setup, fraction=fraction, delta=delta, seed=seed)
    ops, _, t_asm, reduced = _operators(p, correction, delta)
    inner = p.points[p.interior]
    g0, u0 = source(inner), exact(inner)

    def boundary(t):
        return BoundaryConditions(p).dirichlet(lambda x: exact(x, t))

    def q(u, x, t):
        return np.exp(-t) * (g0 - u0)

    system = HeatSystem(ops, boundary, 1.0,
                        heat_source=Coefficient(q, uses_u=False, uses_x=False))
    t0 = time.perf_counter()
    result = integrate(system, u0, end=end, steps=steps, scheme="bdf2", method=method)
    t_solve = time.perf_counter() - t0
    err = np.abs(result.u - exact(inner, end))
    its = int(result.report.linear_iterations)
    return SolveRow("heat", setup, correction, delta, h, len(inner),
                    ops.pattern.nnz / ops.n_targets, method, True, its, float(err.max()),
                    float(err.mean()), t_asm, t_solve, reduced)


def render(rows) -> str:
    """A markdown table of :class:`SolveRow` s, with the max-norm orders between levels."""
    out = ["| problem | set-up | correction | delta | h | unknowns | nnz/row | method | "
           "converged | iterations | max error | order | mean error | rows below degree |",
           "|" + " --- |" * 14]
    prev = {}
    for r in rows:
        key = (r.problem, r.setup, r.correction, r.delta, r.method)
        order = ""
        if key in prev:
            h0, e0 = prev[key]
            order = f"{np.log(e0 / r.max_error) / np.log(h0 / r.h):.2f}"
        prev[key] = (r.h, r.max_error)
        out.append(f"| {r.problem} | {r.setup} | {r.correction} | {r.delta:g} | 1/{1 / r.h:.0f} "
                   f"| {r.unknowns} | {r.nnz_per_row:.1f} | {r.method} | "
                   f"{'yes' if r.converged else 'NO'} | {r.iterations} | {r.max_error:.2e} | "
                   f"{order} | {r.mean_error:.2e} | {r.reduced_rows} |")
    return "\n".join(out)


def as_dicts(rows) -> list[dict]:
    """The rows as plain dicts (for JSON)."""
    return [asdict(r) for r in rows]
