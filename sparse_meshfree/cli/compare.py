"""``sparse-meshfree compare``: the paper's scheme against each correction, per operator.

For every case (the paper's 2D lattice, a jittered cloud without ghosts, the
neighbourhood of the axis, ...) and every correction it prints the error of
each operator at each spacing, the observed order (p-hat, Eq. 38 between the
two finest spacings, and the least-squares slope over all of them) and the cost
(neighbour search and assembly of all six operators, one run each, side by side).
``--markdown --output docs/corrections.md`` refreshes the tables of the docs
between the ``<!-- compare:begin -->`` and ``<!-- compare:end -->`` markers.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from ..convergence import convergence_slope, eq38_label, observed_orders, slope_label
from ..correction import FirstOrder
from ..files import atomic_write
from ..paper.correction_study import EXACTNESS_CLOUDS, SETUPS, exactness, run_many
from ._progress import ProgressBar

#: The schemes compared: name (as typed after ``--schemes``) -> correction.
SCHEMES = {
    "raw": None,
    "0": 0,
    "1": 1,
    "1-fm": FirstOrder(laplacian="renormalised"),
    "2": 2,
    "3": 3,
    "4": 4,
}

#: What each scheme is (the help text and the tables' legend).
SCHEME_HELP = {
    "raw": "the raw kernel, no correction",
    "0": "zero-order RKPM (Shepard), the paper's scheme",
    "1": "first order (Bonet-Lok gradients, least-squares Laplacian)",
    "1-fm": "first order with Fatehi-Manzari's renormalised Laplacian",
    "2": "polynomial reproduction of degree 2",
    "3": "polynomial reproduction of degree 3",
    "4": "polynomial reproduction of degree 4",
}

#: Other names accepted for a scheme.
ALIASES = {"paper": "0", "none": "raw"}

#: The schemes of the default run (the published tables of docs/corrections.md); ``all``
#: runs every scheme of :data:`SCHEMES`.
DEFAULT_SCHEMES = ("raw", "0", "1", "1-fm")

#: Cases of the default comparison, in order.
CASES = ("lattice", "lattice-cyl", "jittered", "jittered-max", "axis", "axis-no-ghosts",
         "axis-vertex", "axis-sph1d")

BEGIN, END = "<!-- compare:begin -->", "<!-- compare:end -->"


def register(sub) -> None:
    """Add the ``compare`` command."""
    p = sub.add_parser("compare", help="error, order and cost of each correction per operator",
                       description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("--quick", action="store_true", help="coarser spacings (seconds, not minutes)")
    p.add_argument("--cases", default=",".join(CASES),
                   help=f"comma-separated cases, from: exactness, {', '.join(SETUPS)}, volumes "
                        f"(default: exactness,{','.join(CASES)},volumes)")
    p.add_argument("--schemes", default=",".join(DEFAULT_SCHEMES),
                   help="comma-separated schemes, or all: "
                        + "; ".join(f"{k}: {v}" for k, v in SCHEME_HELP.items())
                        + f" ('paper' names 0) (default: {','.join(DEFAULT_SCHEMES)})")
    p.add_argument("--markdown", action="store_true", help="markdown tables")
    p.add_argument("--output", type=Path, help="write there (between the compare markers if "
                                               "the file has them) instead of printing "
                                               "(default: print)")
    p.add_argument("--plot", type=Path, help="save a log-log figure of the errors of every "
                                             "case run (PNG; default: no figure)")
    p.set_defaults(func=run)


def _parse(text, known, what, aliases=None):
    items = [t.strip() for t in text.split(",") if t.strip()]
    if aliases is not None:
        items = list(known) if items == ["all"] else [aliases.get(t, t) for t in items]
    bad = [t for t in items if t not in known]
    if bad or not items:
        raise ValueError(f"--{what}: unknown {bad or text!r}; choose from {list(known)}")
    return items


class _Work:
    """The run's progress bar (work: particles of each case and spacing) and its log."""

    bar: ProgressBar | None = None
    done = 0.0

    @classmethod
    def add(cls, amount: float, label: str) -> None:
        cls.done += amount
        if cls.bar is not None:
            cls.bar.update(cls.done, label=label)


def _weight(setup, h) -> float:
    """Work of one case at one spacing: its particle count, ``h^-d``."""
    return float(h) ** -float(setup.dim) if hasattr(setup, "dim") else 1.0 / float(h) ** 2


def _progress(msg):
    if _Work.bar is not None:
        _Work.bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr, flush=True)


def study(setup, hs, schemes):
    """Errors (scheme -> operator -> (K,)), seconds (scheme -> (K,)) and pairs (K,)."""
    errors = {s: {op: [] for op in setup.operators} for s in schemes}
    seconds = {s: [] for s in schemes}
    pairs = []
    for h in hs:
        t0 = time.perf_counter()
        results = run_many(setup, h, [SCHEMES[s] for s in schemes])
        for s, res in zip(schemes, results, strict=True):
            for op in setup.operators:
                errors[s][op].append(res["errors"][op])
            seconds[s].append(res["seconds"])
        pairs.append(results[0]["nnz"])
        _Work.add(_weight(setup, h), f"compare {setup.name} h={h:.4g}")
        _progress(f"  {setup.name}: h = {h:.5g}, {results[0]['n']} targets, "
                  f"{results[0]['nnz']} pairs ({time.perf_counter() - t0:.1f} s)")
    return ({s: {op: np.array(v) for op, v in d.items()} for s, d in errors.items()},
            {s: np.array(v) for s, v in seconds.items()}, np.array(pairs))


def _table(headers, rows, markdown):
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    fmt = "  ".join(f"{{:{'<' if i < 2 else '>'}{w}}}" for i, w in enumerate(widths))
    return "\n".join([fmt.format(*headers)] + [fmt.format(*r) for r in rows])


def _rate(fn, hs, errors, index=None) -> float:
    """An order from :mod:`~sparse_meshfree.convergence`, nan where an error is 0 (exact)."""
    if min(errors) <= 0:
        return float("nan")
    out = fn(hs, errors)
    return float(out if index is None else out[index])


def _case_report(setup, hs, errors, seconds, pairs, markdown):
    headers = ["operator", "scheme", *(f"h = {h:.4g}" for h in hs), "p-hat", "slope"]
    rows = []
    for op in setup.operators:
        for s, per_op in errors.items():
            e = per_op[op]
            rows.append([op, s, *(f"{v:.3e}" for v in e),
                         f"{_rate(observed_orders, hs, e, -1):.2f}",
                         f"{_rate(convergence_slope, hs, e):.2f}"])
    base = "0" if "0" in seconds else next(iter(seconds))
    cost_headers = ["cost", "scheme", *(f"h = {h:.4g}" for h in hs), f"finest / {base}"]
    cost_rows = [["pairs", "", *(str(int(p)) for p in pairs), ""]]
    for s, t in seconds.items():
        cost_rows.append(["seconds", s, *(f"{v:.3f}" for v in t),
                          f"{t[-1] / seconds[base][-1]:.2f}"])
    norm = "Eq. 36 mean |error|" if setup.norm == "mean" else "max |error|"
    title = f"{setup.name}: {setup.title}"
    orders = f"p-hat: {eq38_label(hs[-2], hs[-1])}; slope: {slope_label(hs)}"
    head = f"### {title}\n\n{norm}; {orders}" if markdown else \
        f"== {title}\n   {norm}; {orders}"
    return "\n\n".join([head, _table(headers, rows, markdown), _table(cost_headers, cost_rows,
                                                                      markdown)])


def _volume_report(quick, markdown):
    """Errors on the jittered cloud with each volume estimate, for correction 0 and 1."""
    base = SETUPS["jittered"]
    hs = base.quick_hs if quick else base.hs[:-1]
    headers = ["operator", "scheme", "volumes", *(f"h = {h:.4g}" for h in hs), "p-hat"]
    rows = []
    results = {}
    for vols in ("nominal", "voronoi", "number_density"):
        setup = dataclasses.replace(base, volumes=vols)
        errors, _, _ = study(setup, hs, ["0", "1"])
        results[vols] = errors
    for op in base.operators:
        for s in ("0", "1"):
            for vols, errors in results.items():
                e = errors[s][op]
                rows.append([op, s, vols, *(f"{v:.3e}" for v in e),
                             f"{_rate(observed_orders, hs, e, -1):.2f}"])
    orders = f"p-hat: {eq38_label(hs[-2], hs[-1])}"
    head = ("### volumes: the jittered cloud with nominal h^d, clipped Voronoi and "
            f"number-density volumes\n\nEq. 36 mean |error|; {orders}" if markdown else
            f"== volumes: the jittered cloud with each volume estimate (mean |error|; "
            f"{orders})")
    return "\n\n".join([head, _table(headers, rows, markdown)])


def _exactness_report(schemes, markdown):
    """Relative errors on the polynomials each operator should reproduce (jittered clouds)."""
    rows = []
    for coords, dim, h in EXACTNESS_CLOUDS:
        _progress(f"  exactness: {coords} {dim}D, h = {h}")
        per_scheme = {s: exactness(coords, dim, h, SCHEMES[s]) for s in schemes}
        for check in per_scheme[schemes[0]]:
            rows.append([f"{coords} {dim}D", check,
                         *(f"{per_scheme[s][check]:.1e}" for s in schemes)])
    headers = ["cloud (h = 0.02, 0.05, 0.1 in 1D, 2D, 3D)", "operator and field", *schemes]
    head = ("### exactness: 20 %-jittered clouds of the unit cube, no ghosts, Voronoi volumes"
            "\n\nmax |error| / max |exact| on linear fields (interpolation, gradient, "
            "divergence, curl) and quadratics (Laplacian, dissipation)" if markdown else
            "== exactness: max relative error on linear fields / quadratics, jittered clouds")
    return "\n\n".join([head, _table(headers, rows, markdown)])


def _legend(scheme: str) -> str:
    """A scheme's name in the figure's legend."""
    return {"raw": "raw kernel", "0": "correction 0 (the paper's)",
            "1-fm": "correction 1, F&M Laplacian"}.get(scheme, f"correction {scheme}")


def _plot(path, collected):
    """Error against h: one row per case (every case run), one column per operator."""
    from matplotlib.ticker import NullFormatter

    from ..plotting import figure, save

    ops = ("gradient", "divergence", "laplacian", "dissipation")
    names = list(collected)
    fig = figure(3.3 * len(ops), 2.3 * len(names) + 1.0)
    axes = fig.subplots(len(names), len(ops), squeeze=False)
    for row, name in zip(axes, names, strict=True):
        hs, errors = collected[name]
        norm = "mean |error|" if SETUPS[name].norm == "mean" else "max |error|"
        for ax, op in zip(row, ops, strict=True):
            for s, per_op in errors.items():
                ax.loglog(hs, per_op[op], "o-", ms=3,
                          label=_legend(s))
            ref = np.asarray(per_op[op])[-1] * (np.asarray(hs) / hs[-1]) ** 2
            ax.loglog(hs, ref, "k:", lw=0.8, label="reference: slope 2")
            ax.set_title(f"{name}: {op}", fontsize=8)
            ax.set_xticks(hs, [f"1/{round(1 / h)}" for h in hs], minor=False)
            ax.set_xticks([], minor=True)
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.tick_params(labelsize=7)
            ax.grid(True, which="both", lw=0.3)
        row[0].set_ylabel(norm, fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("h", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=8)
    fig.suptitle("sparse-meshfree compare: error against h of each correction (rows: cases, "
                 "columns: operators)")
    save(fig, path)


def run(args) -> int:
    """Run the comparison and print (or write) the tables."""
    cases = _parse(args.cases, [*SETUPS, "exactness", "volumes"], "cases")
    schemes = _parse(args.schemes, SCHEMES, "schemes", ALIASES)
    if args.cases == ",".join(CASES):
        cases = ["exactness", *cases, "volumes"]
    t0 = time.perf_counter()
    total = 0.0
    for name in cases:
        if name == "exactness":
            continue
        base = SETUPS["jittered"] if name == "volumes" else SETUPS[name]
        hs = base.quick_hs if args.quick else (base.hs[:-1] if name == "volumes" else base.hs)
        total += sum(_weight(base, h) for h in hs) * (3 if name == "volumes" else 1)
    with ProgressBar("compare", total, unit="particles") as bar:
        _Work.bar, _Work.done = bar, 0.0
        try:
            parts, collected = _run_cases(args, cases, schemes)
        finally:
            _Work.bar = None
    return _finish(args, parts, collected, t0)


def _run_cases(args, cases, schemes):
    parts, collected = [], {}
    for name in cases:
        _progress(f"{name} ...")
        if name == "volumes":
            parts.append(_volume_report(args.quick, args.markdown))
            continue
        if name == "exactness":
            parts.append(_exactness_report(schemes, args.markdown))
            continue
        setup = SETUPS[name]
        hs = setup.quick_hs if args.quick else setup.hs
        errors, seconds, pairs = study(setup, hs, schemes)
        collected[name] = (hs, errors)
        parts.append(_case_report(setup, hs, errors, seconds, pairs, args.markdown))
    return parts, collected


def _finish(args, parts, collected, t0) -> int:
    command = "sparse-meshfree compare" + (" --quick" if args.quick else "") + \
        ("" if args.cases == ",".join(CASES) else f" --cases {args.cases}") + \
        ("" if args.schemes == ",".join(DEFAULT_SCHEMES) else f" --schemes {args.schemes}")
    footer = (f"Generated by `{command}` in {time.perf_counter() - t0:.0f} s (single runs on a "
              f"shared machine: compare the cost columns side by side, not across runs).")
    text = "\n\n".join([*parts, footer]) + "\n"
    if args.plot is not None:
        _plot(args.plot, collected)
        _progress(f"figure written to {args.plot}")
    if args.output is None:
        print(text, end="")
        return 0
    old = args.output.read_text() if args.output.exists() else ""
    if BEGIN in old and END in old:
        text = old[:old.index(BEGIN) + len(BEGIN)] + "\n\n" + text + "\n" + old[old.index(END):]
    with atomic_write(args.output, "w") as fh:
        fh.write(text)
    _progress(f"written to {args.output}")
    return 0
