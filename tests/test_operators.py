"""The assembled matrices against the slow pair-by-pair reference, and their invariants."""

from __future__ import annotations

import numpy as np
import pytest
from _reference import evaluate
from cases import CASES, canonical
from scipy import sparse

import sparse_meshfree as sm

RTOL = 1e-12


def _fields(case, seed=0):
    rng = np.random.default_rng(seed)
    n, d = case.points.shape
    return {"f": rng.normal(size=n), "V": rng.normal(size=(n, d)),
            "lam": rng.uniform(0.5, 2.0, size=n), "phi": rng.normal(size=n)}


def _apply_all(ops, fl):
    d = ops.dim
    out = {
        "interpolation": ops.interpolation() @ fl["f"],
        "gradient": sm.split_components(ops.gradient() @ fl["f"], d),
        "divergence": ops.divergence() @ sm.stack_components(fl["V"]),
        "laplacian": ops.laplacian() @ fl["f"],
        "dissipation": ops.dissipation(fl["lam"]) @ fl["phi"],
    }
    if d > 1:
        c = 1 if d == 2 else 3
        out["curl"] = sm.split_components(ops.curl() @ sm.stack_components(fl["V"]), c)
    return out


def _check_against_reference(case, kernel, correction):
    fl = _fields(case)
    ref = evaluate(case.points, case.volumes, case.h, case.delta, case.coords, kernel,
                   correction, case.targets, fl["f"], fl["V"], fl["lam"], fl["phi"])
    got = _apply_all(case.operators(kernel=kernel, correction=correction), fl)
    for name, value in got.items():
        want = ref[name].reshape(value.shape)
        scale = np.abs(want).max()
        err = np.abs(value - want).max()
        assert err <= RTOL * scale, f"{case.name} {kernel} c={correction} {name}: " \
                                    f"max error {err:.3e} vs scale {scale:.3e}"


@pytest.mark.parametrize("correction", [0, None])
def test_matches_reference_cubic(case, correction):
    _check_against_reference(case, "cubic_spline", correction)


@pytest.mark.parametrize("kernel", ["quintic_spline", "wendland_c2"])
@pytest.mark.parametrize("name", ["cart2d-cloud", "cyl1d-lattice", "cyl2d-axis", "cart3d-cloud"])
def test_matches_reference_other_kernels(kernel, name):
    _check_against_reference(CASES[name](), kernel, 0)


def test_canonical_finite_shapes(case):
    ops = case.operators()
    m, n, d = len(case.targets), len(case.points), case.points.shape[1]
    shapes = {"interpolation": (m, n), "gradient": (d * m, n), "divergence": (m, d * n),
              "laplacian": (m, n), "dissipation": (m, n)}
    if d > 1:
        shapes["curl"] = ((1 if d == 2 else 3) * m, d * n)
    mats = ops.assemble(*shapes)
    mats["dissipation"] = ops.dissipation(np.linspace(1.0, 2.0, n))
    for name, a in mats.items():
        assert isinstance(a, sparse.csr_array), name
        assert a.shape == shapes[name], name
        assert canonical(a), name
        assert np.isfinite(a.data).all(), name


def test_constants(case):
    """Derivative operators annihilate constants; interpolation reproduces them."""
    ops = case.operators()
    n, d = case.points.shape
    one = np.ones(n)
    scale = 1.0 / case.h
    assert np.allclose(ops.interpolation() @ one, 1.0, rtol=0, atol=1e-13)
    assert np.abs(ops.gradient() @ one).max() <= 1e-12 * scale
    assert np.abs(ops.laplacian() @ one).max() <= 1e-12 * scale**2
    assert np.abs(ops.dissipation(np.linspace(1, 3, n)) @ one).max() <= 1e-12 * scale**2
    # constant vector fields: every component in Cartesian, the non-radial ones otherwise
    comps = range(d) if case.coords == "cartesian" else range(1, d)
    for a in comps:
        V = np.zeros((n, d))
        V[:, a] = 1.0
        v = sm.stack_components(V)
        assert np.abs(ops.divergence() @ v).max() <= 1e-12 * scale, a
    if d > 1:
        v = sm.stack_components(np.ones((n, d)))
        assert np.abs(ops.curl() @ v).max() <= 1e-12 * scale


def test_dissipation_new_lambda_equals_fresh_assembly(case):
    rng = np.random.default_rng(3)
    n = len(case.points)
    lam1, lam2 = rng.uniform(0.1, 1, n), rng.uniform(1, 5, n)
    ops = case.operators()
    ops.dissipation(lam1)
    reused = ops.dissipation(lam2)
    fresh = case.operators().dissipation(lam2)
    assert np.array_equal(reused.indptr, fresh.indptr)
    assert np.array_equal(reused.indices, fresh.indices)
    np.testing.assert_allclose(reused.data, fresh.data, rtol=0, atol=0)
    # and lambda = 1 is half the Laplacian... twice: (lam_i + lam_j) = 2
    np.testing.assert_allclose(ops.dissipation(1.0).toarray(), ops.laplacian().toarray(),
                               rtol=1e-14, atol=1e-14 * abs(ops.laplacian().data).max())


def test_operators_in_one_pass_equal_separate():
    case = CASES["cyl2d-lattice"]()
    names = ["interpolation", "gradient", "curl", "divergence", "laplacian"]
    together = case.operators().assemble(*names)
    for name in names:
        alone = getattr(case.operators(), name)()
        assert (together[name] != alone).nnz == 0, name


def test_small_blocks_equal_one_block():
    case = CASES["cart3d-lattice"]()
    names = ["interpolation", "gradient", "curl", "divergence", "laplacian"]
    big = case.operators().assemble(*names)
    small = case.operators(max_block_pairs=97).assemble(*names)
    for name in names:
        np.testing.assert_array_equal(big[name].data, small[name].data, err_msg=name)


def test_cache_and_assembled():
    case = CASES["cart2d-cloud"]()
    ops = case.operators()
    assert ops.assembled == ()
    g = ops.gradient()
    assert ops.gradient() is g
    ops.dissipation(1.0)
    assert ops.assembled == ("gradient", "dissipation")


def test_float32():
    case = CASES["cart2d-lattice"]()
    a64 = case.operators().laplacian()
    a32 = case.operators(dtype=np.float32).laplacian()
    assert a32.dtype == np.float32
    np.testing.assert_allclose(a32.data, a64.data, rtol=1e-6, atol=1e-6 * abs(a64.data).max())


def test_lattice_neighbour_counts():
    """delta = 1 in 1D: neighbours i-1, i, i+1 (i +- 2 sit on the support edge)."""
    p = sm.lattice([0.0], [1.0], 0.02, ghost_layers=3)
    ops = sm.Operators.from_particles(p, delta=1.0)
    assert set(ops.pattern.counts.tolist()) == {3}


def test_index_dtype_int32():
    case = CASES["cart2d-lattice"]()
    for a in case.operators().assemble("laplacian", "gradient", "divergence").values():
        assert a.indices.dtype == np.int32 and a.indptr.dtype == np.int32


def test_threaded_dissipation_equals_serial(monkeypatch):
    """The new-lambda product on 1, 2 or 3 threads: the same entries, bit for bit."""
    from sparse_meshfree import _dissipation

    case = CASES["cart3d-lattice"]()
    ops = case.operators()
    lam = np.random.default_rng(5).uniform(0.5, 2.0, len(case.points))
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "1")
    serial = ops.dissipation(lam).data.copy()
    monkeypatch.setattr(_dissipation, "CHUNK_PAIRS", 7)  # many chunks: every thread works
    for threads in ("2", "3"):
        monkeypatch.setenv("SPARSE_MESHFREE_THREADS", threads)
        assert _dissipation.threads() == int(threads)
        np.testing.assert_array_equal(ops.dissipation(lam).data, serial)
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "two")
    with pytest.raises(ValueError, match=r"SPARSE_MESHFREE_THREADS must be a whole number"):
        ops.dissipation(lam)
