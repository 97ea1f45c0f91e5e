"""The paper's reproduction: every study behind Tables 2, 4 and 6, and the variants
that explain where our figures differ.

:func:`plan` lists the studies (:class:`Run`) of a reproduction: the main ones
(the paper's set-up) and the variants of the investigation (other ghost values,
no correction). :func:`reproduce` runs them and returns a
:class:`Reproduction`, which :mod:`sparse_meshfree.paper.report` turns into
``docs/verification.md``. The default plan runs every 1D and 2D level and the
first :data:`DEFAULT_3D_LEVEL_COUNT` 3D level(s) at the deltas of
:data:`DEFAULT_3D_DELTAS` (``levels_3d`` runs that many levels of both deltas,
``full=True`` all four). Skipped levels are listed with their size and the time
they would take at the measured rate.
"""

from __future__ import annotations

import logging
import math
import resource
import time
from dataclasses import dataclass, field

import numpy as np

from ..memory import lattice_pairs_per_row
from .investigation import delta_scan
from .problems import paper_problem
from .tables import TABLES, PaperTable
from .verification import Study, run_study

__all__ = ["DEFAULT_3D_DELTAS", "DEFAULT_3D_LEVELS", "DEFAULT_3D_LEVEL_COUNT", "SCAN_DELTAS",
           "Reproduction", "Run", "Skipped", "plan", "plan_work", "reproduce"]

log = logging.getLogger(__name__)

#: Table 6 levels of the default run (the coarsest: the main job stays within two minutes
#: on a loaded 2-core machine); ``levels_3d`` runs more, ``full=True`` all four.
DEFAULT_3D_LEVEL_COUNT = 1

#: The 3D levels of the default run.
DEFAULT_3D_LEVELS = TABLES[3].h[:DEFAULT_3D_LEVEL_COUNT]

#: Table 6 deltas of the default run: both of the paper's (with the compiled assembly the
#: default run's time is in the README, measured by benchmarks/bench_first_run.py).
DEFAULT_3D_DELTAS = tuple(TABLES[3].deltas)

#: Table 6 levels that the "3D, delta = 2.0, every row" check compares (where the paper's
#: rows and ours agree to 1 %; the finer ones part, see the report).
CHECKED_3D_LEVELS = (0.02, 0.0125)

#: Deltas of the 2D scan of the investigation (Table 4, Cartesian).
SCAN_DELTAS = tuple(np.round(np.arange(1.35, 1.6501, 0.01), 2).tolist())


@dataclass(frozen=True)
class Run:
    """One study to run.

    Attributes
    ----------
    key : str
        Unique name, e.g. ``"1d/cartesian"`` or ``"1d/cartesian/exact-ghosts"``.
    dim : int
    coords : str
    delta : float
    hs : tuple of float
    mirror_axis : bool
    correction : int or None
    main : bool
        True for the paper's set-up (the tables), False for a variant.
    keep_samples : tuple of int
        Levels whose values are kept for figures.
    """

    key: str
    dim: int
    coords: str
    delta: float
    hs: tuple
    mirror_axis: bool
    correction: int | None = 0
    main: bool = True
    keep_samples: tuple = ()

    @property
    def table(self) -> PaperTable:
        """The paper's table of this run's dimension."""
        return TABLES[self.dim]


@dataclass(frozen=True)
class Skipped:
    """A level of the paper not run, with the estimate that made it skipped."""

    dim: int
    coords: str
    delta: float
    h: float
    targets: int
    pairs: int
    seconds: float | None
    reason: str


@dataclass
class Reproduction:
    """Results of :func:`reproduce`."""

    full: bool
    max_pairs: int
    dims: tuple = (1, 2, 3)
    levels_3d: tuple = DEFAULT_3D_LEVELS
    studies: dict = field(default_factory=dict)
    runs: dict = field(default_factory=dict)
    skipped: list = field(default_factory=list)
    scan: dict = field(default_factory=dict)
    seconds: float = 0.0
    peak_memory_mib: float = 0.0

    def main(self, dim: int) -> list[Study]:
        """The paper's set-up studies of one table, in plan order."""
        return [self.studies[k] for k, r in self.runs.items() if r.main and r.dim == dim]

    def variant(self, key: str) -> Study | None:
        """A study by key (None if not run)."""
        return self.studies.get(key)


def _levels_3d(full: bool, levels_3d) -> tuple:
    """The Table 6 levels to run."""
    t = TABLES[3]
    if full:
        return t.h
    count = DEFAULT_3D_LEVEL_COUNT if levels_3d is None else levels_3d
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) \
            or not 1 <= count <= len(t.h):
        raise ValueError(f"levels_3d must be an integer from 1 to {len(t.h)}, got {count!r}")
    return t.h[:int(count)]


def plan(*, full: bool = False, variants: bool = True, dims=(1, 2, 3),
         levels_3d: int | None = None) -> list[Run]:
    """The studies of a reproduction.

    Parameters
    ----------
    full : bool, optional
        Every 3D level (``h = 0.01, 0.008`` too: about 5e8 and 1e9 pairs).
    levels_3d : int, optional
        Number of Table 6 levels, coarse first, at both deltas (default:
        :data:`DEFAULT_3D_LEVEL_COUNT` level at :data:`DEFAULT_3D_DELTAS`; ignored with
        ``full``).
    variants : bool, optional
        Include the investigation's variants.
    dims : collection of int, optional
        Tables to run (1: Table 2, 2: Table 4, 3: Table 6).

    Returns
    -------
    list of Run
    """
    bad = [d for d in dims if d not in TABLES]
    if bad or not dims:
        raise ValueError(f"dims must be a non-empty subset of (1, 2, 3), got {dims!r}")
    runs = []
    run_3d = _levels_3d(full, levels_3d)
    deltas_3d = TABLES[3].deltas if (full or levels_3d is not None) else DEFAULT_3D_DELTAS
    for dim in sorted(set(dims)):
        t = TABLES[dim]
        hs = t.h if dim < 3 else run_3d
        for coords in t.coords:
            mirror = t.mirror_axis[coords]
            for delta in (deltas_3d if dim == 3 else t.deltas):
                name = f"{dim}d/{coords}" + (f"/delta{delta:g}" if dim == 3 else "")
                runs.append(Run(name, dim, coords, delta, hs, mirror,
                                keep_samples=(0,) if dim < 3 else ()))
                if variants and dim < 3:
                    other = "exact" if mirror else "mirror"
                    runs.append(Run(f"{name}/{other}-ghosts", dim, coords, delta, hs,
                                    not mirror, main=False))
        if variants and dim == 2:
            for coords in t.coords:
                runs.append(Run(f"2d/{coords}/no-correction", 2, coords, 1.5, t.h,
                                t.mirror_axis[coords], correction=None, main=False))
    return runs


def _skipped(runs, studies, full) -> list[Skipped]:
    """The paper's 3D levels left out of the plan, sized from the finest level run."""
    out = []
    for r in runs:
        if r.dim != 3 or not r.main:
            continue
        st = studies[r.key]
        last = st.levels[-1]
        rate = last.seconds / last.n_pairs if last.n_pairs else None
        per_row = last.n_pairs / last.n_targets
        problem = paper_problem(r.dim)
        for h in r.table.h:
            if h in r.hs:
                continue
            m = math.prod(round((b - a) / h) for a, b in zip(problem.lower, problem.upper,
                                                             strict=True))
            pairs = int(m * per_row)
            out.append(Skipped(3, r.coords, r.delta, h, m, pairs,
                               pairs * rate if rate else None,
                               "left out of this run to keep it short; "
                               "`sparse-meshfree reproduce --full` runs it"))
    return out


#: Fixed cost of one level, in pair-equivalents (lattice, fields, exact values).
_LEVEL_OVERHEAD = 20_000


def _level_pairs(dim: int, h: float, delta: float) -> int:
    """Pairs of one level of the paper's lattice (the unit of :func:`plan_work`)."""
    problem = paper_problem(dim)
    m = math.prod(round((b - a) / h) for a, b in zip(problem.lower, problem.upper, strict=True))
    return int(m * lattice_pairs_per_row(dim, 2.0 * delta)) + _LEVEL_OVERHEAD


def plan_work(runs, *, scan: bool) -> int:
    """Work of a plan in pairs (levels and, with ``scan``, the 2D delta scan).

    The unit of :func:`reproduce`'s progress: the time per pair is about the same in
    1D, 2D and 3D, so the share of pairs done is a fair share of the time.

    Returns
    -------
    int
    """
    work = sum(_level_pairs(r.dim, h, r.delta) for r in runs for h in r.hs)
    if scan:
        work += sum(_level_pairs(2, h, d) for d in SCAN_DELTAS for h in TABLES[2].h)
    return work


def reproduce(*, full: bool = False, variants: bool = True, max_pairs: int = 1 << 22,
              dims=(1, 2, 3), levels_3d: int | None = None, progress=None,
              on_study=None) -> Reproduction:
    """Run every study of :func:`plan`.

    Parameters
    ----------
    full : bool, optional
        Every 3D level.
    variants : bool, optional
        Run the investigation's variants and the 2D delta scan.
    max_pairs : int, optional
        Neighbour pairs per assembly block (bounds the memory, about 170 B per pair).
    dims : collection of int, optional
        Tables to run.
    levels_3d : int, optional
        Table 6 levels (coarse first); default :data:`DEFAULT_3D_LEVEL_COUNT`.
    progress : callable, optional
        ``progress(label, done, total)`` in pairs of the whole job (:func:`plan_work`):
        called with ``done = 0`` before the first level starts, then after every block.
    on_study : callable, optional
        ``on_study(run, study)`` as soon as each study is complete (e.g. to print its table).

    Returns
    -------
    Reproduction
    """
    t0 = time.perf_counter()
    runs = plan(full=full, variants=variants, dims=dims, levels_3d=levels_3d)
    scan = variants and 2 in dims
    rep = Reproduction(full=full, max_pairs=max_pairs, dims=tuple(sorted(set(dims))),
                       levels_3d=_levels_3d(full, levels_3d))
    total = plan_work(runs, scan=scan)
    done = 0
    if progress is not None:
        progress(runs[0].key if runs else "", 0, total)
    for r in runs:
        cb = None
        if progress is not None:
            def cb(i, d, n, r=r, before=done):
                size = _level_pairs(r.dim, r.hs[i], r.delta)
                start = before + sum(_level_pairs(r.dim, h, r.delta) for h in r.hs[:i])
                progress(f"{r.key} h={r.hs[i]:.4g}", start + int(size * d / max(n, 1)), total)
        log.info("running %s at h = %s", r.key, r.hs)
        rep.studies[r.key] = run_study(paper_problem(r.dim), r.hs, r.delta, coords=r.coords,
                                       mirror_axis=r.mirror_axis, correction=r.correction,
                                       max_pairs=max_pairs, keep_samples=r.keep_samples,
                                       progress=cb)
        rep.runs[r.key] = r
        done += sum(_level_pairs(r.dim, h, r.delta) for h in r.hs)
        if on_study is not None:
            on_study(r, rep.studies[r.key])
    if scan:
        log.info("2D delta scan over %d deltas", len(SCAN_DELTAS))
        size = total - done
        cb = None if progress is None else \
            (lambda d, n, before=done: progress("2d delta scan",
                                                before + int(size * d / max(n, 1)), total))
        rep.scan = delta_scan(SCAN_DELTAS, TABLES[2].h, progress=cb)
    if progress is not None:
        progress("done", total, total)
    rep.skipped = _skipped(runs, rep.studies, full)
    rep.seconds = time.perf_counter() - t0
    rep.peak_memory_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return rep
