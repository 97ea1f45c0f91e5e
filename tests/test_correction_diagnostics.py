"""Per-particle diagnostics, and what correction=1 does where a correction matrix is singular."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from cases import CASES

import sparse_meshfree as sm


def _degenerate_cloud():
    """A 2D cloud with an isolated particle (0) and a collinear cluster (1-4)."""
    rng = np.random.default_rng(7)
    pts = np.concatenate([[[5.0, 5.0]],
                          [[2.0 + 0.05 * t, 2.0] for t in range(4)],
                          rng.uniform(0.0, 1.0, size=(150, 2))])
    return pts, np.full(len(pts), 1.0 / 150)


@pytest.fixture
def degenerate_ops():
    pts, vol = _degenerate_cloud()
    return sm.Operators(pts, vol, h=0.08, delta=1.5, correction=1)


def test_fallback_is_flagged_logged_and_finite(degenerate_ops, caplog):
    with caplog.at_level(logging.WARNING, logger="sparse_meshfree"):
        mats = degenerate_ops.assemble("interpolation", "gradient", "curl", "divergence",
                                       "laplacian")
    messages = " ".join(r.getMessage() for r in caplog.records)
    assert "fall back to the Shepard (correction=0) kernel gradient" in messages
    assert "fall back to Eq. 8" in messages
    assert "particle 0, 1 neighbours incl. itself" in messages
    for name, a in mats.items():
        assert np.isfinite(a.data).all(), name
    diag = degenerate_ops.diagnostics()
    for name in sm.diagnostics.DIAGNOSED_OPERATORS:
        flagged = np.flatnonzero(diag.fallback[name])
        assert {0, 1, 2, 3, 4} <= set(flagged.tolist()), (name, flagged)
        assert not np.isfinite(diag.condition[name][0]) or diag.condition[name][0] > 1e8
    # the isolated particle: interpolation reproduces its value, derivatives are zero
    f = np.arange(len(degenerate_ops.particles.points), dtype=float)
    assert (mats["interpolation"] @ f)[0] == pytest.approx(0.0)
    assert np.abs(mats["gradient"][[0, 155]].toarray()).max() == 0.0
    assert "fallback rows" in diag.summary()


def test_fallback_rows_are_the_paper_rows(degenerate_ops):
    """The Laplacian fallback rows are Eq. 8 rows: equal to correction=0's there."""
    lap1 = degenerate_ops.laplacian().toarray()
    pts, vol = _degenerate_cloud()
    lap0 = sm.Operators(pts, vol, h=0.08, delta=1.5, correction=0).laplacian().toarray()
    flagged = np.flatnonzero(degenerate_ops.diagnostics().fallback["laplacian"])
    np.testing.assert_allclose(lap1[flagged], lap0[flagged], rtol=1e-14, atol=0)


@pytest.mark.parametrize("laplacian", sm.LAPLACIAN_SCHEMES)
def test_on_singular_raise_names_the_particle(laplacian):
    pts, vol = _degenerate_cloud()
    corr = sm.FirstOrder(on_singular="raise", laplacian=laplacian)
    ops = sm.Operators(pts, vol, h=0.08, delta=1.5, correction=corr)
    with pytest.raises(ValueError, match=r"correction=1: the .* of target 0 \(particle 0, 1 "
                                         r"neighbours incl\. itself\) has condition number inf"):
        ops.laplacian()


def test_collinear_support_falls_back():
    """Particles on a line in 2D: every gradient matrix is singular."""
    x = np.linspace(0, 1, 30)
    pts = np.stack([x, 2 * x], axis=1)
    ops = sm.Operators(pts, 1 / 30, h=1 / 30, delta=1.5, correction=1)
    diag = ops.diagnostics()
    assert diag.fallback["gradient"].all() and diag.fallback["laplacian"].all()
    assert np.isfinite(ops.gradient().data).all()


@pytest.mark.parametrize("name", ["cart2d-lattice", "cyl2d-lattice", "cart3d-cloud"])
def test_residuals_rounding_small_for_correction_1(name):
    case = CASES[name]()
    diag = case.operators(correction=1).diagnostics()
    for op, res in diag.residual.items():
        assert res.max() < 1e-9, (op, res.max())
    assert not any(f.any() for f in diag.fallback.values())
    assert diag.correction == 1 and len(diag.targets) == len(case.targets)
    assert (diag.neighbours == case.operators().pattern.counts).all()


def test_residuals_show_the_convergence_block():
    """correction=0 on the paper's 2D lattice: the discrete second moment is 1.0033."""
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 0.02, ghost_layers=4)
    diag = sm.Operators.from_particles(p, delta=1.5).diagnostics()
    assert diag.residual["interpolation"].max() < 1e-12
    assert diag.residual["laplacian"].max() == pytest.approx(3.27e-3, rel=0.01)
    assert diag.residual["gradient"].max() == pytest.approx(3.27e-3, rel=0.01)
    assert (diag.condition["gradient"] == 1).all()


@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_delta_for_boundary_rows(dim):
    """Without ghosts, delta = 1 leaves corner rows too few neighbours; delta = 1.2 suffices."""
    p = sm.lattice([0.0] * dim, [1.0] * dim, 0.1)
    for delta, fallbacks in ((1.0, True), (1.2, False)):
        diag = sm.Operators.from_particles(p, delta=delta, correction=1).diagnostics()
        assert diag.fallback["laplacian"].any() == fallbacks, delta
        assert not diag.fallback["gradient"].any()
        corner = int(np.argmin(p.points.sum(axis=1)))
        if fallbacks:
            assert diag.fallback["laplacian"][corner] and diag.neighbours[corner] == 2**dim
