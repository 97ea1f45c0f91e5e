"""Writing a scene's results: ``.npz``, plots and (optionally) VTU / XDMF files for ParaView.

The VTU and XDMF files are written through meshio (:mod:`sparse_meshfree.export`).

Every file of a run is written through :class:`~sparse_meshfree.files.StagedFiles`: each
goes to a temporary file in the results directory, and only when all are complete are
they renamed into place, ``summary.json`` (the manifest: scene, files) last. An
interrupted run leaves the previous results as they were. A directory that holds the
results of an earlier run is replaced file by file, the files of that run which this one
does not write are removed, and what was replaced is said. Only files the library wrote
are ever replaced or removed: the manifest records the SHA-256 of each file it wrote
(``written``), and a file whose name or content is not there is left alone; a directory
where this run would overwrite such a file (another program's ``summary.json`` included)
is refused before anything is written.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..convergence import finest_order
from ..export import write_vtu, write_xdmf_series
from ..files import StagedFiles, file_digest, large_output_note
from ..plotting import figure, save
from .schema import SceneError
from .series import plot_history, series_arrays

__all__ = ["MANIFEST", "WRITER", "check_directory", "write_results"]

#: The manifest of a results directory (written last).
MANIFEST = "summary.json"

#: Its ``writer``: a manifest without it (and its ``written`` digests) is not this library's.
WRITER = "sparse_meshfree"


def _vtu_bytes(m: int, data: dict) -> int:
    """About the size of a VTU file of ``m`` particles and ``data`` (base64 float64)."""
    return int(1.4 * (40 * m + sum(24 * m if np.ndim(v) == 2 else 8 * m
                                   for v in data.values())))


# -- figures -----------------------------------------------------------------------------
def _components(value: np.ndarray | None) -> list:
    if value is None:
        return [None]
    return [value] if value.ndim == 1 else [value[:, c] for c in range(value.shape[1])]


def _field_panel(fig, ax, pts, vals, title, axes_names, cmap="viridis"):
    """Filled contours of ``vals`` at ``pts`` (2 columns), with a colour bar of its height."""
    levels = 20
    if cmap == "RdBu_r":  # an error: white at zero
        top = float(np.abs(vals).max()) or 1.0
        levels = np.linspace(-top, top, 21)
    tc = ax.tricontourf(pts[:, 0], pts[:, 1], vals, levels=levels, cmap=cmap)
    ax.set_aspect("equal")
    ax.set_xlabel(axes_names[0])
    ax.set_ylabel(axes_names[1])
    ax.set_title(title, fontsize=9)
    cax = ax.inset_axes([1.03, 0.0, 0.045, 1.0])  # in axes units: exactly the plot's height
    bar = fig.colorbar(tc, cax=cax)
    bar.ax.tick_params(labelsize=7)
    bar.formatter.set_powerlimits((-3, 4))


def _plot_output(path, pts, value, exact, name, h, axes_names, file=None) -> Path:
    """One figure of an output: numerical, exact and error (numerical - exact) panels."""
    d = pts.shape[1]
    comps = list(zip(_components(value), _components(exact), strict=True))
    label = name if len(comps) == 1 else None
    slice_note = ""
    if d == 3:  # the slice nearest the middle of the last axis
        z = pts[:, 2]
        mid = z[np.argmin(np.abs(z - 0.5 * (z.min() + z.max())))]
        keep = np.isclose(z, mid)
        pts = pts[keep]
        comps = [(v[keep], None if e is None else e[keep]) for v, e in comps]
        slice_note = f", slice {axes_names[2]} = {mid:.3g}"
    have_exact = exact is not None
    if d == 1:
        fig = figure(9.5 if have_exact else 5.5, 3.4 * len(comps))
        axes = fig.subplots(len(comps), 2 if have_exact else 1, squeeze=False)
        order = np.argsort(pts[:, 0])
        x = pts[order, 0]
        for row, (k, (v, e)) in zip(axes, enumerate(comps), strict=True):
            what = label or f"{name}[{k}]"
            row[0].plot(x, v[order], "o", ms=3, mfc="none", label="numerical")
            if e is not None:
                row[0].plot(x, e[order], "-", lw=1, label="exact")
                row[1].plot(x, (v - e)[order], "-", lw=1, color="tab:red")
                row[1].axhline(0.0, color="k", lw=0.5)
                row[1].set_title(f"{what}: error (numerical - exact)", fontsize=9)
                row[1].set_xlabel(axes_names[0])
                row[1].set_ylabel(f"error of {what}")
            row[0].set_title(f"{what} (h = {h:g})", fontsize=9)
            row[0].set_xlabel(axes_names[0])
            row[0].set_ylabel(what)
            row[0].legend(fontsize=8, loc="best")
        return save(fig, path, file=file)
    cols = 3 if have_exact else 1
    extent = np.ptp(pts[:, 0]) / max(np.ptp(pts[:, 1]), 1e-300)
    width = 4.2 * cols
    height = max(2.2, min(5.0, 3.2 / max(extent, 1e-3) + 0.9)) * len(comps) + 0.4
    fig = figure(width, height)
    axes = fig.subplots(len(comps), cols, squeeze=False)
    for row, (k, (v, e)) in zip(axes, enumerate(comps), strict=True):
        what = label or f"{name}[{k}]"
        _field_panel(fig, row[0], pts, v, f"{what}: numerical", axes_names)
        if e is not None:
            _field_panel(fig, row[1], pts, e, f"{what}: exact", axes_names)
            _field_panel(fig, row[2], pts, v - e, f"{what}: error (numerical - exact)", axes_names,
                         cmap="RdBu_r")
    fig.suptitle(f"{name}, h = {h:g}{slice_note}")
    return save(fig, path, file=file)


def _convergence_series(result) -> dict:
    """Errors per level of every output (and the solution) with an error at each level."""
    if len(result.levels) < 2:
        return {}
    lv = result.levels[-1]
    series = {name: [v.outputs[name]["error"] for v in result.levels] for name in lv.outputs}
    if result.scene.problem is not None:
        series["solution"] = [v.problem.get("error") for v in result.levels]
    return {k: s for k, s in series.items() if all(e is not None and e > 0 for e in s)}


def _plot_convergence(path, result, series, file=None) -> Path:
    """Error against h of each series; the legend gives Eq. 38 between the two finest."""
    hs = np.array([v.h for v in result.levels])
    fig = figure(6.5, 4.8)
    ax = fig.subplots()
    for name, errs in series.items():
        p_hat = finest_order(hs, errs)
        ax.loglog(hs, errs, "o-", label=name if p_hat is None else f"{name}: {p_hat}")
    ref = np.array([hs.max(), hs.min()])
    first = min(s[int(np.argmax(hs))] for s in series.values())
    ax.loglog(ref, first * (ref / ref[0]) ** 2, "k--", lw=1, label="reference: slope 2")
    ax.set_xticks(hs, [f"{x:.4g}" for x in hs], minor=False)
    ax.set_xticks([], minor=True)
    ax.set_xlabel("h")
    ax.set_ylabel(r"error $\|\varepsilon_h\|$ (Eq. 36)")
    ax.set_title(f"{result.scene.name}: error against h")
    ax.grid(True, which="both", alpha=0.3)
    fig.legend(fontsize=7, loc="outside lower center", ncols=1)
    return save(fig, path, file=file)


# -- the results directory ---------------------------------------------------------------
#: The names of the files a run writes (a manifest listing others is not followed for them).
_OUTPUT_NAME = re.compile(r"(results\.npz|[^/]+\.png|L\d+\.vtu|L\d+\.xdmf)")


def _is_plain(name) -> bool:
    return isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name \
        and _OUTPUT_NAME.fullmatch(name) is not None


def _previous(directory: Path, names: list[str]):
    """What a run into ``directory`` may replace: ``(scene or None, {name: digest})``.

    Only files this library wrote are replaced or removed: those the manifest
    (``summary.json``, key ``written``) lists by a plain name with the SHA-256 of the
    file now there. Raises SceneError when a file this run writes exists and is not
    one of them (a foreign ``summary.json`` included), before anything is written.
    """
    if not directory.exists():
        return None, {}
    if not directory.is_dir():
        raise SceneError(f"output directory {directory} is a file, not a directory")
    manifest = directory / MANIFEST
    scene, written = None, {}
    try:
        data = json.loads(manifest.read_text())
        if data.get("writer") == WRITER and isinstance(data.get("written"), dict):
            scene = str(data["scene"])
            written = {n: d for n, d in data["written"].items()
                       if _is_plain(n) and n != MANIFEST and isinstance(d, str)}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    owned = {n: d for n, d in written.items() if file_digest(directory / n) == d}
    clash = [n for n in names if n not in owned and n != MANIFEST
             and ((directory / n).exists() or (directory / n).is_symlink())]
    if scene is None and (manifest.exists() or manifest.is_symlink()):
        clash.insert(0, MANIFEST)
    if clash:
        why = f"no {MANIFEST} of a scene run lists it" if scene is None else \
            f"its content is not what {MANIFEST} says this library wrote"
        raise SceneError(f"output directory {directory} holds {clash[0]!r}, which is not the "
                         f"result of a scene run ({why}); choose a new or empty directory "
                         f"(--out) or remove the file")
    return scene, owned


def check_directory(directory) -> None:
    """Raise SceneError now if a run could not write its results into ``directory``.

    The check :func:`write_results` makes (a foreign ``summary.json``, or a
    ``results.npz`` this library did not write), made before a scene starts so that a
    refused directory costs no assembly.

    Parameters
    ----------
    directory : str or Path
    """
    _previous(Path(directory), ["results.npz", MANIFEST])


def write_results(result, directory, *, plots=True, vtk=False, say=None) -> list[Path]:
    """Write a scene's results.

    Files: ``results.npz`` (per level ``L<k>.points`` of the targets and, per output,
    ``L<k>.<name>`` and ``L<k>.<name>.exact``; a transient problem's final solution as
    ``L<k>.solution`` and its records as ``L<k>.times``, ``L<k>.series``),
    ``summary.json`` (the manifest), one PNG per output (numerical, exact and error
    panels; ``convergence.png`` for refinement sequences, ``history.png`` for a transient
    problem), and ``L<k>.vtu`` per level when ``vtk`` (the particles, every output, the
    solution and the boundary normals where the particles carry them; a transient
    problem's records as the time series ``L<k>.xdmf``), through meshio. All are renamed
    into place together when every one is complete (see the module docstring).

    Parameters
    ----------
    result : SceneResult
    directory : str or Path
    plots, vtk : bool
    say : callable, optional
        ``say(message)``: what was replaced, and outputs above 100 MB before they are
        written.

    Returns
    -------
    list of Path
    """
    say = say or (lambda message: None)
    directory = Path(directory)
    scene = result.scene
    arrays = {"h": np.array([lv.h for lv in result.levels])}
    vtk_data, transient = [], []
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
        normals = getattr(lv.particles, "normals", None)
        vtk_data.append((pts, point_data,
                         None if normals is None else np.asarray(normals)[lv.targets]))
        if lv.problem is not None and "series" in lv.problem:  # a transient problem
            arrays.update(series_arrays(k, lv.problem))
            transient.append((k, lv.problem))
    lv = result.levels[-1]
    panels = {name: (out["value"], out["exact"]) for name, out in lv.outputs.items()}
    if lv.problem is not None and "solution" in lv.problem:
        panels["solution"] = (lv.problem["solution"], lv.problem.get("exact"))
    names = ["results.npz", MANIFEST]
    names += [f"L{k}.vtu" for k in range(len(result.levels))] if vtk else []
    names += [f"{n}.png" for n in panels] + ["convergence.png", "history.png"] if plots else []
    if vtk:
        names += [f"L{k}.xdmf" for k, _ in transient]
    old_scene, old_files = _previous(directory, names)
    if old_scene is not None:
        whose = "the previous results" if old_scene == scene.name else \
            f"the results of another scene, {old_scene!r},"
        say(f"replacing {whose} in {directory} ({len(old_files)} files)")
    note = large_output_note(directory / "results.npz", sum(a.nbytes for a in arrays.values()))
    if note:
        say(note)
    with StagedFiles(directory, last=MANIFEST) as staged:
        with staged.open("results.npz") as fh:
            np.savez(fh, **arrays)
        files = [directory / "results.npz"]
        if vtk:
            for k, (pts, data, normals) in enumerate(vtk_data):
                note = large_output_note(directory / f"L{k}.vtu", _vtu_bytes(len(pts), data))
                if note:
                    say(note)
                with staged.open(f"L{k}.vtu") as fh:
                    files.append(write_vtu(directory / f"L{k}.vtu", pts, data,
                                           normals=normals, file=fh))
            for k, problem in transient:  # the records as one XDMF time series
                pts, _, normals = vtk_data[k]
                with staged.open(f"L{k}.xdmf") as fh:
                    files.append(write_xdmf_series(
                        directory / f"L{k}.xdmf", pts, problem["times"],
                        {"solution": np.asarray(problem["series"])}, normals=normals,
                        file=fh))
        if plots:
            axes_names = scene.coordinate_names[:scene.dim]
            pts = np.asarray(lv.particles.points)[lv.targets]
            for name, (value, exact) in panels.items():
                with staged.open(f"{name}.png") as fh:
                    files.append(_plot_output(directory / f"{name}.png", pts, value, exact,
                                              name, lv.h, axes_names, file=fh))
            if lv.problem is not None and "series" in lv.problem:
                with staged.open("history.png") as fh:
                    files.append(plot_history(
                        directory / "history.png", pts, lv.problem,
                        f"{scene.name}: solution in time (h={lv.h:g})",
                        scene.coordinate_names, file=fh))
            series = _convergence_series(result)
            if series:
                with staged.open("convergence.png") as fh:
                    files.append(_plot_convergence(directory / "convergence.png", result,
                                                   series, file=fh))
        files.insert(1, directory / MANIFEST)
        result.files = files
        summary = result.summary()
        summary["scene_directory"] = str(scene.base)
        summary["writer"] = WRITER
        summary["written"] = dict(staged.digests)  # the manifest's own digest is not in it
        with staged.open(MANIFEST, "w") as fh:
            json.dump(summary, fh, indent=2)
    written = {f.name for f in files}
    stale = [n for n in old_files if n not in written]
    for n in stale:  # written by the previous run and unchanged since (its digest)
        (directory / n).unlink(missing_ok=True)
    if stale:
        say(f"removed {len(stale)} files of the previous run that this one does not write "
            f"({', '.join(stale[:3])}{', ...' if len(stale) > 3 else ''})")
    return files
