"""Our convergence studies beside the paper's printed tables.

:func:`compare` matches the levels of a :class:`~sparse_meshfree.paper.verification.Study`
with the columns of a :class:`~sparse_meshfree.paper.PaperTable` and gives, per
operator, our errors, the printed ones and their ratio (printed / ours), the
relative error at the table's ``h = 0.01`` column and the observed order
between the table's two finest levels. :func:`text_table` and
:func:`markdown_table` lay the result out like the paper's tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..convergence import eq38_label, observed_orders
from .tables import PaperTable

__all__ = ["RowComparison", "compare", "markdown_table", "order_label", "text_table"]

NAMES = {"f": "f", "laplacian": "Δf", "gradient": "[∇f]_i", "divergence": "∇·V",
         "curl": "[∇×V]", "dissipation": "∇·(λ∇φ)"}  # noqa: RUF001 (the curl)


@dataclass
class RowComparison:
    """One operator of one study against the printed row.

    Attributes
    ----------
    operator, key : str
        Operator and row label (coordinate system or delta).
    labels : list of str
        Printed level labels (``h`` of the table's columns).
    ours, paper : list of float or None
        Per column (None: level not run, or no printed row).
    relative, paper_relative : float or None
        At the table's ``h = 0.01`` column (fractions).
    order, paper_order : float or None
        Eq. 38 between the table's two finest levels.
    slope : float or None
        Our least-squares order over the levels run.
    """

    operator: str
    key: str
    labels: list
    ours: list
    paper: list
    relative: float | None
    paper_relative: float | None
    order: float | None
    paper_order: float | None
    slope: float | None

    @property
    def ratios(self) -> list:
        """Printed / ours per column (None where either is missing)."""
        return [p / o if p is not None and o is not None and o > 0 else None
                for p, o in zip(self.paper, self.ours, strict=True)]

    @property
    def max_deviation(self) -> float | None:
        """Largest ``|printed / ours - 1|`` over the columns compared."""
        r = [abs(x - 1.0) for x in self.ratios if x is not None]
        return max(r) if r else None


def _match(h_run, h_table):
    """Index of each table level in the run (None if not run)."""
    out = []
    for ht in h_table:
        hits = [i for i, h in enumerate(h_run) if math.isclose(h, ht, rel_tol=1e-6)]
        out.append(hits[0] if hits else None)
    return out


def compare(study, table: PaperTable) -> list[RowComparison]:
    """Compare a study with the printed table, operator by operator.

    Parameters
    ----------
    study : Study
        Levels run (any subset of the table's, in any order; extra levels are ignored).
    table : PaperTable

    Returns
    -------
    list of RowComparison
        In the table's operator order, then any operator the paper does not print.
    """
    idx = _match(study.h, table.h)
    key = study.coords if table.dim < 3 else f"δ = {study.delta:g}"
    ops = [o for o in table.operators if o in study.operators]
    ops += [o for o in study.operators if o not in ops]
    fine = (len(table.h) - 2, len(table.h) - 1)
    rows = []
    for op in ops:
        printed = table.row(op, study.coords, study.delta)
        errs = study.errors(op)
        ours = [errs[i] if i is not None else None for i in idx]
        paper = list(printed.errors) if printed else [None] * len(table.h)
        rel_i = idx[table.relative_index]
        relative = study.levels[rel_i].relative(op) if rel_i is not None else None
        order = None
        if idx[fine[0]] is not None and idx[fine[1]] is not None:
            order = float(observed_orders([table.h[k] for k in fine],
                                          [ours[k] for k in fine])[0])
        rows.append(RowComparison(op, key, list(table.h_printed), ours, paper, relative,
                                  printed.relative if printed else None, order,
                                  printed.order if printed else None, study.slope(op)))
    return rows


def order_label(table: PaperTable) -> str:
    """The label of the tables' order column: Eq. 38 between the table's two finest levels.

    Examples
    --------
    >>> from sparse_meshfree.paper.tables import TABLES
    >>> order_label(TABLES[2])
    'p-hat (Eq. 38, h = 0.0067 -> 0.005)'
    """
    return eq38_label(*table.h_printed[-2:])


def _e(x):
    return "—" if x is None else f"{x:.4e}"


def _r(x):
    return "—" if x is None else f"{x:.4f}"


def _pct(x):
    return "—" if x is None else f"{100 * x:.3f}%"


def _p(x):
    return "—" if x is None else f"{x:.5f}"


def text_table(rows: list[RowComparison], table: PaperTable, title: str = "") -> str:
    """Plain-text layout like the paper's tables: ours, printed and ratio per operator.

    Parameters
    ----------
    rows : list of RowComparison
    table : PaperTable
    title : str, optional

    Returns
    -------
    str
    """
    labels = [f"h={s}" for s in table.h_printed]
    head = f"{'Object':<10}{'':<12}" + "".join(f"{s:>13}" for s in labels) \
        + f"{'rel(h=0.01)':>13}{'p-hat':>10}"
    lines = [title] if title else []
    lines += [head, "-" * len(head)]
    for r in rows:
        name = NAMES.get(r.operator, r.operator)
        lines.append(f"{name:<10}{'ours':<12}" + "".join(f"{_e(x):>13}" for x in r.ours)
                     + f"{_pct(r.relative):>13}{_p(r.order):>10}")
        if all(x is None for x in r.paper):
            lines.append(f"{'':<10}{'paper':<12}(no printed row in Table {table.number})")
        else:
            lines.append(f"{'':<10}{'paper':<12}" + "".join(f"{_e(x):>13}" for x in r.paper)
                         + f"{_pct(r.paper_relative):>13}{_p(r.paper_order):>10}")
            diff = None if r.order is None or r.paper_order is None \
                else r.paper_order - r.order
            lines.append(f"{'':<10}{'paper/ours':<12}"
                         + "".join(f"{_r(x):>13}" for x in r.ratios) + f"{'':>13}"
                         + (f"{diff:>+10.4f}" if diff is not None else f"{'—':>10}"))
    lines.append(f"p-hat column: {order_label(table)}; rel: ||e|| / Lambda at h = 0.01; "
                 f"ratio rows: printed error over ours (p-hat: printed minus ours)")
    return "\n".join(lines)


def markdown_table(rows: list[RowComparison], table: PaperTable) -> str:
    """Markdown layout: one line per operator and source (ours, paper, ratio).

    Parameters
    ----------
    rows : list of RowComparison
    table : PaperTable

    Returns
    -------
    str
    """
    labels = [f"‖ε‖ h={s}" for s in table.h_printed]
    head = ["Object", "", *labels, "rel. h=0.01", order_label(table)]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        name = NAMES.get(r.operator, r.operator)
        out.append("| " + " | ".join([name, "ours", *map(_e, r.ours), _pct(r.relative),
                                      _p(r.order)]) + " |")
        if all(x is None for x in r.paper):
            out.append("| " + " | ".join(["", "paper", f"(no printed row in Table {table.number})",
                                          *[""] * (len(r.paper) + 1)]) + " |")
        else:
            out.append("| " + " | ".join(["", "paper", *map(_e, r.paper),
                                          _pct(r.paper_relative), _p(r.paper_order)]) + " |")
            diff = None if r.order is None or r.paper_order is None \
                else f"{r.paper_order - r.order:+.4f}"
            out.append("| " + " | ".join(["", "paper/ours", *map(_r, r.ratios), "",
                                          diff or "—"]) + " |")
    return "\n".join(out)
