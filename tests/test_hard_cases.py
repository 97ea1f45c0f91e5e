"""Hard cases stay numerically stable (issue 8): each test is a row of docs/hard-cases.md.

Coincident and near-coincident particles, targets at and next to the axis (with and
without mirror particles), too few neighbours, irregular and two-scale clouds, volumes
that vary by 100x, length scales 1e-8 and 1e8, float32 input, and what the solvers do
with nonsymmetric, indefinite, singular and non-converging systems. RuntimeWarnings are
errors in this suite (pyproject), so "no warning" is checked everywhere too.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np
import pytest
from _reference import evaluate
from cases import canonical
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree.coordinates import NEAR_AXIS
from sparse_meshfree.correction import FirstOrder
from sparse_meshfree.pairs import COINCIDENCE_TOLERANCE
from sparse_meshfree.paper.analytic import axis_lattice, regular_axis_fields
from sparse_meshfree.solvers import AMGSolver, ConvergenceError, ConvergenceWarning, direct_solve

CORRECTIONS = {"raw": None, "paper": 0, "first": 1,
               "first-FM": FirstOrder(laplacian="renormalised")}
NAMES = ("interpolation", "gradient", "divergence", "laplacian")


def _all_matrices(ops, lam=None):
    """Every operator of ``ops`` (curl in 2D/3D, a dissipation), checked canonical and finite."""
    names = NAMES + (("curl",) if ops.dim > 1 else ())
    mats = dict(ops.assemble(*names))
    mats["dissipation"] = ops.dissipation(1.0 + ops.particles.points[:, 0] ** 2
                                          if lam is None else lam)
    for name, m in mats.items():
        assert isinstance(m, sparse.csr_array) and canonical(m), name
        assert np.isfinite(m.data).all(), f"{name}: non-finite entries"
    return mats


# -- coincident and near-coincident particles ------------------------------------
H2 = 1 / 16


@pytest.fixture(scope="module")
def cloud_2d():
    """A 30 %-jittered 2D lattice with ghost layers (all particles jittered)."""
    p = sm.lattice([0, 0], [1, 1], H2, ghost_layers=4)
    pts = np.array(p.points) + np.random.default_rng(3).uniform(-0.3 * H2, 0.3 * H2,
                                                                 p.points.shape)
    return pts, np.array(p.interior)


def _with_twins(cloud, separation, count=6, seed=5):
    """The cloud with ``count`` interior particles duplicated at ``separation * l``."""
    pts, inside = cloud
    rng = np.random.default_rng(seed)
    pick = rng.choice(np.flatnonzero(inside), count, replace=False)
    step = rng.normal(size=(count, 2))
    step *= separation * 1.5 * H2 / np.linalg.norm(step, axis=1)[:, None]
    return np.vstack([pts, pts[pick] + step]), np.r_[inside, np.ones(count, bool)]


@pytest.mark.parametrize("corr", sorted(CORRECTIONS))
@pytest.mark.parametrize("separation", [0.0, 1e-12, 1e-6, COINCIDENCE_TOLERANCE, 0.1])
def test_near_coincident_pairs_finite_and_bounded(cloud_2d, corr, separation):
    """r_ij = 0 ... 0.1 l: finite entries, within a bounded factor of the cloud's own."""
    ref = sm.Operators(cloud_2d[0], H2**2, h=H2, delta=1.5, targets=cloud_2d[1],
                       correction=CORRECTIONS[corr]).laplacian()
    pts, inside = _with_twins(cloud_2d, separation)
    ops = sm.Operators(pts, H2**2, h=H2, delta=1.5, targets=inside,
                       correction=CORRECTIONS[corr])
    mats = _all_matrices(ops)
    ratio = np.abs(mats["laplacian"].data).max() / np.abs(ref.data).max()
    # the worst case is a separation of COINCIDENCE_TOLERANCE * l (measured 15 for the
    # paper's scheme); without the treatment 1e-12 l gave 1e13 times the cloud's largest entry
    assert ratio < 50, f"largest Laplacian entry {ratio:.3g} times the cloud's own"


@pytest.mark.parametrize("corr", ["raw", "paper"])
def test_near_coincident_weight_fades_to_coincident(cloud_2d, corr):
    """As r_ij -> 0 the Brookshaw weight tends continuously (like r_ij) to the coincident 0."""
    mats = {}
    for s in (0.0, 1e-9, 1e-8):
        pts, inside = _with_twins(cloud_2d, s)
        mats[s] = sm.Operators(pts, H2**2, h=H2, delta=1.5, targets=inside,
                               correction=CORRECTIONS[corr]).laplacian()
    scale = np.abs(mats[0.0].data).max()
    diff = {s: np.abs((mats[s] - mats[0.0]).data).max() / scale for s in (1e-9, 1e-8)}
    # the Shepard term r . grad S / max(r^2, cut^2) fades like r / cut (the raw one like r^2)
    assert diff[1e-9] <= 50 * 1e-9 / COINCIDENCE_TOLERANCE, diff
    assert diff[1e-8] >= 5 * diff[1e-9] or diff[1e-8] < 1e-12, diff


@pytest.mark.parametrize("corr", [None, 0])
def test_pairs_beyond_the_tolerance_follow_eq8(corr):
    """A pair just beyond COINCIDENCE_TOLERANCE * l: the matrices are Eqs. 4-9 to 1e-12."""
    rng = np.random.default_rng(2)
    h, delta = 0.1, 1.5
    pts = rng.uniform(0, 1, (40, 2))
    pts[1] = pts[0] + [2.0 * COINCIDENCE_TOLERANCE * delta * h, 0.0]
    vol = rng.uniform(0.5, 1.5, 40) * h * h
    f, lam, phi = rng.normal(size=40), rng.uniform(0.5, 2, 40), rng.normal(size=40)
    V = rng.normal(size=(40, 2))
    tg = np.arange(40)
    ref = evaluate(pts, vol, h, delta, "cartesian", "cubic_spline", corr, tg, f, V, lam, phi)
    ops = sm.Operators(pts, vol, h=h, delta=delta, correction=corr)
    for name, got in (("laplacian", ops.laplacian() @ f),
                      ("dissipation", ops.dissipation(lam) @ phi)):
        scale = np.abs(ref[name]).max()
        assert np.abs(got - ref[name]).max() <= 1e-12 * scale, name


def test_near_coincident_matrix_solves():
    """Dirichlet Poisson with six near-duplicates at 1e-10 l: AMG converges, same error.

    Without the treatment this system had a mixed-sign diagonal and 1e10-times entries,
    GMRES did not converge in 200 iterations and the error was 500 times larger.
    """
    h = 1 / 24
    p = sm.lattice([0, 0], [1, 1], h, ghost_layers=4)
    rng = np.random.default_rng(3)
    base = np.array(p.points) + rng.uniform(-0.3 * h, 0.3 * h, p.points.shape)

    def error(pts, inside):
        u = np.sin(np.pi * pts[:, 0]) * np.sin(2 * np.pi * pts[:, 1])
        lap = sm.Operators(pts, h * h, h=h, delta=1.5, targets=inside).laplacian()
        t, g = np.flatnonzero(inside), np.flatnonzero(~inside)
        a = sparse.csr_array(-lap[:, t])
        b = 5 * np.pi**2 * u[t] + lap[:, g] @ u[g]
        x, rep = AMGSolver(a).solve(b, tol=1e-8, maxiter=60)
        assert rep.converged and rep.iterations <= 20, rep
        return np.abs(x - u[t]).mean()

    plain = error(base, np.array(p.interior))
    pick = rng.choice(np.flatnonzero(p.interior), 6, replace=False)
    twins = base[pick] + 1e-10 * 1.5 * h * np.array([0.6, 0.8])
    twinned = error(np.vstack([base, twins]), np.r_[p.interior, np.ones(6, bool)])
    assert twinned <= 1.1 * plain, (twinned, plain)


# -- the axis ----------------------------------------------------------------------
AXIS_SYSTEMS = [("cylindrical", 1), ("cylindrical", 2), ("spherical", 1)]


@pytest.mark.parametrize("coords, dim", AXIS_SYSTEMS)
@pytest.mark.parametrize("corr", [0, 1])
@pytest.mark.parametrize("mirrors", [True, False], ids=["mirrors", "no-mirrors"])
def test_axis_limit_is_continuous(coords, dim, corr, mirrors):
    """Targets at r = 1e-12 h and 1e-8 h get the r = 0 limit form: finite, no 1e24 factors.

    Before the fix the paper's divergence weights (r_j / r_i)^k reached 1e24 at
    r = 1e-12 h (spherical) and the divergence error 3e24. The matrices move
    continuously with the shift: like ``shift / h``, except for the cylindrical
    Laplacian weight ``(r_j / r_i)^(1/2)`` of Eq. 11, which moves like
    ``(shift / h)^(1/2)`` where ``r_j`` is the (shifted) axis particle.
    """
    h = 0.05
    mats = {}
    for shift in (0.0, 1e-12 * h, 1e-8 * h):
        pts, inside = axis_lattice(dim, h, shift, mirrors, 1.5)
        ops = sm.Operators(pts, h**dim, h=h, delta=1.5, coords=coords, targets=inside,
                           correction=corr)
        mats[shift] = _all_matrices(ops, lam=1.0 + pts[:, 0] ** 2)
    for shift in (1e-12 * h, 1e-8 * h):
        tol = max(1e-6, 10 * np.sqrt(shift / h) if coords == "cylindrical" else 0.0)
        for name, m in mats[shift].items():
            ref = mats[0.0][name]
            assert np.abs((m - ref).data).max() <= tol * np.abs(ref.data).max(), name


@pytest.mark.parametrize("coords, dim", AXIS_SYSTEMS)
@pytest.mark.parametrize("mirrors", [True, False], ids=["mirrors", "no-mirrors"])
def test_axis_second_order_correction1(coords, dim, mirrors):
    """correction=1 at r = 0: div and Laplacian errors of regular fields fall at order 2."""
    k = {"cylindrical": 1, "spherical": 2}[coords]
    errors = []
    for h in (0.04, 0.02):
        pts, inside = axis_lattice(dim, h, 0.0, mirrors, 1.5)
        ops = sm.Operators(pts, h**dim, h=h, delta=1.5, coords=coords, targets=inside,
                           correction=1)
        f, lap, v, div = regular_axis_fields(pts, k)
        t = ops.targets
        axis = pts[t, 0] == 0.0
        errors.append([np.abs(ops.laplacian() @ f - lap[t])[axis].max(),
                       np.abs(ops.divergence() @ v.T.ravel() - div[t])[axis].max()])
    rates = np.log2(np.array(errors[0]) / np.array(errors[1]))
    assert (rates > 1.9).all(), f"observed orders (Laplacian, divergence) {rates}"


@pytest.mark.parametrize("coords", ["cylindrical", "spherical"])
def test_axis_second_order_paper_with_mirrors(coords):
    """The paper's scheme on the axis (limit form), 1D with mirrors at delta = 1: order 2."""
    k = {"cylindrical": 1, "spherical": 2}[coords]
    errors = []
    for h in (0.04, 0.02):
        pts, inside = axis_lattice(1, h, 0.0, True, 1.0)
        ops = sm.Operators(pts, h, h=h, delta=1.0, coords=coords, targets=inside)
        f, lap, v, div = regular_axis_fields(pts, k)
        t = ops.targets
        axis = pts[t, 0] == 0.0
        errors.append([abs((ops.laplacian() @ f - lap[t])[axis][0]),
                       abs((ops.divergence() @ v.T.ravel() - div[t])[axis][0])])
    rates = np.log2(np.array(errors[0]) / np.array(errors[1]))
    assert (rates > 1.9).all(), f"observed orders (Laplacian, divergence) {rates}"


@pytest.mark.parametrize("corr, warned", [(0, True), (None, True), (1, False)])
def test_next_to_axis_warns_for_eq11(caplog, corr, warned):
    """0 < r < NEAR_AXIS * l with Eq. 11: a logged warning (errors grow like (l / r)^k)."""
    h = 0.05
    pts, inside = axis_lattice(1, h, 1e-4 * h, True, 1.5)
    with caplog.at_level(logging.WARNING, logger="sparse_meshfree.operators"):
        sm.Operators(pts, h, h=h, delta=1.5, coords="spherical", targets=inside,
                     correction=corr)
    hits = [r for r in caplog.records if "next to the axis" in r.getMessage()]
    assert bool(hits) == warned
    if warned:
        assert f"0 < r < {NEAR_AXIS:g} l" in hits[0].getMessage()


def test_lattice_axis_does_not_warn(caplog):
    """The paper's cell-centred lattices (first particle at h / 2) are not 'next to the axis'."""
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 0.05, ghost_layers=4, coords="cylindrical")
    with caplog.at_level(logging.WARNING):
        sm.Operators.from_particles(p, delta=3.0)
    assert not [r for r in caplog.records if "next to the axis" in r.getMessage()]


# -- too few neighbours --------------------------------------------------------------
def _few_neighbour_clouds():
    t = np.linspace(0, 1, 11)
    xx, yy = np.meshgrid(t, t)
    rng = np.random.default_rng(0)
    isolated = rng.uniform(0, 1, (40, 2))
    isolated[0] = [5.0, 5.0]
    square = np.array(sm.lattice([0, 0], [1, 1], 0.1).points)
    return {
        "self-only (delta 0.3)": (square, 0.3, "cartesian"),
        "4 neighbours (delta 0.6)": (square, 0.6, "cartesian"),
        "isolated particle": (isolated, 1.5, "cartesian"),
        "single particle": (np.array([[0.3, 0.4]]), 1.5, "cartesian"),
        "collinear 2D": (np.c_[t, 2 * t + 0.1], 1.5, "cartesian"),
        "coplanar 3D": (np.c_[xx.ravel(), yy.ravel(), 0.3 * xx.ravel() - 0.2 * yy.ravel()],
                        1.5, "cartesian"),
        "r-z line at fixed r": (np.c_[0.3 + 0 * t, t], 1.5, "cylindrical"),
        "isolated on the axis": (np.array([[0.0], [3.0], [3.05]]), 1.0, "spherical"),
    }


FEW = _few_neighbour_clouds()


@pytest.mark.parametrize("name", sorted(FEW))
@pytest.mark.parametrize("corr", ["raw", "paper", "first"])
def test_too_few_neighbours(name, corr):
    """Finite everywhere; Shepard never singular; correction=1 falls back and says where."""
    pts, delta, coords = FEW[name]
    correction = CORRECTIONS[corr]
    ops = sm.Operators(pts, 0.01, h=0.1, delta=delta, coords=coords, correction=correction)
    mats = _all_matrices(ops)
    rows = lambda m: np.add.reduceat(m.data, m.indptr[:-1]) if m.nnz else np.zeros(0)  # noqa: E731
    if correction is not None:  # constants: reproduced, and annihilated by the derivatives
        assert np.allclose(rows(mats["interpolation"]), 1.0, rtol=0, atol=1e-12)
        g = mats["gradient"]
        assert np.abs(g @ np.ones(g.shape[1])).max() <= 1e-10 * max(np.abs(g.data).max(), 1)
    lap = mats["laplacian"]
    assert np.abs(lap @ np.ones(lap.shape[1])).max() <= 1e-10 * max(np.abs(lap.data).max(), 1)
    if corr == "first":
        diag = ops.diagnostics()
        degenerate = name.startswith(("self-only", "single", "collinear", "coplanar", "r-z"))
        assert diag.fallback["gradient"].any() == degenerate or name.startswith("isolated")
        for op in ("interpolation", "gradient", "laplacian"):
            assert np.isfinite(diag.residual[op]).all()


def test_too_few_neighbours_raise_policy():
    """FirstOrder(on_singular='raise'): a ValueError naming the particle and its neighbours."""
    pts, delta, _ = FEW["collinear 2D"]
    ops = sm.Operators(pts, 0.01, h=0.1, delta=delta,
                       correction=FirstOrder(on_singular="raise"))
    with pytest.raises(ValueError, match=r"target 0 \(particle 0, \d+ neighbours incl\. itself\)"):
        ops.gradient()


# -- irregular and clustered clouds, volumes ------------------------------------------
def _irregular_clouds():
    rng = np.random.default_rng(7)
    h = 1 / 16
    jit = sm.jittered_lattice([0, 0], [1, 1], h, 0.45, seed=1)
    coarse = np.array(sm.lattice([0, 0], [1, 1], h).points)
    fine = np.array(sm.lattice([0.25, 0.25], [0.75, 0.75], h / 4).points)
    keep = ~((coarse > 0.25) & (coarse < 0.75)).all(axis=1)
    two_scale = np.vstack([coarse[keep], fine])
    lat = np.array(sm.lattice([0, 0], [1, 1], h).points)
    vol = h * h * 10.0 ** rng.uniform(-1, 1, len(lat))  # 100x between extremes
    return {
        "jitter 45 %": (np.array(jit.points), None, h),
        "two-scale (h and h/4)": (two_scale, None, h),
        "volumes 0.1-10 h^2": (lat, vol, h),
    }


IRREGULAR = _irregular_clouds()


@pytest.mark.parametrize("name", sorted(IRREGULAR))
@pytest.mark.parametrize("corr", ["paper", "first"])
def test_irregular_clouds(name, corr):
    """Finite, constants annihilated; correction=1 exact for linear fields and quadratics."""
    pts, vol, h = IRREGULAR[name]
    ops = sm.Operators(pts, vol, h=h, delta=1.5, correction=CORRECTIONS[corr])
    mats = _all_matrices(ops)
    ones = np.ones(len(pts))
    for op in ("gradient", "laplacian"):
        m = mats[op]
        assert np.abs(m @ ones).max() <= 1e-10 * np.abs(m.data).max(), op
    if corr == "first":
        x, y = pts.T
        grad = sm.split_components(mats["gradient"] @ (2 * x - 3 * y + 1), 2)
        assert np.abs(grad - [2.0, -3.0]).max() < 1e-9
        lap = mats["laplacian"] @ (x * x + x * y - 2 * y * y)
        assert np.abs(lap - (2.0 - 4.0)).max() < 1e-7


def test_two_scale_support_from_the_fine_spacing():
    """Support from the fine h: the coarse particles have too few neighbours, still finite."""
    pts, _, h = IRREGULAR["two-scale (h and h/4)"]
    ops = sm.Operators(pts, None, h=h / 4, delta=1.5, correction=1)
    _all_matrices(ops)
    diag = ops.diagnostics()
    assert diag.fallback["gradient"].any() and not diag.fallback["gradient"].all()


# -- scale and precision ---------------------------------------------------------------
def _scaled_errors(scale, corr, coords, pdtype=np.float64, dtype=np.float64, h0=1 / 16):
    """Relative errors of gradient, Laplacian and interpolation at length scale ``scale``."""
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], h0, ghost_layers=4, coords=coords)
    pts0 = np.array(p.points) + np.random.default_rng(0).uniform(-0.3 * h0, 0.3 * h0,
                                                                 p.points.shape)
    if coords != "cartesian":
        pts0[p.interior, 0] = np.abs(pts0[p.interior, 0])
    pts = (pts0 * scale).astype(pdtype)
    ops = sm.Operators(pts, None, h=h0 * scale, delta=1.5, coords=coords,
                       targets=p.interior, correction=corr, dtype=dtype)
    x, y = np.asarray(pts, dtype=float).T / scale
    f = np.cos(2 * x) * np.cos(3 * y)
    gx = -2 * np.sin(2 * x) * np.cos(3 * y)
    lap = -13 * f + (gx / x if coords != "cartesian" else 0)
    t = p.interior
    grad = sm.split_components(ops.gradient() @ f, 2)[:, 0] * scale
    return np.array([np.abs(grad - gx[t]).mean() / np.abs(gx[t]).max(),
                     np.abs(ops.laplacian() @ f * scale**2 - lap[t]).mean() / np.abs(lap[t]).max(),
                     np.abs(ops.interpolation() @ f - f[t]).mean()])


@pytest.mark.parametrize("coords", ["cartesian", "cylindrical"])
@pytest.mark.parametrize("corr", [0, 1])
def test_scale_invariance(coords, corr):
    """The same jittered problem at 1e-8 and 1e8 in length: the same relative errors."""
    base = _scaled_errors(1.0, corr, coords)
    for scale in (1e-8, 1e8):
        got = _scaled_errors(scale, corr, coords)
        assert np.allclose(got, base, rtol=1e-9, atol=0), (scale, got / base - 1)


@pytest.mark.parametrize("corr", [0, 1])
def test_float32_input(corr):
    """float32 points and volumes: the operators of their float64 values, same accuracy."""
    h = 0.01
    p = sm.lattice([0.0, 0.0], [0.3, 0.2], h, ghost_layers=4)
    pts32 = np.array(p.points, dtype=np.float32)
    vol32 = np.full(p.n, h * h, dtype=np.float32)
    a = sm.Operators(pts32, vol32, h=h, delta=1.5, targets=p.interior, correction=corr)
    b = sm.Operators(pts32.astype(float), vol32.astype(float), h=h, delta=1.5,
                     targets=p.interior, correction=corr)
    for name in ("gradient", "laplacian"):
        ma, mb = a.assemble(name)[name], b.assemble(name)[name]
        assert ma.dtype == np.float64 and (ma != mb).nnz == 0, name
    f = np.sin(3 * p.points[:, 0]) * np.cos(2 * p.points[:, 1])
    lap = -13 * f[p.interior]
    c = sm.Operators(p.points, h * h, h=h, delta=1.5, targets=p.interior, correction=corr)
    err32 = np.abs(a.laplacian() @ f - lap).mean()
    err64 = np.abs(c.laplacian() @ f - lap).mean()
    assert np.isfinite(err32) and err32 <= 2 * err64 + 1e-3, (err32, err64)


def test_float32_matrices_match_float64():
    """dtype=float32: the float64 entries rounded once."""
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 0.05, ghost_layers=4)
    a, b = (sm.Operators.from_particles(p, delta=1.5, dtype=dt).laplacian()
            for dt in (np.float32, np.float64))
    assert a.dtype == np.float32 and np.array_equal(a.data, b.data.astype(np.float32))


@pytest.mark.parametrize("kw, match", [
    ({"h": 1e-100}, r"h=1e-100 with delta=1.5: the smoothing length l = 1.5e-100 is outside"),
    ({"h": 1e100}, r"h=1e\+100 with delta=1.5: the smoothing length"),
    ({"scale": 1e200}, r"points: coordinates up to 9.\d+e\+199 overflow the squared"),
])
def test_unrepresentable_scales_are_errors(kw, match):
    """Scales where float64 kernel factors would overflow: a ValueError, not Inf/NaN entries."""
    pts = np.random.default_rng(0).uniform(0, 1, (20, 2)) * kw.get("scale", 1.0)
    with pytest.raises(ValueError, match=match):
        sm.Operators(pts, 1.0, h=kw.get("h", 0.1), delta=1.5).laplacian()


def test_float32_overflow_is_an_error():
    """Entries beyond the float32 range: a ValueError naming the entry, no RuntimeWarning."""
    s = 1e-25
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 8, ghost_layers=4)
    ops = sm.Operators(np.array(p.points) * s, (s / 8) ** 2, h=s / 8, delta=1.5,
                       targets=p.interior, dtype=np.float32)
    with pytest.raises(ValueError, match=r"laplacian: entry \(0, \d+\) is inf .* float32"):
        ops.laplacian()
    assert ops.assemble("interpolation")["interpolation"].dtype == np.float32


def test_dissipation_overflow_is_an_error():
    """A lam that overflows the product: a ValueError naming lam."""
    p = sm.lattice([0.0], [1.0], 0.1, ghost_layers=3)
    ops = sm.Operators.from_particles(p, delta=1.0)
    with pytest.raises(ValueError, match=r"lam: the dissipation overflows float64"):
        ops.dissipation(1e308)


def test_dissipation_near_the_range_is_not_an_error():
    """A lam whose a-priori bound exceeds the range but whose entries do not overflow."""
    p = sm.lattice([0.0], [1.0], 0.1, ghost_layers=3)
    ops = sm.Operators.from_particles(p, delta=1.0)
    lap = ops.laplacian()
    lam = 2e305
    assert lam * np.abs(lap.data).max() * np.diff(lap.indptr).max() > 0.5 * np.finfo(float).max
    d = ops.dissipation(lam)
    assert np.isfinite(d.data).all()
    np.testing.assert_allclose(d.toarray(), lam * lap.toarray(), rtol=1e-13)


# -- solves ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dirichlet_2d():
    """-Laplacian on a 2D lattice with Dirichlet ghosts, and a right-hand side."""
    p = sm.lattice([0, 0], [1, 1], 1 / 16, ghost_layers=3)
    cmap = sm.BoundaryConditions(p).dirichlet(0.0).column_map()
    a, b = cmap.reduce(-sm.Operators.from_particles(p, delta=1.52).laplacian(),
                       np.ones(int(p.interior.sum())))
    return sparse.csr_array(a), b


def test_nonsymmetric_detected(radial_system):
    """A radial (nonsymmetric) system: detected, nonsymmetric AMG + flexible GMRES."""
    solver = AMGSolver(radial_system.matrix)
    assert not solver.properties.symmetric and solver.method == "gmres"
    _, rep = solver.solve(radial_system.rhs, tol=1e-8)
    assert rep.converged and rep.method == "fgmres+sa-nonsymmetric"


def test_mildly_indefinite_switches_to_gmres(dirichlet_2d, caplog):
    """Symmetric, positive diagonal, but indefinite (shift past the smallest eigenvalue).

    CG breaks down (p.Ap < 0); 'auto' continues with flexible GMRES on the same
    hierarchy and converges to the direct solution; the report says what happened.
    """
    a, b = dirichlet_2d
    m = sparse.csr_array(a - 25.0 * sparse.eye_array(a.shape[0]))
    with caplog.at_level(logging.WARNING, logger="sparse_meshfree.solvers.amg"):
        x, rep = AMGSolver(m).solve(b, tol=1e-10)
    assert rep.converged and rep.method == "fgmres+sa"
    assert "not positive definite, continued with flexible GMRES" in rep.message
    assert any("CG broke down" in r.getMessage() for r in caplog.records)
    xd, _ = direct_solve(m, b)
    assert np.linalg.norm(x - xd) <= 1e-8 * np.linalg.norm(xd)


def test_strongly_indefinite_says_so(dirichlet_2d):
    """Far from definite: no convergence, and the message says why and what to use."""
    a, b = dirichlet_2d
    m = sparse.csr_array(a - 300.0 * sparse.eye_array(a.shape[0]))
    with pytest.warns(ConvergenceWarning, match=r"not positive definite.*method='direct'"):
        _, rep = AMGSolver(m).solve(b, maxiter=30)
    assert not rep.converged
    with pytest.raises(ConvergenceError, match=r"CG broke down after 0 iterations"):
        AMGSolver(m, method="cg").solve(b, on_failure="raise")


def test_non_convergence_says_so(dirichlet_2d):
    """maxiter too small: converged=False, a ConvergenceWarning naming residual and maxiter."""
    a, b = dirichlet_2d
    with pytest.warns(ConvergenceWarning, match=r"did not converge: relative residual .* "
                                                r"after 1 iterations \(maxiter 1\)"):
        _, rep = AMGSolver(a).solve(b, tol=1e-14, maxiter=1)
    assert not rep.converged and "NOT CONVERGED" in str(rep)
    with pytest.raises(ConvergenceError) as info:
        AMGSolver(a).solve(b, tol=1e-14, maxiter=1, on_failure="raise")
    assert info.value.report.iterations == 1


@pytest.mark.parametrize("make, match", [
    (lambda a: sparse.csr_array(a.multiply(np.r_[0.0, np.ones(a.shape[0] - 1)][:, None])),
     r"matrix is singular: 1 of its \d+ rows are zero \(first: row 0\)"),
    (lambda a: sparse.csr_array(a - sparse.diags_array(a.diagonal())),
     r"zero diagonal entries \(first: row 0\).*method='direct'"),
    (lambda a: sparse.csr_array(a - sparse.diags_array(np.asarray(a.sum(axis=1)).ravel())),
     r"matrix is singular: every row of one of its 1 connected components sums to zero"),
])
def test_unsolvable_matrices_are_errors(dirichlet_2d, make, match):
    """Zero rows, zero diagonal, constants in the null space: a clear ValueError up front."""
    with pytest.raises(ValueError, match=match):
        AMGSolver(make(dirichlet_2d[0]))


def test_pure_neumann_is_singular():
    """Mirror ghosts on every face (no Dirichlet part): detected as singular, not iterated."""
    p = sm.lattice([0.0], [1.0], 0.05, ghost_layers=3)
    cmap = sm.BoundaryConditions(p).neumann(0, 0.0).neumann(0, 1.0).column_map()
    a, _ = cmap.reduce(-sm.Operators.from_particles(p, delta=1.0).laplacian(), np.ones(20))
    with pytest.raises(ValueError, match=r"constants there are in its null space"):
        AMGSolver(a)


def test_zero_conductivity_heat():
    """lambda = 0: a zero dissipation matrix, a ValueError (was a ZeroDivisionError in pyamg)."""
    p = sm.lattice([0.0], [1.0], 0.1, ghost_layers=3)
    cmap = sm.BoundaryConditions(p).dirichlet(0.0).column_map()
    a, _ = cmap.reduce(-sm.Operators.from_particles(p, delta=1.0).dissipation(0.0),
                       np.ones(10))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"rows are zero.*zero conductivity"):
            AMGSolver(a)


@pytest.mark.parametrize("spread", [1e-30, 1e9])
def test_cell_search_with_extent_far_beyond_the_support(spread):
    """A support tiny against the cloud's extent (delta 1e-30, or two clusters 1e9 apart in
    3D): the cell list (cells capped at 2^20 per axis in 3D) finds the k-d tree's pattern,
    no int64 overflow."""
    rng = np.random.default_rng(6)
    pts = rng.uniform(0, 1, (60, 3))
    delta = 1.5
    if spread > 1:
        pts[30:] += spread
    else:
        delta = spread
    cells = sm.Operators(pts, 1 / 60, h=0.25, delta=delta, search="cells")
    tree = sm.Operators(pts, 1 / 60, h=0.25, delta=delta, search="kdtree")
    assert np.array_equal(cells.pattern.indptr, tree.pattern.indptr)
    assert np.array_equal(cells.pattern.indices, tree.pattern.indices)
    _all_matrices(cells)


def test_guard_constants_are_read_at_assembly_time(monkeypatch):
    """tools/hard_cases_report.py switches the guards off through the module constants."""
    from sparse_meshfree import pairs

    p = sm.lattice([0, 0], [1, 1], 1 / 8, ghost_layers=3)
    pts = np.array(p.points)
    pts[0] = pts[1] + [1e-12 * 1.5 / 8, 0.0]  # a near-duplicate of particle 1

    def largest():
        ops = sm.Operators(pts, p.volumes, h=1 / 8, delta=1.5, targets=np.arange(len(pts)))
        return float(np.abs(ops.laplacian().data).max())

    guarded = largest()
    monkeypatch.setattr(pairs, "COINCIDENCE_TOLERANCE", 1e-140)
    assert largest() > 1e6 * guarded
