"""The paper's test functions and exact operator values, checked two independent ways.

1. Symbolically: every field of Eqs. 39-53 written out in sympy, differentiated
   there, and every exact operator built from its textbook form in each
   coordinate system (Eqs. 15-20).
2. Numerically: fourth-order central differences of the closed-form values.
"""

from __future__ import annotations

import numpy as np
import pytest

from sparse_meshfree.paper.problems import (
    PAPER_PROBLEMS,
    Cos,
    Polynomial,
    Product,
    Sin,
    paper_problem,
)

SYSTEMS = {1: ["cartesian", "cylindrical", "spherical"], 2: ["cartesian", "cylindrical"],
           3: ["cartesian"]}


def _points(dim, n=40, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array(PAPER_PROBLEMS[dim].lower)
    hi = np.array(PAPER_PROBLEMS[dim].upper)
    return lo + (hi - lo) * rng.uniform(0.05, 0.95, size=(n, dim))


def _fields(problem):
    return {"f": problem.f, "lam": problem.lam, "phi": problem.phi,
            **{f"V{a + 1}": c for a, c in enumerate(problem.V)}}


def _symbolic(dim):
    sp = pytest.importorskip("sympy")
    x = sp.symbols(f"x1:{dim + 1}")
    pi = sp.pi
    if dim == 1:
        (r,) = x
        f = r**2 * sp.sin(sp.Rational(5, 2) * pi * r)                       # Eq. 39
        fields = {"f": f, "lam": sp.sin(6 * pi * r),                          # Eq. 40
                  "phi": sp.cos(sp.Rational(5, 2) * pi * r), "V1": f}          # Eqs. 41-42
    elif dim == 2:
        a, b = x
        fields = {"f": sp.cos(2 * pi * a) * sp.sin(6 * pi * b),               # Eq. 43
                  "lam": sp.sin(4 * pi * (a + b)),                            # Eq. 44
                  "phi": sp.cos(2 * pi * a * b),                              # Eq. 45
                  "V1": sp.sin(2 * pi * a) * sp.cos(2 * pi * b),              # Eq. 46
                  "V2": sp.cos(2 * pi * a) * sp.sin(6 * pi * b)}              # Eq. 47
    else:
        a, b, c = x
        fields = {"f": sp.sin(2 * pi * a * b * c),                            # Eq. 48
                  "lam": sp.sin(2 * pi * (a + b + c)),                        # Eq. 49
                  "phi": sp.sin(2 * pi * a * b * c),                          # Eq. 50
                  "V1": sp.sin(2 * pi * (a + b)),                             # Eq. 51
                  "V2": sp.sin(2 * pi * (b + c)),                             # Eq. 52
                  "V3": sp.sin(2 * pi * (a + c))}                             # Eq. 53
    return sp, x, fields


def _symbolic_exact(sp, x, fields, coords):
    """Textbook operators (Eqs. 15-20; their r-z and 3D Cartesian forms)."""
    dim = len(x)
    k = {"cartesian": 0, "cylindrical": 1, "spherical": 2}[coords]
    r = x[0]
    f, lam, phi = fields["f"], fields["lam"], fields["phi"]
    V = [fields[f"V{a + 1}"] for a in range(dim)]
    # radial part in conservative form, (1/r^k) d/dr (r^k ...), then the rest
    out = {
        "f": [f],
        "gradient": [sp.diff(f, xa) for xa in x],
        "laplacian": [sp.diff(r**k * sp.diff(f, r), r) / r**k
                      + sum(sp.diff(f, xa, 2) for xa in x[1:])],
        "divergence": [sp.diff(r**k * V[0], r) / r**k + sum(sp.diff(V[a], x[a])
                                                            for a in range(1, dim))],
        "dissipation": [sp.diff(r**k * lam * sp.diff(phi, r), r) / r**k
                        + sum(sp.diff(lam * sp.diff(phi, xa), xa) for xa in x[1:])],
    }
    if dim == 2:
        out["curl"] = [sp.diff(V[1], x[0]) - sp.diff(V[0], x[1])]
    if dim == 3:
        out["curl"] = [sp.diff(V[2], x[1]) - sp.diff(V[1], x[2]),
                       sp.diff(V[0], x[2]) - sp.diff(V[2], x[0]),
                       sp.diff(V[1], x[0]) - sp.diff(V[0], x[1])]
    return out


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_fields_and_derivatives_match_sympy(dim):
    sp, x, sym = _symbolic(dim)
    pts = _points(dim)
    for name, fn in _fields(paper_problem(dim)).items():
        expr = sym[name]
        value = sp.lambdify(x, expr, "numpy")(*pts.T)
        np.testing.assert_allclose(fn(pts), value, rtol=1e-12, atol=1e-12, err_msg=name)
        for a, xa in enumerate(x):
            g = sp.lambdify(x, sp.diff(expr, xa), "numpy")(*pts.T)
            s = sp.lambdify(x, sp.diff(expr, xa, 2), "numpy")(*pts.T)
            np.testing.assert_allclose(fn.gradient(pts)[:, a], g * np.ones(len(pts)),
                                       rtol=1e-11, atol=1e-10, err_msg=f"d{name}/dx{a + 1}")
            np.testing.assert_allclose(fn.second(pts)[:, a], s * np.ones(len(pts)),
                                       rtol=1e-11, atol=1e-9, err_msg=f"d2{name}/dx{a + 1}^2")


@pytest.mark.parametrize("dim, coords", [(d, c) for d, cs in SYSTEMS.items() for c in cs])
def test_exact_operators_match_sympy(dim, coords):
    sp, x, sym = _symbolic(dim)
    problem = paper_problem(dim)
    pts = _points(dim, seed=1)
    for op, exprs in _symbolic_exact(sp, x, sym, coords).items():
        want = np.stack([np.broadcast_to(sp.lambdify(x, e, "numpy")(*pts.T), len(pts))
                         for e in exprs], axis=1)
        got = problem.exact(op, pts, coords).reshape(len(pts), -1)
        scale = np.abs(want).max()
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-11 * scale,
                                   err_msg=f"{dim}D {coords} {op}")


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_derivatives_match_finite_differences(dim):
    pts = _points(dim, n=25, seed=2)
    eps = 1e-3
    for name, fn in _fields(paper_problem(dim)).items():
        for a in range(dim):
            e = np.zeros(dim)
            e[a] = eps
            f = [fn(pts + s * e) for s in (-2, -1, 0, 1, 2)]
            d1 = (f[0] - 8 * f[1] + 8 * f[3] - f[4]) / (12 * eps)
            d2 = (-f[0] + 16 * f[1] - 30 * f[2] + 16 * f[3] - f[4]) / (12 * eps**2)
            np.testing.assert_allclose(fn.gradient(pts)[:, a], d1, rtol=1e-7, atol=1e-6,
                                       err_msg=f"{name} d/dx{a + 1}")
            np.testing.assert_allclose(fn.second(pts)[:, a], d2, rtol=1e-5, atol=1e-3,
                                       err_msg=f"{name} d2/dx{a + 1}^2")


def test_lambda_of_the_2d_rows_agrees_with_the_paper():
    """Table 4's relative column implies Lambda = ||e|| / rel; the exact fields give it too."""
    p = paper_problem(2)
    pts = np.stack(np.meshgrid(np.linspace(0, 1, 401)[1:], np.linspace(0, 0.5, 201),
                               indexing="ij"), -1).reshape(-1, 2)
    assert np.abs(p.exact("laplacian", pts)).max() == pytest.approx(40 * np.pi**2, rel=1e-3)
    assert np.abs(p.exact("divergence", pts)).max() == pytest.approx(8 * np.pi, rel=1e-3)
    assert np.abs(p.exact("curl", pts)).max() == pytest.approx(4 * np.pi, rel=1e-3)
    assert np.abs(p.exact("laplacian", pts, "cylindrical")).max() == pytest.approx(
        44 * np.pi**2, rel=1e-3)


def test_mirror_sampling_reflects_scalars_and_reverses_radial_component():
    p = paper_problem(2)
    pts = np.array([[-0.1, 0.2], [0.1, 0.2]])
    s = p.sample(pts, mirror_axis=True)
    exact = p.sample(pts)
    assert s["lam"][0] == exact["lam"][1] != exact["lam"][0]
    assert s["V"][0, 0] == -exact["V"][1, 0]
    assert s["V"][0, 1] == exact["V"][1, 1]
    np.testing.assert_array_equal(s["f"][1], exact["f"][1])


def test_expression_algebra():
    x = np.array([[0.3, 0.7]])
    f = Product(Polynomial([(2.0, (2, 1))]), Cos(Polynomial([(1.0, (1, 0))])))
    # 2 x^2 y cos x
    assert f(x)[0] == pytest.approx(2 * 0.09 * 0.7 * np.cos(0.3))
    assert f.gradient(x)[0, 1] == pytest.approx(2 * 0.09 * np.cos(0.3))
    assert (Sin(Polynomial([(1.0, (1, 0))])) * Polynomial([(1.0, (0, 1))])).dim == 2


@pytest.mark.parametrize("call, match", [
    (lambda: paper_problem(4), r"dim must be 1, 2 or 3, got 4"),
    (lambda: paper_problem(2).exact("hessian", [[0.1, 0.1]]), r"operator must be one of"),
    (lambda: paper_problem(1).exact("laplacian", [[0.0]], "spherical"), r"xi_1 > 0"),
    (lambda: paper_problem(1).exact("curl", [[0.5]]), r"curl needs 2 or 3"),
    (lambda: paper_problem(2).exact("f", [[0.5]]), r"points must have shape"),
    (lambda: paper_problem(3).exact("f", [[0.5] * 3], "cylindrical"), r"not supported"),
    (lambda: Polynomial([(1.0, (1,)), (1.0, (1, 2))]), r"one non-negative exponent"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
