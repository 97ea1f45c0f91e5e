"""Poisson's equation on an irregular cloud without ghosts: correction=1 against correction=3.

``-Lap u = g`` on the unit square with ``u = sin(pi x) sin(pi y) + exp(x) y``, on a
30 %-jittered cloud. No ghost particles: one layer of boundary particles on the faces
(``jittered_lattice(..., boundary=True)``) carries the Dirichlet values, so the rows next
to the boundary have one-sided supports. ``correction=3`` (RKPM/GMLS of degree 3 with a
degree-4 Laplacian, ``docs/higher-order.md``) at its recommended delta against
``correction=1`` at the paper's 1.5. The matrices are not symmetric: smoothed-aggregation
AMG + GMRES (``method="gmres"``) to a relative residual of 1e-10.

Run: ``python examples/poisson_irregular.py [finest cells per unit length, default 128]``
"""

from __future__ import annotations

import sys

import numpy as np
from _common import Level, plot_levels, print_levels

import sparse_meshfree as sm
from sparse_meshfree.correction import ThirdOrder
from sparse_meshfree.jit import stopwatch
from sparse_meshfree.solvers import BoundaryConditions


def exact(x):
    """``u(x, y) = sin(pi x) sin(pi y) + exp(x) y``; ``x`` of shape ``(P, 2)``."""
    return np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]) + np.exp(x[:, 0]) * x[:, 1]


def source(x):
    """``g = -Lap u``."""
    return 2 * np.pi**2 * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]) \
        - np.exp(x[:, 0]) * x[:, 1]


#: The solves' relative-residual tolerance.
TOL = 1e-10

#: The two schemes compared: label -> (correction, delta).
SCHEMES = {"correction=1": (1, 1.5), "correction=3": (3, ThirdOrder.recommended_delta(2))}


def level(n: int, correction: int, delta: float, *, seed: int = 0) -> Level:
    """Assemble and solve on the cloud with ``n`` cells per unit length."""
    clock = stopwatch()  # a first compile (once per installation) is not the work's time
    p = sm.jittered_lattice([0.0, 0.0], [1.0, 1.0], 1.0 / n, 0.3, seed=seed, boundary=True)
    ops = sm.Operators.from_particles(p, delta=delta, correction=correction)
    cmap = BoundaryConditions(p).dirichlet(exact).column_map()
    inner = p.points[p.interior]
    a, b = cmap.reduce(-ops.laplacian(), source(inner))
    assemble_seconds = clock()
    u, report = sm.make_solver(a, "gmres").solve(b, tol=TOL, maxiter=200)
    err = np.abs(u - exact(inner))
    worst = tuple(float(c) for c in inner[int(np.argmax(err))])
    return Level(1.0 / n, a.shape[0], float(err.mean()), float(err.max()), report.iterations,
                 report.relative_residual, assemble_seconds, report.setup_time,
                 report.solve_time, report.method, None, report.residuals, worst)


def main(size: int = 128, levels: int = 4, verbose: bool = True) -> dict:
    """Both schemes on ``levels`` clouds, the finest with ``size`` cells per unit length.

    Returns
    -------
    dict
        ``{label: [Level, ...]}`` (see ``_common.Level``), coarsest first.
    """
    out = {label: [level(size // 2**k, c, d) for k in range(levels - 1, -1, -1)]
           for label, (c, d) in SCHEMES.items()}
    if verbose:
        print("-Lap u = g, u = sin(pi x) sin(pi y) + exp(x) y on [0,1]^2, 30 %-jittered cloud, "
              "Dirichlet values on boundary particles (no ghosts)")
        for label, lv in out.items():
            print_levels(f"{label}, delta = {SCHEMES[label][1]:g}", lv)
    return out


if __name__ == "__main__":
    results = main(int(sys.argv[1]) if len(sys.argv) > 1 else 128)
    plot_levels(results, "poisson_irregular.png",
                "Poisson on a jittered cloud without ghosts (AMG + GMRES)", tol=TOL)
