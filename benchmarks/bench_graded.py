"""A 4x-graded cloud with a per-particle h against treverhines-rbf (issue 22's checks).

Run:  python benchmarks/bench_graded.py [--h0 0.0078125] [--repeat 3] [--cloud columns|fill]
(treverhines-rbf: pip install -e ".[bench]")
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv=None) -> int:
    from sparse_meshfree.bench.graded import study

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--h0", type=float, default=1 / 128)
    ap.add_argument("--correction", type=int, default=3)
    ap.add_argument("--delta", type=float, default=1.75)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cloud", default="columns", choices=["columns", "fill"],
                    help="columns at the local spacing, or geometry.fill of the square")
    args = ap.parse_args(argv)
    r = study(args.h0, correction=args.correction, delta=args.delta, repeat=args.repeat,
              cloud=args.cloud)
    checks = [
        ("median nonzeros a row", r["nnz median"], "<= 60", r["nnz median"] <= 60),
        ("max / median nonzeros", r["nnz max"] / r["nnz median"], "<= 3",
         r["nnz max"] <= 3 * r["nnz median"]),
        ("rows >= 3 spacings in at full degree", r["deep rows at full degree"], "= 1",
         r["deep rows at full degree"] == 1.0),
        ("mean Laplacian error, ours / RBF-FD", r["laplacian error ours"] /
         r["laplacian error rbf-fd"], "<= 0.5",
         r["laplacian error ours"] <= 0.5 * r["laplacian error rbf-fd"]),
        ("Poisson max error, ours / RBF-FD", r["poisson max error ours"] /
         r["poisson max error rbf-fd"], "<= 1",
         r["poisson max error ours"] <= r["poisson max error rbf-fd"]),
        ("ns per nonzero, graded / uniform", r["ns per nonzero graded"] /
         r["ns per nonzero uniform"], "<= 1.3",
         r["ns per nonzero graded"] <= 1.3 * r["ns per nonzero uniform"]),
    ]
    for key, value in r.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    print("\n| check | value | target | met |\n|---|---|---|---|")
    for name, value, target, met in checks:
        print(f"| {name} | {value:.3g} | {target} | {'yes' if met else '**no**'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
