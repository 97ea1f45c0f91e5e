"""Dirichlet Poisson in a unit sphere read from an STL file (issue 23).

An icosphere (:func:`~sparse_meshfree.geometry.icosphere`, 1280 triangles) written as
STL and read back with :func:`~sparse_meshfree.geometry.from_mesh`, filled by
:func:`~sparse_meshfree.geometry.fill` (boundary particles on the triangles, their
edges and corners), ``-Lap u = f`` with ``u = sin(1.1 x + 0.3) cos(0.9 y) + 0.4 z^2 x``
(the domain is the polyhedron: ``u`` is defined everywhere), Dirichlet rows on the
boundary particles, the Laplacian of ``correction`` at the rest, the default solve to
``1e-10``. ``benchmarks/bench_boundaries.py --section mesh`` prints the table of
``docs/boundaries.md``.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import fill, from_mesh, icosphere
from ..operators import Operators
from ..solvers import BoundaryConditions, make_solver

__all__ = ["MeshRow", "exact", "poisson", "render", "source", "sphere_from_stl"]


def exact(x) -> np.ndarray:
    """``u = sin(1.1 x + 0.3) cos(0.9 y) + 0.4 z^2 x`` at ``(G, 3)`` points, ``(G,)``."""
    return np.sin(1.1 * x[:, 0] + 0.3) * np.cos(0.9 * x[:, 1]) + 0.4 * x[:, 2] ** 2 * x[:, 0]


def source(x) -> np.ndarray:
    """``f = -Lap u``, ``(G,)``."""
    return 2.02 * np.sin(1.1 * x[:, 0] + 0.3) * np.cos(0.9 * x[:, 1]) - 0.8 * x[:, 0]


def sphere_from_stl(subdivisions: int = 3, directory=None):
    """The icosphere written as STL (in ``directory``, default a temporary one) and read
    back with :func:`~sparse_meshfree.geometry.from_mesh`.

    Returns
    -------
    TriangleMesh
    """
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(directory or tmp) / "icosphere.stl"
        icosphere(subdivisions).write(path)
        return from_mesh(path)


@dataclass(frozen=True)
class MeshRow:
    """One solve of :func:`poisson`.

    Attributes
    ----------
    correction : int
    h : float
    particles, boundary, nonzeros : int
    error : float
        Max error over every particle.
    iterations : int
        Of the default solve to ``1e-10`` (-1: not converged in 500).
    fill_seconds, assembly_seconds, solve_seconds : float
    """

    correction: int
    h: float
    particles: int
    boundary: int
    nonzeros: int
    error: float
    iterations: int
    fill_seconds: float
    assembly_seconds: float
    solve_seconds: float


def poisson(h: float, correction: int = 3, delta: float = 1.75, *, mesh=None,
            seed: int = 0) -> MeshRow:
    """Solve at spacing ``h`` in ``mesh`` (default :func:`sphere_from_stl`).

    Returns
    -------
    MeshRow
    """
    mesh = sphere_from_stl() if mesh is None else mesh
    t0 = time.perf_counter()
    p = fill(mesh, h, seed=seed)
    t1 = time.perf_counter()
    bc = BoundaryConditions(p).dirichlet(exact, where=p.boundary)
    ops = Operators.from_particles(p, delta=delta, correction=correction,
                                   targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(-ops.laplacian(), source(p.points[ops.targets]))
    t2 = time.perf_counter()
    u, report = make_solver(a).solve(b, tol=1e-10, maxiter=500, on_failure="ignore")
    t3 = time.perf_counter()
    err = np.abs(cmap.extend(u) - exact(p.points))
    return MeshRow(correction, h, p.n, int(p.boundary.sum()), int(a.nnz), float(err.max()),
                   int(report.iterations) if report.converged else -1, t1 - t0, t2 - t1,
                   t3 - t2)


def render(rows) -> str:
    """A markdown table of :func:`poisson` rows."""
    lines = ["| correction | h | particles | on the boundary | nonzeros | max error | "
             "iterations | fill s | assembly s | solve s |", "|" + " --- |" * 10]
    for r in rows:
        lines.append(f"| {r.correction} | 1/{round(1 / r.h)} | {r.particles} | {r.boundary} | "
                     f"{r.nonzeros} | {r.error:.2e} | {r.iterations} | {r.fill_seconds:.1f} | "
                     f"{r.assembly_seconds:.1f} | {r.solve_seconds:.1f} |")
    return "\n".join(lines)
