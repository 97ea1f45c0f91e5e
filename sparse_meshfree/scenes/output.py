"""Writing a scene's results: ``.npz``, plots and (optionally) legacy VTK for ParaView."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..plotting import figure, save
from .series import plot_history, series_arrays, write_series_index

__all__ = ["write_results", "write_vtk"]


def write_vtk(path, points: np.ndarray, data: dict[str, np.ndarray]) -> Path:
    """Write particles and their values as a legacy binary VTK polydata file.

    Parameters
    ----------
    path : str or Path
        Destination ``.vtk``.
    points : (M, d) float array
        Coordinates (padded to 3D with zeros).
    data : dict of str to (M,) or (M, c) float array
        Point data; ``c`` = 2 or 3 becomes a VTK vector, other widths one scalar per column.

    Returns
    -------
    Path
    """
    path = Path(path)
    m, d = points.shape
    xyz = np.zeros((m, 3), dtype=">f4")
    xyz[:, :d] = points
    with path.open("wb") as fh:
        fh.write(b"# vtk DataFile Version 3.0\nsparse_meshfree particles\nBINARY\n"
                 b"DATASET POLYDATA\n")
        fh.write(f"POINTS {m} float\n".encode())
        fh.write(xyz.tobytes())
        verts = np.empty((m, 2), dtype=">i4")
        verts[:, 0] = 1
        verts[:, 1] = np.arange(m)
        fh.write(f"\nVERTICES {m} {2 * m}\n".encode())
        fh.write(verts.tobytes())
        fh.write(f"\nPOINT_DATA {m}\n".encode())
        for name, values in data.items():
            v = np.asarray(values, dtype=float)
            key = name.replace(" ", "_")
            if v.ndim == 2 and v.shape[1] in (2, 3):
                vec = np.zeros((m, 3), dtype=">f4")
                vec[:, : v.shape[1]] = v
                fh.write(f"VECTORS {key} float\n".encode())
                fh.write(vec.tobytes())
                fh.write(b"\n")
                continue
            cols = v.reshape(m, -1)
            for c in range(cols.shape[1]):
                suffix = f"_{c}" if cols.shape[1] > 1 else ""
                fh.write(f"SCALARS {key}{suffix} float 1\nLOOKUP_TABLE default\n".encode())
                fh.write(cols[:, c].astype(">f4").tobytes())
                fh.write(b"\n")
    return path


def _plot_output(ax_num, ax_ex, pts, value, exact, title):
    d = pts.shape[1]
    v = value if value.ndim == 1 else value[:, 0]
    e = None if exact is None else (exact if exact.ndim == 1 else exact[:, 0])
    if d == 1:
        order = np.argsort(pts[:, 0])
        ax_num.plot(pts[order, 0], v[order], ".", ms=3, label="numerical")
        if e is not None:
            ax_num.plot(pts[order, 0], e[order], "-", lw=1, label="exact")
        ax_num.legend()
        ax_num.set_title(title)
        if ax_ex is not None:
            ax_ex.set_visible(False)
        return
    if d == 3:  # the slice nearest the middle of the last axis
        z = pts[:, 2]
        mid = z[np.argmin(np.abs(z - 0.5 * (z.min() + z.max())))]
        keep = np.isclose(z, mid)
        pts, v = pts[keep], v[keep]
        e = None if e is None else e[keep]
    for ax, vals, label in ((ax_num, v, "numerical"), (ax_ex, e, "exact")):
        if ax is None:
            continue
        if vals is None:
            ax.set_visible(False)
            continue
        tc = ax.tricontourf(pts[:, 0], pts[:, 1], vals, levels=20, cmap="viridis")
        ax.figure.colorbar(tc, ax=ax)
        ax.set_aspect("equal")
        ax.set_title(f"{title}: {label}")


def _plots(result, directory: Path) -> list[Path]:
    files = []
    lv = result.levels[-1]
    pts = np.asarray(lv.particles.points)[lv.targets]
    panels = {name: (out["value"], out["exact"]) for name, out in lv.outputs.items()}
    if lv.problem is not None and "solution" in lv.problem:
        panels["solution"] = (lv.problem["solution"], lv.problem.get("exact"))
    for name, (value, exact) in panels.items():
        fig = figure(10, 4, layout="tight")
        axes = fig.subplots(1, 2)
        _plot_output(axes[0], axes[1], pts, value, exact, f"{name} (h={lv.h:g})")
        files.append(save(fig, directory / f"{name}.png"))
    if lv.problem is not None and "series" in lv.problem:
        files.append(plot_history(directory / "history.png", pts, lv.problem,
                                  f"{result.scene.name}: solution in time (h={lv.h:g})",
                                  result.scene.coordinate_names))
    series = {name: [v.outputs[name]["error"] for v in result.levels] for name in lv.outputs}
    if result.scene.problem is not None:
        series["solution"] = [v.problem.get("error") for v in result.levels]
    series = {k: s for k, s in series.items() if all(e is not None and e > 0 for e in s)}
    if len(result.levels) > 1 and series:
        hs = [v.h for v in result.levels]
        fig = figure(5.5, 4.5, layout="tight")
        ax = fig.subplots()
        for name, errs in series.items():
            slope = result.orders.get(name)
            ax.loglog(hs, errs, "o-", label=f"{name} (slope {slope:.2f})" if slope else name)
        ref = np.array([hs[0], hs[-1]])
        first = min(s[0] for s in series.values())
        ax.loglog(ref, first * (ref / hs[0]) ** 2, "k--", lw=1, label="slope 2")
        ax.set_xlabel("h")
        ax.set_ylabel("error (Eq. 36)")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        files.append(save(fig, directory / "convergence.png"))
    return files


def write_results(result, directory, *, plots=True, vtk=False) -> list[Path]:
    """Write a scene's results.

    Files: ``results.npz`` (per level ``L<k>.points`` of the targets and, per output,
    ``L<k>.<name>`` and ``L<k>.<name>.exact``; a transient problem's final solution as
    ``L<k>.solution`` and its records as ``L<k>.times``, ``L<k>.series``),
    ``summary.json``, one PNG per output (and the error against h for refinement
    sequences, ``history.png`` for a transient problem), and ``L<k>.vtk`` per level when
    ``vtk`` (with the records as ``L<k>_<j>.vtk`` and their index ``L<k>.vtk.series``).

    Parameters
    ----------
    result : SceneResult
    directory : str or Path
    plots, vtk : bool

    Returns
    -------
    list of Path
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    arrays = {"h": np.array([lv.h for lv in result.levels])}
    files = []
    for k, lv in enumerate(result.levels):
        pts = np.asarray(lv.particles.points)[lv.targets]
        arrays[f"L{k}.points"] = pts
        point_data = {}
        for name, out in lv.outputs.items():
            arrays[f"L{k}.{name}"] = out["value"]
            point_data[name] = out["value"]
            if out["exact"] is not None:
                arrays[f"L{k}.{name}.exact"] = out["exact"]
                point_data[f"{name}_exact"] = out["exact"]
        if lv.problem is not None and "solution" in lv.problem:
            arrays[f"L{k}.solution"] = lv.problem["solution"]
            point_data["solution"] = lv.problem["solution"]
            if lv.problem.get("exact") is not None:
                arrays[f"L{k}.solution.exact"] = lv.problem["exact"]
                point_data["solution_exact"] = lv.problem["exact"]
        if vtk:
            files.append(write_vtk(directory / f"L{k}.vtk", pts, point_data))
        if lv.problem is not None and "series" in lv.problem:  # a transient problem
            arrays.update(series_arrays(k, lv.problem))
            if vtk:
                steps = [write_vtk(directory / f"L{k}_{j:04d}.vtk", pts, {"solution": u})
                         for j, u in enumerate(lv.problem["series"])]
                files += [*steps, write_series_index(directory / f"L{k}.vtk.series", steps,
                                                     lv.problem["times"])]
    f = directory / "results.npz"
    np.savez(f, **arrays)
    files.insert(0, f)
    if plots:
        files += _plots(result, directory)
    f = directory / "summary.json"
    files.insert(1, f)
    result.files = files
    f.write_text(json.dumps(result.summary(), indent=2))
    return files
