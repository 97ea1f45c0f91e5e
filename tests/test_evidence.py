"""The numbers of docs/verification.md (paper/evidence.py), without the markdown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparse_meshfree.paper.evidence import (
    checks,
    delta_matches,
    ghost_rule,
    lambda_rules,
    table4_evidence,
    table6_evidence,
)
from sparse_meshfree.paper.reproduction import Reproduction, reproduce


@pytest.fixture(scope="module")
def rep1d() -> Reproduction:
    """Table 2 with its variants (every 1D level: a few seconds)."""
    return reproduce(dims=(1,))


def test_delta_matches_finds_each_crossing():
    deltas = [1.0, 2.0, 3.0, 4.0]
    ours = np.array([[1.0, 1.0], [4.0, 0.5], [1.0, 0.25], [4.0, 0.125]])
    got = delta_matches(deltas, ours, [2.0, 8.0])
    assert got[1] == []  # ours never reaches 8
    # log-linear between the scanned deltas: 2 is met half way in each of the 3 intervals
    assert got[0] == pytest.approx([1.5, 2.5, 3.5])


def test_ghost_rule_measured_excess_is_the_closed_form(rep1d):
    ev = ghost_rule(rep1d)
    assert ev is not None and len(ev.excess) == 4
    for h, measured, closed in ev.excess:
        assert measured == pytest.approx(closed, rel=1e-3), f"h={h}: {measured} vs {closed}"
    assert ev.moment == pytest.approx(1.0, abs=1e-12)  # no plateau at delta = 1 in 1D
    assert ev.deviation < 0.03
    assert set(ev.systems) == {"cartesian", "cylindrical", "spherical"}


def test_ghost_rule_needs_the_variants():
    assert ghost_rule(reproduce(dims=(1,), variants=False)) is None


def test_checks_of_table2(rep1d):
    by_name = {c.name: c for c in checks(rep1d)}
    assert by_name["1D: every entry of Table 2"].passed
    assert by_name["1D: f, divergence, dissipation"].passed
    assert by_name["3D, delta = 2.0: h = 0.02, every row"].passed is None


def test_lambda_rules_classify_the_printed_relative_column(rep1d):
    """The verdicts docs/verification.md states for Table 2 (point 5 of investigation 1)."""
    fits = {r.label: r.fits for r in lambda_rules(rep1d, 1)}
    assert len(fits) == 12
    assert fits["f cartesian"] == (True, True)  # |f| <= 1: the print is too coarse to tell
    assert fits["Δf cartesian"] == (True, False)  # our Lambda, over the particles
    assert fits["Δf cylindrical"] == (False, True)  # the closed domain
    assert fits["∇·(λ∇φ) spherical"] == (False, False)  # neither


def test_table6_evidence_from_the_print_alone():
    """Without 3D studies the identity check of the printed rows still stands: the printed
    delta = 2.5 curl entries break it at the two coarse levels, the delta = 2.0 ones do not."""
    ev = table6_evidence(Reproduction(full=False, max_pairs=1, dims=()))
    assert ev.broken[2.0] == [] and ev.broken[2.5] == [0, 1]
    assert ev.broken_rows == {} and ev.columns == {} and ev.f_deviation is None
    for r in ev.ratios:
        assert r["ours 2"] is None and r["lattice"] > 0
        assert math.isclose(r["printed 2"], r["lattice"], rel_tol=0.01)


def test_table4_evidence_needs_the_cartesian_study(rep1d):
    assert table4_evidence(rep1d) is None
