"""A nonlinear time step (refills in place, AMG kept) against a fresh assembly per iteration.

Run:  python benchmarks/bench_transient.py [--preset full|small] [--cells N ...]

BLAS runs on one thread here unless OPENBLAS_NUM_THREADS is set: on a loaded machine
OpenBLAS's threads wait for cores and make pyamg's set-up (its small dense products)
up to 12x slower (docs/transient.md).
"""

import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sparse_meshfree.bench.transient import main

if __name__ == "__main__":
    sys.exit(main())
