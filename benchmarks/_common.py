"""Shared entry point of the benchmark scripts: one report section, printed."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

# One BLAS thread unless the caller says otherwise, set before numpy is first imported: the
# RBF-FD baseline solves many small dense systems, which a multi-threaded OpenBLAS slows down
# erratically on a shared machine (sparse_meshfree/bench/rbf_fd.py); nothing timed here
# relies on BLAS threads (the assembly's threads are numba's).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: glibc's settings that keep freed memory in the process for the next allocation: no
#: ``mmap`` for large blocks, and a trim threshold beyond any size (nothing given back).
KEEP_FREED_MEMORY = {"MALLOC_MMAP_MAX_": "0", "MALLOC_TRIM_THRESHOLD_": str(1 << 46)}


def rerun_keeping_freed_memory(script: str, argv=None):
    """Run ``script`` again with ``argv`` (default: this process's) under
    :data:`KEEP_FREED_MEMORY`, unless this process already runs so.

    Returns
    -------
    int or None
        The rerun's exit status, or ``None`` when this process keeps freed memory already.
    """
    if all(os.environ.get(k) == v for k, v in KEEP_FREED_MEMORY.items()):
        return None
    argv = sys.argv[1:] if argv is None else list(argv)
    return subprocess.run([sys.executable, os.path.abspath(script), *argv],
                          env=dict(os.environ, **KEEP_FREED_MEMORY), check=False).returncode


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
