"""The axis without ghosts (issue 23): Poisson on the r-z half-ball and the spherical ball.

Particles from :func:`~sparse_meshfree.geometry.fill` in the (r, z) half-plane
(``coords="cylindrical"``) and in r (``coords="spherical"``), with a row of
particles on the axis ``r = 0`` (``Particles.axis``) and no ghost. ``-Lap u = f``
with a manufactured field regular at the axis (even in r, :func:`exact`), Dirichlet
rows on the sphere ``r^2 + z^2 = 1`` (``r = 1`` in 1D), the operator's rows at every
other particle: the axis rows take the limit forms (``(1 + k) d^2/dr^2`` for
``(1/r^k) d/dr (r^k d/dr)``), fitted by ``correction >= 2`` in the monomials even in r.

:func:`poisson` solves one level (the direct solve's max error over every particle,
split into the axis and the rest, and each solver's iterations to ``1e-10``);
``benchmarks/bench_boundaries.py --section axis`` prints the table of
``docs/boundaries.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sla

from ..geometry import Ball, Box, fill
from ..operators import Operators
from ..solvers import BoundaryConditions
from ._util import logged_warnings
from .boundaries import iterations

__all__ = ["SHAPES", "AxisRow", "domain", "exact", "poisson", "render", "source"]

#: The problems of :func:`poisson`: the r-z half-ball and the spherical ball (in r).
SHAPES = ("half-ball", "sphere")

_A, _B = 1.1, 1.3


def domain(shape: str):
    """The domain of ``shape`` (in (r, z) or r) and its ``coords``.

    Returns
    -------
    domain : Domain
    coords : str
    """
    if shape == "half-ball":
        return Ball((0.0, 0.0), 1.0) & Box((0.0, -1.0), (1.0, 1.0)), "cylindrical"
    if shape == "sphere":
        return Box((0.0,), (1.0,)), "spherical"
    raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")


def exact(x) -> np.ndarray:
    """``u = cos(1.1 r) sin(1.3 z + 0.4) + 0.3 r^2 z`` (``(G, 2)`` points, r-z) or
    ``u = cos(1.3 r) + 0.2 r^4`` (``(G, 1)``, spherical), ``(G,)``: even in r."""
    r = x[:, 0]
    if x.shape[1] == 1:
        return np.cos(_B * r) + 0.2 * r ** 4
    z = x[:, 1]
    return np.cos(_A * r) * np.sin(_B * z + 0.4) + 0.3 * r ** 2 * z


def _over_r(num, r, limit):
    """``num / r``, ``limit`` at ``r = 0``."""
    safe = np.where(r > 0, r, 1.0)
    return np.where(r > 0, num / safe, limit)


def source(x) -> np.ndarray:
    """``f = -Lap u`` of :func:`exact` (``Lap = u_rr + (k / r) u_r + u_zz``), ``(G,)``."""
    r = x[:, 0]
    if x.shape[1] == 1:  # k = 2
        urr = -_B * _B * np.cos(_B * r) + 2.4 * r ** 2
        ur_r = _over_r(-_B * np.sin(_B * r) + 0.8 * r ** 3, r, -_B * _B)
        return -(urr + 2.0 * ur_r)
    z = x[:, 1]
    s = np.sin(_B * z + 0.4)
    urr = -_A * _A * np.cos(_A * r) * s + 0.6 * z
    ur_r = _over_r(-_A * np.sin(_A * r) * s + 0.6 * r * z, r, -_A * _A * s + 0.6 * z)
    uzz = -_B * _B * np.cos(_A * r) * s
    return -(urr + ur_r + uzz)


@dataclass(frozen=True)
class AxisRow:
    """One solve of :func:`poisson`.

    Attributes
    ----------
    shape : str
    correction : int
    delta : float
    h : float
    particles, on_axis : int
        Particles, and those on the axis.
    error : float
        Max error over every particle, direct solve.
    axis_error : float
        Max error over the axis particles.
    iterations : dict of str to int
        Per solver, to ``1e-10`` (-1: did not converge in 500; -2: the set-up failed).
    assembly_seconds : float
    warnings : int
        Warnings logged during the assembly (fallback rows).
    """

    shape: str
    correction: int
    delta: float
    h: float
    particles: int
    on_axis: int
    error: float
    axis_error: float
    iterations: dict
    assembly_seconds: float
    warnings: int


def poisson(h: float, shape: str = "half-ball", correction: int = 3, delta: float = 1.75, *,
            solvers=("auto", "ilu"), seed: int = 0) -> AxisRow:
    """Solve the Dirichlet problem of ``shape`` at spacing ``h``.

    Parameters
    ----------
    h : float
        Spacing of the fill.
    shape : {"half-ball", "sphere"}
    correction : int
    delta : float
    solvers : tuple of str
        ``"ilu"`` or backends of :func:`~sparse_meshfree.solvers.make_solver`.
    seed : int

    Returns
    -------
    AxisRow
    """
    dom, coords = domain(shape)
    p = fill(dom, h, coords=coords, seed=seed)
    bc = BoundaryConditions(p).dirichlet(exact, where=p.boundary)
    with logged_warnings() as logged:
        t0 = time.perf_counter()
        ops = Operators.from_particles(p, delta=delta, correction=correction,
                                       targets=bc.operator_targets)
        lap = ops.laplacian()
        cmap = bc.column_map(operators=ops)
        seconds = time.perf_counter() - t0
    a, b = cmap.reduce(-lap, source(p.points[ops.targets]))
    u = cmap.extend(sla.spsolve(sparse.csc_matrix(a), b))
    err = np.abs(u - exact(p.points))
    its = {name: iterations(a, b, name) for name in solvers}
    return AxisRow(shape, correction, delta, h, len(p.points), int(p.axis.sum()),
                   float(err.max()), float(err[p.axis].max()), its, seconds, len(logged))


def render(rows) -> str:
    """A markdown table of :func:`poisson` rows."""
    solvers = sorted({k for r in rows for k in r.iterations})
    head = ("| shape | correction | h | particles | on the axis | max error | on the axis | "
            + " | ".join(f"iterations {s}" for s in solvers) + " | warnings |")
    lines = [head, "|" + " --- |" * (8 + len(solvers))]
    for r in rows:
        its = " | ".join(str(r.iterations.get(s, "")) for s in solvers)
        lines.append(f"| {r.shape} | {r.correction} | 1/{round(1 / r.h)} | {r.particles} | "
                     f"{r.on_axis} | {r.error:.2e} | {r.axis_error:.2e} | {its} | "
                     f"{r.warnings} |")
    return "\n".join(lines)
