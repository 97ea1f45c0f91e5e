"""The paper's reproduction: every study behind Tables 2, 4 and 6, and the variants
that explain where our figures differ.

:func:`plan` lists the studies (:class:`Run`) of a reproduction: the main ones
(the paper's set-up) and the variants of the investigation (other ghost values,
no correction). :func:`reproduce` runs them and returns a
:class:`Reproduction`, which :mod:`sparse_meshfree.paper.report` turns into
``docs/verification.md``. The default plan runs every 1D and 2D level and the
two coarse 3D levels (``h = 0.02, 0.0125``) of both deltas; ``full=True`` adds
``h = 0.01`` and ``h = 0.008``. Skipped levels are listed with their size and
the time they would take at the measured rate.
"""

from __future__ import annotations

import logging
import math
import resource
import time
from dataclasses import dataclass, field

import numpy as np

from .investigation import delta_scan
from .problems import paper_problem
from .tables import TABLES, PaperTable
from .verification import Study, run_study

__all__ = ["DEFAULT_3D_LEVELS", "SCAN_DELTAS", "Reproduction", "Run", "Skipped", "plan",
           "reproduce"]

log = logging.getLogger(__name__)

#: 3D levels of the default (minutes) run; ``full=True`` runs all four.
DEFAULT_3D_LEVELS = (0.02, 0.0125)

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


def plan(*, full: bool = False, variants: bool = True, dims=(1, 2, 3)) -> list[Run]:
    """The studies of a reproduction.

    Parameters
    ----------
    full : bool, optional
        Every 3D level (``h = 0.01, 0.008`` too: about 5e8 and 1e9 pairs).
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
    for dim in sorted(set(dims)):
        t = TABLES[dim]
        hs = t.h if (dim < 3 or full) else tuple(h for h in t.h if h in DEFAULT_3D_LEVELS)
        for coords in t.coords:
            mirror = t.mirror_axis[coords]
            for delta in t.deltas:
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
    if full:
        return []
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
                               "left out of the default run to keep it to minutes; "
                               "run `sparse-meshfree reproduce --full`"))
    return out


def reproduce(*, full: bool = False, variants: bool = True, max_pairs: int = 1 << 22,
              dims=(1, 2, 3), progress=None) -> Reproduction:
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
    progress : callable, optional
        ``progress(label, done, total)``: rows of each level, (delta, h) pairs of the scan.

    Returns
    -------
    Reproduction
    """
    t0 = time.perf_counter()
    runs = plan(full=full, variants=variants, dims=dims)
    rep = Reproduction(full=full, max_pairs=max_pairs, dims=tuple(sorted(set(dims))))
    for r in runs:
        cb = None if progress is None else \
            (lambda i, d, n, r=r: progress(f"{r.key} h={r.hs[i]:g}", d, n))
        log.info("running %s at h = %s", r.key, r.hs)
        rep.studies[r.key] = run_study(paper_problem(r.dim), r.hs, r.delta, coords=r.coords,
                                       mirror_axis=r.mirror_axis, correction=r.correction,
                                       max_pairs=max_pairs, keep_samples=r.keep_samples,
                                       progress=cb)
        rep.runs[r.key] = r
    if variants and 2 in dims:
        log.info("2D delta scan over %d deltas", len(SCAN_DELTAS))
        cb = None if progress is None else (lambda d, n: progress("2d delta scan", d, n))
        rep.scan = delta_scan(SCAN_DELTAS, TABLES[2].h, progress=cb)
    rep.skipped = _skipped(runs, rep.studies, full)
    rep.seconds = time.perf_counter() - t0
    rep.peak_memory_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return rep
