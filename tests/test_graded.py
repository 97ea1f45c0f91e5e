"""A per-particle smoothing length: ``Operators(h=(N,) array)``, the gather support.

* A constant array gives the scalar's matrices bit for bit, for every operator, every
  coordinate system and corrections 0, 1 and 3, both through ``Operators`` and through
  the compiled per-particle path itself (``assembly.run_pass`` with an ``(N,)`` length).
* The per-row search radii give the k-d tree's pattern.
* On a 4x-graded cloud, every full-degree row of ``correction=3`` is exact for cubics
  (gradient) and quartics (Laplacian), and a varying ``h`` needs a small fraction of the
  neighbours that the largest spacing would.
"""

from __future__ import annotations

import numpy as np
import pytest
from cases import CASES
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree import assembly
from sparse_meshfree.neighbours import find_neighbours

NAMES = ("interpolation", "gradient", "curl", "divergence", "laplacian")
CASE_NAMES = ["cart1d-cloud", "cart2d-cloud", "cart3d-cloud", "cyl1d-axis", "cyl2d-axis",
              "sph1d-axis", "cart2d-lattice", "cyl2d-lattice"]


def _names(dim):
    return [n for n in NAMES if n != "curl" or dim > 1]


def _same(a, b):
    return (a.shape == b.shape and np.array_equal(a.indptr, b.indptr)
            and np.array_equal(a.indices, b.indices)
            and a.data.tobytes() == b.data.tobytes())


@pytest.mark.parametrize("correction", [0, 1, 3])
@pytest.mark.parametrize("case_name", CASE_NAMES)
def test_constant_array_is_the_scalar(case_name, correction):
    case = CASES[case_name]()
    n, d = case.points.shape
    kw = dict(delta=case.delta, coords=case.coords, targets=case.targets, correction=correction)
    scalar = sm.Operators(case.points, case.volumes, h=case.h, **kw)
    array = sm.Operators(case.points, case.volumes, h=np.full(n, case.h), **kw)
    names = _names(d)
    want = scalar.assemble(*names)
    got = array.assemble(*names)
    lam = np.linspace(1.0, 2.0, n)
    want["dissipation"] = scalar.dissipation(lam)
    got["dissipation"] = array.dissipation(lam)
    for name in want:
        assert _same(got[name], want[name]), name
    # the compiled per-particle path itself: an (N,) smoothing length of one value
    l = case.delta * case.h
    pattern = scalar.pattern
    for corr in (sm.correction.get_correction(correction),):
        ref = assembly.assemble(pattern, case.points, case.volumes, scalar.kernel, l, corr,
                                scalar.coords, names)
        per = assembly.assemble(pattern, case.points, case.volumes, scalar.kernel,
                                np.full(n, l), corr, scalar.coords, names)
        for name in names:
            assert _same(per[name], ref[name]), f"run_pass {name}"


def _graded(h0=1 / 40, jitter=0.2, seed=3):
    """A cloud in the unit square whose spacing grows 4x along x: ``s = h0 (1 + 3 x)``."""
    rng = np.random.default_rng(seed)
    xs = [0.0]
    while xs[-1] < 1.0:
        xs.append(xs[-1] + h0 * (1.0 + 3.0 * xs[-1]))
    cols = []
    for x in xs:
        s = h0 * (1.0 + 3.0 * x)
        y = np.arange(0.0, 1.0 + 1e-12, s)
        cols.append(np.column_stack([np.full(len(y), x), y, np.full(len(y), s)]))
    a = np.vstack(cols)
    pts, s = a[:, :2], a[:, 2]
    pts = pts + rng.uniform(-jitter, jitter, pts.shape) * s[:, None]
    return pts, s


def test_per_row_radius_search_is_the_kdtree():
    pts, s = _graded()
    radius = 3.5 * s
    cells = find_neighbours(pts, np.arange(len(pts)), radius, method="cells")
    tree = find_neighbours(pts, np.arange(len(pts)), radius, method="kdtree")
    assert np.array_equal(cells.indptr, tree.indptr)
    assert np.array_equal(cells.indices, tree.indices)
    r = np.linalg.norm(pts[cells.indices] - pts[np.repeat(cells.targets, cells.counts)], axis=1)
    assert (r < np.repeat(radius, cells.counts)).all()


def test_graded_cloud_full_degree_rows_are_exact():
    pts, s = _graded()
    ops = sm.Operators(pts, s**2, h=s, delta=1.75, correction=3)
    x, y = pts[:, 0], pts[:, 1]
    cubic = x**3 - 2 * x * y**2 + y**3
    grad = ops.apply("gradient", cubic)
    want = np.column_stack([3 * x**2 - 2 * y**2, -4 * x * y + 3 * y**2])
    quartic = x**4 + x**2 * y**2 - y**4
    lap = ops.laplacian() @ quartic
    want_lap = 12 * x**2 + 2 * y**2 + 2 * x**2 - 12 * y**2
    degree = ops.diagnostics().degree
    full_g = degree["gradient"] == 3
    full_l = degree["laplacian"] == 4
    assert full_g.mean() > 0.9 and full_l.mean() > 0.5, (full_g.mean(), full_l.mean())
    np.testing.assert_allclose(grad[full_g], want[full_g], rtol=0, atol=1e-8)
    np.testing.assert_allclose(lap[full_l], want_lap[full_l], rtol=0, atol=1e-6)
    # the support follows the local spacing: far fewer pairs than one h = max(s) everywhere
    counts = np.diff(ops.laplacian().indptr)
    big = sm.Operators(pts, s**2, h=float(s.max()), delta=1.75, correction=3)
    assert np.median(counts) < 0.3 * np.median(np.diff(big.laplacian().indptr))


def test_bad_per_particle_h_is_refused():
    pts, s = _graded()
    with pytest.raises(ValueError, match=r"h must be positive, got h\[3\] = -1.0"):
        bad = s.copy()
        bad[3] = -1.0
        sm.Operators(pts, s**2, h=bad, delta=1.5)
    with pytest.raises(ValueError, match="h must have shape"):
        sm.Operators(pts, s**2, h=s[:-1], delta=1.5)


def test_from_particles_takes_the_array():
    pts, s = _graded()
    p = sm.Particles(pts, s**2)
    ops = sm.Operators.from_particles(p, delta=1.5, h=s, targets=None)
    assert ops.smoothing_length.shape == (len(pts),)
    assert isinstance(ops.laplacian(), sparse.csr_array)
    assert "values from" in repr(ops)


def test_graded_study_beats_rbf_fd():
    """issue 22's graded checks at a small size: full degree inside, few neighbours, and
    the errors of treverhines-rbf's phs3 + quartic with as many neighbours (its package
    from the bench extra)."""
    pytest.importorskip("rbf.pde.fd")
    from sparse_meshfree.bench.graded import study

    r = study(1 / 48, repeat=1)
    assert r["deep rows at full degree"] == 1.0, r
    assert r["nnz median"] <= 60 and r["nnz max"] <= 3 * r["nnz median"], r
    assert r["laplacian error ours"] <= 0.5 * r["laplacian error rbf-fd"], r
    assert r["poisson max error ours"] <= r["poisson max error rbf-fd"], r
    assert r["default solve converged"], r
