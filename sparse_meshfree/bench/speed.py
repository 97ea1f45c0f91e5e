"""Issue 21's speed targets on the 512k-particle 3D jittered cloud, side by side in one run.

* the Laplacian (search included, 2 threads) over scipy's ``cKDTree.query_pairs`` of the
  same support (target <= 0.5), and the same ratio in a process whose allocator keeps
  freed memory, rounds after a first one (the worker's ``reused`` task: the first touch
  of fresh memory left out, a diagnostic: ``benchmarks/bench_first_touch.py``);
* 2 threads over 1, against the machine's two-process ceiling measured now: two
  single-thread processes assembling the same Laplacian at once, against one alone just
  before and one just after (target >= 0.9x the ceiling);
* peak RSS of a process that builds the cloud and assembles the Laplacian, over the CSR
  it returns (target <= 1.3), and the memory the assembly adds over the CSR;
* the same Laplacian and peak with the package of :data:`BEFORE_COMMIT` (the issue's base,
  a ``git archive`` export, or any checkout): the before/after table.

Every figure is a median of ``repeat`` runs in fresh processes (``_worker.py``), the
compile outside the timings; a ratio of two timings of one process is the median of
the ratios of its rounds, each round timing both side by side (the machine's speed
drifts from one second to the next). ``benchmarks/bench_speed.py`` and the ``speed`` section of
``docs/performance.md`` run it.
"""

from __future__ import annotations

import tempfile
import threading

from ._util import KEEP_FREED_MEMORY
from .compiled import _ROOT, _worker, before_checkout

__all__ = ["BEFORE_COMMIT", "floor", "markdown", "peak", "peak_table", "run"]

#: The commit the issue measured (its "before").
BEFORE_COMMIT = "7f6b654"


def run(cells: int = 80, repeat: int = 3, before: str | None = None, progress=None, *,
        compare: bool = True, peak_cells=()) -> dict:
    """Measure the targets (see the module docstring).

    Parameters
    ----------
    cells : int, optional
        Particles a side (80: 512,000).
    repeat : int, optional
        Runs per median.
    before : str, optional
        A checkout to compare with; default an export of :data:`BEFORE_COMMIT` (none if
        git is unavailable).
    progress : callable, optional
        ``progress(message)``.
    compare : bool, optional
        Measure the before checkout (False: the targets alone).
    peak_cells : iterable of int, optional
        More sizes (cells a side) whose peak RSS over the CSR is measured
        (:func:`peak`): how the whole process's fixed memory weighs against N.

    Returns
    -------
    dict
        The workers' results: ``after``, ``both`` (two at once), ``peak``, ``before``,
        ``before_peak`` (``None`` without a before checkout).
    """
    say = progress or (lambda msg: None)
    cloud = {"task": "cloud", "cells": cells, "jitter": 0.3, "repeats": repeat,
             "corrections": [0]}
    say("speed: threads 2 and 1, and query_pairs")
    after = _worker({**cloud, "kdtree": True, "threads": [2, 1]}, _ROOT)
    say("speed: two single-thread processes at once, between two alone")
    alone = [_worker({**cloud, "threads": [1]}, _ROOT)]
    both = [None, None]

    def one(k):
        both[k] = _worker({**cloud, "threads": [1]}, _ROOT)

    workers = [threading.Thread(target=one, args=(k,)) for k in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    alone.append(_worker({**cloud, "threads": [1]}, _ROOT))
    say("speed: peak memory")
    peak_ = peak(cells)
    peaks = [peak(c) for c in peak_cells]
    say("speed: the first ratio with the first touch of fresh memory left out")
    reused = _worker({"task": "reused", "cells": cells, "jitter": 0.3, "rounds": repeat},
                     _ROOT, **KEEP_FREED_MEMORY)
    res = {"after": after, "alone": alone, "both": both, "peak": peak_, "peaks": peaks,
           "floor": floor(), "reused": reused, "before": None, "before_peak": None,
           "before_path": None}
    path = before_checkout(before, BEFORE_COMMIT) if compare else None
    if path:
        say(f"speed: before ({path})")
        res["before_path"] = path
        res["before_given"] = before  # None: the export of BEFORE_COMMIT
        res["before"] = _worker({**cloud, "threads": [2]}, path)
        res["before_peak"] = peak(cells, path)
    return res


def peak(cells: int, root: str = _ROOT) -> dict:
    """Peak RSS of a fresh process that builds the ``cells^3`` cloud and assembles its
    Laplacian, over the CSR it returns (the worker's ``peak`` task).

    Parameters
    ----------
    cells : int
        Particles a side.
    root : str, optional
        The checkout to measure (default this one).

    Returns
    -------
    dict
        ``N``, ``nnz``, ``csr_bytes``, ``rss_start``, ``rss_with_points``, ``peak_rss``,
        ``peak_over_csr`` and ``added_over_csr``, among others.
    """
    return _worker({"task": "peak", "cells": cells, "jitter": 0.3}, root)


def floor() -> int:
    """RSS in bytes of a fresh process holding only the package's dependencies: numpy,
    scipy and numba imported, one small numba function loaded from its cache and called
    (the worker's ``floor`` task, run twice on a temporary cache: the first compiles)."""
    with tempfile.TemporaryDirectory() as cache:
        _worker({"task": "floor"}, _ROOT, NUMBA_CACHE_DIR=cache)
        return int(_worker({"task": "floor"}, _ROOT, NUMBA_CACHE_DIR=cache)["rss"])


def peak_table(peaks) -> str:
    """The markdown table of :func:`peak` results, one row per size."""
    lines = ["| particles | CSR [MB] | process before the assembly [MB] | peak [MB] | "
             "peak / CSR | assembly adds / CSR |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['N']:,} | {r['csr_bytes'] / 1e6:.0f} | {r['rss_with_points'] / 1e6:.0f} "
              f"| {r['peak_rss'] / 1e6:.0f} | {r['peak_over_csr']:.2f} | "
              f"{r['added_over_csr']:.2f} |" for r in peaks]
    return "\n".join(lines)


def _rounds_text(timings) -> str:
    """``wall (system) / ...`` of ``(wall, system)`` seconds per round."""
    return " / ".join(f"{t:.2f} ({k:.2f})" for t, k in timings)


def _reused_text(reused) -> str:
    """The sentence on the worker's ``reused`` rounds (empty without them)."""
    if not reused:
        return ""
    return (" In a process whose allocator keeps freed memory (rounds after a first, fresh "
            f"one): query_pairs {_rounds_text(reused['kdtree rounds'])} s, 2 threads "
            f"{_rounds_text(reused['laplacian rounds'])} s.")


def markdown(res: dict) -> str:
    """The targets table and the before/after table of :func:`run`'s result."""
    after, both, peak = res["after"], res["both"], res["peak"]
    t2, t1 = after["laplacian c0 t2"], after["laplacian c0 t1"]
    kd = after["kdtree"]
    # ratios within rounds (see _worker.cloud), medians over the rounds
    over_kd = after["laplacian c0 t2 / kdtree"]
    speedup = 1.0 / after["laplacian c0 t2 / laplacian c0 t1"]
    alone = sum(a["laplacian c0 t1"] for a in res["alone"]) / len(res["alone"])
    ceiling = 2 * alone / max(b["laplacian c0 t1"] for b in both)
    rows = [("Laplacian (search incl.), 2 threads / cKDTree.query_pairs", over_kd, "<= 0.5")]
    if res.get("reused"):
        rows.append(("the same in a process that keeps freed memory (the first touch of "
                     "fresh memory left out: a diagnostic)", res["reused"]["ratio"], ""))
    rows += [("2 threads / 1 thread (speed-up)", speedup, ""),
             ("two processes at once / one alone (the ceiling)", ceiling, ""),
             ("speed-up / ceiling", speedup / ceiling, ">= 0.9"),
             ("peak RSS / returned CSR (whole process)", peak["peak_over_csr"], "<= 1.3"),
             ("memory the assembly adds / returned CSR", peak["added_over_csr"], ""),
             ("process before the assembly (interpreter, packages, loaded code, the "
              "cloud) / CSR", peak["rss_with_points"] / peak["csr_bytes"], "")]
    if res.get("floor"):
        rows.append(("a process with numpy, scipy and numba only (one cached numba "
                     "function called) / CSR", res["floor"] / peak["csr_bytes"], ""))
    pair = ", ".join(format(b["laplacian c0 t1"], ".2f") for b in both)

    def rounds(key):
        return _rounds_text(zip(after[f"{key} rounds"], after[f"{key} kernel rounds"],
                                strict=True))

    lines = [f"3D jittered cloud (30 %), {after['N']:,} particles, delta = 1.5, "
             f"{after['nnz']:,} Laplacian nonzeros; Laplacian 2 threads {t2:.2f} s, 1 thread "
             f"{t1:.2f} s, query_pairs {kd:.2f} s (medians of the rounds; the ratios are "
             f"medians of each round's); one single-thread process alone {alone:.2f} s (the "
             f"mean of one just before and one just after), two at once {pair} s. Rounds, "
             f"with the seconds the process spent in the operating system in brackets (the "
             f"page faults of the first touch of fresh memory, which vary from round to "
             f"round with the state of the machine's memory; see "
             f"benchmarks/bench_first_touch.py): query_pairs {rounds('kdtree')} s, 2 threads "
             f"{rounds('laplacian c0 t2')} s, 1 thread {rounds('laplacian c0 t1')} s."
             + _reused_text(res.get("reused")), "",
             "| target | value | threshold | met |", "|---|---|---|---|"]
    for name, value, threshold in rows:
        met = ""
        if threshold:
            bound = float(threshold.split()[1])
            met = "yes" if (value <= bound if threshold.startswith("<=") else value >= bound) \
                else "**no**"
        lines.append(f"| {name} | {value:.2f} | {threshold} | {met} |")
    singles = [a["laplacian c0 t1"] for a in res["alone"]]
    if ceiling > 2.0 or max(singles) > 1.2 * min(singles):
        lines += ["", f"**This run's ceiling is not a measurement of the machine**: "
                  f"{'a ceiling above 2, which two cores cannot give, ' if ceiling > 2 else ''}"
                  f"one single-thread process took {' and '.join(f'{t:.2f}' for t in singles)} s "
                  f"before and after the two at once: the machine's speed changed between "
                  f"them (another load on the host), so the speed-up / ceiling row does not "
                  f"say how the assembly scales. Rerun on a quieter minute."]
    if res.get("peaks"):
        lines += ["", "Peak RSS against N (the process's fixed memory, about 135 MB after "
                  "import, weighs less as the CSR grows):", "", peak_table([peak, *res["peaks"]])]
    if res["before"]:
        b, bp = res["before"]["laplacian c0 t2"], res["before_peak"]
        given = res.get("before_given")
        what = (f"the checkout {given}" if given
                else f"commit {BEFORE_COMMIT} (the issue's base)")
        lines += ["", f"Before: {what}, same run.", "",
                  "| measurement | before | after | after / before |", "|---|---|---|---|",
                  f"| Laplacian (search incl.), 2 threads [s] | {b:.2f} | {t2:.2f} | "
                  f"{t2 / b:.2f} |",
                  f"| ... / cKDTree.query_pairs | {b / kd:.2f} | {t2 / kd:.2f} | |",
                  f"| peak RSS / CSR (whole process) | {bp['peak_over_csr']:.2f} | "
                  f"{peak['peak_over_csr']:.2f} | |",
                  f"| process after import [MB] | {bp['rss_start'] / 1e6:.0f} | "
                  f"{peak['rss_start'] / 1e6:.0f} | |",
                  f"| process before the assembly [MB] | {bp['rss_with_points'] / 1e6:.0f} | "
                  f"{peak['rss_with_points'] / 1e6:.0f} | |"]
    return "\n".join(lines) + "\n"
