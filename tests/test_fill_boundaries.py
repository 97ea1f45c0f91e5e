"""Boundaries without ghosts on a filled domain: ``fill`` (geometry, normals, per-particle h)
with the flux and Robin rows of ``BoundaryConditions`` (issues 22 and 23 together).

A disc with an off-centre hole, correction 3 at delta 1.75, the manufactured
``u = sin(2x + 0.5) cos(1.5y) + 0.3 x^2 y``: Dirichlet or Robin on the circle, the flux
``n . grad u`` on the hole's edge (the fill's boundary particles and normals), the default
solve. Max-norm error over every particle.
"""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.convergence import convergence_slope
from sparse_meshfree.geometry import Ball

CENTRE, RADIUS = np.array([0.3, 0.1]), 0.3


def _u(x):
    return np.sin(2 * x[:, 0] + 0.5) * np.cos(1.5 * x[:, 1]) + 0.3 * x[:, 0] ** 2 * x[:, 1]


def _grad(x):
    return np.stack([2 * np.cos(2 * x[:, 0] + 0.5) * np.cos(1.5 * x[:, 1])
                     + 0.6 * x[:, 0] * x[:, 1],
                     -1.5 * np.sin(2 * x[:, 0] + 0.5) * np.sin(1.5 * x[:, 1])
                     + 0.3 * x[:, 0] ** 2], axis=1)


def _lap(x):
    return -6.25 * np.sin(2 * x[:, 0] + 0.5) * np.cos(1.5 * x[:, 1]) + 0.6 * x[:, 1]


def solve(h, outside):
    p = sm.fill(Ball([0.0, 0.0], 1.0) - Ball(CENTRE, RADIUS), h, seed=0)
    hole = p.boundary & (np.linalg.norm(p.points - CENTRE, axis=1) < RADIUS + 1e-9)
    circle = p.boundary & ~hole
    dudn = np.einsum("ij,ij->i", _grad(p.points), p.normals)
    bc = sm.BoundaryConditions(p).flux(dudn, where=hole)
    if outside == "dirichlet":
        bc.dirichlet(_u, where=circle)
    else:  # u + n . grad u = g
        bc.robin(1.0, 1.0, _u(p.points) + dudn, where=circle)
    ops = sm.Operators.from_particles(p, delta=1.75, correction=3,
                                      targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(-ops.laplacian(), -_lap(p.points[ops.targets]))
    u, report = sm.solve(a, b, tol=1e-12)
    assert report.converged and report.iterations <= 100, report
    return float(np.abs(cmap.extend(u) - _u(p.points)).max())


@pytest.mark.parametrize("outside", ["dirichlet", "robin"])
def test_filled_annulus_two_levels(outside):
    e16, e32 = solve(1 / 16, outside), solve(1 / 32, outside)
    assert np.log2(e16 / e32) >= 2.8, (e16, e32)
    assert e32 < 2e-4, e32


@pytest.mark.slow
@pytest.mark.parametrize("outside", ["dirichlet", "robin"])
def test_filled_annulus_order(outside):
    hs = [1 / 16, 1 / 32, 1 / 64]
    errors = [solve(h, outside) for h in hs]
    assert convergence_slope(hs, errors) >= 2.8, errors
    assert errors[-1] <= 5e-5, errors
