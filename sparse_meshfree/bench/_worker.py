"""One measurement of the issue-13 benchmark, in a process of its own; prints one JSON line.

Run by path (``python .../_worker.py '<json spec>'``) with ``PYTHONPATH`` at the
checkout to measure: it imports nothing of the benchmark package, only the
public API that 0.1.0 (commit 65871b2) and this version share (``Operators``,
``lattice``, ``jittered_lattice``), so the same file measures "before" and
"after" in one run. Tasks (``spec["task"]``):

* ``cloud``: a 3D lattice or jittered cloud of ``cells^3`` particles (no ghosts,
  every particle a target, ``delta = 1.5``): ``cKDTree.query_pairs``, the
  Laplacian (search included) per correction and thread count, interpolation +
  gradient + divergence + Laplacian in one call, and a new lambda (fresh, in
  place) against a full dissipation assembly and one ``numpy.add`` of nnz length;
* ``peak``: the Laplacian alone; peak resident memory against the CSR's bytes;
* ``compile``: the first calls (the caller points ``NUMBA_CACHE_DIR`` at an empty
  or a filled cache);
* ``reused``: ``query_pairs`` and the 2-thread Laplacian in rounds after a first, fresh
  one, for a process whose allocator keeps freed memory (the caller sets
  ``bench._util.KEEP_FREED_MEMORY``): the same ratio with the first touch of fresh
  memory left out.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time


def _rss() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0  # pragma: no cover


def _timed(fn, setup=None):
    """``(wall, kernel)`` seconds of one call of ``fn`` after ``setup()`` (untimed): the
    wall clock, and the CPU time the process spent in the operating system (all threads;
    on Linux mostly the page faults of the first touch of fresh memory)."""
    import resource

    if setup is not None:
        setup()
    s0 = resource.getrusage(resource.RUSAGE_SELF).ru_stime
    t = time.perf_counter()
    fn()
    wall = time.perf_counter() - t
    return wall, resource.getrusage(resource.RUSAGE_SELF).ru_stime - s0


def _median(fn, repeats, setup=None):
    """The median wall seconds of ``repeats`` calls of ``fn`` (:func:`_timed`)."""
    import numpy as np

    return float(np.median([_timed(fn, setup)[0] for _ in range(repeats)]))


def _release(holder):
    """Drop the previous run's results before the next one is timed (``gc.collect`` takes
    60-80 ms in a process that has loaded numba: never inside a timing)."""
    import gc

    holder.clear()
    gc.collect()


def _cloud(cells, jitter, seed=0):
    import numpy as np

    import sparse_meshfree as sm

    h = 1.0 / cells
    if jitter:
        p = sm.jittered_lattice([0.0] * 3, [1.0] * 3, h, jitter, seed=seed)
    else:
        p = sm.lattice([0.0] * 3, [1.0] * 3, h)
    return np.ascontiguousarray(p.points), np.asarray(p.volumes, dtype=float), h


def _set_threads(n):
    if n is None:
        os.environ.pop("SPARSE_MESHFREE_THREADS", None)
    else:
        os.environ["SPARSE_MESHFREE_THREADS"] = str(n)


def cloud(spec):
    """The timings of one cloud (see the module docstring)."""

    import numpy as np
    from scipy.spatial import cKDTree

    import sparse_meshfree as sm

    pts, vol, h = _cloud(spec["cells"], spec["jitter"])
    delta, reps = 1.5, spec.get("repeats", 3)
    out = {"N": len(pts)}
    warm_pts, warm_vol, warm_h = _cloud(8, spec["jitter"])
    for corr in spec.get("corrections", [0]):  # compile / load outside the timings
        w = sm.Operators(warm_pts, warm_vol, h=warm_h, delta=delta, correction=corr)
        w.assemble("interpolation", "gradient", "divergence", "laplacian")
        w.dissipation(1.0)
    # rounds side by side (query_pairs, then each thread count): the machine's speed
    # drifts between seconds, so each ratio is taken within a round, then its median
    kd = lambda: cKDTree(pts).query_pairs(2 * delta * h, output_type="ndarray")  # noqa: E731
    for corr in spec.get("corrections", [0]):
        holder = {}

        def lap(corr=corr, holder=holder):
            holder["L"] = sm.Operators(pts, vol, h=h, delta=delta,
                                       correction=corr).laplacian()

        rounds, kernel = {}, {}

        def one(key, fn, rounds=rounds, kernel=kernel, holder=holder):
            wall, sys_s = _timed(fn, setup=lambda: _release(holder))
            rounds.setdefault(key, []).append(wall)
            kernel.setdefault(key, []).append(sys_s)

        for _ in range(reps):
            if spec.get("kdtree") and corr == spec.get("corrections", [0])[0]:
                one("kdtree", kd)
            for threads in spec.get("threads", [None]):
                _set_threads(threads)
                one(f"laplacian c{corr} t{threads}", lap)
            _set_threads(None)
        out["nnz"] = int(holder["L"].nnz)
        holder.clear()
        for key, times in rounds.items():
            out[key] = float(np.median(times))
            out[f"{key} rounds"] = times
            out[f"{key} kernel rounds"] = kernel[key]
        base = f"laplacian c{corr} t{spec.get('threads', [None])[0]}"
        for key, times in rounds.items():
            if key != base:
                out[f"{base} / {key}"] = float(np.median(np.divide(rounds[base], times)))
    if spec.get("four"):
        names = ("interpolation", "gradient", "divergence", "laplacian")
        holder = {}

        def four(holder=holder):
            holder["m"] = sm.Operators(pts, vol, h=h, delta=delta).assemble(*names)

        out["four"] = _median(four, reps, setup=lambda: _release(holder))
        holder.clear()
    if spec.get("dissipation"):
        rng = np.random.default_rng(0)
        lam1, lam2 = rng.uniform(1, 2, len(pts)), rng.uniform(1, 2, len(pts))
        holder = {}

        def full(holder=holder):
            holder["ops"] = sm.Operators(pts, vol, h=h, delta=delta)
            holder["D"] = holder["ops"].dissipation(lam1)

        out["dissipation full"] = _median(full, reps, setup=lambda: _release(holder))
        ops, d = holder["ops"], holder["D"]
        out["dissipation new"] = _median(lambda: ops.dissipation(lam2), 2 * reps + 1)
        out["dissipation out"] = _median(lambda: ops.dissipation(lam2, out=d), 2 * reps + 1)
        a, b, c = d.data.copy(), ops.laplacian().data, np.empty_like(d.data)
        np.add(a, b, out=c)
        out["numpy add"] = _median(lambda: np.add(a, b, out=c), 2 * reps + 1)
    return out


def peak(spec):
    """Search + Laplacian in this fresh process: time, peak RSS, the CSR's bytes.

    A small cloud's Laplacian runs first (the compiled code is loaded outside the
    timing; its memory is part of the whole process's peak).
    """
    import numpy as np

    import sparse_meshfree as sm

    base = _rss()
    w_pts, w_vol, w_h = _cloud(8, spec["jitter"])
    sm.Operators(w_pts, w_vol, h=w_h, delta=1.5).laplacian()  # load the compiled code
    pts, vol, h = _cloud(spec["cells"], spec["jitter"])
    before = _rss()
    t = time.perf_counter()
    lap = sm.Operators(pts, vol, h=h, delta=1.5).laplacian()
    sec = time.perf_counter() - t
    peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    csr = lap.data.nbytes + lap.indices.nbytes + lap.indptr.nbytes
    return {"N": len(pts), "nnz": int(lap.nnz), "seconds": sec, "csr_bytes": int(csr),
            "rss_start": base, "rss_with_points": before, "peak_rss": peak_rss,
            "peak_over_csr": peak_rss / csr, "added_over_csr": (peak_rss - before) / csr,
            "index_dtypes": [str(lap.indices.dtype), str(lap.indptr.dtype)],
            "finite": bool(np.isfinite(lap.data[: 1 << 20]).all())}


def _one_numba_function():
    import numba

    @numba.njit(cache=True)
    def total(x):
        return x.sum()

    return total


def floor(spec):
    """RSS of a process with the package's dependencies and not the package: numpy,
    scipy's sparse and spatial modules and numba imported, and one small numba function
    called (from the cache when ``NUMBA_CACHE_DIR`` holds it): the least that a process
    assembling with numba holds."""
    import numpy as np
    import scipy.sparse
    import scipy.spatial  # noqa: F401

    _one_numba_function()(np.ones(3))
    return {"rss": _rss()}


def reused(spec, say=None):
    """``query_pairs`` and the Laplacian (search included) in ``spec["rounds"]`` rounds
    after a first one, each call's ``(wall, system)`` seconds, and the median of the
    rounds' ratios. Run with glibc keeping freed memory, every call after the first
    round writes pages the process has touched before.

    The Laplacian runs on each of ``spec["threads"]`` (default ``[2]``): the first's
    rounds are ``"laplacian rounds"`` (and ``"ratio"`` theirs over ``query_pairs``'),
    another count ``n``'s ``"laplacian t<n> rounds"``. ``say`` (optional) receives a
    line per round, the first, fresh one included (``benchmarks/bench_reused_memory.py``
    prints them).
    """
    import numpy as np
    from scipy.spatial import cKDTree

    import sparse_meshfree as sm

    pts, vol, h = _cloud(spec["cells"], spec["jitter"])
    delta = 1.5
    w_pts, w_vol, w_h = _cloud(8, spec["jitter"])
    sm.Operators(w_pts, w_vol, h=w_h, delta=delta).laplacian()  # compile or load
    holder = {}

    def kd():
        holder["x"] = cKDTree(pts).query_pairs(2 * delta * h, output_type="ndarray")

    def lap():
        holder["x"] = sm.Operators(pts, vol, h=h, delta=delta).laplacian()

    threads = spec.get("threads", [2])
    calls = [("query_pairs", "kdtree rounds", None, kd)] + [
        (f"{n} thread{'s' if n > 1 else ''}",
         "laplacian rounds" if i == 0 else f"laplacian t{n} rounds", n, lap)
        for i, n in enumerate(threads)]
    out = {key: [] for _, key, _, _ in calls}
    if say:
        say(f"{len(pts):,} particles, rounds after a first fresh one; wall (system) s:")
    for k in range(spec["rounds"] + 1):
        line = []
        for label, key, n, fn in calls:
            _set_threads(n)
            timed = _timed(fn, setup=lambda: _release(holder))
            line.append(f"{label} {timed[0]:.2f} ({timed[1]:.2f})")
            if k:  # the first round touches fresh memory
                out[key].append(timed)
        if say:
            say(("fresh: " if k == 0 else f"round {k}: ") + ", ".join(line))
    _set_threads(None)
    out["ratio"] = float(np.median([a[0] / b[0] for a, b in
                                    zip(out["laplacian rounds"], out["kdtree rounds"],
                                        strict=True)]))
    return out


def compile_task(spec):
    """Seconds of the first calls of a process (compiled now or loaded from the cache)."""
    t0 = time.perf_counter()
    import sparse_meshfree as sm

    t1 = time.perf_counter()
    pts, vol, h = _cloud(10, 0.3)
    sm.Operators(pts, vol, h=h, delta=1.5).assemble("interpolation", "gradient", "curl",
                                                     "divergence", "laplacian")
    t2 = time.perf_counter()
    ops = sm.Operators(pts, vol, h=h, delta=1.5, correction=1)
    ops.assemble("interpolation", "gradient", "curl", "divergence", "laplacian")
    t3 = time.perf_counter()
    ops.dissipation(1.0)
    t4 = time.perf_counter()
    return {"import": t1 - t0, "correction 0": t2 - t1, "correction 1": t3 - t2,
            "dissipation": t4 - t3, "total": t4 - t0}


TASKS = {"cloud": cloud, "peak": peak, "compile": compile_task, "floor": floor,
         "reused": reused}


def main(argv=None) -> int:
    spec = json.loads((argv or sys.argv[1:])[0])
    print(json.dumps(TASKS[spec["task"]](spec)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
