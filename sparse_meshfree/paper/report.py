"""``docs/verification.md``: the reproduction report, generated from a :class:`Reproduction`.

:func:`checks` evaluates the issue's acceptance points on the results;
:func:`write_report` writes the markdown (tables side by side, figures, levels
run and skipped, and the evidence where our figures differ). Every number in
the report is computed here from the run (or by :mod:`sparse_meshfree.paper.investigation`).
"""

from __future__ import annotations

import datetime
import math
import os
import platform
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .comparison import NAMES, compare, markdown_table
from .figures import plot_contours, plot_convergence, plot_delta_scan, plot_profiles
from .investigation import (
    axis_ghost_excess,
    implied_orders,
    lattice_moments,
    moment_crossing,
    plane_wave_ratio,
    stencil_sensitivity,
)
from .problems import paper_problem
from .reproduction import DEFAULT_3D_LEVELS, SCAN_DELTAS, Reproduction
from .tables import TABLES

__all__ = ["REPRODUCED", "Check", "checks", "reproduced_orders", "write_figures", "write_report"]

#: A row's errors count as reproduced when both finest levels are within this of the print.
REPRODUCED = 0.01

_FIG_1D = {"cartesian": 1, "cylindrical": 2, "spherical": 3}


@dataclass(frozen=True)
class Check:
    """One acceptance point: what was measured against what was asked."""

    name: str
    measured: float | None
    target: float
    detail: str
    kind: str = "fraction"

    @property
    def passed(self) -> bool | None:
        """True/False, or None when not measured in this run."""
        return None if self.measured is None else self.measured <= self.target

    def format(self, value: float | None) -> str:
        """A measured value or target as text."""
        if value is None:
            return "-"
        return f"{value:.4f}" if self.kind == "order" else f"{100 * value:.3f} %"


def _dev(rows, ops=None, columns=None):
    vals = []
    for r in rows:
        if ops is not None and r.operator not in ops:
            continue
        for k, x in enumerate(r.ratios):
            if x is not None and (columns is None or k in columns):
                vals.append(abs(x - 1.0))
    return max(vals) if vals else None


def _rows(rep: Reproduction, dim: int):
    return [row for st in rep.main(dim) for row in compare(st, TABLES[dim])]


def reproduced_orders(rep: Reproduction) -> list[tuple[str, float, float]]:
    """Rows whose two finest errors are within :data:`REPRODUCED` of the print.

    Returns
    -------
    list of (str, float, float)
        Row label, our p-hat and the printed one.
    """
    out = []
    for dim in (1, 2, 3):
        t = TABLES[dim]
        fine = (len(t.h) - 2, len(t.h) - 1)
        for r in _rows(rep, dim):
            ratios = r.ratios
            if r.order is None or r.paper_order is None or any(
                    ratios[k] is None or abs(ratios[k] - 1) > REPRODUCED for k in fine):
                continue
            out.append((f"{dim}D {r.key} {r.operator}", r.order, r.paper_order))
    return out


def checks(rep: Reproduction) -> list[Check]:
    """The issue's "How it is checked" points, measured on a reproduction.

    Parameters
    ----------
    rep : Reproduction

    Returns
    -------
    list of Check
    """
    rows1 = _rows(rep, 1)
    t3 = TABLES[3]
    cols = [k for k, h in enumerate(t3.h) if h in DEFAULT_3D_LEVELS]
    rows3 = [r for st in rep.main(3) if st.delta == 2.0 for r in compare(st, t3)]
    orders = reproduced_orders(rep)
    worst = max((abs(a - b) for _, a, b in orders), default=None)
    return [
        Check("1D: every entry of Table 2", _dev(rows1), 0.03,
              "max abs(printed/ours - 1) over 4 operators x 3 systems x 4 levels"),
        Check("1D: f, divergence, dissipation", _dev(rows1, {"f", "divergence",
                                                             "dissipation"}), 0.005,
              "max abs(printed/ours - 1)"),
        Check("3D, delta = 2.0: h = 0.02 and 0.0125, every row", _dev(rows3, columns=cols),
              0.01, "max abs(printed/ours - 1) over the 6 rows"),
        Check("Observed orders where the errors are reproduced", worst, 0.05,
              f"max abs(p-hat printed - ours) over the {len(orders)} rows whose two finest "
              f"errors are within {100 * REPRODUCED:g} % of the print", kind="order"),
    ]


def write_figures(rep: Reproduction, fig_dir: Path) -> dict[str, Path]:
    """Write every figure of the report.

    Parameters
    ----------
    rep : Reproduction
    fig_dir : Path

    Returns
    -------
    dict of str to Path
    """
    figs = {}
    for dim, number in ((1, 4), (2, 7), (3, 9)):
        studies = rep.main(dim)
        if not studies:
            continue
        titles = [st.coords if dim < 3 else f"δ = {st.delta:g}" for st in studies]
        figs[f"convergence{dim}"] = plot_convergence(
            studies, fig_dir / f"fig{number}_convergence_{dim}d.png", table=TABLES[dim],
            titles=titles, suptitle=f"{dim}D: error norm against h (paper's Fig. {number})")
    for st in rep.main(1):
        figs[f"profiles/{st.coords}"] = plot_profiles(
            st, fig_dir / f"fig{_FIG_1D[st.coords]}_profiles_1d_{st.coords}.png")
    for st, number in zip(rep.main(2), (5, 6), strict=False):
        figs[f"contours/{st.coords}"] = plot_contours(
            st, fig_dir / f"fig{number}_contours_2d_{st.coords}.png", problem=paper_problem(2))
    if rep.scan:
        t = TABLES[2]
        paper = {op: (t.row(op, "cartesian", 1.5).errors if t.row(op, "cartesian", 1.5)
                      else None) for op in rep.scan}
        figs["scan"] = plot_delta_scan(np.array(SCAN_DELTAS), t.h_printed, rep.scan,
                                       fig_dir / "table4_delta_scan.png", paper=paper)
    return figs


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=False)
        if out.returncode == 0:
            return out.stdout.strip() + (" + uncommitted changes" if dirty.stdout.strip()
                                         else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def _pct(x, digits=2):
    return "-" if x is None else f"{100 * x:.{digits}f} %"


def _ratios(rows, op):
    r = next((r for r in rows if r.operator == op), None)
    return "-" if r is None else ", ".join("-" if x is None else f"{x:.4f}" for x in r.ratios)


def _level(study, h):
    hits = [lv for lv in study.levels if math.isclose(lv.h, h, rel_tol=1e-9)]
    return hits[0] if hits else None


# -- the tables ---------------------------------------------------------------------------
def _section_1d(rep, lines):
    t = TABLES[1]
    lines += ["## Table 2: 1D (δ = 1.0, h = 0.02 ... 0.0025)", ""]
    for st in rep.main(1):
        lines += [f"### {st.coords}", "", markdown_table(compare(st, t), t), ""]
    lines += ["Figures 1-3 (profiles at h = 0.02: numerical markers on the exact lines) and "
              "Fig. 4 (error norms):", ""]
    for st in rep.main(1):
        lines.append(f"![1D {st.coords}](figures/fig{_FIG_1D[st.coords]}_profiles_1d_"
                     f"{st.coords}.png)")
    lines += ["", "![Fig. 4](figures/fig4_convergence_1d.png)", ""]


def _section_2d(rep, lines):
    t = TABLES[2]
    lines += ["## Table 4: 2D (δ = 1.5, h = 0.02, 0.01, 1/150, 0.005)", "",
              "The paper prints h = 0.0067 and η = 1.34; a lattice needs whole cells on [0, 1], "
              "so that level is h = 1/150 (its printed p̂ is consistent with η = 4/3, see the "
              "investigation below).", ""]
    for st in rep.main(2):
        lines += [f"### {st.coords}", "", markdown_table(compare(st, t), t), ""]
    lines += ["Figures 5-6 (contours at h = 0.02: exact solid, numerical dashed) and Fig. 7:",
              "", "![Fig. 5](figures/fig5_contours_2d_cartesian.png)", "",
              "![Fig. 6](figures/fig6_contours_2d_cylindrical.png)", "",
              "![Fig. 7](figures/fig7_convergence_2d.png)", ""]


def _section_3d(rep, lines):
    t = TABLES[3]
    lines += ["## Table 6: 3D (Cartesian, δ = 2.0 and 2.5)", ""]
    for st in rep.main(3):
        lines += [f"### δ = {st.delta:g}", "", markdown_table(compare(st, t), t), ""]
    lines += ["`[∇f]_i` and `[∇×V]` are the mean over all components and particles of the "  # noqa: RUF001
              "component errors, i.e. the mean of the three component norms (Eq. 36 per "
              "component). The 3D test is symmetric under a cyclic permutation of the axes, so "
              "the three component norms agree to rounding (`verify --json` lists them), which "
              "is what the paper's `[.]_i` rows say.", "",
              "![Fig. 9](figures/fig9_convergence_3d.png)", ""]


def _section_levels(rep, lines):
    lines += ["## Levels run and skipped", "",
              "| study | h | M (rows) | pairs (nnz of one scalar operator) | blocks | s |",
              "|---|---|---|---|---|---|"]
    for dim in (1, 2, 3):
        for st in rep.main(dim):
            name = f"{dim}D {st.coords}" + (f" δ={st.delta:g}" if dim == 3 else "")
            for lv in st.levels:
                lines.append(f"| {name} | {lv.h:g} | {lv.n_targets} | {lv.n_pairs:.3e} | "
                             f"{lv.blocks} | {lv.seconds:.1f} |")
    lines += ["", f"Operators are assembled for row blocks of at most {rep.max_pairs} pairs "
              f"(about {rep.max_pairs * 170 / 2**20:.0f} MiB with every 3D operator), applied "
              "and discarded, so the peak memory does not grow with the level; only the time "
              "does. No level is out of reach for memory.", ""]
    if rep.skipped:
        lines += ["Skipped in this run (sizes from the finest level run: pairs per row times "
                  "rows; time at that level's measured rate):", "",
                  "| δ | h | M | pairs | est. s | why |", "|---|---|---|---|---|---|"]
        for s in rep.skipped:
            est = "-" if s.seconds is None else f"{s.seconds:.0f}"
            lines.append(f"| {s.delta:g} | {s.h:g} | {s.targets} | {s.pairs:.2e} | {est} | "
                         f"{s.reason} |")
        lines.append("")
    elif 3 in rep.dims:
        lines += ["Every level of every table was run.", ""]


# -- the investigation ---------------------------------------------------------------------
def _closure_max(dim, operator, coords):
    """Largest |exact| over the closed domain, by dense sampling (axis: xi_1 = 1e-6)."""
    p = paper_problem(dim)
    n = {1: 4001, 2: 801}[dim]
    axes = [np.linspace(max(a, 1e-6) if (k == 0 and coords != "cartesian") else a, b,
                        n if k == 0 else (n + 1) // 2 if dim == 2 else n)
            for k, (a, b) in enumerate(zip(p.lower, p.upper, strict=True))]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    return float(np.abs(p.exact(operator, pts, coords)).max())


def _lambda_table(rep, dim, lines):
    """Lambda implied by the printed relative column against two rules of ours.

    Returns the row labels consistent with (both, particles only, closed domain only, neither).
    """
    t = TABLES[dim]
    lines += ["| row | implied by the print (±rounding) | max over particles | max over the "
              "closed domain |", "|---|---|---|---|"]
    out = ([], [], [], [])
    for st in rep.main(dim):
        lv = st.levels[t.relative_index]
        for r in compare(st, t):
            if r.paper_relative is None:
                continue
            implied = r.paper[t.relative_index] / r.paper_relative
            # half a unit of the per-cent column's 3rd decimal and of the 4th digit of ||e||
            tol = 5e-6 / r.paper_relative + 5e-4
            on_particles = lv.scales[r.operator]
            closure = _closure_max(dim, r.operator, st.coords)
            label = f"{NAMES[r.operator]} {st.coords}"
            fits = (abs(implied / on_particles - 1) <= tol, abs(implied / closure - 1) <= tol)
            out[{(True, True): 0, (True, False): 1, (False, True): 2,
                 (False, False): 3}[fits]].append(label)
            lines.append(f"| {label} | {implied:.4g} (±{100 * tol:.2f} %) | {on_particles:.4g} "
                         f"| {closure:.4g} |")
    return out


def _lambda_verdict(groups):
    names = ("either rule (the print is too coarse to tell)",
             "the largest |exact| over the particles (our Λ)",
             "the largest |exact| over the closed domain", "neither")
    text = "; ".join(f"{n}: {', '.join(g)}" for n, g in zip(names, groups, strict=True) if g)
    return ["", f"Within the rounding of the print, Λ is {text}.", ""]


def _gap_1d(rep, lines):
    t = TABLES[1]
    main = {st.coords: st for st in rep.main(1)}
    exact = {c: rep.variant(f"1d/{c}/exact-ghosts") for c in main}
    lines += ["### 1. The 1D Laplacian rows: the ghost values beyond x = 0", ""]
    if any(v is None for v in exact.values()):
        lines += ["(Variants not run: `reproduce --no-variants`.)", ""]
        return
    dev_main = _dev(_rows(rep, 1))
    lines += [
        "With exact ghost values everywhere the Laplacian rows of Table 2 come out below the "
        "print; with the ghosts beyond ξ₁ = 0 carrying **mirror** values (scalars "
        "f(-ξ₁) := f(ξ₁), the ξ₁ component of V reversed; exact values beyond ξ₁ = 1) every "
        f"entry of Table 2 agrees with the print to {_pct(dev_main, 3)} (4 printed digits), "
        "in all three systems:", "",
        "| system | ghosts beyond x = 0 | Δf printed/ours at h = 0.02, 0.01, 0.005, 0.0025 | "
        "max dev. of f, ∇·V, ∇·(λ∇φ) |", "|---|---|---|---|"]
    for c, st in main.items():
        for label, s in (("mirror (paper's set-up)", st), ("exact values", exact[c])):
            rows = compare(s, t)
            lines.append(f"| {c} | {label} | {_ratios(rows, 'laplacian')} | "
                         f"{_pct(_dev(rows, {'f', 'divergence', 'dissipation'}), 3)} |")
    cart, cart_exact = main["cartesian"], exact["cartesian"]
    own = cart_exact.levels[-1].errors["laplacian"] / cart_exact.levels[-1].h ** 2
    lines += ["", "The extra Laplacian error, (‖ε‖ mirror - ‖ε‖ exact) / h², against the closed "
              "form of `investigation.axis_ghost_excess`:", "",
              "| h | measured | closed form |", "|---|---|---|"]
    for a, b in zip(cart.levels, cart_exact.levels, strict=True):
        measured = (a.errors["laplacian"] - b.errors["laplacian"]) / a.h**2
        lines.append(f"| {a.h:g} | {measured:.4f} | {axis_ghost_excess(a.h):.4f} |")
    limit = axis_ghost_excess(1e-6)
    sens = stencil_sensitivity(0.006, 0.0025)
    lines += [
        "", "Why the Laplacian, and by this much:", "",
        "* At δ = 1 in 1D the neighbours are i ± 1, S_i = 1 and the Brookshaw sum (Eq. 8) is "
        "the three-point difference (f_{i-1} - 2 f_i + f_{i+1}) / h² (the lattice moment "
        f"`lattice_moments(1, 1.0)` is m = {lattice_moments(1, 1.0)['gradient']:.12f}, no "
        "plateau). Its mean error is the scheme's own O(h²) plus the first row's ghost error "
        "divided by h².",
        "* f = x² sin(2.5πx) is odd: the mirror ghost at -h/2 carries f(h/2) instead of "
        "-f(h/2), a change 2 f(h/2) ~ a h³/4 (a = 2.5π) that enters the first row over h², so "
        f"the mean (M = 1/h rows) by ~ (a/4) h² = {limit:.4f} h², against the scheme's own "
        f"{own:.1f} h² (Cartesian, h = 0.0025): +{100 * limit / own:.2f} %, the same at every "
        "h because both are O(h²); the radial terms dilute it in the other systems.",
        "* The same ghost changes the interpolation (Eq. 4) by O(h³) in one row, O(h⁴) in the "
        "mean. V₁ = f is odd and the mirror reverses the radial component, so its mirror value "
        "is the exact one. In the dissipation (Eq. 9) the pair across x = 0 carries "
        "(λ_i + λ_j)(φ_i - φ_j) with φ = cos(2.5πx) even, so it is the same under both rules. "
        "Those rows cannot tell the rules apart (table: identical deviations); the Laplacian "
        "rows pick the mirror rule in all three systems.",
        "* In cylindrical and spherical coordinates the mirror rule is the physical one (a "
        "scalar is even across the axis, the radial component odd); the analytic continuation "
        "of x² sin(2.5πx) to x < 0 is not a field regular at the axis. The paper evidently used "
        "the same ghost rule in its 1D Cartesian runs.",
        "* Ruled out first: a wider stencil. Giving the i ± 2 neighbours the weight b = 0.006 "
        "(`investigation.stencil_sensitivity`, second moment kept at 1) raises the h = 0.0025 "
        f"Laplacian error by {_pct(sens['laplacian'])} and the dissipation error by "
        f"{_pct(sens['dissipation'])}: Eqs. 8 and 9 share their weights, and the printed "
        "dissipation rows match ours to 4 digits. A constant rescaling of the weights "
        "(regularised r², another normalisation) gives an O(1) error floor, excluded by the "
        "printed p̂ ~ 2.", "",
        "The relative-error column (‖ε‖ / Λ at h = 0.01): Λ implied by the print against two "
        "rules:", ""]
    lines += _lambda_verdict(_lambda_table(rep, 1, lines))


def _gap_2d(rep, lines):
    t = TABLES[2]
    main = {st.coords: st for st in rep.main(2)}
    cart = main.get("cartesian")
    if cart is None:
        return
    rows = {r.operator: r for r in compare(cart, t)}
    m = lattice_moments(2, 1.5)["gradient"]
    cross = moment_crossing(2, 1.5, 1.55)
    m3 = lattice_moments(3, 2.0)["gradient"]
    pinned = _dev([rows[o] for o in ("f", "laplacian", "curl")], columns=[3])
    lines += ["### 2. The 2D derivative rows (not explained; the evidence)", "",
              "Printed/ours (Cartesian, paper's set-up), per level h = 0.02, 0.01, 1/150, 0.005:",
              ""]
    lines += [f"* {NAMES[o]}: {_ratios(list(rows.values()), o)}" for o in rows
              if t.row(o, "cartesian", 1.5) is not None]
    lines += [
        "", "1. **The set-up is pinned at h = 0.005.** There our Cartesian f, Δf and [∇×V] "  # noqa: RUF001
        f"agree with the print to {_pct(pinned, 3)}. On a ghosted lattice the test fields are "
        "sums of plane waves, which the operators multiply by lattice symbols; each of these "
        "errors is a fixed combination of those symbols at the fields' wave vectors, so three "
        "independent 4-digit matches fix the kernel, δ, the lattice, the ghost values "
        "of f and V, the Brookshaw weights and the kernel gradient at that level. The exact "
        "values are those of Eqs. 43-47 (checked against sympy and finite differences in "
        "`tests/test_problems.py`); point 5 compares the Λ implied by the relative-error "
        "column with ours.",
        "2. **Our derivative errors carry a plateau that partly cancels the h² term.** On the "
        "2D lattice at δ = 1.5 the Shepard-corrected gradient/Brookshaw moment is "
        f"m = {m:.6f} (`lattice_moments(2, 1.5)`; m = 1 exactly in 1D at δ = 1, and "
        f"m = {m3:.6f} in 3D at δ = 2.0, section 3). Each derivative error "
        "is then about abs((m - 1) exact + c h² (...)): here the two parts have opposite signs, "
        "so our errors fall faster than h² and then turn (Δf, successive orders "
        + ", ".join(f"{p:.2f}" for p in cart.orders("laplacian"))
        + "), whereas the printed rows fall like h² (point 4). m(δ) = 1 at "
        f"δ = {cross:.4f} (`moment_crossing`), so near δ = 1.5 the derivative errors are very "
        "sensitive to δ while f is not:", ""]
    if rep.scan:
        deltas = np.array(SCAN_DELTAS)
        i0, i1 = int(np.argmin(abs(deltas - 1.49))), int(np.argmin(abs(deltas - 1.51)))
        lines += ["| row | ‖ε‖ at h = 0.005, δ = 1.49 | δ = 1.51 | factor |", "|---|---|---|---|"]
        for op, vals in rep.scan.items():
            a, b = vals[i0, -1], vals[i1, -1]
            lines.append(f"| {NAMES[op]} | {a:.4e} | {b:.4e} | {b / a:.3f} |")
        lines += ["", "3. **No single δ, correction or ghost rule reproduces the rows.** The "
                  f"δ scan (δ = {deltas[0]:g} ... {deltas[-1]:g}, Cartesian; figure below) "
                  "gives, for each printed value, the δ at which ours meets it:", ""]
        lines += ["| row | " + " | ".join(f"h = {s}" for s in t.h_printed) + " |",
                  "|---|" + "---|" * len(t.h)]
        for op, vals in rep.scan.items():
            printed = t.row(op, "cartesian", 1.5)
            if printed is None:
                continue
            cells = []
            for j, p in enumerate(printed.errors):
                e = np.log(vals[:, j]) - np.log(p)
                hits = [deltas[i] - e[i] * (deltas[i + 1] - deltas[i]) / (e[i + 1] - e[i])
                        for i in range(len(deltas) - 1) if e[i] * e[i + 1] <= 0]
                cells.append(", ".join(f"{d:.3f}" for d in hits) if hits else "none")
            lines.append(f"| {NAMES[op]} | " + " | ".join(cells) + " |")
        near = {}
        for op, vals in rep.scan.items():
            printed = t.row(op, "cartesian", 1.5)
            if printed is None or op == "f":
                continue
            for j in (2, 3):
                e = np.log(vals[:, j]) - np.log(printed.errors[j])
                hits = [deltas[i] - e[i] * (deltas[i + 1] - deltas[i]) / (e[i + 1] - e[i])
                        for i in range(len(deltas) - 1) if e[i] * e[i + 1] <= 0]
                if hits:
                    near[(op, j)] = min(hits, key=lambda d: abs(d - cross))
        if near:
            lo, hi = min(near.values()), max(near.values())
            lines += ["", "At the two finest levels every printed derivative value is met by "
                      f"ours at a δ between {lo:.3f} and {hi:.3f}, around δ = {cross:.4f} where "
                      "m = 1, whereas f is met at δ = 1.500: the printed derivative rows "
                      "behave like a plateau-free version of the scheme, its interpolation "
                      "row like the scheme at the stated δ."]
        lines += ["", "![δ scan](figures/table4_delta_scan.png)", "",
                  "Other variants run by `reproduce` (max abs(printed/ours - 1) over the four "
                  "levels):", ""]
    lines += ["| variant | f | Δf | ∇·V | [∇×V] | ∇·(λ∇φ) |", "|---|---|---|---|---|---|"]  # noqa: RUF001
    for key in ("2d/cartesian", "2d/cartesian/mirror-ghosts", "2d/cartesian/no-correction",
                "2d/cylindrical", "2d/cylindrical/exact-ghosts", "2d/cylindrical/no-correction"):
        st = rep.variant(key)
        if st is None:
            continue
        rs = compare(st, t)
        lines.append(f"| {key} | " + " | ".join(
            _pct(_dev(rs, {op}), 1) for op in ("f", "laplacian", "divergence", "curl",
                                               "dissipation")) + " |")
    io, ip = implied_orders(t), implied_orders(t, printed_h=True)
    lines += ["", "4. **The printed table is internally consistent.** Orders implied by adjacent "
              "printed columns (Eq. 38) with h = 1/150, and the last pair with the printed "
              "0.0067:", "", "| row | implied (h = 1/150) | last pair, 0.0067 | printed p̂ |",
              "|---|---|---|---|"]
    for key, row in t.rows.items():
        lines.append(f"| {NAMES[key[0]]} {key[1]} | "
                     + ", ".join(f"{p:.4f}" for p in io[key]) + f" | {ip[key][-1]:.4f} | "
                     f"{row.order:.5f} |")
    lines += ["", "The printed p̂ is Eq. 38 between the last two columns with η = 4/3 (not the "
              "stated 1.34): the columns are what the authors computed with.", "",
              "5. **Λ and the relative-error column.** Λ implied by the print (‖ε‖ / relative, "
              "h = 0.01) against two rules:", ""]
    lines += _lambda_verdict(_lambda_table(rep, 2, lines))
    f_row = rows["f"]
    derivs = [o for o in ("laplacian", "divergence", "curl", "dissipation") if o in rows]
    other = [x for o in derivs for k, x in enumerate(rows[o].ratios)
             if x is not None and abs(x - 1) > 5e-4]
    lo_r, hi_r = min(other), max(other)
    implied = [p for key, p in io.items() if key[0] in derivs and key[1] == "cartesian"]
    lo_p, hi_p = float(min(p.min() for p in implied)), float(max(p.max() for p in implied))
    dip = int(np.argmin(cart.errors("laplacian")))
    lines += ["The f entry's 0.597 % with ‖ε‖ = 5.792e-3 "
              f"implies Λ = {f_row.paper[1] / f_row.paper_relative:.3f} where |f| ≤ 1, and its "
              "5.792e-3 "
              f"is {_pct(f_row.ratios[1] - 1)} above ours while the row's other three columns "
              f"are within {_pct(_dev([f_row], columns=[0, 2, 3]))}: a slip in the printed "
              "f entry at h = 0.01.", "",
              "**Conclusion.** At h = 0.005 our Cartesian f, Δf and curl are the paper's to 4 "
              "digits; elsewhere the printed Cartesian derivative rows are "
              f"{lo_r:.2f} to {hi_r:.2f} times ours, and they fall at every step (implied "
              f"orders {lo_p:.2f} to {hi_p:.2f}), which Eqs. 4-9 on this lattice at δ = 1.5 "
              f"cannot do: their moment error m - 1 = {m - 1:.2e} sets a plateau of that "
              "relative size, which our h² term crosses (our Δf error is smallest at h = "
              f"{t.h_printed[dip]} and grows again after it). We found no single "
              "set-up that gives the printed rows at every level: the printed 2D derivative "
              "rows cannot all be what Eqs. 4-9 give on the stated lattice and δ, and the "
              "paper does not say what else was used. Our Table 4 is what Eqs. 4-9 give on "
              "the stated set-up.", ""]


def _gap_3d(rep, lines):
    t = TABLES[3]
    ours = {st.delta: st for st in rep.main(3)}
    lines += ["### 3. Table 6: the curl at δ = 2.5 and the finest columns", "",
              "The divergence and curl of the 3D test field (plane waves along face diagonals, "
              "Eqs. 51-53) share one lattice symbol, so on a ghosted lattice "
              "‖ε_div‖ / ‖ε_curl‖ is a constant of the lattice for any kernel, δ or correction "
              "(`investigation.plane_wave_ratio`, tested for several δ and without correction). "
              "The printed rows must obey it:", "",
              "| h | lattice constant | printed δ = 2.0 | printed δ = 2.5 | ours δ = 2.0 | "
              "ours δ = 2.5 |", "|---|---|---|---|---|---|"]
    for k, h in enumerate(t.h):
        cells = []
        for d in (2.0, 2.5):
            dv, cv = t.row("divergence", "cartesian", d), t.row("curl", "cartesian", d)
            cells.append(f"{dv.errors[k] / cv.errors[k]:.4f}")
        for d in (2.0, 2.5):
            lv = _level(ours[d], h) if d in ours else None
            cells.append(f"{lv.errors['divergence'] / lv.errors['curl']:.4f}" if lv else "-")
        lines.append(f"| {h:g} | {plane_wave_ratio(h):.4f} | " + " | ".join(cells) + " |")
    broken = {}
    for d in (2.0, 2.5):
        dv, cv = t.row("divergence", "cartesian", d), t.row("curl", "cartesian", d)
        broken[d] = [k for k, h in enumerate(t.h)
                     if abs(dv.errors[k] / cv.errors[k] / plane_wave_ratio(h) - 1) > 0.01]
    lines.append("")
    for d, ks in broken.items():
        st = ours.get(d)
        if not ks:
            lines.append(f"At δ = {d:g} the printed rows obey the identity at every level "
                         "(within 1 %).")
            continue
        where = ", ".join(f"h = {t.h_printed[k]}" for k in ks)
        text = f"At δ = {d:g} the printed pair breaks it at {where}."
        if st is not None:
            rs = {r.operator: r for r in compare(st, t)}
            run = [k for k in ks if rs["curl"].ratios[k] is not None]
            if run:
                text += (" There the printed curl over ours is "
                         + ", ".join(f"{rs['curl'].ratios[k]:.4f}" for k in run)
                         + " and the printed divergence over ours "
                         + ", ".join(f"{rs['divergence'].ratios[k]:.4f}" for k in run))
                k0 = run[0]
                if abs(rs["curl"].ratios[k0] / (math.pi / 4) - 1) < 2e-4:
                    text += f" (the first is π/4 = {math.pi / 4:.4f} to the printed digits)"
                text += (": where the divergence agrees with ours, the printed curl entries "
                         "are inconsistent with the paper's own divergence entries, a slip in "
                         "the paper rather than a difference of scheme.")
        lines.append(text)
    lines.append("")
    excluded = {(2.5, "curl", k) for k in broken.get(2.5, [])} | \
        {(2.0, "curl", k) for k in broken.get(2.0, [])}
    lines += ["Column by column (max abs(printed/ours - 1) over the rows; printed curl entries "
              "that break the identity excluded), against the lattice moment m of each δ "
              "(`lattice_moments(3, δ)`):", "",
              "| δ | m - 1 | " + " | ".join(f"h = {s}" for s in t.h_printed)
              + " | rows beyond 1 % |", "|---|---|" + "---|" * len(t.h) + "---|"]
    departures = False
    for d, st in ours.items():
        rs = compare(st, t)
        m = lattice_moments(3, d)["gradient"]
        cells, beyond = [], []
        for k, h in enumerate(t.h):
            vals = [(r.operator, r.ratios[k]) for r in rs if r.ratios[k] is not None
                    and (d, r.operator, k) not in excluded]
            cells.append(_pct(max(abs(x - 1) for _, x in vals), 2) if vals else "-")
            beyond += [f"{NAMES[o]} h={h:g} ({x:.4f})" for o, x in vals if abs(x - 1) > 0.01]
        departures = departures or bool(beyond)
        lines.append(f"| {d:g} | {m - 1:+.2e} | " + " | ".join(cells) + " | "
                     + (", ".join(beyond) or "none") + " |")
    lines.append("")
    f_dev = _dev([r for st in ours.values() for r in compare(st, t)], {"f"})
    if departures:
        lines += ["Where the printed and our values part, f still agrees (to "
                  f"{_pct(f_dev, 3)} at every level run), which fixes h and δ, and the "
                  "derivative rows part by more where |m - 1| is "
                  "larger: our derivative errors carry the plateau (m - 1) x exact of the "
                  "lattice moment (as in 2D), which shows once the h² error has fallen to its "
                  "size, while the printed rows keep falling like h². Our observed orders "
                  "between those levels are then off the printed p̂ (the orders check counts "
                  "only rows reproduced at both finest levels).", ""]


# -- the report ----------------------------------------------------------------------------
def write_report(rep: Reproduction, out_dir, *, command: str = "sparse-meshfree reproduce",
                 figures: bool = True) -> Path:
    """Write ``verification.md`` (and its figures under ``figures/``) into ``out_dir``.

    Parameters
    ----------
    rep : Reproduction
    out_dir : str or Path
        Usually the repository's ``docs/``.
    command : str, optional
        The command line that made the report (recorded in it).
    figures : bool, optional
        Write the figures too.

    Returns
    -------
    Path
        The markdown file.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if figures:
        write_figures(rep, out_dir / "figures")
    lines = [
        "# Verification: the paper's Tables 2, 4 and 6 from the assembled matrices", "",
        f"Generated by `{command}` on {datetime.date.today().isoformat()} (commit "
        f"{_git_commit()}, Python {platform.python_version()}, {os.cpu_count()} cores): "
        f"{rep.seconds:.0f} s wall, peak RSS {rep.peak_memory_mib:.0f} MiB. Do not edit by "
        "hand: rerun the command.", ""]
    if not rep.full and 3 in rep.dims:
        lines += ["This is the default run (3D at h = 0.02 and 0.0125). The same report with "
                  "every level, made by `sparse-meshfree reproduce --full --out docs/full`, is "
                  "[full/verification.md](full/verification.md).", ""]
    lines += [
        "Each error is the mean absolute error over the in-domain particles (Eq. 36) of an "
        "assembled CSR operator applied to the paper's test functions (Eqs. 39-53), against "
        "their exact values. `paper/ours` is the printed value over ours; `p̂` is Eq. 38 "
        "between the table's two finest levels (the printed p̂ column); the relative error "
        "is ‖ε‖ / Λ at h = 0.01, Λ the largest |exact| over the in-domain particles.", "",
        "## Checks", "", "| check | measured | target | |", "|---|---|---|---|"]
    for c in checks(rep):
        status = "not run" if c.passed is None else ("pass" if c.passed else "**fail**")
        lines.append(f"| {c.name} ({c.detail}) | {c.format(c.measured)} | <= "
                     f"{c.format(c.target)} | {status} |")
    lines += ["", "## Set-up", "", "| item | value |", "|---|---|",
              "| particles | cell-centred lattices `x_i = (i + 1/2) h` on [0,1] (1D), "
              "[0,1] x [0,0.5] (2D), [0,1]^3 (3D); volumes h^d |",
              "| kernel | cubic B-spline, l = δh, support 2l; zero-order RKPM (Shepard), n = 0 |",
              "| boundaries | ceil(2δ) + 1 ghost layers beyond every face carrying exact values, "
              "except beyond ξ₁ = 0 in 1D and in 2D cylindrical: mirror values (scalars even, "
              "ξ₁ component of V odd; investigation 1) |",
              "| radial systems | ghosts continue to negative ξ₁; Eq. 11 uses abs(ξ₁ of j) |",
              "| vector rows | mean over all components (the mean of the component norms) |", ""]
    sections = {1: (_section_1d, _gap_1d), 2: (_section_2d, _gap_2d), 3: (_section_3d, _gap_3d)}
    present = [d for d in (1, 2, 3) if rep.main(d)]
    missing = [f"Table {TABLES[d].number}" for d in (1, 2, 3) if d not in present]
    if missing:
        lines += [f"Not run here: {', '.join(missing)} (`--dims`).", ""]
    for d in present:
        sections[d][0](rep, lines)
    _section_levels(rep, lines)
    lines += ["## Where our figures differ from the paper's, and why", ""]
    for d in present:
        sections[d][1](rep, lines)
    path = out_dir / "verification.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
