"""Time series of a transient problem: the npz arrays and the history plot (the XDMF file of
the records: :func:`sparse_meshfree.export.write_xdmf_series`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import figure, save

__all__ = ["plot_history", "series_arrays"]


def series_arrays(k: int, problem: dict) -> dict:
    """``L<k>.times`` (K,), ``L<k>.series`` (K, M) and ``L<k>.series_error`` (K,) if known."""
    out = {f"L{k}.times": np.asarray(problem["times"]),
           f"L{k}.series": np.asarray(problem["series"])}
    if problem.get("series_error") is not None:
        out[f"L{k}.series_error"] = np.asarray(problem["series_error"])
    return out


def _profile(points: np.ndarray, names) -> tuple[np.ndarray, str]:
    """Particles on the line through the middle along the first axis, sorted; its label."""
    if points.shape[1] == 1:
        return np.argsort(points[:, 0]), ""
    keep = np.ones(len(points), dtype=bool)
    where = []
    for a in range(1, points.shape[1]):
        c = points[:, a]
        mid = c[np.argmin(np.abs(c - 0.5 * (c.min() + c.max())))]
        keep &= np.isclose(c, mid)
        where.append(f"{names[a]} = {mid:.3g}")
    idx = np.flatnonzero(keep)
    return idx[np.argsort(points[idx, 0])], ", ".join(where)


def plot_history(path, points: np.ndarray, problem: dict, title: str,
                 names=("xi1", "xi2", "xi3"), *, file=None) -> Path:
    """Profiles along the first axis at the recorded times, and the error (or range) in time.

    Parameters
    ----------
    path : str or Path
    points : (M, d) float array
        The unknowns' coordinates.
    problem : dict
        ``times``, ``series`` and ``series_error`` (see
        :func:`~sparse_meshfree.scenes.transient.solve_transient`).
    title : str
    names : sequence of str, optional
        The coordinates' names (axis labels).
    file : binary file object, optional
        Write the PNG there (``path`` is then only returned).

    Returns
    -------
    Path
    """
    times, series = np.asarray(problem["times"]), np.asarray(problem["series"])
    idx, where = _profile(points, names)
    fig = figure(11, 4.2, layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    colours = figure_colours(len(times))
    for t, u, c in zip(times, series, colours, strict=True):
        ax1.plot(points[idx, 0], u[idx], color=c, lw=1.2, label=f"t = {t:.3g}")
    ax1.set(xlabel=names[0], ylabel="u",
            title="profiles" + (f" along {where}" if where else ""))
    ax1.legend(fontsize=7, ncol=2, loc="best")
    err = problem.get("series_error")
    if err is not None:
        shown = np.asarray(err) > 0  # the initial field may be exact
        ax2.semilogy(times[shown], np.asarray(err)[shown], "o-", ms=3)
        ax2.set(xlabel="t", ylabel="mean |u_h - u| (Eq. 36)", title="error in time")
    else:
        ax2.plot(times, series.min(axis=1), "o-", ms=3, label="min u")
        ax2.plot(times, series.max(axis=1), "s-", ms=3, label="max u")
        ax2.set(xlabel="t", ylabel="u", title="range in time")
        ax2.legend(fontsize=8)
    ax2.grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    return save(fig, path, file=file)


def figure_colours(n: int) -> list:
    """``n`` colours from light (early) to dark (late) of one colour map."""
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(v) for v in np.linspace(0.9, 0.0, n)]
