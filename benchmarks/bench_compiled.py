"""The issue-13 targets of the compiled pipeline beside their thresholds; 65871b2 as "before".

Run:  python benchmarks/bench_compiled.py [--preset full|small]
"""

import sys

from _common import main

if __name__ == "__main__":
    sys.exit(main("compiled", __doc__))
