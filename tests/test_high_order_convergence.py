"""correction=2, 3, 4 on 30 %-jittered clouds: observed operator orders (h halved three
times) and the Poisson/heat solves through the solver layer (issue 18's checks)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.bench.irregular_solves import cloud, exact, heat, operator_errors, poisson

HS = (1 / 16, 1 / 32, 1 / 64, 1 / 128)


def _errors(order, delta):
    e = operator_errors(order, delta, HS)
    return e["laplacian_orders"], e["gradient_orders"]


@pytest.mark.parametrize(("order", "laplacian_min"), [(2, 1.0), (3, 1.9), (4, 2.8)])
def test_operator_orders_on_jittered_clouds(order, laplacian_min):
    """Laplacian order >= 1.9 (p = 3), >= 2.8 (p = 4); gradient >= p - 0.2, at every refinement
    of h = 1/16 .. 1/128 (ghost values exact, the issue's field)."""
    delta = sm.get_correction(order).recommended_delta(2)
    lap, grad = _errors(order, delta)
    assert lap.min() >= laplacian_min, lap
    assert grad.min() >= order - 0.2, grad


def test_correction_one_laplacian_is_first_order_there():
    """The reason for the higher orders: correction=1's Laplacian is first order on the
    jittered cloud (about 1.2 at the finest refinement)."""
    lap, _ = _errors(1, 1.5)
    assert lap[-1] < 1.5


def test_poisson_without_ghosts_correction_3():
    """Dirichlet values on boundary particles, no ghosts: max-norm order >= 1.9 and an error
    below correction=1's at the finest level, every GMRES solve converged."""
    hs = (1 / 16, 1 / 32, 1 / 64)
    rows3 = [poisson(h, "boundary", 3, 1.75) for h in hs]
    row1 = poisson(hs[-1], "boundary", 1, 1.5)
    e = np.array([r.max_error for r in rows3])
    orders = np.log2(e[:-1] / e[1:])
    assert all(r.converged for r in (*rows3, row1))
    assert orders.min() >= 1.9, orders
    assert rows3[-1].max_error < row1.max_error / 100


def test_heat_with_ghosts_and_without_correction_3():
    """BDF2 heat steps on both set-ups converge and beat correction=1 by far."""
    for setup in ("ghosts", "boundary"):
        r3 = heat(1 / 32, setup, 3, 1.75, steps=40)
        r1 = heat(1 / 32, setup, 1, 1.5, steps=40)
        assert r3.max_error < r1.max_error / 50, (setup, r3.max_error, r1.max_error)


def test_boundary_cloud_layout():
    p = cloud(1 / 8, "boundary")
    edge = p.points[~p.interior]
    on_face = np.isclose(edge, 0.0) | np.isclose(edge, 1.0)
    assert on_face.any(axis=1).all() and len(edge) == 4 * 8 + 4
    assert ((p.points[p.interior] > 0) & (p.points[p.interior] < 1)).all()
    with pytest.raises(ValueError, match="setup must be 'ghosts' or 'boundary', got 'x'"):
        cloud(1 / 8, "x")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isfinite(exact(p.points)).all()
