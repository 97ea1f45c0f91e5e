"""Per-particle diagnostics of a correction: conditioning, reproducing residuals, fallbacks.

For every target row :func:`diagnose` reports

* ``condition``: the 2-norm condition number of each correction matrix
  (``correction=1``: the linear RKPM moment matrix of the interpolation, the
  kernel-gradient matrix ``B_i`` of Bonet & Lok, the system of the consistent
  Laplacian; ``inf`` where singular). These matrices are dimensionless and
  about the identity on healthy supports, so the number is
  ``max(s_max, 1) / s_min`` (a uniformly tiny matrix counts as singular). The
  paper's Shepard correction divides by a positive number only: 1 everywhere;
* ``fallback``: rows where that matrix was singular or ill-conditioned
  (condition above ``FirstOrder.max_condition``) and the row used the
  zero-order scheme instead (see :class:`~sparse_meshfree.correction.FirstOrder`);
* ``residual``: how far the *assembled* matrices are from reproducing the
  polynomials they should, per row, made dimensionless with the smoothing
  length ``l`` (``d_ij = x_j - x_i``):

  - interpolation: ``|sum_j A_ij - 1|`` and ``|sum_j A_ij d_ij| / l``;
  - gradient: ``l |sum_j G_ij|`` and ``|sum_j G_ij d_ij^T - I|``;
  - laplacian: ``l^2 |sum_j L_ij|``, ``l |sum_j L_ij d_ij - m_i|`` and
    ``|sum_j L_ij d_ij d_ij^T / 2 - I_k|``, with the metric vector
    ``m_i = (k / xi_1i) e_1`` and ``I_k = I + k e_1 e_1^T`` on the axis. On the axis
    the higher corrections (``correction >= 2``) fit the Laplacian of fields even in
    ``r`` (regular there), so the conditions odd in ``d_1`` are not checked on those rows.

  Each is the largest entry over those conditions. ``correction=1`` makes them
  rounding-small (where no fallback was needed); for ``correction=0`` they show
  the discrete-moment error behind the paper's convergence block and, in
  radial systems, the metric error of Eq. 11 near the axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .assembly import SYSTEMS, run_pass
from .correction import FirstOrder, HighOrder

__all__ = ["DIAGNOSED_OPERATORS", "Diagnostics", "diagnose"]

#: Operators whose correction matrices and residuals are reported.
DIAGNOSED_OPERATORS = ("interpolation", "gradient", "laplacian")


@dataclass(frozen=True)
class Diagnostics:
    """Per-target diagnostics of an :class:`~sparse_meshfree.operators.Operators` set.

    Attributes
    ----------
    correction : int or None
        The correction order.
    targets : (M,) int array
        Particle index of each row.
    neighbours : (M,) int array
        Neighbours of each target, itself included.
    condition : dict of str to (M,) float array
        Condition number of each operator's correction matrix (``inf``: singular).
    fallback : dict of str to (M,) bool array
        Rows that used the zero-order fallback for that operator (the Laplacian
        falls back where its own system or the gradient matrix is ill-conditioned;
        the divergence and curl follow the gradient).
    residual : dict of str to (M,) float array
        Largest dimensionless residual of the reproducing conditions per row.
    degree : dict of str to (M,) int array
        The polynomial degree each row reproduces by construction: ``correction >= 2``
        the degree its system reached (lower where it fell back, 0: the Shepard
        scheme), ``correction=1`` 1 (Laplacian 2), 0 where it fell back;
        ``correction=0`` 0 (``None``: -1, nothing on a general cloud).
    """

    correction: int | None
    targets: np.ndarray
    neighbours: np.ndarray
    condition: dict = field(default_factory=dict)
    fallback: dict = field(default_factory=dict)
    residual: dict = field(default_factory=dict)
    degree: dict = field(default_factory=dict)

    def summary(self) -> str:
        """A few lines: per operator, the worst condition number and residual, fallback count."""
        lines = [f"correction={self.correction}: {len(self.targets)} targets, "
                 f"{int(self.neighbours.min())}-{int(self.neighbours.max())} neighbours"]
        for name in DIAGNOSED_OPERATORS:
            cond = self.condition[name]
            finite = cond[np.isfinite(cond)]
            worst = f"{finite.max():.3g}" if finite.size else "-"
            singular = int((~np.isfinite(cond)).sum())
            lines.append(f"  {name:13s} max condition {worst:>9s} ({singular} singular), "
                         f"fallback rows {int(self.fallback[name].sum())}, "
                         f"max residual {self.residual[name].max():.2e}"
                         + (f", degree {int(self.degree[name].min())}-"
                            f"{int(self.degree[name].max())}" if name in self.degree else ""))
        return "\n".join(lines)


def _residual(matrix, ops, d, conditions):
    """Largest dimensionless residual per target of a matrix made of pattern-shaped block rows.

    ``matrix`` is ``(R*M, N)`` with every block row laid out as the neighbour
    pattern (single block column); ``d`` is ``(x_j - x_i) / l`` per pattern pair.
    """
    pat = ops.pattern
    m, nnz = ops.n_targets, pat.nnz
    starts = pat.indptr[:-1]
    out = np.zeros(m)
    for br in range(matrix.shape[0] // m):
        data = matrix.data[br * nnz:(br + 1) * nnz]
        for weights, expected in conditions(d, br):
            dev = np.abs(np.add.reduceat(data * weights, starts) - expected)
            np.maximum(out, dev, out=out)
    return out


def _metric(ops):
    """``l m_i`` (first-moment target) and the axis factor of the radial second moment."""
    cs, l = ops.coords, ops.row_smoothing_length
    ri = ops.particles.points[ops.targets, 0]
    hoop = cs.hoop_coefficient(ri, l)
    axis = cs.axis_factor(ri, l)
    if hoop is None:
        return np.zeros(len(ri)), np.ones(len(ri))
    return hoop * l, axis


def diagnose(ops) -> Diagnostics:
    """Diagnostics of an operator set (assembles its interpolation, gradient and Laplacian).

    Parameters
    ----------
    ops : Operators

    Returns
    -------
    Diagnostics
    """
    mats = ops.assemble(*DIAGNOSED_OPERATORS)
    dim, l = ops.dim, ops.row_smoothing_length
    m = ops.n_targets
    hoop_l, axis = _metric(ops)

    # (x_j - x_i) / l_i per pattern pair, shared by every matrix (all are pattern-shaped)
    pat = ops.pattern
    rows = np.repeat(ops.targets, pat.counts)
    if np.ndim(l) > 0:  # a per-particle h: each pair scaled by its row's l_i
        l = np.repeat(l, pat.counts)
    d = (ops.particles.points[pat.indices] - ops.particles.points[rows]) / (
        l if np.ndim(l) == 0 else l[:, None])
    del rows

    def interp(d, br):
        yield 1.0, 1.0
        for a in range(dim):
            yield d[:, a], 0.0

    def grad(d, br):  # block row br: d/dx_br; sum G = 0, sum G (x_j - x_i)_b = delta_br,b
        yield l, 0.0
        for b in range(dim):
            yield d[:, b] * l, float(b == br)

    # correction >= 2 fits the axis rows' Laplacian in the monomials even in r: the
    # conditions odd in d_1 do not hold there (and are not asked of a regular field)
    odd = 1.0
    if isinstance(ops.correction, HighOrder) and ops.coords.is_radial:
        on_axis = ops.coords.on_axis(ops.particles.points[ops.targets, 0],
                                     ops.row_smoothing_length)
        odd = np.repeat(~on_axis, pat.counts).astype(float)

    def lap(d, br):
        l2 = l * l
        yield l2, 0.0
        for a in range(dim):
            yield d[:, a] * l2 * (odd if a == 0 else 1.0), hoop_l if a == 0 else 0.0
        for a in range(dim):
            for b in range(a, dim):
                want = 0.0 if a != b else (axis if a == 0 else 1.0)
                parity = odd if (a == 0) != (b == 0) else 1.0
                yield (0.5 * l2) * d[:, a] * d[:, b] * parity, want

    residual = {"interpolation": _residual(mats["interpolation"], ops, d, interp),
                "gradient": _residual(mats["gradient"], ops, d, grad),
                "laplacian": _residual(mats["laplacian"], ops, d, lap)}
    del d
    condition = {name: np.ones(m) for name in DIAGNOSED_OPERATORS}
    fallback = {name: np.zeros(m, dtype=bool) for name in DIAGNOSED_OPERATORS}
    corr = ops.correction
    base = -1 if corr.order is None else 0
    degree = {name: np.full(m, base, dtype=np.int64) for name in DIAGNOSED_OPERATORS}
    if isinstance(corr, (FirstOrder, HighOrder)):  # one pass solving every system
        _, systems = run_pass(ops.pattern, ops.particles.points, ops.particles.volumes,
                              ops.kernel, ops.smoothing_length, corr, ops.coords, (),
                              systems=SYSTEMS,
                              exact=True, check=False, max_block_pairs=ops.max_block_pairs)
        for name in DIAGNOSED_OPERATORS:
            condition[name] = systems.condition[name]
            fallback[name] = ~systems.ok[name]
            if systems.degree is not None:
                degree[name] = systems.degree[name].astype(np.int64)
            else:
                degree[name] = np.where(systems.ok[name], corr.degree_of(name), 0)
    return Diagnostics(ops.correction.order, np.asarray(ops.targets), ops.pattern.counts.copy(),
                       condition, fallback, residual, degree)
