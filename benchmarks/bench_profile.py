"""Profile each step of an assembly on a 3D lattice, with the public API only.

Times the neighbour search, each operator's assembly (one after the other on one
Operators, so the search is shared), a new-lambda dissipation and one SpMV of
the Laplacian. It uses only API that every version has, so it also measures an
older commit:

    mkdir /tmp/sm-old && git archive d9fabdc | tar -x -C /tmp/sm-old
    PYTHONPATH=/tmp/sm-old python benchmarks/bench_profile.py --cells 40

``--cprofile NAME`` prints the top functions of one operator's assembly.

``--jitter J`` splits the first Laplacian of a jittered cloud instead (``cells^3``
particles, no ghosts, every particle a target; issue 21's cloud is ``--cells 80 --jitter
0.3``): the search alone (count and fill passes), the Laplacian on the stored pattern, the
Laplacian with the search fused into its pass (what ``Operators(...).laplacian()`` does),
and the first touch of fresh arrays of the CSR's size; medians of ``--repeat`` runs in
this process, with ``SPARSE_MESHFREE_THREADS`` threads.

Run:  python benchmarks/bench_profile.py [--cells 40] [--delta 1.5] [--cprofile laplacian]
      python benchmarks/bench_profile.py --cells 80 --jitter 0.3 [--repeat 3]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import time

import numpy as np

if "PYTHONPATH" not in os.environ:  # default: this checkout
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import sparse_meshfree as sm


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--delta", type=float, default=1.5)
    ap.add_argument("--cprofile", default=None, help="operator to profile with cProfile")
    ap.add_argument("--jitter", type=float, default=None,
                    help="split the first Laplacian of a jittered cloud instead")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    if a.jitter is not None:
        return phases(a.cells, a.jitter, a.delta, a.repeat)
    p = sm.lattice([0.0] * 3, [1.0] * 3, 1.0 / a.cells, ghost_layers=int(np.ceil(2 * a.delta)))
    ops = sm.Operators.from_particles(p, delta=a.delta)
    print(f"sparse_meshfree from {os.path.dirname(sm.__file__)}")
    t = time.perf_counter()
    pat = ops.pattern
    t_search = time.perf_counter() - t
    print(f"{a.cells}^3 lattice, N={p.n}, M={ops.n_targets}, delta={a.delta}: {pat.nnz} pairs "
          f"({pat.nnz / ops.n_targets:.1f} a row)")
    print(f"  {'search':14s} {t_search:8.3f} s  {t_search / pat.nnz * 1e9:7.1f} ns/pair")
    for name in ("interpolation", "gradient", "curl", "divergence", "laplacian"):
        if a.cprofile == name:
            prof = cProfile.Profile()
            prof.enable()
        t = time.perf_counter()
        m = getattr(ops, name)()
        sec = time.perf_counter() - t
        if a.cprofile == name:
            prof.disable()
        print(f"  {name:14s} {sec:8.3f} s  {sec / pat.nnz * 1e9:7.1f} ns/pair  "
              f"{sec / m.nnz * 1e9:7.1f} ns/nnz")
        if a.cprofile == name:
            pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    lam = np.random.default_rng(0).uniform(1, 2, p.n)
    ops.dissipation(lam)
    times = []
    for _ in range(5):
        t = time.perf_counter()
        ops.dissipation(lam)
        times.append(time.perf_counter() - t)
    sec = float(np.median(times))
    print(f"  {'new lambda':14s} {sec:8.4f} s  {sec / pat.nnz * 1e9:7.2f} ns/nnz (median of 5)")
    lap, x = ops.laplacian(), np.random.default_rng(1).random(p.n)
    times = []
    for _ in range(20):
        t = time.perf_counter()
        lap @ x
        times.append(time.perf_counter() - t)
    sec = float(np.median(times))
    print(f"  {'SpMV (lap)':14s} {sec:8.4f} s  {sec / lap.nnz * 1e9:7.2f} ns/nnz (median of 20)")


def phases(cells: int, jitter: float, delta: float, repeat: int) -> None:
    """The first Laplacian of a jittered cloud, split into its phases (see the docstring)."""
    h = 1.0 / cells
    p = sm.jittered_lattice([0.0] * 3, [1.0] * 3, h, jitter, seed=0)
    w = sm.jittered_lattice([0.0] * 3, [1.0] * 3, 1 / 8, jitter, seed=0)
    warm = sm.Operators(w.points, w.volumes, h=1 / 8, delta=delta)
    warm.laplacian()
    warm = sm.Operators(w.points, w.volumes, h=1 / 8, delta=delta)
    warm.pattern  # noqa: B018 - load the compiled code of both paths
    warm.laplacian()
    times = {"search alone": [], "Laplacian, stored pattern": [], "Laplacian, search fused": [],
             "first touch (CSR-sized arrays)": []}
    for _ in range(repeat):
        ops = sm.Operators(p.points, p.volumes, h=h, delta=delta)
        t = time.perf_counter()
        pat = ops.pattern
        times["search alone"].append(time.perf_counter() - t)
        t = time.perf_counter()
        nnz = ops.laplacian().nnz
        times["Laplacian, stored pattern"].append(time.perf_counter() - t)
        del ops, pat
        t = time.perf_counter()
        sm.Operators(p.points, p.volumes, h=h, delta=delta).laplacian()
        times["Laplacian, search fused"].append(time.perf_counter() - t)
        t = time.perf_counter()
        np.empty(nnz).fill(1.0)
        np.empty(nnz, dtype=np.int32).fill(1)
        times["first touch (CSR-sized arrays)"].append(time.perf_counter() - t)
    print(f"sparse_meshfree from {os.path.dirname(sm.__file__)}; {sm.jit.threads()} threads")
    print(f"{cells}^3 jittered cloud ({jitter:g}), N={p.n}, delta={delta}: {nnz:,} nonzeros; "
          f"medians of {repeat}")
    for name, ts in times.items():
        sec = float(np.median(ts))
        print(f"  {name:32s} {sec:7.3f} s  {sec / nnz * 1e9:6.1f} ns/nnz")


if __name__ == "__main__":
    main()
