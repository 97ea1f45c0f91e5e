"""Accuracy against cost on irregular clouds: our corrections, RBF-FD and findiff (issue 18).

Set-up (2D, the unit square): cell-centred lattices of spacing ``h`` (jitter 0)
and lattices with every particle moved uniformly within ``+- 0.3 h`` per axis
(:func:`~sparse_meshfree.clouds.jittered_lattice`, seed :data:`SEED`), each with
:data:`GHOST_LAYERS` = 3 layers of ghost particles beyond every side. The ghosts
are jittered like the rest (the jittered lattice of the padded square
``[-3h, 1 + 3h]^2``); they carry the exact field, and only the in-domain particles
are targets (rows). Volumes are the nominal ``h^2``. Three ghost layers are a full
support for delta <= 1.5 only: at larger delta, and for the wider RBF-FD stencils,
rows next to the boundary see a truncated (or one-sided) neighbourhood, as a
solver with three ghost layers would.

Field ``f = sin(pi x) sin(pi y) + exp(x) y``, with its exact Laplacian
``-2 pi^2 sin(pi x) sin(pi y) + exp(x) y`` and gradient.

Methods: every correction of :data:`~sparse_meshfree.correction.CORRECTIONS`
(``None``, the raw kernel, is left out) at the deltas of :func:`deltas` (so the
higher orders another issue adds appear without a change here), the RBF-FD
baseline (:mod:`~sparse_meshfree.bench.rbf_fd`: r^3 + cubic with the 20 and 28
nearest, r^3 + quartic with the 45 nearest) and, on the lattice only, findiff's
finite differences of accuracy order 2, 4 and 6 (skipped with a note if findiff
is not installed).

Per (method, cloud, h): mean and max absolute Laplacian error over the targets,
the mean gradient error (over targets and components), observed orders between
successive h (``log2`` of the error ratio, h halves), nonzeros a row of the
Laplacian, its assembly time (median of :data:`PRESETS` ``repeat`` runs, the
neighbour search included: our search, the k-d tree of RBF-FD) and its bytes
(data + indices + indptr). A correction and delta whose assembly raises or logs
a warning (e.g. rows falling back to a lower order) is recorded with the
message in ``note``, and the study goes on.
"""

from __future__ import annotations

import itertools
import time
import warnings

import numpy as np
from scipy import sparse

from .. import Operators
from ..clouds import jittered_lattice
from ..correction import CORRECTIONS
from ..registry import get_operator
from . import rbf_fd
from ._util import logged_warnings, markdown_table
from .accuracy import pareto
from .irregular_solves import field

__all__ = ["GHOST_LAYERS", "PRESETS", "RBF_FD", "SEED", "cloud", "deltas", "fronts",
           "markdown", "plot", "run"]

#: Ghost layers beyond every side of the unit square.
GHOST_LAYERS = 3

#: Seed of the jittered clouds.
SEED = 18

#: Spacings, jitter fractions and timing repeats per preset.
PRESETS = {
    "small": {"h": [1 / 16, 1 / 32, 1 / 64], "jitter": [0.0, 0.3], "repeat": 3},
    "full": {"h": [1 / 32, 1 / 64, 1 / 128], "jitter": [0.0, 0.3], "repeat": 3},
}

#: RBF-FD variants: (polynomial degree m, stencil size k). k = 28, 39, 50 are the
#: nonzeros a row of our patterns at delta = 1.5, 1.75, 2.0 in 2D (the equal-nonzeros
#: comparison, :func:`equal_nonzeros`); 20 and 45 the issue's.
RBF_FD = ((3, 20), (3, 28), (3, 39), (4, 28), (4, 39), (4, 45), (4, 50))

#: findiff's accuracy orders (on the lattice only).
FINDIFF_ACC = (2, 4, 6)

_DELTAS = {0: (1.5, 2.2), 1: (1.5, 2.0)}
_HIGHER_DELTAS = (1.5, 1.75, 2.0, 2.25)

_NAMES = {0: "lattice"}


def deltas(order: int) -> tuple:
    """The deltas run for a correction of ``order`` (1.5 to 2.25 for orders >= 2)."""
    return _DELTAS.get(order, _HIGHER_DELTAS)


def _cloud_name(jitter: float) -> str:
    return _NAMES.get(jitter, f"{jitter:.0%} jitter")


def cloud(h: float, jitter: float, *, seed: int = SEED):
    """Particles of the study: the padded (jittered) lattice and its in-domain mask.

    Parameters
    ----------
    h : float
        Spacing; ``1 / h`` whole cells.
    jitter : float
        Fraction of ``h`` (0: the lattice).
    seed : int, optional

    Returns
    -------
    points : (N, 2) float array
    inside : (N,) bool array
        In-domain particles (the targets).
    """
    p = jittered_lattice([0.0, 0.0], [1.0, 1.0], h, jitter, seed=seed,
                         ghost_layers=GHOST_LAYERS)
    return np.asarray(p.points), np.asarray(p.interior)


def _timed(build, repeat):
    """``(median seconds, last result, notes)`` of ``build()`` run ``repeat`` times."""
    times, out = [], None
    with logged_warnings() as messages, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(repeat):
            t = time.perf_counter()
            out = build()
            times.append(time.perf_counter() - t)
    notes = sorted(set(messages) | {str(w.message) for w in caught})
    return float(np.median(times)), out, notes


def _errors(lap_mat, grad_mat, f, lap, grad, inside):
    got_lap = lap_mat @ f
    got_grad = get_operator("gradient").apply(grad_mat, f, 2)
    e = np.abs(got_lap - lap[inside])
    return {"lap_mean": float(e.mean()), "lap_max": float(e.max()),
            "grad_mean": float(np.abs(got_grad - grad[inside]).mean()),
            "per_row": lap_mat.nnz / lap_mat.shape[0],
            "bytes": lap_mat.data.nbytes + lap_mat.indices.nbytes + lap_mat.indptr.nbytes}


def _ours(pts, inside, h, correction, delta, repeat):
    def build():
        ops = Operators(pts, h * h, h=h, delta=delta, correction=correction, targets=inside)
        return ops, ops.laplacian()

    seconds, (ops, lap_mat), notes = _timed(build, repeat)
    grad_mat = ops.gradient()
    return seconds, lap_mat, grad_mat, notes


def _rbf(pts, inside, degree, k, repeat):
    seconds, lap_mat, notes = _timed(
        lambda: rbf_fd.laplacian(pts, degree=degree, k=k, targets=inside), repeat)
    grad_mat = rbf_fd.gradient(pts, degree=degree, k=k, targets=inside)
    return seconds, lap_mat, grad_mat, notes


def _findiff(h, acc, shape, inside, repeat):
    import findiff

    def build():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            d2 = [(findiff.Diff(a, h, acc=acc) ** 2).matrix(shape).tocsr() for a in range(2)]
        return (d2[0] + d2[1]).tocsr()[inside]

    seconds, full, notes = _timed(build, repeat)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        d1 = [findiff.Diff(a, h, acc=acc).matrix(shape).tocsr()[inside] for a in range(2)]
    lap_mat = sparse.csr_array(full)
    lap_mat.sort_indices()
    return seconds, lap_mat, sparse.csr_array(sparse.vstack(d1, format="csr")), notes


def _methods(corrections, on_lattice):
    """``(method, label, family, builder-args)`` of every method run on one cloud."""
    out = []
    for c in corrections:
        for delta in deltas(c):
            out.append(("ours", f"correction {c}, delta {delta:g}", f"correction {c}",
                        {"correction": c, "delta": delta}))
    for degree, k in RBF_FD:
        poly = {2: "quadratic", 3: "cubic", 4: "quartic"}[degree]
        out.append(("rbf-fd", f"RBF-FD r^3 + {poly}, k = {k}", f"RBF-FD r^3 + {poly}",
                    {"degree": degree, "k": k}))
    if on_lattice:
        for acc in FINDIFF_ACC:
            out.append(("findiff", f"findiff acc {acc}", "findiff", {"acc": acc}))
    return out


def _have_findiff() -> bool:
    try:
        import findiff  # noqa: F401
    except ImportError:
        return False
    return True


def _warm_up(corrections):
    """Compile (or load) every code path once on a tiny cloud, untimed."""
    pts, inside = cloud(1 / 8, 0.3)
    for c in corrections:
        for delta in deltas(c)[:1]:
            try:
                Operators(pts, 1 / 64, h=1 / 8, delta=delta, correction=c,
                          targets=inside).assemble("laplacian", "gradient")
            except Exception:  # reported by the timed run
                pass


def run(preset: str = "small", *, corrections=None, progress=None) -> list:
    """Every row of the study.

    Parameters
    ----------
    preset : {"small", "full"}
        Spacings and repeats (:data:`PRESETS`).
    corrections : list of int, optional
        Correction orders (default every order in
        :data:`~sparse_meshfree.correction.CORRECTIONS` but ``None``).
    progress : callable, optional
        ``progress(message)``.

    Returns
    -------
    list of dict
        One per (method, cloud, h): ``method`` ("ours", "rbf-fd", "findiff"), ``label``,
        ``family``, ``cloud``, ``jitter``, ``h``, ``N``, ``M``, ``per_row``, ``lap_mean``,
        ``lap_max``, ``grad_mean``, ``order_lap``, ``order_lap_max``, ``order_grad``
        (against the next coarser h; None at the coarsest), ``seconds``, ``bytes``,
        ``note``; ``operator`` = "laplacian" and ``error`` = ``lap_mean`` for
        :func:`~sparse_meshfree.bench.accuracy.pareto`. A row whose assembly failed has
        no errors and says why in ``note``.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {list(PRESETS)}, got {preset!r}")
    grid = PRESETS[preset]
    if corrections is None:
        corrections = sorted(c for c in CORRECTIONS if c is not None)
    corrections = list(corrections)
    orders = sorted(k for k in CORRECTIONS if k is not None)
    for c in corrections:
        if c not in orders:
            raise ValueError(f"corrections must hold orders of {orders}, got {c!r}")
    fd = _have_findiff()
    _warm_up(corrections)
    rows = []
    for jitter in grid["jitter"]:
        name = _cloud_name(jitter)
        for h in grid["h"]:
            pts, inside = cloud(h, jitter)
            f, grad, lap = field(pts)
            n_cells = round(1 / h) + 2 * GHOST_LAYERS
            base = {"cloud": name, "jitter": jitter, "h": h, "cells": round(1 / h),
                    "N": len(pts), "M": int(inside.sum()), "operator": "laplacian"}
            for method, label, family, args in _methods(corrections, jitter == 0 and fd):
                if progress:
                    progress(f"irregular: {name}, h = 1/{round(1 / h)}, {label}")
                repeat = grid["repeat"]
                row = {**base, "method": method, "label": label, "family": family,
                       "repeat": repeat, "note": ""}
                try:
                    if method == "ours":
                        sec, lm, gm, notes = _ours(pts, inside, h, args["correction"],
                                                   args["delta"], repeat)
                    elif method == "rbf-fd":
                        sec, lm, gm, notes = _rbf(pts, inside, args["degree"], args["k"], repeat)
                    else:
                        sec, lm, gm, notes = _findiff(h, args["acc"], (n_cells, n_cells),
                                                      np.flatnonzero(inside), repeat)
                except Exception as exc:  # recorded, the study goes on
                    rows.append({**row, "note": f"{type(exc).__name__}: {exc}"})
                    continue
                errs = _errors(lm, gm, f, lap, grad, inside)
                if not all(np.isfinite(v) for v in errs.values()):
                    rows.append({**row, "note": "; ".join(["non-finite errors", *notes])})
                    continue
                rows.append({**row, **errs, "error": errs["lap_mean"], "seconds": sec,
                             "note": "; ".join(notes)})
    if fd is False:
        rows.append({"method": "findiff", "label": "findiff", "note":
                     "findiff is not installed: the finite-difference baseline is left out "
                     "(pip install '.[bench]')"})
    _orders(rows)
    return rows


def _orders(rows) -> None:
    """Observed orders against the next coarser h, in place."""
    done = [r for r in rows if r.get("error") is not None]
    for r in done:
        for key in ("order_lap", "order_lap_max", "order_grad"):
            r.setdefault(key, None)
    keyed = {}
    for r in done:
        keyed.setdefault((r["label"], r["cloud"]), []).append(r)
    for seq in keyed.values():
        seq.sort(key=lambda r: -r["h"])
        for coarse, fine in itertools.pairwise(seq):
            ratio = np.log2(coarse["h"] / fine["h"])
            for key, err in (("order_lap", "lap_mean"), ("order_lap_max", "lap_max"),
                             ("order_grad", "grad_mean")):
                if coarse[err] > 0 and fine[err] > 0:
                    fine[key] = float(np.log2(coarse[err] / fine[err]) / ratio)


def clouds(rows) -> list:
    """The cloud names of ``rows``, lattice first."""
    return sorted({r["cloud"] for r in rows if r.get("cloud")}, key=lambda c: (c != "lattice", c))


def fronts(rows) -> dict:
    """Pareto fronts of the mean Laplacian error, per cloud.

    Returns
    -------
    dict
        ``{(cloud, "per_row"): rows at the finest h on the front of error against
        nonzeros a row, (cloud, "seconds"): rows (every h) on the front of error
        against assembly time}``, cheapest first
        (:func:`~sparse_meshfree.bench.accuracy.pareto`).
    """
    out = {}
    for c in clouds(rows):
        mine = [r for r in rows if r.get("cloud") == c and r.get("error") is not None]
        finest = min(r["h"] for r in mine)
        out[(c, "per_row")] = pareto([r for r in mine if r["h"] == finest], cost="per_row")
        out[(c, "seconds")] = pareto(mine, cost="seconds")
    return out


def _fmt_h(h):
    return f"1/{round(1 / h)}"


def summary(rows) -> list:
    """One row per (cloud, method): errors at every h, orders, cost at the finest h."""
    out = []
    for c in clouds(rows):
        labels = list(dict.fromkeys(r["label"] for r in rows if r.get("cloud") == c))
        for label in labels:
            seq = sorted((r for r in rows if r.get("cloud") == c and r["label"] == label),
                         key=lambda r: -r["h"])
            ok = [r for r in seq if r.get("error") is not None]
            s = {"cloud": c, "label": label,
                 "note": "; ".join(dict.fromkeys(r["note"] for r in seq if r.get("note")))}
            for r in ok:
                s[f"e{round(1 / r['h'])}"] = r["lap_mean"]
            if ok:
                fine = ok[-1]
                orders = [r["order_lap"] for r in ok if r.get("order_lap") is not None]
                s.update(h=fine["h"], per_row=fine["per_row"], lap_max=fine["lap_max"],
                         grad_mean=fine["grad_mean"], seconds=fine["seconds"],
                         mb=fine["bytes"] / 1e6,
                         orders=", ".join(f"{o:.2f}" for o in orders) or "-",
                         order_grad=fine.get("order_grad"))
            out.append(s)
    return out


def markdown(rows) -> str:
    """The study's tables (summary per cloud, Pareto fronts) as markdown."""
    hs = sorted({r["h"] for r in rows if r.get("h")}, reverse=True)
    finest = _fmt_h(hs[-1]) if hs else "-"
    cols = [("label", "method", ""), ("per_row", "nnz/row", ".1f")]
    cols += [(f"e{round(1 / h)}", f"mean Lap. error h={_fmt_h(h)}", ".3e") for h in hs]
    cols += [("orders", "order (mean, successive h)", ""),
             ("lap_max", f"max Lap. error {finest}", ".2e"),
             ("grad_mean", f"mean grad. error {finest}", ".2e"),
             ("order_grad", "grad. order (last)", ".2f"),
             ("seconds", f"search + assembly {finest} [s]", ".4f"),
             ("mb", "matrix [MB]", ".2f"), ("note", "note", "")]
    text = []
    summ = summary(rows)
    for c in clouds(rows):
        text += [f"**{c}** (h = {', '.join(_fmt_h(h) for h in hs)}; {GHOST_LAYERS} ghost "
                 f"layers; Laplacian errors over the in-domain targets):", "",
                 markdown_table([s for s in summ if s["cloud"] == c], cols), ""]
    missing = [r["note"] for r in rows if r.get("cloud") is None and r.get("note")]
    text += [f"*{m}*" for m in missing]
    fcols = [("label", "method", ""), ("h", "h", ""), ("per_row", "nnz/row", ".1f"),
             ("lap_mean", "mean Lap. error", ".3e"), ("seconds", "time [s]", ".4f")]
    for (c, cost), front in fronts(rows).items():
        what = (f"nonzeros a row at h = {finest}" if cost == "per_row"
                else "search + assembly time, every h")
        text += [f"Pareto front, {c}, mean Laplacian error against {what}:", "",
                 markdown_table([dict(r, h=_fmt_h(r["h"])) for r in front], fcols), ""]
    return "\n".join(text).rstrip() + "\n"


_COLOURS = {"correction 0": "tab:blue", "correction 1": "tab:orange", "correction 2": "tab:green",
            "correction 3": "tab:olive", "correction 4": "tab:brown",
            "RBF-FD r^3 + cubic": "tab:red", "RBF-FD r^3 + quartic": "tab:purple",
            "findiff": "black"}


def plot(rows, path):
    """Pareto fronts: error against nonzeros a row (finest h) and against time, per cloud.

    Parameters
    ----------
    rows : list of dict
        From :func:`run`.
    path : str or Path
        PNG file.

    Returns
    -------
    Path
    """
    from matplotlib.lines import Line2D

    from ..plotting import figure, save

    names = clouds(rows)
    fig = figure(11, 4.2 * len(names))
    axes = np.asarray(fig.subplots(len(names), 2, squeeze=False))
    fr = fronts(rows)
    markers = ["o", "s", "^", "D", "v", "P", "X"]
    families = list(dict.fromkeys(r["family"] for r in rows if r.get("error") is not None))
    for i, c in enumerate(names):
        mine = [r for r in rows if r.get("cloud") == c and r.get("error") is not None]
        finest = min(r["h"] for r in mine)
        for j, cost in enumerate(("per_row", "seconds")):
            ax = axes[i, j]
            pts = [r for r in mine if cost == "seconds" or r["h"] == finest]
            for r in pts:
                fam = r["family"]
                ax.scatter(r[cost], r["error"], c=_COLOURS.get(fam, "grey"),
                           marker=markers[families.index(fam) % len(markers)], s=30, alpha=0.8)
                if cost == "per_row":
                    ax.annotate(r["label"].replace("RBF-FD ", "").replace("correction", "c"),
                                (r[cost], r["error"]), fontsize=6, xytext=(3, 3),
                                textcoords="offset points")
            f = fr[(c, cost)]
            ax.step([r[cost] for r in f], [r["error"] for r in f], where="post", c="red",
                    lw=1)
            if cost == "seconds":
                ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_ylabel("mean |Laplacian error|")
            ax.set_xlabel(f"nonzeros a row (h = {_fmt_h(finest)})" if cost == "per_row"
                          else "search + assembly [s] (every h)")
            ax.set_title(f"{c}: error against "
                         + ("nonzeros a row" if cost == "per_row" else "assembly time"))
    handles = [Line2D([], [], c=_COLOURS.get(fam, "grey"), ls="", label=fam,
                      marker=markers[families.index(fam) % len(markers)]) for fam in families]
    handles.append(Line2D([], [], c="red", label="Pareto front"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 5),
               fontsize=8)
    return save(fig, path, dpi=100)


#: What issue 18 quoted for the 30 %-jittered cloud at h = 1/128: (label, nnz/row, mean
#: Laplacian error or its ratio to correction 1's, observed order).
ISSUE_18 = (
    ("correction 0, delta 2.2", "62", "6.7", "-1"),
    ("correction 1, delta 1.5", "28", "8.8e-3", "1.2-1.3"),
    ("RBF-FD r^3 + cubic, k = 28", "28", "about 9x smaller than correction 1", "2"),
    ("RBF-FD r^3 + quartic, k = 45", "45", "about 900x smaller than correction 1", "3"),
)


def issue_comparison(rows, cloud_name: str = "30% jitter") -> list:
    """The issue's quoted figures beside ours on ``cloud_name`` at its finest h."""
    mine = {s["label"]: s for s in summary(rows) if s["cloud"] == cloud_name}
    ref = mine.get("correction 1, delta 1.5", {})
    ref_key = next((k for k in ref if k.startswith("e") and k[1:].isdigit()), None)
    out = []
    for label, nnz, err, order in ISSUE_18:
        s = mine.get(label)
        if not s or "h" not in s:
            out.append({"label": label, "issue_nnz": nnz, "issue_error": err,
                        "issue_order": order, "note": "not run"})
            continue
        key = f"e{round(1 / s['h'])}"
        measured = f"{s[key]:.2e}"
        if label.startswith("RBF-FD") and ref_key and key in ref:
            measured += f" ({ref[key] / s[key]:.0f}x smaller)"
        out.append({"label": label, "h": _fmt_h(s["h"]), "issue_nnz": nnz,
                    "nnz": f"{s['per_row']:.1f}", "issue_error": err, "error": measured,
                    "issue_order": order, "orders": s["orders"], "note": s["note"]})
    return out


def equal_nonzeros(rows, cloud_name: str = "30% jitter") -> list:
    """Each higher-order correction against RBF-FD of its degree at about its nonzeros a row.

    For ``correction=p`` (``p >= 2``) at every delta, on ``cloud_name`` at its finest h:
    the RBF-FD variant of polynomial degree ``min(p, 4)`` (``p = 2``: cubic, the
    lowest run) whose ``k`` is nearest our nonzeros a row, and the ratio of our mean
    Laplacian error to its.

    Returns
    -------
    list of dict
        ``label``, ``nnz``, ``error``, ``rbf`` (its label), ``rbf_nnz``, ``rbf_error``,
        ``ratio``.
    """
    mine = [s for s in summary(rows) if s["cloud"] == cloud_name and "h" in s]
    out = []
    for s in mine:
        if not s["label"].startswith("correction ") or int(s["label"].split()[1][:-1]) < 2:
            continue
        p = int(s["label"].split()[1][:-1])
        poly = {3: "cubic", 4: "quartic"}[max(3, min(p, 4))]
        peers = [r for r in mine if r["label"].startswith(f"RBF-FD r^3 + {poly}")]
        if not peers:
            continue
        key = f"e{round(1 / s['h'])}"
        peer = min(peers, key=lambda r: abs(r["per_row"] - s["per_row"]))
        out.append({"label": s["label"], "nnz": f"{s['per_row']:.1f}", "error": f"{s[key]:.3e}",
                    "rbf": peer["label"], "rbf_nnz": f"{peer['per_row']:.1f}",
                    "rbf_error": f"{peer[key]:.3e}", "ratio": f"{s[key] / peer[key]:.3g}"})
    return out


def page(rows, *, command: str, figure: str | None = None, environment: str = "") -> str:
    """The markdown page ``docs/irregular-clouds.md``: set-up, comparison, tables, figure."""
    hs = sorted({r["h"] for r in rows if r.get("h")}, reverse=True)
    jit = sorted({r["jitter"] for r in rows if r.get("jitter")})
    repeats = sorted({r["repeat"] for r in rows if r.get("repeat")})
    comparison = markdown_table(issue_comparison(rows, _cloud_name(jit[-1])) if jit else [], [
        ("label", "method", ""), ("h", "h", ""), ("issue_nnz", "issue: nnz/row", ""),
        ("nnz", "measured nnz/row", ""), ("issue_error", "issue: mean Lap. error", ""),
        ("error", "measured", ""), ("issue_order", "issue: order", ""),
        ("orders", "measured orders", ""), ("note", "note", "")])
    equal = markdown_table(equal_nonzeros(rows, _cloud_name(jit[-1])) if jit else [], [
        ("label", "ours", ""), ("nnz", "nnz/row", ""), ("error", "mean Lap. error", ""),
        ("rbf", "RBF-FD", ""), ("rbf_nnz", "nnz/row", ""), ("rbf_error", "mean Lap. error", ""),
        ("ratio", "ratio", "")])
    lines = [
        "# Accuracy against cost on irregular clouds", "",
        f"Generated by `{command}`; do not edit by hand. "
        + (f"Environment: {environment}." if environment else ""), "",
        "What is compared (issue 18): the Laplacian (and gradient) of our kernel estimates "
        "with every correction order available (`correction.CORRECTIONS`, the raw kernel "
        "left out) at a few deltas, the RBF-FD baseline of `sparse_meshfree.bench.rbf_fd` "
        "(polyharmonic spline r^3 with all monomials up to degree m, the k nearest "
        "particles; Flyer, Fornberg, Bayona & Barnett, JCP 321 (2016); Bayona et al., JCP "
        "332 (2017)), and, on the lattice only, findiff's finite differences of accuracy "
        "2, 4 and 6.", "",
        f"Set-up: the unit square; the cell-centred lattice and the lattice with every "
        f"particle moved uniformly within +-{', '.join(f'{j:.0%}' for j in jit)} of h per "
        f"axis (seed {SEED}), spacings h = {', '.join(_fmt_h(h) for h in hs)}, with "
        f"{GHOST_LAYERS} layers of ghost particles beyond every side, jittered like the "
        f"rest (the jittered lattice of [-3h, 1 + 3h]^2). Ghosts carry the exact field; "
        f"only in-domain particles are targets; volumes are h^2. f = sin(pi x) sin(pi y) + "
        f"exp(x) y. Errors are absolute, over the targets; orders are log2 of the ratio of "
        f"mean errors between successive h; the time is the median of "
        f"{'/'.join(map(str, repeats))} runs of the neighbour "
        f"search (our search, RBF-FD's k-d tree) plus the Laplacian's assembly; memory is "
        f"the Laplacian's CSR (data + indices + indptr). Three ghost layers are a full "
        f"support for delta <= 1.5 only (support 2 delta h): wider supports and the "
        f"RBF-FD stencils are truncated or one-sided next to the boundary.", "",
        "## Against the figures quoted in the issue", "", comparison, "",
        "## Equal nonzeros: the higher orders against RBF-FD", "",
        "Each `correction=p >= 2` beside the RBF-FD variant of its degree (cubic for p = 2, "
        "3; quartic for p = 4) with the stencil size nearest its nonzeros a row, on the "
        "jittered cloud at the finest h; ratio: our mean Laplacian error over RBF-FD's "
        "(issue 18's target for `correction=4`: at most 1.25).", "",
        equal if equal else "(no correction >= 2 was run)", "",
        "## Every method", "", markdown(rows).rstrip(), ""]
    if figure:
        lines += ["## Pareto fronts", "",
                  "Left: mean Laplacian error against nonzeros a row at the finest h; right: "
                  "against search + assembly time over every h; red: the Pareto front.", "",
                  f"![Pareto fronts]({figure})", ""]
    return "\n".join(lines)
