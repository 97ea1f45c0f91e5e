"""The targets of issue 13 (the compiled, multi-core pipeline), each beside its threshold.

Every measurement runs in a fresh process (``bench/_worker.py``, by path), so
that timings start from the same state and peak memory is the measurement's
own; the same worker runs with ``PYTHONPATH`` at commit 65871b2 (0.1.0, its
default install: ``SPARSE_MESHFREE_NUMBA=0``) for the before/after table, in
the same run. The before checkout is a ``git archive`` export of that commit
(``before=PATH`` uses another one; ``before=False`` skips it).

Clouds: 3D, ``cells^3`` particles on the unit cube (a lattice, or 30 %
jittered), no ghosts, every particle a target, ``delta = 1.5``, cubic spline.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile

__all__ = ["BEFORE_COMMIT", "SIZES", "before_checkout", "run", "targets"]

#: The commit measured as "before" (0.1.0, the numpy pipeline).
BEFORE_COMMIT = "65871b2"

#: Cells per axis: the clouds of the ratio targets, the scaling sizes (about 1e5, 4e5,
#: 1e6 and 4e6 particles), and the 1e9-nonzero cloud (about 1e7 particles).
SIZES = {
    "small": {"cloud": 24, "scaling": [16, 24, 32], "big": None, "peak": 24},
    "full": {"cloud": 80, "scaling": [46, 74, 100, 159], "big": 210, "peak": 80},
}

#: Free memory the 1e9-nonzero run needs before it starts (it holds about 13 GiB).
BIG_FREE_BYTES = 17 * 2**30

_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_WORKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_worker.py")


def before_checkout(path: str | None = None, commit: str = BEFORE_COMMIT) -> str | None:
    """A directory holding the package of ``commit`` (``None`` if unavailable).

    ``path`` if given; else ``$TMPDIR/sparse_meshfree-<commit>``, exported from this
    checkout's git repository on first use.
    """
    if path:
        return path
    out = os.path.join(tempfile.gettempdir(), f"sparse_meshfree-{commit}")
    if os.path.isdir(os.path.join(out, "sparse_meshfree")):
        return out
    if shutil.which("git") is None:
        return None
    tmp = out + ".part"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    try:
        archive = subprocess.run(["git", "-C", _ROOT, "archive", commit],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
    except (OSError, subprocess.CalledProcessError):
        shutil.rmtree(tmp, ignore_errors=True)
        return None
    os.replace(tmp, out)
    return out


def _worker(spec: dict, root: str, **env) -> dict:
    """Run the worker on ``spec`` with ``PYTHONPATH=root``; its JSON result."""
    full_env = dict(os.environ, PYTHONPATH=root, PYTHONDONTWRITEBYTECODE="1")
    full_env.update({k: str(v) for k, v in env.items()})
    res = subprocess.run([sys.executable, "-P", _WORKER, json.dumps(spec)], capture_output=True,
                         text=True, env=full_env, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"benchmark worker failed ({spec}):\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _free_bytes() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover
        pass
    return 0


def run(preset: str = "small", *, before=None, big: bool | None = None, progress=None) -> dict:
    """Every measurement of the issue-13 targets (and of the before commit).

    Parameters
    ----------
    preset : {"small", "full"}
    before : str, False or None, optional
        Checkout of the before commit (default: exported on demand); ``False`` skips it.
    big : bool, optional
        Run the 1e9-nonzero Laplacian (default: with the full preset, if the memory
        is free).
    progress : callable, optional
        ``progress(message)``.

    Returns
    -------
    dict
        ``{"after": {...}, "before": {...} or None, "environment": ...}``.
    """
    sizes = SIZES[preset]
    say = progress or (lambda msg: None)
    reps = 3 if preset == "full" else 2
    results = {"after": {}, "before": None}
    root_before = None if before is False else before_checkout(before)
    runs = [("after", _ROOT, {})]
    if root_before:
        results["before"] = {}
        runs.append(("before", root_before, {"SPARSE_MESHFREE_NUMBA": 0}))
    for label, root, env in runs:
        out = results[label]
        for jitter in (0.0, 0.3):
            key = "jittered" if jitter else "lattice"
            say(f"compiled: {label} {key} {sizes['cloud']}^3")
            spec = {"task": "cloud", "cells": sizes["cloud"], "jitter": jitter,
                    "repeats": reps if label == "after" else 1, "kdtree": label == "after",
                    "corrections": [0, 1], "four": True, "dissipation": True,
                    "threads": [2, 1] if label == "after" else [None]}
            out[key] = _worker(spec, root, **env)
            say(f"compiled: {label} peak memory {key}")
            out[f"peak {key}"] = _worker({"task": "peak", "cells": sizes["peak"],
                                          "jitter": jitter}, root, **env)
    after = results["after"]
    after["scaling"] = []
    for cells in sizes["scaling"]:
        say(f"compiled: scaling {cells}^3")
        after["scaling"].append(_worker({"task": "peak", "cells": cells, "jitter": 0.3}, _ROOT))
    with tempfile.TemporaryDirectory() as cache:
        say("compiled: first call with an empty cache, then with the filled one")
        after["compile first"] = _worker({"task": "compile"}, _ROOT, NUMBA_CACHE_DIR=cache)
        after["compile cached"] = _worker({"task": "compile"}, _ROOT, NUMBA_CACHE_DIR=cache)
    if big is None:
        big = sizes["big"] is not None
    after["big"] = None
    if big and sizes["big"]:
        if _free_bytes() >= BIG_FREE_BYTES:
            say(f"compiled: the 1e9-nonzero Laplacian, {sizes['big']}^3")
            after["big"] = _worker({"task": "peak", "cells": sizes["big"], "jitter": 0.3},
                                   _ROOT)
        else:
            after["big"] = {"skipped": f"{_free_bytes() / 2**30:.1f} GiB free, "
                                       f"{BIG_FREE_BYTES / 2**30:.0f} GiB needed"}
    return results


def _ratio(a, b):
    return a / b if a and b else None


def targets(results: dict) -> list[dict]:
    """The issue's targets: ``{target, cloud, value, threshold, met}`` rows."""
    after = results["after"]
    rows = []

    def row(target, cloud, value, threshold, smaller_is_better=True, fmt=".2f"):
        met = None if value is None else (value <= threshold if smaller_is_better
                                          else value >= threshold)
        rows.append({"target": target, "cloud": cloud,
                     "value": None if value is None else format(value, fmt),
                     "threshold": ("<= " if smaller_is_better else ">= ") + format(threshold, "g"),
                     "met": None if met is None else ("yes" if met else "**no**")})

    for key in ("lattice", "jittered"):
        c = after[key]
        lap = c["laplacian c0 t2"]
        row("Laplacian (search incl.) / cKDTree.query_pairs", key, _ratio(lap, c["kdtree"]), 0.5)
        row("correction=1 / correction=0 Laplacian", key,
            _ratio(c["laplacian c1 t2"], lap), 1.5)
        row("4 operators in one assemble / Laplacian", key, _ratio(c["four"], lap), 3.0)
        row("full dissipation / new lambda", key,
            _ratio(c["dissipation full"], c["dissipation new"]), 30, False, ".1f")
        row("full dissipation / new lambda, out=", key,
            _ratio(c["dissipation full"], c["dissipation out"]), 50, False, ".1f")
        row("new lambda, out= / one numpy.add (nnz)", key,
            _ratio(c["dissipation out"], c["numpy add"]), 3.0)
        row("1 thread / 2 threads (Laplacian)", key, _ratio(c["laplacian c0 t1"], lap), 1.7,
            False)
    per = [r["seconds"] / r["nnz"] * 1e9 for r in after["scaling"]]
    row(f"ns/nnz, largest / smallest over N = {after['scaling'][0]['N']:.2g} .. "
        f"{after['scaling'][-1]['N']:.2g}", "jittered", max(per) / min(per) if per else None,
        1.3)
    for key in ("lattice", "jittered"):
        p = after[f"peak {key}"]
        row("peak RSS / returned CSR (whole process)", f"{key} N = {p['N']:,}",
            p["peak_over_csr"], 1.3)
    big = after.get("big")
    if big and "seconds" in big:
        row(f"1e9-nonzero Laplacian ({big['nnz']:,} nnz, N = {big['N']:,}) [s]", "jittered",
            big["seconds"], 90, fmt=".1f")
        row("its peak RSS / CSR (whole process)", "jittered", big["peak_over_csr"], 1.3)
    elif big:
        rows.append({"target": "1e9-nonzero Laplacian", "cloud": "jittered",
                     "value": "skipped: " + big["skipped"], "threshold": "<= 90 s", "met": "-"})
    return rows


def before_after(results: dict) -> list[dict]:
    """``{measurement, cloud, before, after, speedup}`` rows (seconds; empty without before)."""
    before, after = results.get("before"), results["after"]
    if not before:
        return []
    rows = []
    items = [("Laplacian (search incl.), correction=0", "laplacian c0 t2", "laplacian c0 tNone"),
             ("Laplacian (search incl.), correction=1", "laplacian c1 t2", "laplacian c1 tNone"),
             ("interpolation + gradient + divergence + Laplacian", "four", "four"),
             ("full dissipation assembly", "dissipation full", "dissipation full"),
             ("new lambda", "dissipation new", "dissipation new"),
             ("new lambda, out=", "dissipation out", "dissipation out")]
    for key in ("lattice", "jittered"):
        for label, ka, kb in items:
            a, b = after[key].get(ka), before[key].get(kb)
            rows.append({"measurement": label, "cloud": key, "before": b, "after": a,
                         "speedup": _ratio(b, a)})
        pa, pb = after[f"peak {key}"], before[f"peak {key}"]
        rows.append({"measurement": "peak RSS / CSR (whole process)", "cloud": key,
                     "before": pb["peak_over_csr"], "after": pa["peak_over_csr"],
                     "speedup": None})
    return rows
