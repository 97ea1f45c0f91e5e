"""A disc filled at a spacing graded 4x across it, and Poisson's equation on it.

``fill(Ball([0, 0], 1), s)`` with ``s = h0 (1 + 1.5 (x + 1))``: ``h0`` on the left,
``4 h0`` on the right. The fill's figures (``fill_quality``): the nearest-neighbour
distance over the local spacing, the coverage (every point of the disc within a spacing
of a particle), the boundary particles' offset from the circle and the error of their
normals. Then ``-Lap u = g`` with ``u = sin(pi x) sin(pi y) + exp(x) y``, the Dirichlet
values on the boundary particles (no ghosts), ``correction=3`` at delta 1.75 with each
particle's own smoothing length (``p.h``, the local spacing), AMG + GMRES to 1e-10.

Writes ``sparse-meshfree-output/examples/graded_disc.npz`` (the particles) and, run as a
script, ``graded_disc.png`` beside it.

Run: ``python examples/graded_disc.py [1 / h0, default 128]``
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from _common import OUTPUT

import sparse_meshfree as sm
from sparse_meshfree.geometry import Ball, fill_quality, plot_fill
from sparse_meshfree.solvers import BoundaryConditions


def spacing(h0: float):
    """The 4x-graded spacing: ``h0`` at x = -1, ``4 h0`` at x = 1; points (P, 2) -> (P,)."""
    return lambda x: h0 * (1.0 + 1.5 * (x[:, 0] + 1.0))


def exact(x):
    """``u(x, y) = sin(pi x) sin(pi y) + exp(x) y``; ``x`` of shape ``(P, 2)``."""
    return np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]) + np.exp(x[:, 0]) * x[:, 1]


def source(x):
    """``g = -Lap u``."""
    return 2 * np.pi**2 * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]) \
        - np.exp(x[:, 0]) * x[:, 1]


def main(size: int = 128, verbose: bool = True) -> dict:
    """Fill the graded disc with ``h0 = 1 / size`` and solve on it.

    Returns
    -------
    dict
        ``particles``, ``quality`` (a ``FillQuality``), ``fill_seconds``, ``error`` and
        ``max_error`` (mean and largest ``|u_h - u|`` over the unknowns), ``iterations``.
    """
    disc = Ball([0.0, 0.0], 1.0)
    t0 = time.perf_counter()
    p = sm.fill(disc, spacing(1.0 / size), seed=0)
    fill_seconds = time.perf_counter() - t0
    quality = fill_quality(p, disc, probes=400_000)
    ops = sm.Operators.from_particles(p, delta=1.75, correction=3)  # p.h: each particle's
    cmap = BoundaryConditions(p).dirichlet(exact).column_map()
    inner = p.points[p.interior]
    a, b = cmap.reduce(-ops.laplacian(), source(inner))
    u, report = sm.make_solver(a, "gmres").solve(b, tol=1e-10, maxiter=300)
    err = np.abs(u - exact(inner))
    os.makedirs(OUTPUT, exist_ok=True)
    np.savez(os.path.join(OUTPUT, "graded_disc.npz"), points=p.points, volumes=p.volumes,
             h=p.h, boundary=p.boundary, normals=p.normals)
    out = {"particles": p, "quality": quality, "fill_seconds": fill_seconds,
           "error": float(err.mean()), "max_error": float(err.max()),
           "iterations": report.iterations}
    if verbose:
        q = quality
        print(f"4x-graded disc, h0 = 1/{size}: {p.n} particles ({int(p.boundary.sum())} on the "
              f"boundary) in {fill_seconds:.2f} s")
        print(f"  nearest neighbour / s in [0.5, 1.5]: {100 * q.nn_within:.2f} % "
              f"(min {q.nn_min:.3f}, max {q.nn_max:.3f}); coverage {q.coverage:.4f}; "
              f"boundary offset {q.boundary_offset:.1e}, normal error {q.normal_error:.1e}")
        print(f"  Poisson, correction=3, delta 1.75, per-particle h: mean error "
              f"{out['error']:.3e}, max {out['max_error']:.3e}, {report.iterations} iterations")
    return out


if __name__ == "__main__":
    result = main(int(sys.argv[1]) if len(sys.argv) > 1 else 128)
    path = plot_fill(result["particles"], os.path.join(OUTPUT, "graded_disc.png"),
                     title="fill(Ball([0, 0], 1), s), s graded 4x from left to right")
    print(f"wrote {path}")
