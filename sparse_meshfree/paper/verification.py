"""Matrix-based convergence tests: assemble, apply, compare with the exact values.

:func:`run_level` builds the paper's lattice (cell-centred, volumes ``h^d``,
ghost layers carrying boundary values), assembles the operators with the
public :class:`~sparse_meshfree.operators.Operators` and measures the error of
each against the exact values of a :class:`~sparse_meshfree.paper.problems.Problem`
over the in-domain particles (Eq. 36). Memory is bounded: the target rows are
split into blocks of at most ``max_pairs`` neighbour pairs; each block gets its
own operators (rows: the block's targets, columns: the particles within the
kernel support of the block), which are applied and discarded. The matrices
are exactly the rows of the whole-lattice operators, so the errors are the
same as with one assembly (a test checks this), and peak memory is about
``170 * max_pairs`` bytes in 3D with every operator, whatever the level.

:func:`run_study` runs several levels and returns a :class:`Study` with the
observed orders (Eq. 38) and least-squares slope (Eq. 37).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..convergence import convergence_slope, finest_order, fitted_order, observed_orders
from ..kernels import get_kernel
from ..operators import Operators
from ..particles import lattice
from ..registry import get_operator
from ..validation import positive_scalar
from .problems import Problem

__all__ = ["MATRICES", "Level", "Study", "ghost_layers", "run_level", "run_study"]

log = logging.getLogger(__name__)

#: The assembled matrix behind each verified operator.
MATRICES = {"f": "interpolation", "laplacian": "laplacian", "gradient": "gradient",
            "divergence": "divergence", "curl": "curl", "dissipation": "dissipation"}


@dataclass
class Level:
    """Errors of every operator at one spacing.

    Attributes
    ----------
    h : float
    n_targets : int
        In-domain particles M.
    n_pairs : int
        Neighbour pairs (nonzeros of one scalar operator).
    errors : dict of str to float
        Eq. 36 norm per operator (mean over components for vector fields).
    scales : dict of str to float
        ``Lambda``: largest magnitude of the exact field over the in-domain particles.
    component_errors : dict of str to tuple of float
        Eq. 36 norm of each component, for vector-valued operators.
    seconds : float
        Wall time of the level.
    blocks : int
        Number of row blocks.
    samples : dict or None
        ``"points" (M, d)`` and, per operator, ``(numerical, exact)`` arrays,
        when kept (for figures).
    """

    h: float
    n_targets: int
    n_pairs: int
    errors: dict
    scales: dict
    component_errors: dict
    seconds: float
    blocks: int
    samples: dict | None = None

    def relative(self, operator: str) -> float:
        """``errors / Lambda`` of one operator."""
        return self.errors[operator] / self.scales[operator]


@dataclass
class Study:
    """A convergence study: one problem, coordinate system and delta over several levels."""

    problem: str
    dim: int
    coords: str
    delta: float
    mirror_axis: bool
    levels: list = field(default_factory=list)

    @property
    def h(self) -> list[float]:
        """Spacings of the levels."""
        return [lv.h for lv in self.levels]

    @property
    def operators(self) -> tuple[str, ...]:
        """Operators measured."""
        return tuple(self.levels[0].errors) if self.levels else ()

    def errors(self, operator: str) -> list[float]:
        """Eq. 36 norm at each level."""
        return [lv.errors[operator] for lv in self.levels]

    def relative_errors(self, operator: str) -> list[float]:
        """``||e_h|| / Lambda`` at each level."""
        return [lv.relative(operator) for lv in self.levels]

    def orders(self, operator: str) -> list[float]:
        """Eq. 38 between successive levels (empty with one level)."""
        if len(self.levels) < 2:
            return []
        return observed_orders(self.h, self.errors(operator)).tolist()

    def slope(self, operator: str) -> float | None:
        """Least-squares order over all levels (None with one level)."""
        if len(self.levels) < 2:
            return None
        return convergence_slope(self.h, self.errors(operator))

    def to_json(self) -> dict:
        """``{operator: {"h", "error", "relative_error", "order", "p_hat", "slope", ...}}``.

        ``order`` holds Eq. 38 between successive levels; ``p_hat`` is Eq. 38 between
        the two finest (an :meth:`~sparse_meshfree.convergence.Order.to_json`, with its
        label) and ``fit`` the least-squares slope over every level (likewise; ``slope``
        is its value alone).
        """
        out = {}
        for op in self.operators:
            p_hat = finest_order(self.h, self.errors(op))
            fit = fitted_order(self.h, self.errors(op))
            entry = {"h": self.h, "error": self.errors(op),
                     "relative_error": self.relative_errors(op),
                     "order": self.orders(op),
                     "order_label": "Eq. 38 between successive levels",
                     "p_hat": None if p_hat is None else p_hat.to_json(),
                     "fit": None if fit is None else fit.to_json(), "slope": self.slope(op),
                     "lambda": [lv.scales[op] for lv in self.levels]}
            if op in self.levels[0].component_errors:
                entry["component_error"] = [list(lv.component_errors[op]) for lv in self.levels]
            out[op] = entry
        return out


def ghost_layers(delta: float, kernel="cubic_spline") -> int:
    """Ghost layers that give every in-domain particle its full support: ``ceil(R delta) + 1``.

    Parameters
    ----------
    delta : float
    kernel : str or Kernel, optional

    Returns
    -------
    int

    Examples
    --------
    >>> ghost_layers(1.5)
    4
    """
    return math.ceil(get_kernel(kernel).radius * delta - 1e-9) + 1


def _pairs_per_row(dim: int, radius_cells: float) -> float:
    """Lattice points within ``radius_cells`` of a point (ball volume), at least 1."""
    ball = {1: 2.0 * radius_cells, 2: math.pi * radius_cells**2,
            3: 4.0 / 3.0 * math.pi * radius_cells**3}[dim]
    return max(ball, 1.0)


def _columns_near(points: np.ndarray, sorted_first: bool, lo: np.ndarray, hi: np.ndarray):
    """Indices of the points inside the box ``[lo, hi]`` (first axis by bisection if sorted)."""
    if sorted_first:
        a = int(np.searchsorted(points[:, 0], lo[0], side="left"))
        b = int(np.searchsorted(points[:, 0], hi[0], side="right"))
        cand = np.arange(a, b)
    else:
        cand = np.arange(len(points))
    sub = points[cand]
    inside = np.all((sub >= lo) & (sub <= hi), axis=1)
    return cand[inside]


def _apply(name, ops, fields):
    """Numerical value of one verified operator at the block's targets: (R,) or (R, c)."""
    op = MATRICES[name]
    spec = get_operator(op)
    field = fields["V"] if spec.input_rank else fields["phi"] if spec.parameter else fields["f"]
    if spec.parameter:  # Eq. 44's lam = sin(...) changes sign: a test field, meant
        return spec.apply(ops.dissipation(fields["lam"], allow_negative=True), field, ops.dim)
    return ops.apply(op, field)


def run_level(problem: Problem, h: float, delta: float, *, coords: str = "cartesian",
              operators=None, mirror_axis: bool = False, kernel="cubic_spline",
              correction=0, max_pairs: int = 1 << 22, keep_samples: bool = False,
              progress=None) -> Level:
    """Errors of the operators at one spacing, assembled block by block.

    Parameters
    ----------
    problem : Problem
        Fields, exact values and domain.
    h : float
        Lattice spacing (must divide the domain into whole cells).
    delta : float
        Support scale factor, ``l = delta h``.
    coords : str, optional
        Coordinate system.
    operators : sequence of str, optional
        Default: every operator of the problem (``problem.operators()``).
    mirror_axis : bool, optional
        Ghosts beyond ``xi_1 = 0`` carry mirror values (see :meth:`Problem.sample`).
    kernel, correction
        As for :class:`Operators`.
    max_pairs : int, optional
        Neighbour pairs per row block; bounds the memory (about 170 bytes per
        pair with every 3D operator).
    keep_samples : bool, optional
        Keep the numerical and exact values (for figures).
    progress : callable, optional
        ``progress(rows_done, rows_total)``: once with 0 rows done before anything is
        built (so a progress bar's clock starts with the level), then after each block.

    Returns
    -------
    Level
    """
    t0 = time.perf_counter()
    h = positive_scalar("h", h)
    if progress is not None:
        rows = math.prod(max(1, round((b - a) / h)) for a, b in zip(problem.lower,
                                                                       problem.upper,
                                                                       strict=True))
        progress(0, rows)
    names = tuple(problem.operators() if operators is None else operators)
    unknown = [n for n in names if n not in problem.operators()]
    if unknown:
        raise ValueError(f"operators {unknown} are not available for the {problem.name} "
                         f"problem; choose from {list(problem.operators())}")
    if isinstance(max_pairs, bool) or not isinstance(max_pairs, (int, np.integer)) \
            or max_pairs < 1:
        raise ValueError(f"max_pairs must be a positive integer, got {max_pairs!r}")
    delta = positive_scalar("delta", delta)
    kern = get_kernel(kernel)
    p = lattice(problem.lower, problem.upper, h, ghost_layers=ghost_layers(delta, kern),
                coords=coords)
    dim = p.dim
    points = np.asarray(p.points)
    sorted_first = bool(np.all(np.diff(points[:, 0]) >= 0))
    fields = problem.sample(points, mirror_axis=mirror_axis)
    targets = np.flatnonzero(p.interior)
    m = len(targets)
    support = kern.radius * delta * h
    per_row = _pairs_per_row(dim, kern.radius * delta)
    rows_per_block = max(1, int(max_pairs // per_row))
    needed = sorted({get_operator(MATRICES[n]).piece or MATRICES[n] for n in names})
    sums = dict.fromkeys(names, 0.0)
    comp_sums = {}
    scales = dict.fromkeys(names, 0.0)
    kept = {n: ([], []) for n in names} if keep_samples else None
    n_pairs = 0
    blocks = 0
    pad = support * (1.0 + 1e-9)
    for start in range(0, m, rows_per_block):
        rows = targets[start:start + rows_per_block]
        tp = points[rows]
        cols = _columns_near(points, sorted_first, tp.min(axis=0) - pad, tp.max(axis=0) + pad)
        local = np.searchsorted(cols, rows)
        # the lattice search for every block, however small: a study searches many
        # times in one process, where the compiled search, once loaded, is the faster
        # one ("auto" would take the k-d tree below KDTREE_PAIRS, and load two row passes)
        ops = Operators(points[cols], np.asarray(p.volumes)[cols], h=h, delta=delta,
                        coords=coords, kernel=kern, correction=correction, targets=local,
                        search="lattice")
        ops.assemble(*needed)  # one pass for every matrix
        sub = {k: v[cols] for k, v in fields.items()}
        for name in names:
            num = _apply(name, ops, sub)
            exact = problem.exact(name, tp, coords)
            exact = exact.reshape(num.shape)
            err = np.abs(num - exact)
            sums[name] += float(err.sum())
            scales[name] = max(scales[name], float(np.abs(exact).max()))
            if err.ndim == 2:
                comp_sums[name] = comp_sums.get(name, 0.0) + err.sum(axis=0)
            if kept is not None:
                kept[name][0].append(num)
                kept[name][1].append(exact)
        n_pairs += ops.pattern.nnz
        blocks += 1
        del ops
        if progress is not None:
            progress(min(start + rows_per_block, m), m)
    errors = {}
    for name in names:
        width = comp_sums[name].size if name in comp_sums else 1
        errors[name] = sums[name] / (m * width)
    component_errors = {n: tuple((s / m).tolist()) for n, s in comp_sums.items()}
    samples = None
    if kept is not None:
        samples = {"points": points[targets]}
        samples.update({n: (np.concatenate(a), np.concatenate(b)) for n, (a, b) in kept.items()})
    seconds = time.perf_counter() - t0
    log.info("%s %s h=%g delta=%g: %d targets, %d pairs, %d blocks, %.2f s", problem.name,
             coords, h, delta, m, n_pairs, blocks, seconds)
    return Level(h=float(h), n_targets=m, n_pairs=n_pairs, errors=errors, scales=scales,
                 component_errors=component_errors, seconds=seconds, blocks=blocks,
                 samples=samples)


def run_study(problem: Problem, hs, delta: float, *, coords: str = "cartesian",
              keep_samples=(), progress=None, **options) -> Study:
    """Run :func:`run_level` at each spacing.

    Parameters
    ----------
    problem : Problem
    hs : sequence of float
        Spacings, coarse to fine.
    delta : float
    coords : str, optional
    keep_samples : collection of int, optional
        Indices of the levels whose values are kept (for figures).
    progress : callable, optional
        ``progress(level_index, rows_done, rows_total)``.
    **options
        Further keywords of :func:`run_level` (``operators``, ``mirror_axis``,
        ``kernel``, ``correction``, ``max_pairs``).

    Returns
    -------
    Study
    """
    study = Study(problem.name, problem.dim, coords, float(delta),
                  bool(options.get("mirror_axis", False)))
    for i, h in enumerate(hs):
        cb = None if progress is None else (lambda done, total, i=i: progress(i, done, total))
        study.levels.append(run_level(problem, h, delta, coords=coords, progress=cb,
                                      keep_samples=i in keep_samples, **options))
    return study
