"""The axis without ghosts (issue 23): r-z and spherical Poisson with particles on r = 0."""

from __future__ import annotations

import numpy as np
import pytest

from sparse_meshfree import Operators
from sparse_meshfree.bench import axis as ba
from sparse_meshfree.convergence import convergence_slope
from sparse_meshfree.geometry import fill

HS = (1 / 16, 1 / 32, 1 / 64)


@pytest.fixture(scope="module", params=ba.SHAPES)
def levels(request):
    return request.param, [ba.poisson(h, request.param, 3, solvers=("auto",)) for h in HS]


def test_correction_3_reaches_its_order_at_the_axis(levels):
    shape, rows = levels
    order = convergence_slope(HS, [r.error for r in rows])
    assert order >= 2.8, (shape, order, [r.error for r in rows])
    assert rows[-1].error < 1e-7, (shape, rows[-1].error)
    assert all(r.on_axis >= 1 for r in rows)
    assert all(r.warnings == 0 for r in rows), [r.warnings for r in rows]


def test_the_default_solve_converges_on_the_axis_systems(levels):
    shape, rows = levels
    its = [r.iterations["auto"] for r in rows]
    assert all(0 < i <= 100 for i in its), (shape, its)


def _half_ball(h):
    dom, coords = ba.domain("half-ball")
    return fill(dom, h, coords=coords, seed=0)


def test_axis_rows_fit_the_even_field_without_falling_back():
    p = _half_ball(1 / 32)
    ops = Operators.from_particles(p, delta=1.75, correction=3)
    d = ops.diagnostics()
    on_axis = p.axis[ops.targets]
    assert on_axis.sum() > 30
    assert not d.fallback["laplacian"].any()
    assert (d.degree["laplacian"][on_axis] == 4).all()
    # the conditions even in r hold to round-off on the axis rows too
    assert d.residual["laplacian"].max() < 1e-10
    # and the truncation error there is of the order of the rest (it was 300x before)
    x = p.points
    t = np.asarray(ops.targets)
    trunc = np.abs(ops.laplacian() @ ba.exact(x) + ba.source(x[t]))
    assert trunc[on_axis].max() < 3 * trunc[~on_axis].max()


def test_an_odd_field_is_not_what_the_axis_rows_fit():
    """The axis rows of ``correction >= 2`` assume a field even in r (regular there): ``r``
    itself, which is not, is not reproduced there (documented, not an accident)."""
    p = _half_ball(1 / 16)
    ops = Operators.from_particles(p, delta=1.75, correction=3)
    on_axis = p.axis[ops.targets]
    r = p.points[:, 0]
    lap_r = ops.laplacian() @ r  # exact: 1 / r off the axis (Lap r = 1/r in r-z)
    off = ~on_axis & (r[ops.targets] > 0.2)
    assert np.allclose(lap_r[off], 1 / r[ops.targets][off], rtol=1e-6)
    assert np.abs(lap_r[on_axis]).max() > 1.0


def test_the_pole_is_one_particle_on_the_axis_and_the_boundary():
    """At h = 1/128 the arc of the sphere ended 1e-8 off the axis (the box's corner makes the
    signed distance flat there) and two particles sat 1e-8 apart at each pole."""
    p = _half_ball(1 / 128)
    poles = np.flatnonzero((p.points[:, 0] < 1e-6) & (np.abs(p.points[:, 1]) > 1 - 1e-6))
    assert len(poles) == 2
    assert p.axis[poles].all() and p.boundary[poles].all()
    assert (p.points[poles, 0] == 0.0).all()
