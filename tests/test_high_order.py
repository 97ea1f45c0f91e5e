"""correction=2, 3, 4: polynomial exactness of all six operators on 45 %-jittered clouds,
the degree fallback at truncated supports, the diagnostics and the policy."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from _polynomials import Polynomial

import sparse_meshfree as sm
from sparse_meshfree.correction import CORRECTIONS, HighOrder

EXACT = 1e-10  # relative to the largest exact value (issue 18)

#: (coords, dim, h): cells of the unit cube; ghosts beyond every face (negative radius too).
CLOUDS = (("cartesian", 1, 1 / 32), ("cartesian", 2, 1 / 12), ("cartesian", 3, 1 / 6),
          ("cylindrical", 1, 1 / 32), ("cylindrical", 2, 1 / 12), ("spherical", 1, 1 / 32))
IDS = [f"{c}{d}d" for c, d, _ in CLOUDS]


def _relative(got, want):
    return float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-300))


def _cloud(coords, dim, h, delta, fraction=0.45, seed=0, ghosts=True):
    """A ``fraction``-jittered cell-centred cloud (ghosts jittered too), nominal volumes."""
    layers = int(np.ceil(2 * delta)) + 1 if ghosts else 0
    p = sm.jittered_lattice([0.0] * dim, [1.0] * dim, h, fraction, seed=seed, coords=coords,
                            ghost_layers=layers)
    return np.asarray(p.points), np.asarray(p.interior)


def _ops(coords, dim, h, order, delta=None, **kw):
    delta = CORRECTIONS[order].recommended_delta(dim) if delta is None else delta
    pts, inside = _cloud(coords, dim, h, delta, **kw)
    ops = sm.Operators(pts, np.full(len(pts), h ** dim), h=h, delta=delta, coords=coords,
                       correction=order, targets=inside)
    return ops, pts, inside


def _checks(ops, pts, inside, order, seed=1):
    """Relative errors of every operator on random polynomials of the degrees it reproduces."""
    dim, k = ops.dim, ops.coords.metric_exponent
    qlap = ops.correction.laplacian_degree
    xt = pts[inside]
    out = {}
    f = Polynomial(dim, order, seed)
    out["interpolation"] = _relative(ops.apply("interpolation", f(pts)), f(xt))
    out["gradient"] = _relative(ops.apply("gradient", f(pts)), f.gradient(xt))
    comps = [Polynomial(dim, order, seed + 10 + a) for a in range(dim)]
    V = np.stack([c(pts) for c in comps], axis=1)
    div = sum(c.derivative(xt, a) for a, c in enumerate(comps))
    if k:
        div = div + k * comps[0](xt) / xt[:, 0]
    out["divergence"] = _relative(ops.apply("divergence", V), div)
    if dim > 1:
        def d(a, b):
            return comps[a].derivative(xt, b)
        want = (d(1, 0) - d(0, 1))[:, None] if dim == 2 else np.stack(
            [d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1)], axis=1)
        out["curl"] = _relative(ops.apply("curl", V), want.reshape(ops.apply("curl", V).shape))
    q = Polynomial(dim, qlap, seed + 20)
    out["laplacian"] = _relative(ops.laplacian() @ q(pts), q.laplacian(xt, k))
    out["dissipation (lam const)"] = _relative(ops.dissipation(2.5) @ q(pts),
                                               2.5 * q.laplacian(xt, k))
    lam_p, phi_p = Polynomial(dim, 1, seed + 30), Polynomial(dim, qlap - 1, seed + 40)
    lam = lam_p(pts) + 4.0 * np.abs(lam_p.c).sum()  # positive
    lam_t = lam[inside]
    want = lam_t * phi_p.laplacian(xt, k) + np.einsum("ia,ia->i", lam_p.gradient(xt),
                                                      phi_p.gradient(xt))
    out["dissipation (lam linear)"] = _relative(ops.dissipation(lam) @ phi_p(pts), want)
    return out


@pytest.mark.parametrize("order", [2, 3, 4])
@pytest.mark.parametrize("cloud", CLOUDS, ids=IDS)
def test_polynomials_are_reproduced_on_jittered_clouds(cloud, order):
    """Degree ``p`` (values, gradient, divergence, curl) and the Laplacian's degree (Laplacian,
    dissipation) to 1e-10 relative, on a 45 %-jittered cloud, every row at its degree."""
    ops, pts, inside = _ops(*cloud, order)
    diag = ops.diagnostics()
    for name in ("interpolation", "gradient"):
        assert (diag.degree[name] == order).all(), name
    assert (diag.degree["laplacian"] == ops.correction.laplacian_degree).all()
    errors = _checks(ops, pts, inside, order)
    bad = {name: e for name, e in errors.items() if not e <= EXACT}
    assert not bad, f"{cloud} correction={order}: {bad}"


@pytest.mark.parametrize("order", [2, 3, 4])
def test_one_degree_more_is_not_reproduced(order):
    """The check can fail: a polynomial of degree p + 1 is not reproduced by the gradient."""
    ops, pts, inside = _ops("cartesian", 2, 1 / 12, order)
    f = Polynomial(2, order + 1, 5)
    assert _relative(ops.apply("gradient", f(pts)), f.gradient(pts[inside])) > 1e-6


@pytest.mark.parametrize("order", [2, 4])
def test_boundary_rows_fall_back_by_degree(order, caplog):
    """Without ghosts, rows whose support cannot carry the degree fall back degree by degree
    (logged, reported per row); the rows that reached degree q reproduce degree q."""
    pts, _ = _cloud("cartesian", 2, 1 / 16, 1.5, ghosts=False)
    with caplog.at_level(logging.WARNING):
        ops = sm.Operators(pts, None, h=1 / 16, delta=1.5, correction=order)
        grad = ops.gradient()
    diag = ops.diagnostics()
    reached = diag.degree["gradient"]
    assert reached.min() >= 1 and (reached == order).mean() > 0.5
    if (reached < order).any():
        assert any("fall back to lower degrees" in r.message for r in caplog.records)
    for q in range(1, order + 1):
        rows = reached == q
        if not rows.any():
            continue
        f = Polynomial(2, q, 7)
        got = (grad @ f(pts)).reshape(2, -1).T[rows]
        assert _relative(got, f.gradient(pts[rows])) <= EXACT, q


def test_raise_policy_names_the_row():
    pts, _ = _cloud("cartesian", 2, 1 / 16, 1.2, ghosts=False)
    ops = sm.Operators(pts, None, h=1 / 16, delta=1.2,
                       correction=sm.correction.FourthOrder(on_singular="raise"))
    with pytest.raises(ValueError, match=r"correction=4: the degree-4 GMLS gradient system of "
                                         r"target \d+"):
        ops.gradient()


def test_parameters_are_checked():
    with pytest.raises(ValueError, match="laplacian_degree must be an integer from 4 to 4, got 2"):
        sm.correction.FourthOrder(laplacian_degree=2)
    with pytest.raises(ValueError, match=r"max_condition must be a number >= 1, got 0\.5"):
        sm.correction.ThirdOrder(max_condition=0.5)
    with pytest.raises(ValueError, match=r"correction=5 is not available"):
        sm.get_correction(5)
    assert isinstance(sm.get_correction(3), HighOrder)
    assert sm.get_correction(3).laplacian_degree == 4
    assert sm.get_correction(2).laplacian_degree == 2
