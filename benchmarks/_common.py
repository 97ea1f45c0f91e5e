"""Shared entry point of the benchmark scripts: one report section, printed."""

from __future__ import annotations

import argparse
import os
import sys

# One BLAS thread unless the caller says otherwise, set before numpy is first imported: the
# RBF-FD baseline solves many small dense systems, which a multi-threaded OpenBLAS slows down
# erratically on a shared machine (sparse_meshfree/bench/rbf_fd.py); nothing timed here
# relies on BLAS threads (the assembly's threads are numba's).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main(section: str | None, doc: str) -> int:
    """Parse ``--preset`` (and ``--write``), run ``section`` (all if None), print it."""
    from sparse_meshfree.cli import main as cli

    ap = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    ap.add_argument("--preset", default="full", choices=["small", "full"])
    ap.add_argument("--write", default=None, help="markdown file to write")
    a = ap.parse_args()
    argv = ["bench", "--preset", a.preset]
    if section:
        argv += ["--only", section]
    if a.write:
        argv += ["--write", a.write]
    return cli(argv)
