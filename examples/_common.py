"""Shared by the example scripts: the support factor, refinement levels, orders, plots.

Private to ``examples/`` (the scripts import it as ``_common``); the numerics
(lattice moments, orders, solves) come from the library.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import sparse_meshfree as sm
from sparse_meshfree.convergence import finest_order, fitted_order
from sparse_meshfree.jit import stopwatch
from sparse_meshfree.moments import lattice_moments, moment_crossing
from sparse_meshfree.solvers.boundary import BoundaryConditions

__all__ = ["OUTPUT", "Level", "Problem", "exact_moment_delta", "lattice_moment",
           "observed_orders", "output_path", "plot_levels", "print_levels", "run"]


def lattice_moment(dim: int, delta: float, kernel: str = "cubic_spline") -> float:
    """Discrete second moment of the Brookshaw Laplacian (Eq. 8) on a full lattice.

    ``<Lap f> / Lap f`` for ``f = xi_1^2 / 2`` at an in-domain particle with a
    full support (the same at every such particle and every ``h``): 1 where the
    operator is consistent on the lattice, otherwise the factor by which the
    solution of ``<Lap u> = g`` is off, whatever the resolution. On a lattice it
    is the gradient moment ``m`` of :func:`sparse_meshfree.moments.lattice_moments`.
    """
    return lattice_moments(dim, delta, kernel)["gradient"]


@functools.cache
def exact_moment_delta(dim: int, bracket: tuple[float, float]) -> float:
    """The ``delta`` in ``bracket`` where :func:`lattice_moment` is exactly 1."""
    return moment_crossing(dim, *bracket)


def observed_orders(h, err) -> tuple[float, np.ndarray]:
    """Least-squares slope (Eq. 37) and Eq. 38 orders between levels, from the library.

    Returns
    -------
    slope : float
    pairwise : (L - 1,) float array
    """
    return sm.convergence.convergence_slope(h, err), sm.convergence.observed_orders(h, err)


@dataclass
class Level:
    """One refinement level of an example."""

    h: float
    unknowns: int
    error: float        # Eq. 36: mean |u_h - u| over the unknowns
    max_error: float
    iterations: int
    residual: float
    assembly_time: float
    setup_time: float
    solve_time: float
    method: str
    direct_difference: float | None = None
    residuals: np.ndarray = field(default=None, repr=False)
    max_error_at: tuple[float, ...] = ()  # coordinates of the particle with the max error


@dataclass(frozen=True)
class Problem:
    """A boundary-value problem ``K u_all = rhs`` on a cell-centred lattice.

    ``operator(ops)`` returns the ``(M, N)`` matrix ``K``; ``rules(bc)`` adds
    the boundary rules to a :class:`BoundaryConditions`; ``source`` and
    ``exact`` map ``(P, d)`` points to values.
    """

    coords: str
    upper: tuple[float, ...]
    delta: float
    operator: Callable
    source: Callable
    exact: Callable
    rules: Callable
    ghost_layers: int | None = None

    def particles(self, n: int) -> sm.Particles:
        """The lattice with ``n`` cells per unit length and its ghost layers."""
        layers = self.ghost_layers if self.ghost_layers is not None \
            else int(np.ceil(2 * self.delta))
        return sm.lattice([0.0] * len(self.upper), self.upper, 1.0 / n, ghost_layers=layers,
                          coords=self.coords)

    def system(self, n: int):
        """``(A, b, particles)``: the square system in the in-domain unknowns."""
        p = self.particles(n)
        ops = sm.Operators.from_particles(p, delta=self.delta)
        cmap = self.rules(BoundaryConditions(p)).column_map()
        a, b = cmap.reduce(self.operator(ops), self.source(p.points[p.interior]))
        return a, b, p

    def level(self, n: int, *, tol: float = 1e-8, cross_check_below: int = 3000) -> Level:
        """Assemble, solve (the default backend: pyamg), compare with the exact solution."""
        clock = stopwatch()  # a first compile (once per installation) is not the work's time
        a, b, p = self.system(n)
        assemble_seconds = clock()
        u, report = sm.solve(a, b, tol=tol, cross_check=a.shape[0] <= cross_check_below)
        inner = p.points[p.interior]
        err = np.abs(u - self.exact(inner))
        worst = tuple(float(c) for c in inner[int(np.argmax(err))])
        return Level(p.h, a.shape[0], float(err.mean()), float(err.max()), report.iterations,
                     report.relative_residual, assemble_seconds, report.setup_time,
                     report.solve_time, report.method, report.direct_difference,
                     report.residuals, worst)


def run(problems: dict[str, Problem], size: int, levels: int) -> dict[str, list[Level]]:
    """Every problem on ``levels`` lattices, ``size // 2^k`` cells per unit, coarsest first."""
    return {name: [prob.level(size // 2**k) for k in range(levels - 1, -1, -1)]
            for name, prob in problems.items()}


def print_levels(title: str, levels: list[Level]) -> None:
    """The refinement table: error, Eq. 38 order, iterations, residual, times."""
    slope, pairwise = observed_orders([lv.h for lv in levels], [lv.error for lv in levels])
    print(f"\n{title}  [{levels[0].method}]")
    print(f"{'h':>10} {'unknowns':>9} {'mean error':>11} {'order':>6} {'max error':>10} "
          f"{'iters':>5} {'residual':>9} {'assemble s':>10} {'setup s':>8} {'solve s':>8}"
          f" {'|x-x_LU|':>9}  max error at")
    for k, lv in enumerate(levels):
        order = "" if k == 0 else f"{pairwise[k - 1]:.3f}"
        check = "" if lv.direct_difference is None else f"{lv.direct_difference:.1e}"
        print(f"{lv.h:10.5f} {lv.unknowns:9d} {lv.error:11.3e} {order:>6} {lv.max_error:10.3e} "
              f"{lv.iterations:5d} {lv.residual:9.1e} {lv.assembly_time:10.3f} "
              f"{lv.setup_time:8.3f} {lv.solve_time:8.3f} {check:>9}  "
              f"({', '.join(f'{c:.4f}' for c in lv.max_error_at)})")
    growth = levels[-1].iterations / levels[0].iterations
    fit = fitted_order([lv.h for lv in levels], [lv.error for lv in levels])
    p_hat = finest_order([lv.h for lv in levels], [lv.error for lv in levels])
    print(f"order column: Eq. 38 between successive levels; {p_hat}; {fit} "
          f"(= {slope:.3f}); iterations {levels[0].iterations} -> {levels[-1].iterations} "
          f"({growth:.2f}x)")


#: Where the examples write their figures (relative to the working directory; gitignored).
OUTPUT = "sparse-meshfree-output/examples"


def output_path(name: str) -> str:
    """``OUTPUT/name``, its directory made (the examples' figures go there)."""
    import os

    os.makedirs(OUTPUT, exist_ok=True)
    return os.path.join(OUTPUT, name)


def plot_levels(cases: dict[str, list[Level]], path: str, title: str, *,
                tol: float = 1e-8) -> None:
    """Error against h with a reference slope per case, and the residual histories, saved to
    ``OUTPUT/path``.

    Each case's reference line has the slope of its fitted order rounded to an integer (2
    for the second-order schemes, 4 for ``correction=3``'s solution); ``tol`` is the solves'
    relative-residual tolerance (the horizontal line of the right panel).
    """
    from sparse_meshfree.plotting import figure, save

    path = output_path(path)
    fig = figure(11, 4.2)
    ax1, ax2 = fig.subplots(1, 2)
    for name, levels in cases.items():
        h = np.array([lv.h for lv in levels])
        e = np.array([lv.error for lv in levels])
        fit = fitted_order(h, e).value
        slope = max(1, round(float(fit)))
        (line,) = ax1.loglog(h, e, "o-", label=f"{name} (fitted order {fit:.2f})")
        ax1.loglog(h, e[-1] * (h / h[-1]) ** slope, ":", color=line.get_color(),
                   label=f"reference: slope {slope}")
        for k, (lv, alpha) in enumerate(zip(levels, np.linspace(0.35, 1.0, len(levels)),
                                            strict=True)):
            ax2.semilogy(lv.residuals, color=line.get_color(), alpha=alpha,
                         label=f"{name} (lighter: coarser)" if k == len(levels) - 1 else None)
    hs = [lv.h for lv in next(iter(cases.values()))]
    ax1.set_xticks(hs, [f"1/{round(1 / x)}" for x in hs], minor=False)
    ax1.set_xticks([], minor=True)
    ax1.set(xlabel="h", ylabel="mean |u_h - u| (Eq. 36)", title="error against h")
    ax1.grid(True, which="both", lw=0.3)
    ax2.axhline(tol, color="k", lw=0.6, ls="--", label=f"tolerance {tol:.0e}".replace("e-0", "e-"))
    ax2.set(xlabel="iteration", ylabel="||b - A x|| / ||b||",
            title="Krylov residuals, one line per level")
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8)
    fig.suptitle(title)
    save(fig, path, dpi=120)
    print(f"wrote {path}")
