"""correction=1: the matrices against a slow reference, and exactness on irregular clouds."""

from __future__ import annotations

import numpy as np
import pytest
from _reference import evaluate_first_order
from cases import CASES
from test_operators import _apply_all, _fields

import sparse_meshfree as sm
from sparse_meshfree.paper.correction_study import EXACTNESS_CLOUDS, exactness

RTOL = 1e-11  # the reference solves the same small systems another way (conditions <= ~1e5)
EXACT = 1e-10  # "exact" for linear fields: relative to the largest exact value (issue #5)
#: quadratics: weights ~ 1/h^2 from systems with condition numbers up to ~1e4 on these clouds
EXACT_QUADRATIC = 1e-9
LINEAR_CHECKS = ("interpolation", "gradient", "divergence", "curl")


def _relative(got, want):
    return float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-300))


@pytest.mark.parametrize("laplacian", sm.LAPLACIAN_SCHEMES)
@pytest.mark.parametrize("name", sorted(CASES))
def test_matches_reference(name, laplacian):
    case = CASES[name]()
    fl = _fields(case)
    ops = case.operators(correction=sm.FirstOrder(laplacian=laplacian))
    diag = ops.diagnostics()  # the reference has the Laplacian's fallback only
    assert not diag.fallback["gradient"].any() and not diag.fallback["interpolation"].any()
    got = _apply_all(ops, fl)
    ref = evaluate_first_order(case.points, case.volumes, case.h, case.delta, case.coords,
                               "cubic_spline", case.targets, fl["f"], fl["V"], fl["lam"],
                               fl["phi"], laplacian=laplacian)
    for op, value in got.items():
        err = _relative(value, ref[op].reshape(value.shape))
        assert err <= RTOL, f"{name} {op}: relative error {err:.2e} against the reference"


@pytest.mark.parametrize("kernel", ["quintic_spline", "wendland_c2"])
@pytest.mark.parametrize("name", ["cart2d-cloud", "cyl2d-axis", "sph1d-lattice"])
def test_matches_reference_other_kernels(name, kernel):
    case = CASES[name]()
    fl = _fields(case)
    got = _apply_all(case.operators(correction=1, kernel=kernel), fl)
    ref = evaluate_first_order(case.points, case.volumes, case.h, case.delta, case.coords,
                               kernel, case.targets, fl["f"], fl["V"], fl["lam"], fl["phi"])
    for op, value in got.items():
        err = _relative(value, ref[op].reshape(value.shape))
        assert err <= RTOL, f"{name} {kernel} {op}: relative error {err:.2e}"


# -- exactness on 20 %-jittered clouds without ghosts --------------------------------------
def _jittered_ops(coords, dim, h, seed=0):
    pts = sm.jittered_lattice([0.0] * dim, [1.0] * dim, h, 0.2, seed=seed).points
    ops = sm.Operators(pts, None, h=h, delta=1.5, coords=coords, correction=1)
    return ops, pts


@pytest.fixture(params=EXACTNESS_CLOUDS, ids=lambda c: f"{c[0]}{c[1]}d")
def jittered(request):
    """Operators of a 20 %-jittered cloud (Voronoi volumes, no ghosts) and its points."""
    return _jittered_ops(*request.param)


def test_volumes_are_not_nominal(jittered):
    ops, _ = jittered
    b = ops.particles.volumes / ops.h**ops.dim
    assert b.min() < 0.9 and b.max() > 1.1


CLOUD_IDS = [f"{c}{d}d" for c, d, _ in EXACTNESS_CLOUDS]


@pytest.mark.parametrize("laplacian", sm.LAPLACIAN_SCHEMES)
@pytest.mark.parametrize("cloud", EXACTNESS_CLOUDS, ids=CLOUD_IDS)
def test_polynomials_exact_on_jittered_clouds(cloud, laplacian):
    """Linear fields: gradient, divergence, curl, interpolation to 1e-10; quadratics:
    Laplacian, dissipation (``sparse-meshfree compare --cases exactness`` prints them)."""
    errors = exactness(*cloud, correction=sm.FirstOrder(laplacian=laplacian))
    bad = {k: v for k, v in errors.items()
           if not v <= (EXACT if k in LINEAR_CHECKS else EXACT_QUADRATIC)}
    assert not bad, f"{cloud}: relative errors above the bounds: {bad}"
    if cloud[0] != "cartesian":
        assert exactness(*cloud, correction=0)["divergence"] > 1e-3  # Eq. 7 is not exact


def test_constants_annihilated(jittered):
    ops, pts = jittered
    one = np.ones(len(pts))
    scale = 1.0 / ops.h
    assert np.abs(ops.gradient() @ one).max() <= 1e-11 * scale
    assert np.abs(ops.laplacian() @ one).max() <= 1e-11 * scale**2
    assert np.abs(ops.dissipation(np.linspace(1, 2, len(pts))) @ one).max() <= 1e-11 * scale**2


def test_dissipation_is_the_product_identity(jittered):
    """D(lam) phi = [lam L phi + L(lam phi) - phi L lam] / 2, and a new lam reuses the pieces."""
    ops, pts = jittered
    rng = np.random.default_rng(6)
    lam, phi = rng.uniform(1, 2, len(pts)), rng.normal(size=len(pts))
    L = ops.laplacian()
    want = 0.5 * (lam * (L @ phi) + L @ (lam * phi) - phi * (L @ lam))
    got = ops.dissipation(lam) @ phi
    assert _relative(got, want) <= 1e-12
    fresh = sm.Operators(pts, ops.particles.volumes, h=ops.h, delta=ops.delta,
                         coords=ops.coords.name, correction=1).dissipation(lam)
    np.testing.assert_array_equal(ops.dissipation(lam).data, fresh.data)


def test_symmetric_lattice_interpolation_is_shepard():
    """On a ghosted lattice the first moments vanish: linear RKPM values equal Shepard's."""
    case = CASES["cart2d-lattice"]()
    a1 = case.operators(correction=1).interpolation()
    a0 = case.operators(correction=0).interpolation()
    np.testing.assert_allclose(a1.data, a0.data, rtol=1e-12, atol=0)


@pytest.mark.parametrize("laplacian", sm.LAPLACIAN_SCHEMES)
def test_float32_and_blocks(laplacian):
    case = CASES["cyl2d-axis"]()
    names = ["interpolation", "gradient", "curl", "divergence", "laplacian"]
    corr = sm.FirstOrder(laplacian=laplacian)
    big = case.operators(correction=corr).assemble(*names)
    small = case.operators(correction=corr, max_block_pairs=53).assemble(*names)
    single = case.operators(correction=corr, dtype=np.float32).assemble(*names)
    for name in names:
        np.testing.assert_array_equal(big[name].data, small[name].data, err_msg=name)
        assert single[name].dtype == np.float32
        np.testing.assert_allclose(single[name].data, big[name].data, rtol=2e-6,
                                   atol=2e-6 * abs(big[name].data).max(), err_msg=name)


def test_repr_and_registry():
    assert sm.get_correction(1).order == 1
    assert repr(sm.get_correction(1)) == ("FirstOrder(laplacian='least_squares', "
                                          "max_condition=1e+08, on_singular='fallback')")
    with pytest.raises(ValueError, match="on_singular must be 'fallback' or 'raise', got 'x'"):
        sm.FirstOrder(on_singular="x")
    with pytest.raises(ValueError, match=r"max_condition must be a number >= 1, got 0\.5"):
        sm.FirstOrder(max_condition=0.5)
    with pytest.raises(ValueError, match=r"laplacian must be one of \['least_squares', "):
        sm.FirstOrder(laplacian="brookshaw")
