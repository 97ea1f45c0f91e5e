"""Figures of a convergence study (matplotlib's object API: :mod:`~sparse_meshfree.plotting`).

* :func:`plot_convergence`: log-log error against h with slope-2 guides and the
  paper's printed points (the paper's Figs. 4, 7, 9);
* :func:`plot_profiles`: numerical and exact values along the line (Figs. 1-3);
* :func:`plot_contours`: numerical and exact contours in the plane (Figs. 5-6);
* :func:`plot_delta_scan`: errors against delta (the investigation of Table 4).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..plotting import figure, save

__all__ = ["plot_contours", "plot_convergence", "plot_delta_scan", "plot_profiles"]

TITLES = {"f": "$f$", "laplacian": r"$\Delta f$", "gradient": r"$[\nabla f]_i$",
          "divergence": r"$\nabla\cdot V$", "curl": r"$[\nabla\times V]$",
          "dissipation": r"$\nabla\cdot(\lambda\nabla\phi)$"}
MARKERS = {"f": "o", "laplacian": "s", "gradient": "^", "divergence": "D", "curl": "v",
           "dissipation": "P"}


def plot_convergence(studies, path, *, table=None, titles=None, suptitle="", file=None) -> Path:
    """Log-log error norm against h, one panel per study, with slope-2 guides.

    Parameters
    ----------
    studies : list of Study
    path : str or Path
        PNG file to write.
    table : PaperTable, optional
        Printed errors to show as open markers.
    titles : list of str, optional
        Panel titles.
    suptitle : str, optional

    file : binary file object, optional
        Write the PNG there (``path`` is then only returned), e.g. a staged file.

    Returns
    -------
    Path
    """
    n = len(studies)
    fig = figure(4.2 * n, 3.8)
    axes = fig.subplots(1, n, squeeze=False)[0]
    drawn = {"paper": False, "guide": False}  # what the legend's style entries stand for
    for k, (ax, st) in enumerate(zip(axes, studies, strict=True)):
        h = np.array(st.h)
        for op in st.operators:
            e = np.array(st.errors(op))
            line, = ax.loglog(h, e, marker=MARKERS.get(op, "o"), label=TITLES.get(op, op))
            row = table.row(op, st.coords, st.delta) if table is not None else None
            if row is not None:
                ax.loglog(table.h, row.errors, marker=MARKERS.get(op, "o"), ls="none",
                          mfc="none", ms=9, color=line.get_color())
                drawn["paper"] = True
            if len(h) > 1:  # slope-2 guide through the coarsest point, shifted down
                ax.loglog(h, 0.5 * e[0] * (h / h[0]) ** 2, ls=":", lw=0.8,
                          color=line.get_color())
                drawn["guide"] = True
        ticks = sorted(set(h.tolist()) | (set(table.h) if table is not None else set()))
        ax.set_xticks(ticks, [f"{x:.4g}" for x in ticks], minor=False)
        ax.set_xticks([], minor=True)
        ax.tick_params(axis="x", labelsize=8)
        ax.set_xlabel("h")
        ax.set_ylabel(r"$\|\varepsilon_h\|$ (Eq. 36)")
        ax.set_title(titles[k] if titles else f"{st.coords}, δ = {st.delta:g}")
        ax.grid(True, which="both", lw=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    # the style entries, each only where its lines are drawn (one level: no slope guide)
    styles = [("ours (filled markers)", {"marker": "o", "ls": "-"}, True),
              ("paper (open markers)", {"marker": "o", "ls": "none", "mfc": "none", "ms": 9},
               drawn["paper"]),
              ("slope 2 (dotted guides)", {"ls": ":", "lw": 0.8}, drawn["guide"])]
    for name, style, shown in styles:
        if shown:
            handles.append(axes[0].plot([], [], color="0.35", **style)[0])
            labels.append(name)
    fig.legend(handles, labels, loc="outside right center", fontsize=8)
    if suptitle:
        fig.suptitle(suptitle)
    return save(fig, path, file=file)


def _sampled_level(study, level: int):
    """Level ``level`` of ``study``, which must have kept its samples."""
    lv = study.levels[level]
    if lv.samples is None:
        raise ValueError(f"level {level} of the study kept no samples (run it with "
                         f"keep_samples)")
    return lv


def plot_profiles(study, path, *, level=0, operators=("f", "divergence", "laplacian",
                                                        "dissipation"), file=None) -> Path:
    """Numerical (markers) and exact (line) values along ``xi_1`` (1D problems).

    Parameters
    ----------
    study : Study
        A 1D study whose level ``level`` kept its samples.
    path : str or Path
    level : int, optional
    operators : sequence of str, optional

    file : binary file object, optional
        Write the PNG there (``path`` is then only returned), e.g. a staged file.

    Returns
    -------
    Path
    """
    lv = _sampled_level(study, level)
    x = lv.samples["points"][:, 0]
    ops = [o for o in operators if o in lv.samples]
    fig = figure(3.3 * len(ops), 3.2)
    axes = fig.subplots(1, len(ops), squeeze=False)[0]
    for ax, op in zip(axes, ops, strict=True):
        num, exact = lv.samples[op]
        ax.plot(x, exact.ravel(), "-", lw=1.2, label="exact")
        ax.plot(x, num.ravel(), "o", ms=3, mfc="none", label="numerical")
        ax.set_title(TITLES.get(op, op))
        ax.set_xlabel(r"$\xi_1$")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{study.coords}, h = {lv.h:g}, δ = {study.delta:g}")
    return save(fig, path, file=file)


def plot_contours(study, path, *, level=0, problem=None, file=None) -> Path:
    """Numerical (dashed) and exact (solid) contours of each operator (2D problems).

    Parameters
    ----------
    study : Study
        A 2D study whose level ``level`` kept its samples.
    path : str or Path
    level : int, optional
    problem : Problem, optional
        Draws the vector field ``V`` as a first panel (arrows).

    file : binary file object, optional
        Write the PNG there (``path`` is then only returned), e.g. a staged file.

    Returns
    -------
    Path
    """
    lv = _sampled_level(study, level)
    pts = lv.samples["points"]
    xs, ys = np.unique(pts[:, 0]), np.unique(pts[:, 1])
    shape = (len(xs), len(ys))
    ops = [o for o in ("f", "divergence", "curl", "laplacian", "dissipation")
           if o in lv.samples]
    panels = len(ops) + (problem is not None)
    cols = 3
    rows = math.ceil(panels / cols)
    fig = figure(4.3 * cols, 3.1 * rows + 0.4)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    k = 0
    if problem is not None:
        step = max(1, len(xs) // 20)
        V = problem.sample(pts)["V"]
        U = V[:, 0].reshape(shape)[::step, ::step]
        W = V[:, 1].reshape(shape)[::step, ::step]
        axes[0].quiver(xs[::step], ys[::step], U.T, W.T, scale=30)
        axes[0].set_title("$V$")
        k = 1
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    for op in ops:
        ax = axes[k]
        num, exact = lv.samples[op]
        ex = exact.reshape(shape)
        levels = np.linspace(ex.min(), ex.max(), 11)[1:-1]
        # one colour a field: matplotlib would dash the negative contours of both
        ax.contour(X, Y, ex, levels=levels, colors="k", linewidths=0.8, linestyles="solid")
        ax.contour(X, Y, num.reshape(shape), levels=levels, colors="tab:red",
                   linewidths=0.8, linestyles="dashed")
        ax.set_title(TITLES.get(op, op), fontsize=9)
        k += 1
    proxies = [axes[0].plot([], [], color="k", lw=0.8, ls="solid")[0],
               axes[0].plot([], [], color="tab:red", lw=0.8, ls="dashed")[0]]
    fig.legend(proxies, ["exact (black, solid)", "numerical (red, dashed)"],
               loc="outside lower center", ncols=2, fontsize=8)
    for ax in axes[:k]:
        ax.set_aspect("equal")
        ax.set_xlabel(r"$\xi_1$")
        ax.set_ylabel(r"$\xi_2$")
    for ax in axes[k:]:
        ax.set_visible(False)
    fig.suptitle(f"{study.coords}, h = {lv.h:g}, δ = {study.delta:g}")
    return save(fig, path, file=file)


def plot_delta_scan(deltas, labels, scan, path, *, paper=None, delta0=1.5, file=None) -> Path:
    """Error against delta at each level, one panel per operator, paper's values as lines.

    Parameters
    ----------
    deltas : (D,) float array
    labels : sequence of str
        Level labels (one per column of the scan).
    scan : dict of str to (D, L) float array
        From :func:`sparse_meshfree.paper.investigation.delta_scan`.
    path : str or Path
    paper : dict of str to sequence of float, optional
        Printed errors per operator and level.
    delta0 : float, optional
        The paper's delta, marked by a vertical line.

    file : binary file object, optional
        Write the PNG there (``path`` is then only returned), e.g. a staged file.

    Returns
    -------
    Path
    """
    ops = list(scan)
    cols = min(3, len(ops))
    rows = math.ceil(len(ops) / cols)
    fig = figure(4.0 * cols, 3.2 * rows + 0.6)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, op in zip(axes, ops, strict=False):
        for j, lab in enumerate(labels):
            line, = ax.semilogy(deltas, scan[op][:, j], label=f"ours, h = {lab}")
            if paper is not None and paper.get(op) is not None:
                ax.axhline(paper[op][j], color=line.get_color(), ls="--", lw=0.8)
        ax.axvline(delta0, color="k", lw=0.5)
        ax.set_title(TITLES.get(op, op))
        ax.set_xlabel(r"$\delta$ (support factor, $l = \delta h$)")
        ax.set_ylabel(r"$\|\varepsilon_h\|$ (Eq. 36)")
        ax.grid(True, which="both", lw=0.3)
    for ax in axes[len(ops):]:
        ax.set_visible(False)
    handles, names = axes[0].get_legend_handles_labels()
    handles.append(axes[0].plot([], [], "k--", lw=0.8)[0])
    names.append(f"paper (printed at δ = {delta0:g}), colour of its h")
    fig.legend(handles, names, loc="outside lower center", ncols=len(names), fontsize=8)
    fig.suptitle(f"Table 4 (2D Cartesian): our error against δ at each h; vertical line: "
                 f"the paper's δ = {delta0:g}")
    return save(fig, path, file=file)
