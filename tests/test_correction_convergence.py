"""correction=1: no convergence block at the paper's 2D set-up, and convergence at the axis.

Observed orders are Eq. 38 between consecutive spacings (halving h); the
failure messages print them.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from sparse_meshfree.convergence import observed_orders
from sparse_meshfree.paper.correction_study import SETUPS, run

DERIVATIVES = ("gradient", "divergence", "curl", "laplacian", "dissipation")


def _errors(setup, correction, names):
    runs = [run(setup, h, correction) for h in setup.hs]
    return {name: np.array([r["errors"][name] for r in runs]) for name in names}


def _report(setup, errors):
    return "; ".join(f"{n}: errors {np.array2string(e, precision=3)} orders "
                     f"{np.array2string(observed_orders(setup.hs, e), precision=2)}"
                     for n, e in errors.items())


@pytest.mark.parametrize("name", ["lattice", "lattice-cyl"])
def test_no_convergence_block_at_paper_2d_setup(name):
    """delta = 1.5, h = 1/50 ... 1/400: corrected orders >= 1.9 where zero-order ones stall."""
    setup = SETUPS[name]
    assert min(setup.hs) == 0.0025
    first = _errors(setup, 1, setup.operators)
    orders = {n: observed_orders(setup.hs, e) for n, e in first.items()}
    low = {n: o for n, o in orders.items() if not (o >= 1.9).all()}
    assert not low, f"{name} correction=1 below order 1.9: {_report(setup, first)}"
    zero = _errors(setup, 0, DERIVATIVES)
    finest = {n: observed_orders(setup.hs, e)[-1] for n, e in zero.items()}
    moving = {n: o for n, o in finest.items() if not o < 1.0}
    assert not moving, f"{name} correction=0 did not stall at h=0.0025: {_report(setup, zero)}"


#: Operators that converge at second order in the max norm next to the axis, and the
#: first-order ones where the support is truncated (no ghosts beyond the axis).
AXIS_CASES = {
    "axis": ("interpolation", "gradient", "divergence", "laplacian", "dissipation"),
    "axis-no-ghosts": ("interpolation", "divergence", "laplacian", "dissipation"),
    "axis-vertex": ("interpolation", "divergence", "laplacian", "dissipation"),
    "axis-cyl1d": ("interpolation", "divergence", "laplacian", "dissipation"),
    "axis-sph1d": ("interpolation", "divergence", "laplacian", "dissipation"),
    "axis-vertex-sph1d": ("interpolation", "divergence", "laplacian", "dissipation"),
}


@pytest.mark.parametrize("name", sorted(AXIS_CASES))
def test_max_norm_convergence_next_to_the_axis(name):
    """f = cos(2 pi r) ... (d2f/dr2 != 0 at r = 0): max error over the first layers."""
    setup = SETUPS[name]
    second = AXIS_CASES[name]
    errors = _errors(setup, 1, setup.operators)
    orders = {n: observed_orders(setup.hs, e)[-2:] for n, e in errors.items()}
    slow = {n: o for n, o in orders.items() if n in second and not (o >= 1.8).all()}
    assert not slow, f"{name} correction=1: {_report(setup, errors)}"
    # truncated supports: the first-order consistent gradient (and curl) still converge
    for n, o in orders.items():
        if n not in second and n != "dissipation_eq44":
            assert (o >= 0.9).all(), f"{name} correction=1 {n}: {_report(setup, errors)}"
    # the paper's Eq. 44 conductivity is not regular at the axis: first order only
    if "dissipation_eq44" in errors:
        assert orders["dissipation_eq44"][-1] >= 0.9, _report(setup, errors)
    zero = _errors(setup, 0, ("laplacian", "divergence"))
    for n, e in zero.items():
        assert observed_orders(setup.hs, e)[-1] < 0.5, \
            f"{name} correction=0 {n} converges at the axis?: {_report(setup, zero)}"


def test_operators_finite_on_the_axis(caplog):
    """Targets exactly at r = 0 get finite limit-form rows, without any warning."""
    setup = SETUPS["axis-vertex"]
    from sparse_meshfree.operators import Operators
    from sparse_meshfree.paper.correction_study import particles
    pts, vol, targets, measured = particles(setup, 1 / 20)
    assert (pts[targets[measured], 0] == 0).all() and measured.sum() == 10
    ops = Operators(pts, vol, h=1 / 20, delta=1.5, coords="cylindrical", correction=1,
                    targets=targets)
    with caplog.at_level(logging.WARNING):
        mats = ops.assemble("interpolation", "gradient", "curl", "divergence", "laplacian")
        mats["dissipation"] = ops.dissipation(np.linspace(1, 2, len(pts)))
    assert not caplog.records
    for name, a in mats.items():
        assert np.isfinite(a.data).all(), name
