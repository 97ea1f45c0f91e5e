"""Run every benchmark and write the results file (``docs/performance.md``).

``python benchmarks/run_all.py`` (the full preset, minutes) regenerates the
file and its plots; ``sparse-meshfree bench`` runs the small preset and prints
the same tables.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time

from ..files import atomic_write
from . import accuracy, compiled, dissipation, evaluation, irregular, scaling, speed, spmv
from ._util import environment, markdown_table

__all__ = ["PRESETS", "SECTIONS", "run_all"]

#: The benchmark presets: "small" (a quick run, what ``sparse-meshfree bench`` does by default)
#: and "full" (the sizes of docs/performance.md).
PRESETS = ("small", "full")
SECTIONS = ("speed", "compiled", "target", "scaling", "spmv", "dissipation", "evaluation",
            "accuracy", "irregular")

#: Cells per axis of the issue-21 speed cloud, per preset.
SPEED_CELLS = {"small": 30, "full": 80}

#: Cells per axis of the 1e6 target run, per preset.
TARGET_CELLS = {"small": 30, "full": 100}


def _cmd(preset: str, section: str) -> str:
    return f"python -m sparse_meshfree bench --preset {preset} --only {section}"


def _target(preset, progress):
    cells = TARGET_CELLS[preset]
    if progress:
        progress(f"target: {cells}^3 Laplacian in a fresh process")
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, "-m", "sparse_meshfree.bench.target", "--cells",
                          str(cells)], capture_output=True, text=True, env=env, check=True)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    gib = 2**30
    lines = [
        f"3D lattice {cells}^3 in-domain particles (N = {r['N']:,} with 3 ghost layers), "
        f"delta = 1.5, cubic spline, Shepard: **{r['nnz']:,} nonzeros, {r['per_row']:.0f} "
        f"a row**.", "",
        markdown_table([
            {"k": "neighbour search", "v": f"{r['search_s']:.2f} s ({r['search_method']})"},
            {"k": "Laplacian assembly", "v": f"{r['laplacian_s']:.2f} s"},
            {"k": "**search + assembly**", "v": f"**{r['total_s']:.2f} s** (target <= 15 s"
             + (" at 1e6 particles" if cells != TARGET_CELLS["full"] else "")
             + (")" if r["total_s"] <= 15 else "; **over the target**)")},
            {"k": "memory estimate beforehand", "v": f"{r['estimate_s']:.2f} s, "
             f"{r['estimated_bytes'] / gib:.2f} GiB estimated"},
            {"k": "final CSR (data + indices + indptr)", "v": f"{r['csr_bytes'] / gib:.3f} GiB"},
            {"k": "peak RSS of the whole process", "v": f"{r['peak_rss'] / gib:.3f} GiB = "
             f"**{r['peak_over_csr']:.2f}x the CSR** (target <= 3x"
             + (")" if r["peak_over_csr"] <= 3 else
                "; **over the target**" + (": at this small size the interpreter's own "
                                           "memory weighs more than the matrix; the target is "
                                           "for 1e6 particles, --preset full)"
                                           if cells != TARGET_CELLS["full"] else ")"))},
            {"k": "peak RSS above the interpreter's start", "v":
             f"{(r['peak_rss'] - r['baseline_rss']) / gib:.3f} GiB = {r['added_over_csr']:.2f}x"},
        ], [("k", "quantity", ""), ("v", "value", "")]),
    ]
    return "\n".join(lines), [r]


def _speed(preset, progress):
    full = preset == "full"  # the small preset (about a minute) compares with nothing
    res = speed.run(SPEED_CELLS[preset], 3 if full else 2, progress=progress, compare=full,
                    peak_cells=(100, 126) if full else ())
    return speed.markdown(res), res


def _compiled(preset, progress):
    res = compiled.run(preset, progress=progress)
    after = res["after"]
    c = after["jittered"]
    first, cached = after["compile first"], after["compile cached"]
    lines = [
        f"Clouds of {c['N']:,} particles ({compiled.SIZES[preset]['cloud']}^3, unit cube, no "
        f"ghosts, every particle a target), delta = 1.5; every measurement in a fresh process, "
        f"medians of {3 if preset == 'full' else 2} runs (1 for the before commit). Threads: "
        f"2 (the default here, the usable cores) unless the row says otherwise.", "",
        markdown_table(compiled.targets(res), [
            ("target", "target", ""), ("cloud", "cloud", ""), ("value", "measured", ""),
            ("threshold", "threshold", ""), ("met", "met", "")]), "",
        f"First call in a fresh environment (compiling, cache empty): import "
        f"{first['import']:.1f} s, search + the five operators with correction=0 "
        f"{first['correction 0']:.1f} s, with correction=1 {first['correction 1']:.1f} s, "
        f"new lambda {first['dissipation']:.1f} s; in the next process (loaded from the "
        f"on-disk cache) {cached['import']:.1f} s, {cached['correction 0']:.2f} s, "
        f"{cached['correction 1']:.2f} s, {cached['dissipation']:.2f} s.", ""]
    rows = compiled.before_after(res)
    if rows:
        lines += [f"Before (commit {compiled.BEFORE_COMMIT}, 0.1.0, the numpy pipeline of its "
                  f"default install) and after, same run, same clouds [s]:", "",
                  markdown_table(rows, [
                      ("measurement", "measurement", ""), ("cloud", "cloud", ""),
                      ("before", "65871b2", ".3f"), ("after", "this", ".3f"),
                      ("speedup", "speed-up", ".1f")])]
    scale = [{"N": r["N"], "nnz": r["nnz"], "seconds": r["seconds"],
              "ns": r["seconds"] / r["nnz"] * 1e9, "peak": r["peak_over_csr"]}
             for r in after["scaling"] + ([after["big"]] if after.get("big") and
                                          "seconds" in after["big"] else [])]
    lines += ["", "Laplacian with the search (30 % jittered, fresh processes):", "",
              markdown_table(scale, [("N", "N", ","), ("nnz", "nnz", ","),
                                     ("seconds", "time [s]", ".2f"), ("ns", "ns/nnz", ".1f"),
                                     ("peak", "peak RSS / CSR", ".2f")])]
    return "\n".join(lines), res


def _scaling(preset, progress, img):
    rows = scaling.run(preset, progress=progress)
    table = markdown_table(rows, [
        ("dim", "d", ""), ("cells", "cells/axis", ""), ("N", "N", ","), ("M", "rows M", ","),
        ("operator", "step", ""), ("nnz", "nnz", ","), ("seconds", "time [s]", ".4f"),
        ("ns_per_nnz", "ns/nnz", ".1f"), ("note", "note", "")])
    fit = markdown_table(scaling.growth(rows), [
        ("dim", "d", ""), ("operator", "step", ""), ("exponent", "p in time ~ N^p", ".2f")])
    text = [table, "", "Growth exponent over the larger half of the sizes:", "", fit]
    if img:
        scaling.plot(rows, os.path.join(img, "scaling.png"))
        text += ["", "![time per nonzero against N](img/scaling.png)"]
    return "\n".join(text), rows


def _spmv(preset, progress):
    res = spmv.run(preset, progress=progress)
    t = res["triad"]
    head = (f"Triad alone: numpy (chunked) {t['numpy'] / 1e9:.1f} GB/s, compiled (every core) "
            f"{t['compiled'] / 1e9:.1f} GB/s; the faster ({t['used']}) is the reference below, "
            "timed alternately with each product.")
    table = markdown_table(res["rows"], [
        ("matrix", "matrix", ""), ("dtype", "dtype", ""), ("product", "product", ""),
        ("nnz", "nnz", ","),
        ("ns_per_nnz", "ns/nnz", ".2f"), ("gbs_compulsory", "GB/s compulsory", ".1f"),
        ("gbs_gathered", "GB/s gather-counted", ".1f"), ("triad_gbs", "triad GB/s", ".1f"),
        ("ratio_compulsory", "compulsory / triad", ".0%"),
        ("ratio_gathered", "gather-counted / triad", ".0%")])
    return head + "\n\n" + table, res["rows"]


def _dissipation(preset, progress):
    rows = dissipation.run(preset, progress=progress)
    return markdown_table(rows, [
        ("cells", "cells/axis", ""), ("nnz", "nnz", ","),
        ("full", "full assembly [s]", ".3f"), ("new", "new lambda [s]", ".4f"),
        ("in_place", "new lambda, out= [s]", ".4f"), ("add", "one numpy.add [s]", ".4f"),
        ("first_touch", "first touch [s]", ".4f"),
        ("touch_per_gib", "first touch [s/GiB]", ".2f"),
        ("ns_in_place", "ns/nnz in place", ".2f"), ("ratio_new", "full / new", ".1f"),
        ("ratio_in_place", "full / in place", ".1f"),
        ("in_place_over_add", "in place / add", ".2f")]), rows


def _evaluation(preset, progress):
    rows = evaluation.run(preset, progress=progress)
    return markdown_table(rows, [
        ("operator", "operator", ""), ("cells", "cells/axis", ""), ("nnz", "nnz", ","),
        ("assemble", "assemble [s]", ".4f"), ("spmv", "SpMV [s]", ".5f"),
        ("direct", "matrix-free [s]", ".4f"), ("speedup", "matrix-free / SpMV", ".0f"),
        ("break_even", "assembly pays after (evaluations)", ""),
        ("agreement", "max rel. difference", ".1e")]), rows


def _accuracy(preset, progress, img, csv_path):
    rows = accuracy.run(preset, progress=progress)
    cols = [("operator", "operator", ""), ("method", "method", ""), ("kernel", "kernel", ""),
            ("correction", "corr.", ""), ("delta", "delta", ""), ("cells", "cells/axis", ""),
            ("per_row", "nnz/row", ".0f"), ("error", "error", ".3e"),
            ("seconds", "time [s]", ".4f"), ("bytes", "memory [MB]", "")]
    front = [dict(r, bytes=f"{r['bytes'] / 1e6:.1f}") for r in accuracy.pareto(rows)]
    front_mem = [dict(r, bytes=f"{r['bytes'] / 1e6:.1f}")
                 for r in accuracy.pareto(rows, cost="bytes")]
    skipped = sum(1 for r in rows if r.get("note"))
    has_findiff = any(r.get("method") == "findiff" for r in rows)
    text = [f"{sum(1 for r in rows if r.get('error') is not None)} (operator, parameters) "
            f"points, {skipped} skipped over the memory budget."
            + ("" if has_findiff else " **findiff is not installed: the finite-difference "
               "baseline is left out** (`pip install '.[bench]'`)."), "",
            "Pareto front in time (no other point is both faster and more accurate):", "",
            markdown_table(front, cols), "",
            "Pareto front in memory:", "", markdown_table(front_mem, cols)]
    if img:
        accuracy.plot(rows, os.path.join(img, "accuracy_time.png"), "seconds")
        accuracy.plot(rows, os.path.join(img, "accuracy_memory.png"), "bytes")
        text += ["", "![error against time](img/accuracy_time.png)", "",
                 "![error against memory](img/accuracy_memory.png)"]
    if csv_path:
        keys = ["operator", "method", "kernel", "correction", "delta", "cells", "h", "per_row",
                "error", "search", "assemble", "evaluate", "seconds", "bytes", "note"]
        with atomic_write(csv_path, "w") as f:
            w = csv.DictWriter(f, keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        text += ["", f"Every point: `{os.path.basename(csv_path)}` beside this file."]
    return "\n".join(text), rows


def _irregular(preset, progress, img):
    rows = irregular.run(preset, progress=progress)
    text = [irregular.markdown(rows).rstrip()]
    if img:
        irregular.plot(rows, os.path.join(img, "irregular_pareto.png"))
        text += ["", "![error against nonzeros a row and time](img/irregular_pareto.png)"]
    return "\n".join(text), rows


def run_all(preset: str = "small", *, only=None, write=None, progress=None,
            on_section=None) -> str:
    """Run the benchmarks and return (and optionally write) the markdown report.

    Parameters
    ----------
    preset : {"small", "full"}
    only : iterable of str, optional
        Sections to run (default all of :data:`SECTIONS`).
    write : str, optional
        Path of the markdown file; plots go to ``img/`` beside it, the accuracy
        points to ``accuracy_cost.csv``.
    progress : callable, optional
        ``progress(message)``.
    on_section : callable, optional
        ``on_section(done, total, name)`` before each section (``done`` sections finished)
        and once at the end.

    Returns
    -------
    str
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {list(PRESETS)}, got {preset!r}")
    only = list(SECTIONS if only is None else only)
    for s in only:
        if s not in SECTIONS:
            raise ValueError(f"unknown section {s!r}; choose from {list(SECTIONS)}")
    img = csv_path = None
    if write:
        img = os.path.join(os.path.dirname(os.path.abspath(write)), "img")
        os.makedirs(img, exist_ok=True)
        csv_path = os.path.join(os.path.dirname(os.path.abspath(write)), "accuracy_cost.csv")
    t0 = time.perf_counter()
    parts = []
    cells = TARGET_CELLS[preset]
    titles = {"speed": "Issue 21: the speed targets, before and after",
              "compiled": "Issue 13: the compiled, multi-core pipeline",
              "target": ("The 1e6-particle Laplacian" if preset == "full" else
                         f"The {cells}^3-particle Laplacian (the 1e6 target at a small size; "
                         f"--preset full runs 100^3)"),
              "scaling": "Assembly time against N",
              "spmv": "SpMV against memory bandwidth",
              "dissipation": "A new lambda against a full assembly",
              "evaluation": "Assembled matrix against matrix-free evaluation",
              "accuracy": "Accuracy against cost",
              "irregular": "Accuracy against cost on irregular clouds (RBF-FD baseline)"}
    for k, s in enumerate(only):
        if on_section is not None:
            on_section(k, len(only), s)
        run = {"speed": lambda: _speed(preset, progress),
               "compiled": lambda: _compiled(preset, progress),
               "target": lambda: _target(preset, progress),
               "scaling": lambda: _scaling(preset, progress, img),
               "spmv": lambda: _spmv(preset, progress),
               "dissipation": lambda: _dissipation(preset, progress),
               "evaluation": lambda: _evaluation(preset, progress),
               "irregular": lambda: _irregular(preset, progress, img)}.get(
                   s, lambda: _accuracy(preset, progress, img, csv_path))
        body, _ = run()
        parts.append(f"## {titles[s]}\n\nCommand: `{_cmd(preset, s)}`\n\n{body}\n")
    if on_section is not None:
        on_section(len(only), len(only), "done")
    env = environment()
    stamp = (f"run in {time.perf_counter() - t0:.0f} s. Environment: "
             + ", ".join(f"{k} {v}" for k, v in env.items()) + ".")
    text = f"Preset `{preset}`, {stamp}\n\n" + "\n".join(parts)
    if write:
        partial = len(only) < len(SECTIONS) and os.path.isfile(write)
        if partial:
            with open(write, encoding="utf-8") as f:
                report = merge_sections(f.read(), parts, [titles[s] for s in SECTIONS],
                                        f"Preset `{preset}`, {stamp}")
        else:
            report = _PREAMBLE.format(preset=preset) + text
        with atomic_write(write, "w") as f:
            f.write(report)
    return text


def merge_sections(report: str, parts: list[str], order: list[str], stamp: str) -> str:
    """``report`` (a written report) with the sections of ``parts`` replaced or inserted.

    A partial run (``--only`` with ``--write``) keeps every other section of the file as
    it was; each new section gets a line saying when and where it ran (``stamp``).

    Parameters
    ----------
    report : str
        The existing markdown (preamble, then ``## `` sections).
    parts : list of str
        New sections, each starting ``## <title>``.
    order : list of str
        Every section title, in report order (where a new section is inserted).
    stamp : str
        The run's preset and environment.

    Returns
    -------
    str
    """
    head, *old = report.split("\n## ")
    sections = {chunk.split("\n", 1)[0]: "## " + chunk for chunk in old}
    for part in parts:
        title, body = part[3:].split("\n", 1)
        sections[title] = f"## {title}\n\n_{stamp} (a partial run; the other sections are " \
                          f"from earlier runs)_\n{body}"
    known = [t for t in order if t in sections] + [t for t in sections if t not in order]
    return head.rstrip("\n") + "\n\n" + "\n".join(
        sections[t].rstrip("\n") + "\n" for t in known)


_PREAMBLE = """# Performance

Generated by `python benchmarks/run_all.py` (= `python -m sparse_meshfree bench --preset
{preset} --write docs/performance.md`); do not edit by hand. `--only SECTION` with
`--write` replaces that section alone and stamps it with its run. Every figure below comes from
the command printed above its table; rerun it to check. Medians of repeated runs on a
shared 2-core machine: absolute times are noisy (other engineers' jobs run at the same
time), the ratios are measured side by side in one run.

Reading notes:

* **Neighbours per row.** With the strict support (pairs within a relative 1e-12 of the
  support edge `2l` dropped, their weight is below 1e-35) a 3D lattice row at delta = 1.5
  has 93 neighbours; an inclusive `<= 3h` search also finds the 30 lattice points exactly
  on the edge (123 in all, the issue's "about 120"), whose entries would be zero.
* **First touch.** On this virtual machine fresh memory costs time the first time it is
  written (page faults into the hypervisor, even with huge pages); the dissipation table
  measures it (`first touch`, seconds per GiB) beside the computation. It varies from run
  to run with the host's state, is paid by every fresh allocation (the CSR arrays of an
  assembly, a new dissipation matrix) and, where large, exceeds the computation:
  `dissipation(lam, out=D)` reuses an earlier matrix's memory.
  `python benchmarks/bench_reused_memory.py` gives the issue-21 speed ratios with it taken
  out (an allocator that keeps freed memory, rounds in one process).
* **Compiled.** Every hot loop is compiled with numba (a required dependency since 0.2):
  the searches (a count and a fill pass), the assembly (one row pass for every requested
  operator), the new-lambda dissipation and the CSR product run over chunks of rows on
  every core (`SPARSE_MESHFREE_THREADS`, default the usable cores); results do not
  depend on the thread count. The first call in a fresh environment compiles (see the
  compile time in the issue-13 table); later processes load the code from the cache.
* **Searches.** `lattice` (a stencil look-up, used when the points lie on the grid of
  spacing h), `cells` (a cell list for any cloud) and `kdtree` (scipy, the reference)
  give identical patterns (`tests/test_neighbours.py`). `search="auto"` takes `kdtree`
  up to 2^18 pairs (`neighbours.KDTREE_PAIRS`), where it is the faster one in a fresh
  process, and the compiled searches above.
* **The 1e6 target** runs in a fresh process (`python -m sparse_meshfree.bench.target`)
  so that its peak resident memory is its own.
* **SpMV.** scipy's CSR product is single-threaded; the compiled one
  (`sparse_meshfree.jit.matvec`; `Operators.apply` keeps scipy's) runs rows on every core.
  float32 halves the bytes of the entries, but the loop is bound by the indirect gathers
  as much as by bandwidth, so it is not twice as fast per nonzero.
* **Accuracy against cost.** On a lattice the finite-difference matrices of findiff are
  both cheaper and far more accurate at equal h (they are exact for polynomials of their
  order, with far fewer entries a row: compare the nnz/row column); the meshfree
  operators pay their cost on irregular clouds, which a finite-difference stencil cannot
  handle. Among the
  meshfree points the smallest delta is usually on the front: at fixed delta the error
  stops falling with h (the discrete kernel moments are not exact, the paper's
  "convergence block"), and a larger delta costs nonzeros.
* **Before the compiled pipeline** (commit 65871b2, 0.1.0): the issue-13 section runs the
  same measurements with that commit's package in subprocesses of the same run (a `git
  archive` export, `--before PATH` to use another checkout) and prints before and after
  side by side. `PYTHONPATH=<checkout> python benchmarks/bench_profile.py` profiles the
  40^3 lattice step by step with the public API of any version.
"""
