"""Accuracy against cost on irregular 2D clouds: corrections, RBF-FD and findiff (issue 18).

Run:  python benchmarks/bench_irregular.py [--preset full|small] [--corrections 0 1 ...]
      python benchmarks/bench_irregular.py --docs   (full preset; writes
      docs/irregular-clouds.md and docs/figures/irregular-pareto.png)

Sets OPENBLAS_NUM_THREADS=1 (unless already set) before numpy is imported: the RBF-FD
baseline solves many small dense systems, which a multi-threaded OpenBLAS slows down
erratically on a shared machine (see sparse_meshfree/bench/rbf_fd.py).
"""

import argparse
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from _common import ROOT  # after the thread setting: _common imports no numpy


def main() -> int:
    """Run the study, print its tables (and with --docs write the page and figure)."""
    from sparse_meshfree.bench import irregular
    from sparse_meshfree.bench._util import environment
    from sparse_meshfree.files import atomic_write

    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--preset", default=None, choices=sorted(irregular.PRESETS),
                    help="spacings (default full with --docs, else small)")
    ap.add_argument("--corrections", type=int, nargs="+", default=None,
                    help="correction orders (default every order in CORRECTIONS but None)")
    ap.add_argument("--docs", action="store_true",
                    help="write docs/irregular-clouds.md and docs/figures/irregular-pareto.png")
    a = ap.parse_args()
    preset = a.preset or ("full" if a.docs else "small")
    t0 = time.perf_counter()
    rows = irregular.run(preset, corrections=a.corrections,
                         progress=lambda m: print(f"[{time.perf_counter() - t0:6.1f} s] {m}",
                                                  file=sys.stderr))
    if not a.docs:
        print(irregular.markdown(rows))
        return 0
    figure = os.path.join(ROOT, "docs", "figures", "irregular-pareto.png")
    irregular.plot(rows, figure)
    cmd = "python benchmarks/bench_irregular.py --docs" + (
        f" --preset {a.preset}" if a.preset and a.preset != "full" else "") + (
        " --corrections " + " ".join(map(str, a.corrections)) if a.corrections else "")
    env = ", ".join(f"{k} {v}" for k, v in environment().items())
    env += f", OPENBLAS_NUM_THREADS {os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
    env += f"run in {time.perf_counter() - t0:.0f} s"
    path = os.path.join(ROOT, "docs", "irregular-clouds.md")
    with atomic_write(path, "w") as f:
        f.write(irregular.page(rows, command=cmd, figure="figures/irregular-pareto.png",
                               environment=env))
    print(f"wrote {path} and {figure}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
