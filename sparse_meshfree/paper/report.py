"""``docs/verification.md``: the reproduction report, rendered from a :class:`Reproduction`.

:func:`write_report` writes the markdown (tables side by side, figures, levels
run and skipped, and the evidence where our figures differ). Every number in
it is computed by :mod:`~sparse_meshfree.paper.evidence` (and, below it,
:mod:`~sparse_meshfree.paper.investigation`); this module only formats them.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path

import numpy as np

from ..files import StagedFiles
from .comparison import NAMES, compare, markdown_table
from .evidence import (
    DIFFERENCES,
    REPRODUCED,
    Check,
    checks,
    deviation,
    ghost_rule,
    lambda_rules,
    reproduced_orders,
    section_titles,
    table4_evidence,
    table6_evidence,
)
from .figures import plot_contours, plot_convergence, plot_delta_scan, plot_profiles
from .problems import paper_problem
from .reproduction import SCAN_DELTAS, Reproduction
from .tables import TABLES

__all__ = ["REPRODUCED", "Check", "checks", "reproduced_orders", "write_figures", "write_report"]

_FIG_1D = {"cartesian": 1, "cylindrical": 2, "spherical": 3}


def write_figures(rep: Reproduction, fig_dir: Path, *, staged: StagedFiles | None = None
                  ) -> dict[str, Path]:
    """Write every figure of the report.

    Parameters
    ----------
    rep : Reproduction
    fig_dir : Path
    staged : StagedFiles, optional
        Write through it (the figures then appear when it commits); default: each file
        atomically on its own.

    Returns
    -------
    dict of str to Path
    """
    figs = {}
    own = staged is None
    staged = StagedFiles(fig_dir) if own else staged
    with staged if own else _noop():
        _figures(rep, fig_dir, staged, figs)
    return figs


class _noop:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


def _figures(rep, fig_dir, staged, figs):
    def put(key, fn, name, *a, **k):
        with staged.open(name) as fh:
            figs[key] = fn(*a, fig_dir / name, file=fh, **k)

    for dim, number in ((1, 4), (2, 7), (3, 9)):
        studies = rep.main(dim)
        if not studies:
            continue
        titles = [st.coords if dim < 3 else f"δ = {st.delta:g}" for st in studies]
        put(f"convergence{dim}", plot_convergence, f"fig{number}_convergence_{dim}d.png",
            studies, table=TABLES[dim], titles=titles,
            suptitle=f"{dim}D: error norm against h (paper's Fig. {number})")
    for st in rep.main(1):
        put(f"profiles/{st.coords}", plot_profiles,
            f"fig{_FIG_1D[st.coords]}_profiles_1d_{st.coords}.png", st)
    for st, number in zip(rep.main(2), (5, 6), strict=False):
        put(f"contours/{st.coords}", plot_contours,
            f"fig{number}_contours_2d_{st.coords}.png", st, problem=paper_problem(2))
    if rep.scan:
        t = TABLES[2]
        paper = {op: (t.row(op, "cartesian", 1.5).errors if t.row(op, "cartesian", 1.5)
                      else None) for op in rep.scan}
        put("scan", plot_delta_scan, "table4_delta_scan.png", np.array(SCAN_DELTAS),
            t.h_printed, rep.scan, paper=paper)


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
def _lambda_table(rep, dim, lines):
    """Lambda implied by the printed relative column against two rules of ours.

    Returns the row labels consistent with (both, particles only, closed domain only, neither).
    """
    lines += ["| row | implied by the print (±rounding) | max over particles | max over the "
              "closed domain |", "|---|---|---|---|"]
    out = ([], [], [], [])
    for row in lambda_rules(rep, dim):
        out[{(True, True): 0, (True, False): 1, (False, True): 2,
             (False, False): 3}[row.fits]].append(row.label)
        lines.append(f"| {row.label} | {row.implied:.4g} (±{100 * row.tolerance:.2f} %) | "
                     f"{row.on_particles:.4g} | {row.closure:.4g} |")
    return out


def _lambda_verdict(groups):
    names = ("either rule (the print is too coarse to tell)",
             "the largest |exact| over the particles (our Λ)",
             "the largest |exact| over the closed domain", "neither")
    text = "; ".join(f"{n}: {', '.join(g)}" for n, g in zip(names, groups, strict=True) if g)
    return ["", f"Within the rounding of the print, Λ is {text}.", ""]


def _gap_1d(rep, lines):
    lines += [f"### {section_titles()[1]}", ""]
    ev = ghost_rule(rep)
    if ev is None:
        lines += ["(Variants not run: `reproduce --no-variants`.)", ""]
        return
    dev_main = ev.deviation
    lines += [
        "With exact ghost values everywhere the Laplacian rows of Table 2 come out below the "
        "print; with the ghosts beyond ξ₁ = 0 carrying **mirror** values (scalars "
        "f(-ξ₁) := f(ξ₁), the ξ₁ component of V reversed; exact values beyond ξ₁ = 1) every "
        f"entry of Table 2 agrees with the print to {_pct(dev_main, 3)} (4 printed digits), "
        "in all three systems:", "",
        "| system | ghosts beyond x = 0 | Δf printed/ours at h = 0.02, 0.01, 0.005, 0.0025 | "
        "max dev. of f, ∇·V, ∇·(λ∇φ) |", "|---|---|---|---|"]
    for c, both in ev.systems.items():
        for label, rows in (("mirror (paper's set-up)", both["mirror"]),
                            ("exact values", both["exact"])):
            lines.append(f"| {c} | {label} | {_ratios(rows, 'laplacian')} | "
                         f"{_pct(deviation(rows, {'f', 'divergence', 'dissipation'}), 3)} |")
    own = ev.scheme_constant
    lines += ["", "The extra Laplacian error, (‖ε‖ mirror - ‖ε‖ exact) / h², against the closed "
              "form of `investigation.axis_ghost_excess`:", "",
              "| h | measured | closed form |", "|---|---|---|"]
    for h, measured, closed in ev.excess:
        lines.append(f"| {h:g} | {measured:.4f} | {closed:.4f} |")
    limit, sens = ev.limit, ev.sensitivity
    lines += [
        "", "Why the Laplacian, and by this much:", "",
        "* At δ = 1 in 1D the neighbours are i ± 1, S_i = 1 and the Brookshaw sum (Eq. 8) is "
        "the three-point difference (f_{i-1} - 2 f_i + f_{i+1}) / h² (the lattice moment "
        f"`lattice_moments(1, 1.0)` is m = {ev.moment:.12f}, no "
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
    ev = table4_evidence(rep)
    if ev is None:
        return
    rows, m, cross, m3 = ev.rows, ev.moment, ev.crossing, ev.moment_3d
    lines += [f"### {section_titles()[2]}", "",
              "Printed/ours (Cartesian, paper's set-up), per level h = 0.02, 0.01, 1/150, 0.005:",
              ""]
    lines += [f"* {NAMES[o]}: {_ratios(list(rows.values()), o)}" for o in rows
              if t.row(o, "cartesian", 1.5) is not None]
    lines += [
        "", "1. **The set-up is pinned at h = 0.005.** There our Cartesian f, Δf and [∇×V] "  # noqa: RUF001
        f"agree with the print to {_pct(ev.pinned, 3)}. On a ghosted lattice the test fields "
        "are sums of plane waves, which the operators multiply by lattice symbols; each of these "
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
        + ", ".join(f"{p:.2f}" for p in ev.orders)
        + "), whereas the printed rows fall like h² (point 4). m(δ) = 1 at "
        f"δ = {cross:.4f} (`moment_crossing`), so near δ = 1.5 the derivative errors are very "
        "sensitive to δ while f is not:", ""]
    if rep.scan:
        deltas = np.array(SCAN_DELTAS)
        lines += ["| row | ‖ε‖ at h = 0.005, δ = 1.49 | δ = 1.51 | factor |", "|---|---|---|---|"]
        for op, (a, b) in ev.sensitivity.items():
            lines.append(f"| {NAMES[op]} | {a:.4e} | {b:.4e} | {b / a:.3f} |")
        lines += ["", "3. **No single δ, correction or ghost rule reproduces the rows.** The "
                  f"δ scan (δ = {deltas[0]:g} ... {deltas[-1]:g}, Cartesian; figure below) "
                  "gives, for each printed value, the δ at which ours meets it:", ""]
        lines += ["| row | " + " | ".join(f"h = {s}" for s in t.h_printed) + " |",
                  "|---|" + "---|" * len(t.h)]
        for op, per_level in ev.matches.items():
            cells = [", ".join(f"{d:.3f}" for d in hits) if hits else "none"
                     for hits in per_level]
            lines.append(f"| {NAMES[op]} | " + " | ".join(cells) + " |")
        if ev.near_crossing:
            lo, hi = ev.near_crossing
            lines += ["", "At the two finest levels every printed derivative value is met by "
                      f"ours at a δ between {lo:.3f} and {hi:.3f}, around δ = {cross:.4f} where "
                      "m = 1, whereas f is met at δ = 1.500: the printed derivative rows "
                      "behave like a plateau-free version of the scheme, its interpolation "
                      "row like the scheme at the stated δ."]
        lines += ["", "![δ scan](figures/table4_delta_scan.png)", "",
                  "Other variants run by `reproduce` (max abs(printed/ours - 1) over the four "
                  "levels):", ""]
    lines += ["| variant | f | Δf | ∇·V | [∇×V] | ∇·(λ∇φ) |", "|---|---|---|---|---|---|"]  # noqa: RUF001
    for key, devs in ev.variants.items():
        lines.append(f"| {key} | " + " | ".join(
            _pct(devs[op], 1) for op in ("f", "laplacian", "divergence", "curl",
                                         "dissipation")) + " |")
    io, ip = ev.implied, ev.implied_printed_h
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
    implied_f, slip, others = ev.f_slip
    c = ev.conclusion
    lines += ["The f entry's 0.597 % with ‖ε‖ = 5.792e-3 "
              f"implies Λ = {implied_f:.3f} where |f| ≤ 1, and its "
              "5.792e-3 "
              f"is {_pct(slip)} above ours while the row's other three columns "
              f"are within {_pct(others)}: a slip in the printed "
              "f entry at h = 0.01.", "",
              "**Conclusion.** At h = 0.005 our Cartesian f, Δf and curl are the paper's to 4 "
              "digits; elsewhere the printed Cartesian derivative rows are "
              f"{c['ratio_low']:.2f} to {c['ratio_high']:.2f} times ours, and they fall at every "
              f"step (implied orders {c['order_low']:.2f} to {c['order_high']:.2f}), which Eqs. "
              f"4-9 on this lattice at δ = 1.5 cannot do: their moment error m - 1 = {m - 1:.2e} "
              "sets a plateau of that relative size, which our h² term crosses (our Δf error is "
              f"smallest at h = {t.h_printed[c['dip']]} and grows again after it). We found no "
              "single set-up that gives the printed rows at every level: the printed 2D "
              "derivative rows cannot all be what Eqs. 4-9 give on the stated lattice and δ, "
              "and the paper does not say what else was used. Our Table 4 is what Eqs. 4-9 give "
              "on the stated set-up.", ""]


def _gap_3d(rep, lines):
    t = TABLES[3]
    ev = table6_evidence(rep)
    lines += [f"### {section_titles()[3]}", "",
              "The divergence and curl of the 3D test field (plane waves along face diagonals, "
              "Eqs. 51-53) share one lattice symbol, so on a ghosted lattice "
              "‖ε_div‖ / ‖ε_curl‖ is a constant of the lattice for any kernel, δ or correction "
              "(`investigation.plane_wave_ratio`, tested for several δ and without correction). "
              "The printed rows must obey it:", "",
              "| h | lattice constant | printed δ = 2.0 | printed δ = 2.5 | ours δ = 2.0 | "
              "ours δ = 2.5 |", "|---|---|---|---|---|---|"]
    for r in ev.ratios:
        cells = [f"{r['printed 2']:.4f}", f"{r['printed 2.5']:.4f}"] + [
            "-" if r[f"ours {d}"] is None else f"{r[f'ours {d}']:.4f}" for d in ("2", "2.5")]
        lines.append(f"| {r['h']:g} | {r['lattice']:.4f} | " + " | ".join(cells) + " |")
    lines.append("")
    for d, ks in ev.broken.items():
        if not ks:
            lines.append(f"At δ = {d:g} the printed rows obey the identity at every level "
                         "(within 1 %).")
            continue
        where = ", ".join(f"h = {t.h_printed[k]}" for k in ks)
        text = f"At δ = {d:g} the printed pair breaks it at {where}."
        row = ev.broken_rows.get(d)
        if row is not None:
            text += (" There the printed curl over ours is "
                     + ", ".join(f"{x:.4f}" for x in row["curl"])
                     + " and the printed divergence over ours "
                     + ", ".join(f"{x:.4f}" for x in row["divergence"]))
            if row["quarter_pi"]:
                text += f" (the first is π/4 = {np.pi / 4:.4f} to the printed digits)"
            text += (": where the divergence agrees with ours, the printed curl entries "
                     "are inconsistent with the paper's own divergence entries, a slip in "
                     "the paper rather than a difference of scheme.")
        lines.append(text)
    lines.append("")
    lines += ["Column by column (max abs(printed/ours - 1) over the rows; printed curl entries "
              "that break the identity excluded), against the lattice moment m of each δ "
              "(`lattice_moments(3, δ)`):", "",
              "| δ | m - 1 | " + " | ".join(f"h = {s}" for s in t.h_printed)
              + " | rows beyond 1 % |", "|---|---|" + "---|" * len(t.h) + "---|"]
    departures = False
    for d, col in ev.columns.items():
        beyond = [f"{NAMES[o]} h={h:g} ({x:.4f})" for o, h, x in col["beyond"]]
        departures = departures or bool(beyond)
        lines.append(f"| {d:g} | {col['moment_excess']:+.2e} | "
                     + " | ".join(_pct(x, 2) for x in col["deviations"]) + " | "
                     + (", ".join(beyond) or "none") + " |")
    lines.append("")
    if departures:
        lines += ["Where the printed and our values part, f still agrees (to "
                  f"{_pct(ev.f_deviation, 3)} at every level run), which fixes h and δ, and the "
                  "derivative rows part by more where |m - 1| is "
                  "larger: our derivative errors carry the plateau (m - 1) x exact of the "
                  "lattice moment (as in 2D), which shows once the h² error has fallen to its "
                  "size, while the printed rows keep falling like h². Our observed orders "
                  "between those levels are then off the printed p̂ (the orders check counts "
                  "only rows reproduced at both finest levels).", ""]


# -- the report ----------------------------------------------------------------------------
def write_report(rep: Reproduction, out_dir, *, command: str = "sparse-meshfree reproduce",
                 figures: bool = True, full_link: bool = False) -> Path:
    """Write ``verification.md`` (and its figures under ``figures/``) into ``out_dir``.

    Every file goes to a temporary file first; the figures, then the markdown, are
    renamed into place once all are complete (an interrupted run leaves the previous
    report as it was).

    Parameters
    ----------
    rep : Reproduction
    out_dir : str or Path
        ``./sparse-meshfree-output`` for a user's run, ``docs/`` for the committed report.
    command : str, optional
        The command line that made the report (recorded in it).
    figures : bool, optional
        Write the figures too.
    full_link : bool, optional
        Link ``full/verification.md`` (the committed report with every level).

    Returns
    -------
    Path
        The markdown file.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with StagedFiles(out_dir) as staged_md, StagedFiles(out_dir / "figures") as staged_figs:
        if figures:
            write_figures(rep, out_dir / "figures", staged=staged_figs)
        text = _markdown(rep, command, full_link)
        with staged_md.open("verification.md", "w") as fh:
            fh.write(text)
    return out_dir / "verification.md"


def _markdown(rep: Reproduction, command: str, full_link: bool) -> str:
    """The text of ``verification.md``."""
    lines = [
        "# Verification: the paper's Tables 2, 4 and 6 from the assembled matrices", "",
        f"Generated by `{command}` on {datetime.date.today().isoformat()} (commit "
        f"{_git_commit()}, Python {platform.python_version()}, {os.cpu_count()} cores): "
        f"{rep.seconds:.0f} s wall, peak RSS {rep.peak_memory_mib:.0f} MiB. Do not edit by "
        "hand: rerun the command.", ""]
    if not rep.full and 3 in rep.dims:
        run_3d = ", ".join(f"{h:g}" for h in rep.levels_3d)
        deltas = sorted({st.delta for st in rep.main(3)})
        at = "" if len(deltas) > 1 else f" and δ = {deltas[0]:g}" if deltas else ""
        lines += [f"This run has Table 6 at h = {run_3d}{at} only. The same report with every "
                  "level is made by `sparse-meshfree reproduce --full`"
                  + (" (committed: [full/verification.md](full/verification.md))." if full_link
                     else "."), ""]
    lines += [
        "Each error is the mean absolute error over the in-domain particles (Eq. 36) of an "
        "assembled CSR operator applied to the paper's test functions (Eqs. 39-53), against "
        "their exact values. `paper/ours` is the printed value over ours; the order column, "
        "labelled `p-hat (Eq. 38, h = a -> b)`, is Eq. 38 between the table's two finest levels "
        "(the printed p̂ column); the relative error "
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
    lines += [f"## {DIFFERENCES}", ""]
    for d in present:
        sections[d][1](rep, lines)
    return "\n".join(lines) + "\n"
