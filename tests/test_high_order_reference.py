"""correction=2, 3, 4 against a slow, independent reference (``tests/_reference_highorder.py``):
the same degree in every row (the documented fallback rule) and the same estimates."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from _reference_highorder import evaluate_high_order
from cases import CASES
from test_operators import _apply_all, _fields

import sparse_meshfree as sm

#: The reference fits by lstsq on the weighted design matrix, the library by Cholesky on the
#: normal equations, whose condition numbers reach max_condition = 1e6 on these random clouds:
#: up to about 1e6 eps = 2e-10 apart (measured: at most 1.9e-11).
RTOL = 1e-10


@pytest.mark.parametrize("order", [2, 3, 4])
@pytest.mark.parametrize("name", sorted(CASES))
def test_matches_reference(name, order, caplog):
    case = CASES[name]()
    fl = _fields(case)
    corr = sm.get_correction(order)
    with caplog.at_level(logging.ERROR):  # the fallback warnings of the sparse clouds
        ops = case.operators(correction=order)
        got = _apply_all(ops, fl)
        degree = ops.diagnostics().degree
    ref = evaluate_high_order(case.points, case.volumes, case.h, case.delta, case.coords,
                              "cubic_spline", case.targets, fl["f"], fl["V"], fl["lam"],
                              fl["phi"], order, corr.laplacian_degree)
    mine = np.stack([degree["interpolation"], degree["gradient"], degree["laplacian"]], axis=1)
    assert (mine == ref["degrees"]).all(), f"{name}: the degree reached differs in some row"
    for op, value in got.items():
        want = ref[op].reshape(value.shape)
        err = float(np.abs(value - want).max() / max(np.abs(want).max(), 1e-300))
        assert err <= RTOL, f"{name} correction={order} {op}: relative error {err:.2e}"
