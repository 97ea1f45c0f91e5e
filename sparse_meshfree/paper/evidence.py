"""The numbers of ``docs/verification.md``, computed from a :class:`Reproduction`.

Every function here returns numbers (dataclasses, dicts, lists), tested in
``tests/test_verification.py``; :mod:`~sparse_meshfree.paper.report` only
renders them. What each measures:

* :func:`checks`: the issue's acceptance points (deviations from the print,
  observed orders where the errors are reproduced);
* :func:`lambda_rules`: the ``Lambda`` that the printed relative-error column
  implies, against two rules of ours;
* :func:`ghost_rule`: the 1D Laplacian rows under mirror against exact ghost
  values beyond ``xi_1 = 0``, and the closed form of the difference;
* :func:`delta_matches`: for each printed 2D value, the ``delta`` at which ours
  meets it (roots of the delta scan);
* :func:`table4_evidence`, :func:`table6_evidence`: the 2D and 3D comparisons
  the report's investigation sections state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from ..moments import lattice_moments, moment_crossing
from .comparison import NAMES, RowComparison, compare
from .investigation import axis_ghost_excess, implied_orders, plane_wave_ratio, stencil_sensitivity
from .problems import paper_problem
from .reproduction import CHECKED_3D_LEVELS, SCAN_DELTAS, Reproduction
from .tables import TABLES

__all__ = [
    "DIFFERENCES",
    "NEAR",
    "REPRODUCED",
    "Check",
    "GhostRule",
    "LambdaRow",
    "Table4Evidence",
    "Table6Evidence",
    "TableVerdict",
    "checks",
    "closure_max",
    "delta_matches",
    "deviation",
    "explanations",
    "ghost_rule",
    "lambda_rules",
    "reproduced_orders",
    "section_titles",
    "table4_evidence",
    "table6_evidence",
    "table_verdicts",
]

#: A row's errors count as reproduced when both finest levels are within this of the print.
REPRODUCED = 0.01

#: A row is "near" the print when every level run is within this (but not within 1 %).
NEAR = 0.03

#: The report's section on the differences from the print (a ``##`` heading).
DIFFERENCES = "Where our figures differ from the paper's, and why"

@cache
def section_titles() -> dict[int, str]:
    """Its subsections (``###`` headings), one per table: what explains the rows that differ.

    A function, not a constant: the 2D title quotes a lattice moment, which evaluates the
    kernel (compiling it on an empty cache), so importing this module computes nothing.

    Returns
    -------
    dict of int to str
        ``{1: ..., 2: ..., 3: ...}`` (1D, 2D, Table 6).
    """
    delta = TABLES[2].deltas[0]
    return {
        1: "1. The 1D Laplacian rows: the ghost values beyond x = 0",
        2: "2. The 2D derivative rows: the lattice moment "
           f"{lattice_moments(2, delta)['gradient']:.4f} at δ = {delta:g}",
        3: "3. Table 6: the curl at δ = 2.5 and the finest columns",
    }


def explanations() -> dict[int, str]:
    """Where the report explains the rows of each table that do not match (by heading, as
    the summary of ``reproduce`` names them).

    Returns
    -------
    dict of int to str
    """
    return {d: f'verification.md, section "{title}" (under "{DIFFERENCES}")'
            for d, title in section_titles().items()}


@dataclass(frozen=True)
class TableVerdict:
    """How one study's rows compare with the printed table.

    Attributes
    ----------
    title : str
        ``"Table 4 (2D, cartesian)"``.
    matched : list of (str, float)
        Rows within :data:`REPRODUCED` of the print at every level run, with the largest
        deviation ``abs(printed/ours - 1)``.
    near : list of (str, float)
        Rows within :data:`NEAR` (but not within 1 %).
    unmatched : list of (str, float, float)
        Other rows: smallest and largest ratio printed/ours.
    ours_only : list of str
        Rows the paper does not print.
    explanation : str or None
        Where the report discusses the unmatched rows.
    """

    title: str
    matched: list
    near: list
    unmatched: list
    ours_only: list
    explanation: str | None


def table_verdicts(rep: Reproduction) -> list[TableVerdict]:
    """One :class:`TableVerdict` per main study of a reproduction, in table order.

    Parameters
    ----------
    rep : Reproduction

    Returns
    -------
    list of TableVerdict
    """
    out = []
    for dim in (1, 2, 3):
        t = TABLES[dim]
        for st in rep.main(dim):
            label = st.coords if dim < 3 else f"delta = {st.delta:g}"
            matched, near, unmatched, ours = [], [], [], []
            for r in compare(st, t):
                ratios = [x for x in r.ratios if x is not None]
                if not ratios:
                    ours.append(NAMES[r.operator])
                    continue
                worst = max(abs(x - 1.0) for x in ratios)
                if worst <= REPRODUCED:
                    matched.append((NAMES[r.operator], worst))
                elif worst <= NEAR:
                    near.append((NAMES[r.operator], worst))
                else:
                    unmatched.append((NAMES[r.operator], min(ratios), max(ratios)))
            out.append(TableVerdict(f"Table {t.number} ({dim}D, {label})", matched, near,
                                    unmatched, ours, explanations()[dim] if unmatched else None))
    return out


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


def deviation(rows, ops=None, columns=None) -> float | None:
    """Largest ``abs(printed / ours - 1)`` over the rows (of ``ops``, at ``columns``).

    Parameters
    ----------
    rows : list of RowComparison
    ops : collection of str, optional
        Operators to include (default all).
    columns : collection of int, optional
        Level indices to include (default all).

    Returns
    -------
    float or None
        None when no entry was compared.
    """
    vals = [abs(x - 1.0) for r in rows if ops is None or r.operator in ops
            for k, x in enumerate(r.ratios) if x is not None and (columns is None or k in columns)]
    return max(vals) if vals else None


def compared_rows(rep: Reproduction, dim: int) -> list[RowComparison]:
    """Every row of the main studies of ``dim`` beside the printed table."""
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
        for r in compared_rows(rep, dim):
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
    rows1 = compared_rows(rep, 1)
    t3 = TABLES[3]
    checked = [h for h in CHECKED_3D_LEVELS if h in rep.levels_3d]
    cols = [k for k, h in enumerate(t3.h) if h in checked]
    levels = " and ".join(f"{h:g}" for h in checked) or "0.02 and 0.0125"
    rows3 = [r for st in rep.main(3) if st.delta == 2.0 for r in compare(st, t3)]
    orders = reproduced_orders(rep)
    worst = max((abs(a - b) for _, a, b in orders), default=None)
    return [
        Check("1D: every entry of Table 2", deviation(rows1), 0.03,
              "max abs(printed/ours - 1) over 4 operators x 3 systems x 4 levels"),
        Check("1D: f, divergence, dissipation",
              deviation(rows1, {"f", "divergence", "dissipation"}), 0.005,
              "max abs(printed/ours - 1)"),
        Check(f"3D, delta = 2.0: h = {levels}, every row", deviation(rows3, columns=cols),
              0.01, "max abs(printed/ours - 1) over the 6 rows"),
        Check("Observed orders where the errors are reproduced", worst, 0.05,
              f"max abs(p-hat printed - ours) over the {len(orders)} rows whose two finest "
              f"errors are within {100 * REPRODUCED:g} % of the print", kind="order"),
    ]


def closure_max(dim: int, operator: str, coords: str) -> float:
    """Largest ``|exact|`` of a paper operator over the closed domain (dense sampling).

    On the axis of a radial system the sample starts at ``xi_1 = 1e-6``.

    Returns
    -------
    float
    """
    p = paper_problem(dim)
    n = {1: 4001, 2: 801}[dim]
    axes = [np.linspace(max(a, 1e-6) if (k == 0 and coords != "cartesian") else a, b,
                        n if k == 0 else (n + 1) // 2 if dim == 2 else n)
            for k, (a, b) in enumerate(zip(p.lower, p.upper, strict=True))]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    return float(np.abs(p.exact(operator, pts, coords)).max())


@dataclass(frozen=True)
class LambdaRow:
    """The ``Lambda`` a printed relative-error entry implies, against our two rules.

    Attributes
    ----------
    label : str
        Row (operator, system).
    implied : float
        Printed ``||e|| / relative`` at the table's relative-error level.
    tolerance : float
        The rounding of the print, relative.
    on_particles, closure : float
        Our ``Lambda`` (largest ``|exact|`` over the particles) and the largest
        ``|exact|`` over the closed domain.
    """

    label: str
    implied: float
    tolerance: float
    on_particles: float
    closure: float

    @property
    def fits(self) -> tuple[bool, bool]:
        """Whether the implied value matches each rule within the rounding."""
        return (abs(self.implied / self.on_particles - 1) <= self.tolerance,
                abs(self.implied / self.closure - 1) <= self.tolerance)


def lambda_rules(rep: Reproduction, dim: int) -> list[LambdaRow]:
    """The ``Lambda`` implied by each printed relative-error entry of Table ``dim``.

    Returns
    -------
    list of LambdaRow
    """
    t = TABLES[dim]
    out = []
    for st in rep.main(dim):
        lv = st.levels[t.relative_index]
        for r in compare(st, t):
            if r.paper_relative is None:
                continue
            # half a unit of the per-cent column's 3rd decimal and of the 4th digit of ||e||
            out.append(LambdaRow(f"{NAMES[r.operator]} {st.coords}",
                                 r.paper[t.relative_index] / r.paper_relative,
                                 5e-6 / r.paper_relative + 5e-4, lv.scales[r.operator],
                                 closure_max(dim, r.operator, st.coords)))
    return out


@dataclass(frozen=True)
class GhostRule:
    """The 1D Laplacian rows under mirror (the paper's set-up) and exact ghost values.

    Attributes
    ----------
    deviation : float
        Largest deviation from the print of every Table 2 entry (mirror rule).
    systems : dict of str to dict
        Per system: ``{"mirror": rows, "exact": rows}`` (lists of RowComparison).
    excess : list of (float, float, float)
        ``(h, measured, closed form)`` of the extra Laplacian error
        ``(||e|| mirror - ||e|| exact) / h^2`` (Cartesian).
    scheme_constant : float
        The scheme's own ``||e|| / h^2`` at the finest level (Cartesian, exact ghosts).
    limit : float
        The closed form as ``h -> 0``.
    moment : float
        The 1D lattice moment at ``delta = 1`` (exactly 1: no plateau).
    sensitivity : dict of str to float
        Relative change of the Laplacian and dissipation errors with a wider stencil.
    """

    deviation: float
    systems: dict
    excess: list
    scheme_constant: float
    limit: float
    moment: float
    sensitivity: dict


def ghost_rule(rep: Reproduction) -> GhostRule | None:
    """The evidence for the ghost values beyond ``x = 0`` in Table 2 (None without variants).

    Returns
    -------
    GhostRule or None
    """
    t = TABLES[1]
    main = {st.coords: st for st in rep.main(1)}
    exact = {c: rep.variant(f"1d/{c}/exact-ghosts") for c in main}
    if not main or any(v is None for v in exact.values()):
        return None
    systems = {c: {"mirror": compare(st, t), "exact": compare(exact[c], t)}
               for c, st in main.items()}
    cart, cart_exact = main["cartesian"], exact["cartesian"]
    excess = [(a.h, (a.errors["laplacian"] - b.errors["laplacian"]) / a.h**2,
               axis_ghost_excess(a.h)) for a, b in zip(cart.levels, cart_exact.levels,
                                                       strict=True)]
    return GhostRule(
        deviation=deviation(compared_rows(rep, 1)), systems=systems, excess=excess,
        scheme_constant=cart_exact.levels[-1].errors["laplacian"] / cart_exact.levels[-1].h ** 2,
        limit=axis_ghost_excess(1e-6), moment=lattice_moments(1, 1.0)["gradient"],
        sensitivity=stencil_sensitivity(0.006, 0.0025))


def delta_matches(deltas, ours: np.ndarray, printed) -> list[list[float]]:
    """For each printed value, the deltas at which ours meets it (linear roots in log error).

    Parameters
    ----------
    deltas : (D,) float array
        The scanned deltas, ascending.
    ours : (D, L) float array
        Our errors at each delta and level.
    printed : (L,) float array
        The printed errors.

    Returns
    -------
    list of list of float
        Per level, every delta between two scanned ones where ``log ours - log
        printed`` changes sign (empty: no match within the scan).

    Examples
    --------
    >>> delta_matches([1.0, 2.0], np.array([[1.0], [4.0]]), [2.0])
    [[1.5]]
    """
    d = np.asarray(deltas, dtype=float)
    out = []
    for j, p in enumerate(printed):
        e = np.log(ours[:, j]) - np.log(p)
        out.append([float(d[i] - e[i] * (d[i + 1] - d[i]) / (e[i + 1] - e[i]))
                    for i in range(len(d) - 1) if e[i] * e[i + 1] <= 0])
    return out


#: Variants of the 2D study compared in the investigation.
VARIANTS_2D = ("2d/cartesian", "2d/cartesian/mirror-ghosts", "2d/cartesian/no-correction",
               "2d/cylindrical", "2d/cylindrical/exact-ghosts", "2d/cylindrical/no-correction")


@dataclass
class Table4Evidence:
    """The numbers of the 2D investigation (Cartesian, the paper's set-up).

    Attributes
    ----------
    rows : dict of str to RowComparison
        Cartesian rows by operator.
    moment, moment_3d : float
        Lattice moments ``m`` at delta 1.5 (2D) and 2.0 (3D).
    crossing : float
        The delta in [1.5, 1.55] at which ``m = 1``.
    pinned : float
        Largest deviation of f, Laplacian and curl at h = 0.005.
    orders : list of float
        Our successive orders of the Laplacian.
    sensitivity : dict of str to (float, float)
        Error at h = 0.005 at delta = 1.49 and 1.51 (from the scan), per operator.
    matches : dict of str to list of list of float
        :func:`delta_matches` per printed row.
    near_crossing : tuple of float or None
        Smallest and largest delta meeting the printed derivative values at the
        two finest levels (each the match closest to ``crossing``).
    variants : dict of str to dict of str to float or None
        Largest deviation per operator of each variant of :data:`VARIANTS_2D` run.
    implied, implied_printed_h : dict
        :func:`~sparse_meshfree.paper.investigation.implied_orders` with h = 1/150 and
        with the printed 0.0067.
    f_slip : tuple of float
        ``(implied Lambda of the f entry at h = 0.01, its ratio - 1, deviation of the
        other three columns)``.
    conclusion : dict of str to float
        ``ratio_low, ratio_high`` (printed/ours of the derivative rows beyond 5e-4),
        ``order_low, order_high`` (implied orders of the derivative rows), ``dip`` (index
        of our smallest Laplacian error).
    """

    rows: dict
    moment: float
    moment_3d: float
    crossing: float
    pinned: float | None
    orders: list
    sensitivity: dict = field(default_factory=dict)
    matches: dict = field(default_factory=dict)
    near_crossing: tuple | None = None
    variants: dict = field(default_factory=dict)
    implied: dict = field(default_factory=dict)
    implied_printed_h: dict = field(default_factory=dict)
    f_slip: tuple = ()
    conclusion: dict = field(default_factory=dict)


_DERIVATIVES = ("laplacian", "divergence", "curl", "dissipation")


def table4_evidence(rep: Reproduction) -> Table4Evidence | None:
    """The numbers behind the 2D investigation (None without the Cartesian study).

    Returns
    -------
    Table4Evidence or None
    """
    t = TABLES[2]
    cart = {st.coords: st for st in rep.main(2)}.get("cartesian")
    if cart is None:
        return None
    rows = {r.operator: r for r in compare(cart, t)}
    ev = Table4Evidence(
        rows=rows, moment=lattice_moments(2, 1.5)["gradient"],
        moment_3d=lattice_moments(3, 2.0)["gradient"], crossing=moment_crossing(2, 1.5, 1.55),
        pinned=deviation([rows[o] for o in ("f", "laplacian", "curl")], columns=[3]),
        orders=list(cart.orders("laplacian")))
    if rep.scan:
        deltas = np.array(SCAN_DELTAS)
        i0, i1 = int(np.argmin(abs(deltas - 1.49))), int(np.argmin(abs(deltas - 1.51)))
        ev.sensitivity = {op: (float(v[i0, -1]), float(v[i1, -1])) for op, v in rep.scan.items()}
        near = []
        for op, vals in rep.scan.items():
            printed = t.row(op, "cartesian", 1.5)
            if printed is None:
                continue
            ev.matches[op] = delta_matches(deltas, vals, printed.errors)
            if op != "f":
                near += [min(hits, key=lambda d: abs(d - ev.crossing))
                         for hits in ev.matches[op][2:4] if hits]
        ev.near_crossing = (min(near), max(near)) if near else None
    for key in VARIANTS_2D:
        st = rep.variant(key)
        if st is not None:
            rs = compare(st, t)
            ev.variants[key] = {op: deviation(rs, {op}) for op in ("f", *_DERIVATIVES)}
    ev.implied, ev.implied_printed_h = implied_orders(t), implied_orders(t, printed_h=True)
    f_row = rows["f"]
    ev.f_slip = (f_row.paper[1] / f_row.paper_relative, f_row.ratios[1] - 1,
                 deviation([f_row], columns=[0, 2, 3]))
    derivs = [o for o in _DERIVATIVES if o in rows]
    other = [x for o in derivs for x in rows[o].ratios if x is not None and abs(x - 1) > 5e-4]
    implied = [p for key, p in ev.implied.items() if key[0] in derivs and key[1] == "cartesian"]
    ev.conclusion = {"ratio_low": min(other), "ratio_high": max(other),
                     "order_low": float(min(p.min() for p in implied)),
                     "order_high": float(max(p.max() for p in implied)),
                     "dip": int(np.argmin(cart.errors("laplacian")))}
    return ev


def _level(study, h):
    hits = [lv for lv in study.levels if math.isclose(lv.h, h, rel_tol=1e-9)]
    return hits[0] if hits else None


@dataclass
class Table6Evidence:
    """The numbers of the 3D investigation.

    Attributes
    ----------
    ratios : list of dict
        Per level: ``h``, the lattice constant ``||e_div|| / ||e_curl||``
        (:func:`~sparse_meshfree.paper.investigation.plane_wave_ratio`), the printed
        ratio at delta 2.0 and 2.5, and ours (None where not run).
    broken : dict of float to list of int
        Levels at which the printed pair breaks the identity (by more than 1 %).
    broken_rows : dict of float to dict
        Where broken and run: ``{"curl": [printed/ours...], "divergence": [...],
        "quarter_pi": bool}`` (the first curl ratio is pi/4 to the printed digits).
    columns : dict of float to dict
        Per delta run: ``moment_excess`` (``m - 1``), ``deviations`` (largest deviation
        per level, identity-breaking printed curl entries excluded) and ``beyond``
        (``(operator, h, ratio)`` of the entries beyond 1 %).
    f_deviation : float or None
        Largest deviation of f over every 3D level run.
    """

    ratios: list
    broken: dict
    broken_rows: dict
    columns: dict
    f_deviation: float | None


def table6_evidence(rep: Reproduction) -> Table6Evidence:
    """The numbers behind the 3D investigation.

    Returns
    -------
    Table6Evidence
    """
    t = TABLES[3]
    ours = {st.delta: st for st in rep.main(3)}
    ratios = []
    for k, h in enumerate(t.h):
        entry = {"h": h, "lattice": plane_wave_ratio(h)}
        for d in (2.0, 2.5):
            dv, cv = t.row("divergence", "cartesian", d), t.row("curl", "cartesian", d)
            entry[f"printed {d:g}"] = dv.errors[k] / cv.errors[k]
            lv = _level(ours[d], h) if d in ours else None
            entry[f"ours {d:g}"] = lv.errors["divergence"] / lv.errors["curl"] if lv else None
        ratios.append(entry)
    broken, broken_rows = {}, {}
    for d in (2.0, 2.5):
        dv, cv = t.row("divergence", "cartesian", d), t.row("curl", "cartesian", d)
        broken[d] = [k for k, h in enumerate(t.h)
                     if abs(dv.errors[k] / cv.errors[k] / plane_wave_ratio(h) - 1) > 0.01]
        st = ours.get(d)
        if broken[d] and st is not None:
            rs = {r.operator: r for r in compare(st, t)}
            run = [k for k in broken[d] if rs["curl"].ratios[k] is not None]
            if run:
                broken_rows[d] = {
                    "curl": [rs["curl"].ratios[k] for k in run],
                    "divergence": [rs["divergence"].ratios[k] for k in run],
                    "quarter_pi": abs(rs["curl"].ratios[run[0]] / (math.pi / 4) - 1) < 2e-4}
    excluded = {(d, "curl", k) for d in broken for k in broken[d]}
    columns = {}
    for d, st in ours.items():
        rs = compare(st, t)
        devs, beyond = [], []
        for k, h in enumerate(t.h):
            vals = [(r.operator, r.ratios[k]) for r in rs if r.ratios[k] is not None
                    and (d, r.operator, k) not in excluded]
            devs.append(max(abs(x - 1) for _, x in vals) if vals else None)
            beyond += [(o, h, x) for o, x in vals if abs(x - 1) > 0.01]
        columns[d] = {"moment_excess": lattice_moments(3, d)["gradient"] - 1,
                      "deviations": devs, "beyond": beyond}
    f_dev = deviation([r for st in ours.values() for r in compare(st, t)], {"f"})
    return Table6Evidence(ratios, broken, broken_rows, columns, f_dev)
