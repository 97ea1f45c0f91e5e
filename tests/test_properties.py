"""Property tests over random clouds (hypothesis, derandomized): invariants of every matrix.

The clouds are drawn by hypothesis (sizes, dimension, coordinate system, support, kernel,
correction, volumes varying 25x, exactly and nearly coincident duplicates, particles on
the axis), their coordinates by a numpy generator seeded from a drawn integer. Checked:
canonical, finite CSR of the documented shapes; constants reproduced and annihilated;
the matrices permute with the particles (``P A P^T``); translation invariance in
Cartesian coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from cases import canonical
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree.registry import OPERATOR_NAMES, curl_components

SETTINGS = settings(derandomize=True, max_examples=200, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

SYSTEMS = [("cartesian", 1), ("cartesian", 2), ("cartesian", 3), ("cylindrical", 1),
           ("cylindrical", 2), ("spherical", 1)]


@dataclass
class Cloud:
    """A drawn particle set and its operator parameters."""

    points: np.ndarray
    volumes: np.ndarray
    h: float
    delta: float
    coords: str
    kernel: str
    correction: int | None

    @property
    def dim(self) -> int:
        return self.points.shape[1]

    def operators(self, points=None, volumes=None) -> sm.Operators:
        return sm.Operators(self.points if points is None else points,
                            self.volumes if volumes is None else volumes, h=self.h,
                            delta=self.delta, coords=self.coords, kernel=self.kernel,
                            correction=self.correction)


@st.composite
def clouds(draw, systems=tuple(SYSTEMS), corrections=(None, 0, 1)):
    coords, dim = draw(st.sampled_from(systems))
    n = draw(st.integers(4, 36))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    h = n ** (-1.0 / dim)
    pts = rng.uniform(0.0, 1.0, (n, dim))
    k = draw(st.integers(0, 3))  # duplicates: exactly (r = 0) or nearly coincident
    if k:
        src = rng.choice(n, k)
        offset = draw(st.sampled_from([0.0, 1e-12, 1e-7])) * h
        pts = np.vstack([pts, pts[src] + offset * rng.normal(size=(k, dim))])
    if coords != "cartesian":
        pts[:, 0] = np.abs(pts[:, 0])
        if draw(st.booleans()):
            pts[0, 0] = 0.0  # a particle on the axis
    vol = rng.uniform(0.2, 5.0, len(pts)) * h**dim
    return Cloud(pts, vol, h, draw(st.floats(0.6, 2.5)), coords,
                 draw(st.sampled_from(["cubic_spline", "quintic_spline", "wendland_c2"])),
                 draw(st.sampled_from(corrections)))


def _assemble_all(ops, lam=None):
    """Every operator; the dissipation with ``lam`` (default ``1 + xi_1^2``)."""
    names = [n for n in OPERATOR_NAMES if n != "dissipation" and (n != "curl" or ops.dim > 1)]
    mats = dict(ops.assemble(*names))
    mats["dissipation"] = ops.dissipation(1.0 + ops.particles.points[:, 0] ** 2
                                          if lam is None else lam)
    return mats


@SETTINGS
@given(clouds())
def test_canonical_finite_csr(cloud):
    """Every operator: a canonical csr_array of the documented shape, finite, int32 indices."""
    ops = cloud.operators()
    for name, m in _assemble_all(ops).items():
        assert isinstance(m, sparse.csr_array), name
        assert m.shape == ops.expected_shape(name), name
        assert m.has_canonical_format and canonical(m), name
        assert m.indices.dtype == np.int32 and m.indptr.dtype == np.int32, name
        assert np.isfinite(m.data).all(), f"{name}: non-finite entries"


def _row_scale(m):
    """Per-row sum of |entries| (at least 1e-300), for relative row-sum checks."""
    out = np.add.reduceat(np.abs(m.data), m.indptr[:-1]) if m.nnz else np.zeros(m.shape[0])
    out[np.diff(m.indptr) == 0] = 0.0
    return np.maximum(out, 1e-300)


@SETTINGS
@given(clouds())
def test_constants(cloud):
    """Constants: interpolated exactly (corrections 0, 1) and annihilated by the derivatives."""
    ops = cloud.operators()
    mats = _assemble_all(ops)
    n, d = len(cloud.points), cloud.dim
    one = np.ones(n)
    const_v = sm.stack_components(np.tile(np.arange(1.0, d + 1.0), (n, 1)))
    checks = {"laplacian": (mats["laplacian"], one), "dissipation": (mats["dissipation"], one)}
    if d > 1:  # (V_i - V_j) x grad W: zero for constant V with any kernel
        checks["curl"] = (mats["curl"], const_v)
    if cloud.correction is not None:
        checks["gradient"] = (mats["gradient"], one)
        if cloud.coords == "cartesian":  # div of a constant radial field is k V_1 / r otherwise
            checks["divergence"] = (mats["divergence"], const_v)
        interp = mats["interpolation"] @ one
        assert np.abs(interp - 1.0).max() <= 1e-12, "interpolation of 1"
    for name, (m, v) in checks.items():
        scale = _row_scale(m) * np.abs(v).max()
        assert (np.abs(m @ v) <= 1e-10 * scale).all(), name


def _block_permutation(perm, blocks):
    """Index map of a component-major block vector under the particle permutation ``perm``."""
    n = len(perm)
    return np.concatenate([a * n + perm for a in range(blocks)])


@SETTINGS
@given(clouds(), st.integers(0, 2**32 - 1))
def test_permutation(cloud, seed):
    """Relabelling the particles permutes rows and columns: A(P x) = P A(x) P^T."""
    perm = np.random.default_rng(seed).permutation(len(cloud.points))
    base = _assemble_all(cloud.operators())
    moved = cloud.operators(cloud.points[perm], cloud.volumes[perm])
    got = _assemble_all(moved)
    d = cloud.dim
    row_blocks = {"gradient": d, "curl": curl_components(d) if d > 1 else 1}
    col_blocks = {"divergence": d, "curl": d}
    for name, a in base.items():
        rows = _block_permutation(perm, row_blocks.get(name, 1))
        cols = _block_permutation(perm, col_blocks.get(name, 1))
        want = a.toarray()[np.ix_(rows, cols)]
        err = np.abs(got[name].toarray() - want).max()
        assert err <= 1e-9 * np.abs(want).max(), f"{name}: {err:.3e}"


@SETTINGS
@given(clouds(systems=(("cartesian", 1), ("cartesian", 2), ("cartesian", 3))),
       st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3))
def test_translation(cloud, shift):
    """Cartesian: moving every particle by the same vector changes no matrix (to rounding)."""
    t = np.asarray(shift[:cloud.dim])
    ops = cloud.operators()
    base = _assemble_all(ops)
    moved = _assemble_all(cloud.operators(cloud.points + t),
                          lam=1.0 + cloud.points[:, 0] ** 2)
    # separations change by rounding, eps |t|: relative to spacings of about h, and to
    # the 1e-3 l of the near-coincident pairs, whose weights vary like r / (1e-3 l);
    # correction=1 amplifies that by the condition numbers of the rows it corrects
    tol = 1e-8
    if cloud.correction == 1:
        cond = np.concatenate(list(ops.diagnostics().condition.values()))
        used = cond[cond <= 1e8]
        tol = 1e-13 * max(1e5, used.max() if used.size else 1.0)
    for name, a in base.items():
        err = np.abs(moved[name].toarray() - a.toarray()).max()
        assert err <= tol * np.abs(a.data).max(), f"{name}: {err:.3e}"


@pytest.mark.parametrize("coords, dim", SYSTEMS)
def test_duplicate_points_are_finite(coords, dim):
    """Every particle doubled exactly: all operators finite and constants still annihilated."""
    rng = np.random.default_rng(4)
    pts = np.abs(rng.uniform(0, 1, (20, dim)))
    pts = np.vstack([pts, pts])
    ops = sm.Operators(pts, 0.02, h=20 ** (-1 / dim), delta=1.5, coords=coords)
    for name, m in _assemble_all(ops).items():
        assert np.isfinite(m.data).all(), name
    lap = ops.laplacian()
    assert np.abs(lap @ np.ones(40)).max() <= 1e-10 * np.abs(lap.data).max()
