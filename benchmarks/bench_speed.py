"""Issue 21's speed targets on the 512k-particle 3D jittered cloud, side by side in one run.

The Laplacian (search included) over ``cKDTree.query_pairs`` (target <= 0.5), 2 threads
against the machine's two-process ceiling (>= 0.9), peak RSS over the CSR (<= 1.3), and
the same with the issue's base commit (``--before PATH`` for another checkout): see
``sparse_meshfree/bench/speed.py``. The ``speed`` section of ``docs/performance.md``.

Run:  python benchmarks/bench_speed.py [--cells 80] [--repeat 3] [--before PATH]
      python benchmarks/bench_speed.py --peak-only --cells 80 126   (peak RSS / CSR alone)
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main(argv=None) -> int:
    from sparse_meshfree.bench import speed

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[80],
                    help="cells a side (80: 512k particles; several with --peak-only)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", default=None, help="a checkout to compare with (default: an "
                    f"export of {speed.BEFORE_COMMIT})")
    ap.add_argument("--peak-only", action="store_true",
                    help="only the whole-process peak RSS over the CSR, at each --cells")
    args = ap.parse_args(argv)
    if args.peak_only:
        print(speed.peak_table([speed.peak(cells) for cells in args.cells]))
        return 0
    if len(args.cells) > 1:
        ap.error("several --cells only with --peak-only")
    res = speed.run(args.cells[0], args.repeat, args.before,
                    progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(speed.markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
