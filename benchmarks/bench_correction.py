"""What the corrections cost: assembly of all six operators per scheme, side by side.

For each scheme: a fresh Operators (neighbour search, kernel, correction, every writer) and
a dissipation matrix, median of ``--repeat`` runs, interleaved so that machine load hits
every scheme alike; the cost per pair (nonzero of one block) and its ratio to
correction=1's; then the peak of the process (ru_maxrss). The higher orders run at
their recommended delta (``HighOrder.recommended_delta``) unless ``--same-delta``, so
their pattern has more pairs: compare the cost per pair.

Run:  python benchmarks/bench_correction.py [--dim 2] [--n 400] [--delta 1.5] [--repeat 5]
      [--jitter 0.3] [--same-delta]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

import sparse_meshfree as sm

NAMES = ("interpolation", "gradient", "curl", "divergence", "laplacian")
SCHEMES = {"0 (paper)": 0, "1": 1, "1 (F&M)": sm.FirstOrder(laplacian="renormalised"),
           "2": 2, "3": 3, "4": 4}


def _particles(dim, n, delta, jitter):
    h = 1.0 / n
    upper = [1.0, 0.5] if dim == 2 else [1.0] * dim
    p = sm.lattice([0.0] * dim, upper, h, ghost_layers=int(np.ceil(2 * delta)) + 1)
    if not jitter:
        return p
    pts = p.points + np.random.default_rng(0).uniform(-jitter * h, jitter * h, p.points.shape)
    return sm.Particles(pts, p.volumes, interior=p.interior, h=h)


def main(dim=2, n=400, delta=1.5, repeat=5, jitter=0.0, same_delta=False):
    deltas = {label: (delta if same_delta or not isinstance(corr, int) or corr < 2 else
                      max(delta, sm.get_correction(corr).recommended_delta(dim)))
              for label, corr in SCHEMES.items()}
    p = _particles(dim, n, max(deltas.values()), jitter)
    lam = np.random.default_rng(0).uniform(1, 2, p.n)
    names = NAMES if dim > 1 else tuple(x for x in NAMES if x != "curl")
    times = {s: [] for s in SCHEMES}
    pairs = {}
    for _ in range(repeat):
        for label, corr in SCHEMES.items():
            t = time.perf_counter()
            ops = sm.Operators.from_particles(p, delta=deltas[label], correction=corr)
            ops.assemble(*names)
            ops.dissipation(lam)
            times[label].append(time.perf_counter() - t)
            pairs[label] = ops.pattern.nnz
    cloud = f"{jitter:.0%}-jittered lattice" if jitter else "lattice"
    print(f"{dim}D {cloud}, {ops.n_targets} targets (+ghosts: N={p.n}), all six operators, "
          f"median of {repeat}")
    per_pair = {label: float(np.median(t)) / pairs[label] for label, t in times.items()}
    base = per_pair["1"]
    for label, t in times.items():
        med = float(np.median(t))
        print(f"  correction={label:10s} delta={deltas[label]:<5g} {med:8.3f} s  "
              f"{pairs[label] / ops.n_targets:6.1f} pairs/row  "
              f"({per_pair[label] * 1e9:6.0f} ns per pair, {per_pair[label] / base:4.2f}x "
              f"correction=1 per pair)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak resident memory of the process: {peak:.0f} MiB")
    return {label: float(np.median(t)) for label, t in times.items()}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--n", type=int, default=400, help="cells along the first axis")
    ap.add_argument("--delta", type=float, default=1.5)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--jitter", type=float, default=0.0, help="jitter amplitude in units of h")
    ap.add_argument("--same-delta", action="store_true",
                    help="every scheme at --delta (the same pattern)")
    a = ap.parse_args()
    main(a.dim, a.n, a.delta, a.repeat, a.jitter, a.same_delta)
