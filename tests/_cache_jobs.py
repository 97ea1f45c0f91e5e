"""The small job the compile-cache tests run in subprocesses (``tests/test_compiled_cache.py``
and the cache cases of ``tests/test_trust.py``), and what it checks.

The job assembles the correction=0 and correction=3 Laplacians of ``x^2 + y^2`` on a
jittered cloud and prints their errors, and finds a pattern by each search on its own;
the first run fills an empty cache, the others start from copies of it, so only what
they break is compiled again.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sparse_meshfree"

JOB = r"""
import numpy as np, sparse_meshfree as sm
p = sm.jittered_lattice([0.0, 0.0], [1.0, 1.0], 1 / 12, 0.3, seed=1, ghost_layers=3)
x, y = p.points.T
for corr, delta in ((0, 1.5), (3, 1.75)):
    # the compiled search named: "auto" takes the k-d tree on a cloud this small
    ops = sm.Operators.from_particles(p, delta=delta, correction=corr, search="cells")
    lap = ops.laplacian() @ (x**2 + y**2)
    print(corr, float(np.abs(lap - 4.0).max()))
# a pattern found on its own (the fill pass outside an assembly), by each search
sm.find_neighbours(p.points, np.arange(p.n), 0.25, method="cells")
q = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 12)
sm.find_neighbours(q.points, np.arange(q.n), 0.25, method="lattice", spacing=1 / 12)
"""


def run_job(cache_dir, tmp=None) -> str:
    """Run the job with ``NUMBA_CACHE_DIR=cache_dir`` (and ``TMPDIR=tmp``); check its
    answers; return its stderr."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), PYTHONPATH=str(ROOT))
    env.pop("XDG_CACHE_HOME", None)
    if tmp is not None:
        env["TMPDIR"] = str(tmp)
    out = subprocess.run([sys.executable, "-c", JOB], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    errors = dict(line.split() for line in out.stdout.splitlines())
    # the paper's correction 0 is not consistent on a jittered cloud (error O(1) there);
    # correction 3 is exact for quadratics
    assert float(errors["0"]) < 20.0 and float(errors["3"]) < 1e-8, out.stdout
    return out.stderr


def compiled_files() -> set:
    """Compiled-code files inside the package (there must be none)."""
    return {p.relative_to(PACKAGE) for p in PACKAGE.rglob("*.nb[ic]")}
