"""Matrix-based convergence tests against the paper's Tables 2, 4 and 6.

Default suite: Table 2 complete (1D, every system and level), Table 4 (2D, all
four levels are cheap) and the coarsest Table 6 level (3D, h = 0.02, delta = 2.0).
``-m slow``: the 3D levels h = 0.0125 (the second check level) and the full
reproduction with every level of every table.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.cli import main
from sparse_meshfree.paper.comparison import compare, text_table
from sparse_meshfree.paper.investigation import (
    axis_ghost_excess,
    implied_orders,
    lattice_moments,
    plane_wave_ratio,
)
from sparse_meshfree.paper.problems import paper_problem
from sparse_meshfree.paper.tables import TABLES, get_table
from sparse_meshfree.paper.verification import run_level, run_study

T2, T4, T6 = TABLES[1], TABLES[2], TABLES[3]


@pytest.fixture(scope="module")
def table2():
    """Our Table 2 in the paper's set-up (mirror ghosts beyond x = 0), every system."""
    return {c: run_study(paper_problem(1), T2.h, 1.0, coords=c, mirror_axis=True)
            for c in T2.coords}


@pytest.fixture(scope="module")
def table2_exact_ghosts():
    return {c: run_study(paper_problem(1), T2.h, 1.0, coords=c, mirror_axis=False)
            for c in T2.coords}


@pytest.fixture(scope="module")
def table4():
    return {c: run_study(paper_problem(2), T4.h, 1.5, coords=c, mirror_axis=T4.mirror_axis[c])
            for c in T4.coords}


@pytest.fixture(scope="module")
def coarse3d():
    """Table 6, delta = 2.0, h = 0.02 (3.1e7 pairs, ~15 s, ~0.9 GB)."""
    return run_level(paper_problem(3), 0.02, 2.0)


def _deviations(study, table):
    return {(r.operator, k): x for r in compare(study, table)
            for k, x in enumerate(r.ratios) if x is not None}


# -- Table 2 (1D) ----------------------------------------------------------------------
@pytest.mark.parametrize("coords", T2.coords)
def test_table2_every_entry_within_3_percent(table2, coords):
    dev = _deviations(table2[coords], T2)
    assert len(dev) == 16
    worst = max(dev, key=lambda k: abs(dev[k] - 1))
    assert abs(dev[worst] - 1) <= 0.03, f"{coords} {worst}: printed/ours = {dev[worst]:.4f}"


@pytest.mark.parametrize("coords", T2.coords)
def test_table2_f_divergence_dissipation_within_half_percent(table2, coords):
    dev = _deviations(table2[coords], T2)
    for key, ratio in dev.items():
        if key[0] in ("f", "divergence", "dissipation"):
            assert abs(ratio - 1) <= 0.005, f"{coords} {key}: printed/ours = {ratio:.5f}"


@pytest.mark.parametrize("coords", T2.coords)
def test_table2_to_the_printed_digits_with_mirror_ghosts(table2, coords):
    """The finding of the investigation: every entry to about 4 digits (5e-4)."""
    dev = _deviations(table2[coords], T2)
    worst = max(dev, key=lambda k: abs(dev[k] - 1))
    assert abs(dev[worst] - 1) <= 5e-4, f"{coords} {worst}: printed/ours = {dev[worst]:.5f}"


@pytest.mark.parametrize("coords", T2.coords)
def test_table2_exact_ghosts_leave_the_laplacian_gap(table2_exact_ghosts, coords):
    """With exact ghost values the Laplacian rows sit 0.8-1.9 % below the print."""
    rows = {r.operator: r for r in compare(table2_exact_ghosts[coords], T2)}
    ratios = np.array(rows["laplacian"].ratios)
    assert np.all((ratios > 1.007) & (ratios < 1.02)), f"{coords}: {ratios}"
    for op in ("f", "divergence", "dissipation"):
        assert rows[op].max_deviation <= 5e-4, op


def test_mirror_ghost_excess_matches_closed_form(table2, table2_exact_ghosts):
    mirror, exact = table2["cartesian"], table2_exact_ghosts["cartesian"]
    for a, b in zip(mirror.levels, exact.levels, strict=True):
        excess = (a.errors["laplacian"] - b.errors["laplacian"]) / a.h**2
        assert excess == pytest.approx(axis_ghost_excess(a.h), rel=2e-3), a.h


@pytest.mark.parametrize("coords", T2.coords)
def test_table2_orders(table2, coords):
    """Least-squares slope ~ 2 for every operator; p-hat as printed to 0.05."""
    st = table2[coords]
    for op in st.operators:
        slope = st.slope(op)
        assert 1.85 <= slope <= 2.1, f"{coords} {op}: observed slope {slope:.4f}"
    for r in compare(st, T2):
        if r.paper_order is not None:
            assert abs(r.order - r.paper_order) <= 0.05, \
                f"{coords} {r.operator}: p-hat {r.order:.5f}, printed {r.paper_order}"


def test_finest_1d_errors_are_small(table2):
    """Bound the finest error too (not only the rate): relative < 0.1 % at h = 0.0025."""
    for coords, st in table2.items():
        for op in st.operators:
            rel = st.levels[-1].relative(op)
            assert rel < 1e-3, f"{coords} {op}: relative error {rel:.2e}"


# -- Table 4 (2D) ----------------------------------------------------------------------
@pytest.mark.parametrize("coords", T4.coords)
def test_table4_f_rows(table4, coords):
    """f within 0.3 % at h = 0.02, 1/150, 0.005 (the printed 0.01 entry is 1.85 % above)."""
    r = next(r for r in compare(table4[coords], T4) if r.operator == "f")
    for k in (0, 2, 3):
        assert abs(r.ratios[k] - 1) <= 3e-3, f"{coords} h={T4.h_printed[k]}: {r.ratios[k]}"
    assert 1.0 < r.ratios[1] < 1.02


def test_table4_cartesian_pinned_at_finest_level(table4):
    """At h = 0.005 our Cartesian f, Laplacian and curl are the paper's to 4 digits."""
    rows = {r.operator: r for r in compare(table4["cartesian"], T4)}
    for op in ("f", "laplacian", "curl"):
        assert abs(rows[op].ratios[3] - 1) <= 5e-4, f"{op}: {rows[op].ratios[3]:.5f}"


def test_table4_rows_identical_across_systems(table4):
    """Interpolation and the (formal) curl do not depend on the coordinate system."""
    for op in ("f", "curl"):
        np.testing.assert_allclose(table4["cartesian"].errors(op),
                                   table4["cylindrical"].errors(op), rtol=1e-12)


@pytest.mark.parametrize("coords", T4.coords)
def test_table4_converges_to_the_moment_plateau(table4, coords):
    """f converges at order 2; the derivative rows stop near the lattice-moment plateau."""
    st = table4[coords]
    slope = st.slope("f")
    assert 1.95 <= slope <= 2.05, f"{coords} f: observed slope {slope:.4f}"
    m = lattice_moments(2, 1.5)["gradient"]
    for op in ("laplacian", "divergence", "dissipation"):
        rel = st.levels[-1].relative(op)
        assert rel < 2.5 * (m - 1), f"{coords} {op}: relative error {rel:.2e} at h = 0.005"


# -- Table 6 (3D) ----------------------------------------------------------------------
def test_table6_coarse_level_every_row(coarse3d):
    for op, e in coarse3d.errors.items():
        printed = T6.row(op, "cartesian", 2.0).errors[0]
        assert printed / e == pytest.approx(1.0, abs=0.01), f"{op}: {e:.4e} vs {printed:.4e}"


def test_table6_components_agree(coarse3d):
    """The symmetric 3D test gives the same error in every gradient and curl component."""
    for op in ("gradient", "curl"):
        c = np.array(coarse3d.component_errors[op])
        np.testing.assert_allclose(c, c.mean(), rtol=1e-10, err_msg=op)
        assert coarse3d.errors[op] == pytest.approx(c.mean(), rel=1e-12)


@pytest.mark.parametrize("delta, correction", [(2.0, 0), (2.5, 0), (1.5, None)])
def test_plane_wave_identity(delta, correction):
    """div/curl error ratio is a lattice constant for any delta or correction (h = 0.1)."""
    lv = run_level(paper_problem(3), 0.1, delta, operators=("divergence", "curl"),
                   correction=correction)
    ratio = lv.errors["divergence"] / lv.errors["curl"]
    assert ratio == pytest.approx(plane_wave_ratio(0.1), rel=1e-9)


def test_printed_delta25_curl_breaks_the_identity():
    """The paper's own div/curl at delta = 2.5 misses the identity at its two coarse levels."""
    div, curl = (T6.row(op, "cartesian", 2.5).errors for op in ("divergence", "curl"))
    off = [abs(d / c / plane_wave_ratio(h) - 1) for d, c, h in zip(div, curl, T6.h,
                                                                   strict=True)]
    assert off[0] > 0.2 and off[1] > 0.1 and off[2] < 1e-3
    div2, curl2 = (T6.row(op, "cartesian", 2.0).errors for op in ("divergence", "curl"))
    for d, c, h in zip(div2, curl2, T6.h, strict=True):
        assert d / c == pytest.approx(plane_wave_ratio(h), rel=1e-3), h


# -- runner mechanics ------------------------------------------------------------------
@pytest.mark.parametrize("dim, coords, h, delta, pairs", [(1, "spherical", 0.02, 1.0, 40),
                                                          (2, "cylindrical", 0.05, 1.5, 500),
                                                          (3, "cartesian", 0.1, 1.5, 5000)])
def test_blocks_give_the_same_errors(dim, coords, h, delta, pairs):
    """Row blocks with local columns give the whole-lattice operators' errors."""
    problem = paper_problem(dim)
    whole = run_level(problem, h, delta, coords=coords, mirror_axis=True, max_pairs=10**9)
    small = run_level(problem, h, delta, coords=coords, mirror_axis=True, max_pairs=pairs)
    assert whole.blocks == 1 and small.blocks > 3
    assert small.n_pairs == whole.n_pairs
    for op, e in whole.errors.items():
        assert small.errors[op] == pytest.approx(e, rel=1e-12), op
        assert small.scales[op] == whole.scales[op]


def test_runner_errors_equal_direct_assembly():
    """The runner's number is Eq. 36 of the public Operators applied by hand."""
    h, delta = 0.05, 1.5
    problem = paper_problem(2)
    p = sm.lattice(problem.lower, problem.upper, h, ghost_layers=4, coords="cylindrical")
    ops = sm.Operators.from_particles(p, delta=delta)
    fields = problem.sample(p.points, mirror_axis=True)
    x = p.points[p.interior]
    lap = ops.laplacian() @ fields["f"]
    div = ops.divergence() @ sm.stack_components(fields["V"])
    lv = run_level(problem, h, delta, coords="cylindrical", mirror_axis=True)
    assert lv.errors["laplacian"] == pytest.approx(
        np.abs(lap - problem.exact("laplacian", x, "cylindrical")).mean(), rel=1e-13)
    assert lv.errors["divergence"] == pytest.approx(
        np.abs(div - problem.exact("divergence", x, "cylindrical")).mean(), rel=1e-13)


def test_lattice_moments_match_the_operators():
    """The moment m is what the assembled gradient gives for f = x in the interior."""
    for dim, delta in ((1, 1.0), (2, 1.5), (3, 2.0)):
        p = sm.lattice([0.0] * dim, [1.0] * dim, 0.125, ghost_layers=4)
        ops = sm.Operators.from_particles(p, delta=delta)
        gx = sm.split_components(ops.gradient() @ p.points[:, 0], dim)[:, 0]
        np.testing.assert_allclose(gx, lattice_moments(dim, delta)["gradient"], rtol=1e-12)
    assert lattice_moments(1, 1.0)["gradient"] == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_printed_orders_consistent_with_columns(dim):
    """Transcription check: every printed p-hat is Eq. 38 of its two finest columns."""
    t = get_table(dim)
    for key, p in implied_orders(t).items():
        assert p[-1] == pytest.approx(t.rows[key].order, abs=2e-3), key


def test_run_level_bad_input():
    with pytest.raises(ValueError, match=r"operators \['curl'\] are not available"):
        run_level(paper_problem(1), 0.1, 1.0, operators=("curl",))
    with pytest.raises(ValueError, match=r"max_pairs must be a positive integer, got 0"):
        run_level(paper_problem(1), 0.1, 1.0, max_pairs=0)
    with pytest.raises(ValueError, match=r"does not divide"):
        run_level(paper_problem(1), 0.03, 1.0)


# -- command line ----------------------------------------------------------------------
def test_verify_command_json_and_plots(tmp_path, capsys):
    out = tmp_path / "v.json"
    code = main(["verify", "--dim", "2", "--coords", "cylindrical", "--h", "0.05", "0.025",
                 "--json", str(out), "--plots", str(tmp_path / "figs")])
    assert code == 0
    text = capsys.readouterr().out
    assert "Table 4 (2D, cylindrical" in text and "paper/ours" in text
    data = json.loads(out.read_text())
    assert set(data) == {"f", "laplacian", "gradient", "divergence", "curl", "dissipation"}
    for entry in data.values():
        assert entry["h"] == [0.05, 0.025]
        assert len(entry["error"]) == 2 and len(entry["relative_error"]) == 2
        assert len(entry["order"]) == 1 and math.isfinite(entry["order"][0])
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "contours_2d_cylindrical_delta1.5.png", "convergence_2d_cylindrical_delta1.5.png"]


def test_verify_command_table2_defaults(capsys):
    assert main(["verify", "--dim", "1", "--coords", "cylindrical"]) == 0
    text = capsys.readouterr().out
    assert "mirror values" in text
    assert text.count("paper/ours") == 4


def test_verify_bad_coords_message(capsys):
    assert main(["verify", "--dim", "3", "--coords", "cylindrical", "--h", "0.25"]) == 2
    assert "coords='cylindrical' with points of dimension 3" in capsys.readouterr().err


def test_reproduce_command_writes_report(tmp_path, capsys):
    code = main(["reproduce", "--dims", "1", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    assert "[pass] 1D: every entry of Table 2" in out
    md = (tmp_path / "verification.md").read_text()
    assert "sparse-meshfree reproduce --out" in md and "--dims 1" in md
    assert "| pass |" in md and "mirror" in md
    figs = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figs == ["fig1_profiles_1d_cartesian.png", "fig2_profiles_1d_cylindrical.png",
                    "fig3_profiles_1d_spherical.png", "fig4_convergence_1d.png"]


def test_text_table_layout(table2):
    text = text_table(compare(table2["cartesian"], T2), T2, "title")
    lines = text.splitlines()
    assert lines[0] == "title" and "h=0.0025" in lines[1] and "p-hat" in lines[1]
    assert any(line.lstrip().startswith("paper/ours") for line in lines)


# -- slow: the rest of Table 6 and the whole reproduction -----------------------------
@pytest.mark.slow
def test_table6_second_level_every_row():
    """Table 6, delta = 2.0, h = 0.0125 (1.3e8 pairs, about a minute)."""
    lv = run_level(paper_problem(3), 0.0125, 2.0)
    for op, e in lv.errors.items():
        printed = T6.row(op, "cartesian", 2.0).errors[1]
        assert printed / e == pytest.approx(1.0, abs=0.01), f"{op}: {e:.4e} vs {printed:.4e}"


@pytest.mark.slow
def test_full_reproduction(tmp_path):
    """The full reproduction (``sparse-meshfree reproduce --full``, about 30 min on 2 cores):
    every check passes, no level is skipped, and Table 6 at delta = 2.0 is reproduced to 1 %
    at its three coarse levels."""
    from sparse_meshfree.paper.report import checks, write_report
    from sparse_meshfree.paper.reproduction import reproduce

    rep = reproduce(full=True)
    assert not rep.skipped
    for c in checks(rep):
        assert c.passed, f"{c.name}: {c.measured} > {c.target}"
    st = next(s for s in rep.main(3) if s.delta == 2.0)
    for r in compare(st, T6):
        assert max(abs(x - 1) for x in r.ratios[:3]) <= 0.01, f"{r.operator}: {r.ratios}"
    md = write_report(rep, tmp_path).read_text()
    assert "Every level of every table was run." in md and "**fail**" not in md
