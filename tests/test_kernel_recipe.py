"""CONTRIBUTING's recipe "a kernel": one class outside the package, registered in KERNELS.

The Wendland C4 kernel is written here once, as its scalar ``pair(q)``; registering it is
all the assembly needs (the compiled passes take its compiled row callback). Its
interpolation and gradient matrices must match the pair-by-pair oracles, which evaluate
the kernel from an independent textbook form, on random 2D and 3D clouds, with every
correction.
"""

from __future__ import annotations

import math
from typing import ClassVar

import _reference
import numpy as np
import pytest
from _reference import evaluate, evaluate_first_order
from _reference_highorder import evaluate_high_order
from cases import CASES
from scipy.integrate import trapezoid

from sparse_meshfree import Operators, kernels

#: Agreement with the oracles: 1e-12 relative for the paper's kernels and ``correction=1``;
#: for ``correction >= 2`` the oracle's own least-squares fits (systems of condition up to
#: ``max_condition = 1e6``) limit it to the bound of ``tests/test_high_order_reference.py``
#: (seen: 2.5e-12 for correction 3 in 3D).
RTOL = {None: 1e-12, 0: 1e-12, 1: 1e-12, 2: 1e-10, 3: 1e-10, 4: 1e-10}


class WendlandC4(kernels.Kernel):
    """Wendland C4 (support ``2 l``): ``w(q) = (1 - q/2)_+^6 (35 q^2 / 12 + 3 q + 1)``."""

    name = "wendland_c4_test"
    radius = 2.0
    _sigma: ClassVar[dict[int, float]] = {2: 9.0 / (4.0 * math.pi),
                                          3: 495.0 / (256.0 * math.pi)}

    @staticmethod
    def pair(q):
        t = max(1.0 - 0.5 * q, 0.0)
        t2 = t * t
        t5 = t2 * t2 * t
        return t5 * t * (35.0 / 12.0 * q * q + 3.0 * q + 1.0), -14.0 / 3.0 * (2.5 * q + 1.0) * t5


def _textbook(q):
    """``(w, dw/dq)`` of Wendland C4, from the polynomial in ``r = q / 2``."""
    if q >= 2.0:
        return 0.0, 0.0
    r = q / 2.0
    w = (1.0 - r) ** 6 * (35.0 * r * r + 18.0 * r + 3.0) / 3.0
    dw_dr = -56.0 / 3.0 * r * (5.0 * r + 1.0) * (1.0 - r) ** 5
    return w, dw_dr / 2.0


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setitem(kernels.KERNELS, WendlandC4.name, WendlandC4)
    monkeypatch.setitem(_reference.KERNELS, WendlandC4.name,
                        (WendlandC4._sigma, 2.0, _textbook))
    return WendlandC4.name


def test_normalised_and_consistent():
    """The shape integrates to one and ``w'/q`` is the derivative of ``w``."""
    k = WendlandC4()
    q = np.linspace(0.0, 2.0, 20001)
    for dim, area in ((2, 2.0 * math.pi * q), (3, 4.0 * math.pi * q * q)):
        integral = trapezoid(k.sigma(dim) * k.shape(q) * area, q)
        assert abs(integral - 1.0) < 1e-7, (dim, integral)
    inner = q[1:-1]
    fd = np.gradient(k.shape(q), q)[1:-1]
    np.testing.assert_allclose(k.shape_derivative_over_q(inner) * inner, fd, atol=1e-6)
    want = np.array([_textbook(v) for v in q])
    np.testing.assert_allclose(k.shape(q), want[:, 0], rtol=1e-13, atol=1e-15)


def _reference_values(case, name, correction, fields):
    args = (case.points, case.volumes, case.h, case.delta, case.coords, name, case.targets,
            fields["f"], fields["V"], fields["lam"], fields["phi"])
    if correction is None or correction == 0:
        return evaluate(*args[:6], correction, *args[6:])
    if correction == 1:
        return evaluate_first_order(*args)
    return evaluate_high_order(*args, correction, max(2, correction + correction % 2))


@pytest.mark.parametrize("case_name", ["cart2d-cloud", "cart3d-cloud"])
@pytest.mark.parametrize("correction", [None, 0, 1, 2, 3, 4])
def test_matrices_match_the_formula(registered, case_name, correction):
    case = CASES[case_name]()
    rng = np.random.default_rng(7)
    n, d = case.points.shape
    fields = {"f": rng.standard_normal(n), "V": rng.standard_normal((n, d)),
              "lam": 1.0 + rng.uniform(size=n), "phi": rng.standard_normal(n)}
    ops = Operators(case.points, case.volumes, h=case.h, delta=case.delta, coords=case.coords,
                    targets=case.targets, correction=correction, kernel=registered)
    ref = _reference_values(case, registered, correction, fields)
    got = {"interpolation": ops.interpolation() @ fields["f"],
           "gradient": ops.apply("gradient", fields["f"])}
    for name, value in got.items():
        want = np.asarray(ref[name]).reshape(value.shape)
        err = np.abs(value - want).max()
        assert err <= RTOL[correction] * np.abs(want).max(), \
            f"{case_name} correction={correction} {name}: max error {err:.3e}"
