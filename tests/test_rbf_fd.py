"""The RBF-FD baseline (bench/rbf_fd.py): polynomial exactness, layout, errors, convergence."""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.bench import rbf_fd
from sparse_meshfree.clouds import jittered_lattice
from sparse_meshfree.polynomials import monomials
from sparse_meshfree.registry import get_operator


def _polynomial(x, degree, seed=0):
    """A random polynomial of total degree ``degree``, its Laplacian and gradient at ``x``."""
    exps = monomials(x.shape[1], degree)
    c = np.random.default_rng(seed).uniform(-1, 1, len(exps))
    f = np.zeros(len(x))
    lap = np.zeros(len(x))
    grad = np.zeros_like(x)
    for cc, e in zip(c, exps, strict=True):
        f += cc * np.prod(x**e, axis=1)
        for a in range(x.shape[1]):
            if e[a] >= 1:
                e1 = e.copy()
                e1[a] -= 1
                grad[:, a] += cc * e[a] * np.prod(x**e1, axis=1)
            if e[a] >= 2:
                e2 = e.copy()
                e2[a] -= 2
                lap += cc * e[a] * (e[a] - 1) * np.prod(x**e2, axis=1)
    return f, lap, grad


@pytest.mark.parametrize("dim, h", [(2, 1 / 14), (3, 1 / 5)])
@pytest.mark.parametrize("degree", rbf_fd.DEGREES)
def test_exact_for_polynomials_up_to_the_degree(dim, h, degree):
    p = jittered_lattice([0.0] * dim, [1.0] * dim, h, 0.45, seed=7)
    x = p.points - 0.5
    mats = rbf_fd.operators(p.points, degree=degree)
    for deg in range(degree + 1):
        f, lap, grad = _polynomial(x, deg, seed=deg)
        got_lap = mats["laplacian"] @ f
        got_grad = get_operator("gradient").apply(mats["gradient"], f, dim)
        scale_lap = max(np.abs(lap).max(), np.abs(f).max())
        scale_grad = max(np.abs(grad).max(), np.abs(f).max())
        err_lap = np.abs(got_lap - lap).max() / scale_lap
        err_grad = np.abs(got_grad - grad).max() / scale_grad
        assert err_lap < 1e-10, f"Laplacian, degree {deg} <= m = {degree}: {err_lap:.2e}"
        assert err_grad < 1e-10, f"gradient, degree {deg} <= m = {degree}: {err_grad:.2e}"


def test_shapes_and_layout_match_operators():
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 8, ghost_layers=2)
    mats = rbf_fd.operators(p.points, degree=3, k=20, targets=p.interior)
    ours = sm.Operators.from_particles(p, delta=1.5)
    assert mats["laplacian"].shape == ours.laplacian().shape == (64, 144)
    assert mats["gradient"].shape == ours.gradient().shape == (128, 144)
    for m in mats.values():
        assert isinstance(m, type(ours.laplacian()))
        assert m.has_canonical_format and np.all(np.diff(m.indptr) == 20)
    x, y = p.points.T
    g = get_operator("gradient").apply(mats["gradient"], x + 2 * y, 2)
    np.testing.assert_allclose(g, np.tile([1.0, 2.0], (64, 1)), atol=1e-11)
    assert rbf_fd.laplacian(p.points, degree=2, targets=[0, 5]).shape == (2, 144)
    assert rbf_fd.gradient(p.points, degree=2).shape == (288, 144)


def test_the_centre_is_in_its_stencil():
    p = jittered_lattice([0.0, 0.0], [1.0, 1.0], 1 / 8, 0.3, seed=1)
    _, nb = rbf_fd.stencils(p.points, 12, [3, 9])
    assert nb[:, 0].tolist() == [3, 9]


@pytest.mark.parametrize("kwargs, match", [
    ({"degree": 1}, r"degree must be one of \[2, 3, 4\], got 1"),
    ({"degree": 2.0}, r"degree must be one of \[2, 3, 4\], got 2.0"),
    ({"degree": 3, "k": 10}, r"k=10 must exceed the number of monomials of degree <= 3 in 2D"),
    ({"degree": 3, "k": 500}, r"k=500 exceeds the number of particles \(64\)"),
    ({"k": 12.5}, r"k must be an integer, got float: 12.5"),
    ({"targets": [64]}, r"targets holds index 64"),
])
def test_bad_arguments_are_named(kwargs, match):
    pts = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 8).points
    with pytest.raises((ValueError, TypeError), match=match):
        rbf_fd.operators(pts, **kwargs)


def test_bad_points_and_operator_names():
    pts = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 8).points.copy()
    with pytest.raises(ValueError, match="operators must name some of"):
        rbf_fd.operators(pts, ["curl"])
    pts[5, 1] = np.nan
    with pytest.raises(ValueError, match=r"points must be finite \(entry 5"):
        rbf_fd.laplacian(pts)
    with pytest.raises(ValueError, match="points must have 1, 2 or 3 coordinates"):
        rbf_fd.laplacian(np.zeros((30, 4)))


def test_singular_stencils_are_reported():
    x = np.linspace(0, 1, 40)
    pts = np.stack([x, 2 * x], axis=1)  # collinear: no quadratic in y is determined
    with pytest.raises(rbf_fd.RBFFDError, match="singular"):
        rbf_fd.laplacian(pts, degree=2)


def test_laplacian_converges_at_order_m_minus_1():
    """Mean error over in-domain targets, jittered ghosts carrying the exact field.

    Measured (seed 3): orders 1.12, 1.98, 3.06 for m = 2, 3, 4; finest errors 0.23, 0.021,
    0.0010.
    """
    def error(h, degree):
        g = 3 if degree < 4 else 4
        p = jittered_lattice([-g * h] * 2, [1 + g * h] * 2, h, 0.3, seed=3)
        x, y = p.points.T
        inside = np.all((p.points > 0) & (p.points < 1), axis=1)
        f = np.sin(np.pi * x) * np.sin(np.pi * y) + np.exp(x) * y
        want = -2 * np.pi**2 * np.sin(np.pi * x) * np.sin(np.pi * y) + np.exp(x) * y
        lap = rbf_fd.laplacian(p.points, degree=degree, targets=inside)
        return np.abs(lap @ f - want[inside]).mean()

    for degree in rbf_fd.DEGREES:
        e = [error(h, degree) for h in (1 / 16, 1 / 32)]
        order = np.log2(e[0] / e[1])
        assert order >= degree - 1.4, f"m = {degree}: order {order:.2f}, errors {e}"
        assert e[1] < {2: 0.5, 3: 0.05, 4: 0.005}[degree], f"m = {degree}: finest error {e[1]:.2e}"
