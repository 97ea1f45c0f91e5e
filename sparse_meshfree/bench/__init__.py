"""Benchmarks: what each operator costs in time and memory, and what accuracy costs.

Each module measures one thing and returns rows (dicts) plus the command that
reproduces them; :mod:`.report` runs them all and writes ``docs/performance.md``.
Two presets: ``"small"`` (seconds; ``sparse-meshfree bench``) and ``"full"``
(minutes, up to 1e6 particles; ``python benchmarks/run_all.py``). Timings are
medians of repeated runs, and every ratio compares two figures measured in the
same run.

==================  ====================================================
module              measures
==================  ====================================================
``scaling``         search and assembly time per operator and per nonzero
                    against N, in 1D, 2D and 3D
``spmv``            SpMV time per nonzero against a STREAM-like triad
``dissipation``     a new-lambda dissipation against a full assembly
``evaluation``      assembled matrix against matrix-free evaluation
``accuracy``        error against time and memory over h, delta, kernel
                    and correction, with findiff as a baseline
``irregular``       error against nonzeros a row and assembly time on 2D
                    lattices and jittered clouds: every correction, the
                    RBF-FD baseline and findiff (issue 18)
``rbf_fd``          the RBF-FD baseline (r^3 + polynomials, k nearest)
``boundaries``      flux and Robin rows without ghosts on an annulus:
                    orders, solver iterations, row scaling and support,
                    the time order of heat (issue 23;
                    ``benchmarks/bench_boundaries.py``)
``target``          the 1e6-particle 3D Laplacian (time, peak memory)
==================  ====================================================
"""

from .report import PRESETS, run_all

__all__ = ["PRESETS", "run_all"]
