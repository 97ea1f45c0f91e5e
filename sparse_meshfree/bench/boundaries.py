"""Boundaries without ghosts: flux and Robin rows on a disc with an off-centre hole (issue 23).

A manufactured smooth solution ``u`` (:func:`exact`) of ``-Lap u = f`` on the
annulus of :mod:`._annulus` (``geometry.fill`` of the disc less the hole), with

* ``case="dirichlet"``: ``u = g`` on the outer circle (identity rows), ``n . grad u
  = g`` on the hole (flux rows);
* ``case="robin"``: ``2 u + n . grad u = g`` on the outer circle, flux on the hole.

:func:`poisson` assembles the Laplacian at the operator rows only
(``targets=bc.operator_targets``: no row, and no warning, at the boundary
particles), reduces with :meth:`~sparse_meshfree.solvers.boundary.ColumnMap.reduce`,
solves directly (the discretisation error, max norm over every particle) and
with the solvers of :data:`SOLVERS` (their iterations to ``1e-10``);
:func:`heat_in_time` integrates the heat equation with a time-dependent flux on
the hole (the time order of BDF2). ``benchmarks/bench_boundaries.py`` prints the
tables of ``docs/boundaries.md``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sla

from ..convergence import convergence_slope
from ..operators import Operators
from ..solvers import BoundaryConditions, HeatSystem, integrate, make_solver
from ..solvers.boundary import BOUNDARY_DELTA_FACTOR
from ._annulus import annulus
from ._util import logged_warnings

__all__ = ["CASES", "SOLVERS", "BoundaryRow", "exact", "gradient", "heat_in_time", "orders",
           "poisson", "render", "source"]

#: The boundary set-ups of :func:`poisson`.
CASES = ("dirichlet", "robin")

#: Solvers measured: the default (pyamg smoothed aggregation + flexible GMRES),
#: GMRES with an incomplete LU (scipy ``spilu``) and the direct solve.
SOLVERS = ("auto", "ilu")

#: Robin coefficients ``alpha u + beta n . grad u = g`` of ``case="robin"``.
ROBIN = (2.0, 1.0)

_K = (2.0, 1.5)


def exact(x) -> np.ndarray:
    """``u = sin(2 x + 0.5) cos(1.5 y) + 0.3 x^2 y`` at ``(G, 2)`` points, ``(G,)``."""
    a, b = _K[0] * x[:, 0] + 0.5, _K[1] * x[:, 1]
    return np.sin(a) * np.cos(b) + 0.3 * x[:, 0] ** 2 * x[:, 1]


def gradient(x) -> np.ndarray:
    """``grad u`` at ``(G, 2)`` points, ``(G, 2)``."""
    a, b = _K[0] * x[:, 0] + 0.5, _K[1] * x[:, 1]
    return np.stack([_K[0] * np.cos(a) * np.cos(b) + 0.6 * x[:, 0] * x[:, 1],
                     -_K[1] * np.sin(a) * np.sin(b) + 0.3 * x[:, 0] ** 2], axis=1)


def source(x) -> np.ndarray:
    """``f = -Lap u`` at ``(G, 2)`` points, ``(G,)``."""
    a, b = _K[0] * x[:, 0] + 0.5, _K[1] * x[:, 1]
    return (_K[0] ** 2 + _K[1] ** 2) * np.sin(a) * np.cos(b) - 0.6 * x[:, 1]


@dataclass(frozen=True)
class BoundaryRow:
    """One solve of :func:`poisson`.

    Attributes
    ----------
    case : str
    correction : int
    delta, boundary_delta : float
        Support of the operator rows and of the flux/Robin rows.
    h : float
    unknowns : int
    boundary_scale : str or float
    error : float
        Max error over every particle, direct solve.
    iterations : dict of str to int
        Per solver of :data:`SOLVERS`, to ``1e-10`` (-1: did not converge in 500).
    assembly_seconds : float
    warnings : int
        Warnings logged during the assembly (fallbacks).
    """

    case: str
    correction: int
    delta: float
    boundary_delta: float
    h: float
    unknowns: int
    boundary_scale: object
    error: float
    iterations: dict
    assembly_seconds: float
    warnings: int


def rules(cloud, case: str) -> BoundaryConditions:
    """The boundary rules of ``case`` on an :func:`~._annulus.annulus` cloud."""
    if case not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    p = cloud.particles
    bc = BoundaryConditions(p, normals=cloud.normals)
    flux = np.sum(gradient(p.points) * cloud.normals, axis=1)
    if case == "dirichlet":
        bc.dirichlet(exact, where=cloud.outer)
    else:
        alpha, beta = ROBIN
        bc.robin(alpha, beta, alpha * exact(p.points) + beta * flux, where=cloud.outer)
    return bc.flux(flux, where=cloud.hole)


def system(h: float, case: str, correction: int, delta: float, *, boundary_delta=None,
           boundary_scale="diagonal", seed: int = 0):
    """The square system of ``case`` at spacing ``h``.

    Returns
    -------
    A : (M, M) csr_array
    b : (M,) float array
    cmap : ColumnMap
    cloud : AnnulusCloud
    seconds : float
        Assembly (operators and boundary rows).
    """
    cloud = annulus(h, seed=seed)
    bc = rules(cloud, case)
    t0 = time.perf_counter()
    ops = Operators.from_particles(cloud.particles, delta=delta, correction=correction,
                                   targets=bc.operator_targets)
    lap = ops.laplacian()
    cmap = bc.column_map(operators=ops, boundary_delta=boundary_delta)
    seconds = time.perf_counter() - t0
    a, b = cmap.reduce(-lap, source(cloud.particles.points[ops.targets]),
                       boundary_scale=boundary_scale)
    return a, b, cmap, cloud, seconds


def iterations(a, b, method: str, *, tol: float = 1e-10, maxiter: int = 500) -> int:
    """Krylov iterations of ``method`` to ``tol`` (-1: no convergence in ``maxiter``; -2: the
    set-up failed, e.g. an exactly singular incomplete factor).

    ``"ilu"``: scipy GMRES (restart 40) with ``spilu(drop_tol=1e-4, fill_factor=10)``
    as the preconditioner; anything else a backend of
    :func:`~sparse_meshfree.solvers.make_solver`.
    """
    if method != "ilu":
        try:
            solver = make_solver(a, method)
        except ValueError:
            return -2
        _, report = solver.solve(b, tol=tol, maxiter=maxiter, on_failure="ignore")
        return int(report.iterations) if report.converged else -1
    try:
        ilu = sla.spilu(sparse.csc_matrix(a), drop_tol=1e-4, fill_factor=10)
    except RuntimeError:
        return -2
    m = sla.LinearOperator(a.shape, ilu.solve)
    count = [0]

    def tick(_):
        count[0] += 1

    _, info = sla.gmres(a, b, M=m, rtol=tol, atol=0.0, restart=40, maxiter=maxiter // 40 + 1,
                        callback=tick, callback_type="pr_norm")
    return count[0] if info == 0 else -1


def poisson(h: float, case: str, correction: int, delta: float, *, boundary_delta=None,
            boundary_scale="diagonal", solvers=SOLVERS, seed: int = 0) -> BoundaryRow:
    """Solve ``case`` at ``h``: the direct solve's max error and each solver's iterations.

    Returns
    -------
    BoundaryRow
    """
    with logged_warnings() as logged:
        a, b, cmap, cloud, seconds = system(h, case, correction, delta,
                                            boundary_delta=boundary_delta,
                                            boundary_scale=boundary_scale, seed=seed)
    u = sla.spsolve(sparse.csc_matrix(a), b)
    error = float(np.abs(cmap.extend(u) - exact(cloud.particles.points)).max())
    its = {name: iterations(a, b, name) for name in solvers}
    bd = delta * BOUNDARY_DELTA_FACTOR if boundary_delta is None else float(boundary_delta)
    return BoundaryRow(case, correction, delta, bd, h, a.shape[0], boundary_scale, error, its,
                       seconds, len(logged))


def orders(rows, hs=(1 / 16, 1 / 32, 1 / 64)) -> dict:
    """Least-squares slope of the max error over ``hs`` per (case, correction, deltas).

    Returns
    -------
    dict of tuple to float
    """
    out = {}
    keys = {(r.case, r.correction, r.delta, r.boundary_delta) for r in rows}
    for key in sorted(keys):
        pick = sorted((r for r in rows if (r.case, r.correction, r.delta, r.boundary_delta) == key
                       and any(np.isclose(r.h, x) for x in hs)), key=lambda r: -r.h)
        if len(pick) >= 2:
            out[key] = convergence_slope([r.h for r in pick], [r.error for r in pick])
    return out


def heat_in_time(steps=(5, 10, 20), *, h: float = 1 / 16, correction: int = 3,
                 delta: float = 1.75, scheme: str = "bdf2", end: float = 0.5):
    """Time order on the annulus with a time-dependent flux on the hole.

    ``u_t = Lap u + q`` with ``u = exp(-t) u_0`` (``u_0`` :func:`exact`,
    ``q = (f - u_0) exp(-t)``), Dirichlet rows ``u = exp(-t) u_0`` outside and the
    flux ``exp(-t) n . grad u_0`` on the hole. The reference is the same spatial
    discretisation integrated with ``8 max(steps)`` steps, so the differences
    measure the time error alone.

    Returns
    -------
    dts : (S,) float array
    errors : (S,) float array
        Max difference from the reference at ``end``.
    """
    cloud = annulus(h)
    p = cloud.particles
    flux0 = np.sum(gradient(p.points) * cloud.normals, axis=1)

    def rules_at(t):
        bc = BoundaryConditions(p, normals=cloud.normals)
        bc.dirichlet(exact(p.points) * np.exp(-t), where=cloud.outer)
        return bc.flux(flux0 * np.exp(-t), where=cloud.hole)

    ops = Operators.from_particles(p, delta=delta, correction=correction,
                                   targets=rules_at(0.0).operator_targets)
    first = rules_at(0.0).column_map(operators=ops)

    def boundary(t):
        return rules_at(t).column_map(rows_from=first)

    def q(u, x, t):
        return (source(x) - exact(x)) * np.exp(-t)

    def run(n):
        system = HeatSystem(ops, boundary, 1.0, heat_source=q)
        return integrate(system, exact, end=end, steps=n, scheme=scheme).u

    reference = run(8 * max(steps))
    errs = np.array([np.abs(run(n) - reference).max() for n in steps])
    return end / np.asarray(steps, dtype=float), errs


def render(rows) -> str:
    """A markdown table of :func:`poisson` rows."""
    solvers = sorted({k for r in rows for k in r.iterations})
    head = ("| case | correction | delta | boundary delta | scale | h | unknowns | max error | "
            + " | ".join(f"iterations {s}" for s in solvers) + " | warnings |")
    lines = [head, "|" + " --- |" * (9 + len(solvers))]
    for r in rows:
        its = " | ".join(str(r.iterations.get(s, "")) for s in solvers)
        scale = r.boundary_scale if isinstance(r.boundary_scale, str) else \
            f"{r.boundary_scale:.3g}"
        lines.append(f"| {r.case} | {r.correction} | {r.delta:g} | {r.boundary_delta:.3g} | "
                     f"{scale} | 1/{round(1 / r.h)} | {r.unknowns} | {r.error:.2e} | {its} | "
                     f"{r.warnings} |")
    return "\n".join(lines)


def as_dicts(rows) -> list[dict]:
    """Rows as plain dicts (JSON)."""
    return [asdict(r) for r in rows]
