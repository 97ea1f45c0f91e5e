"""What the assembled matrices are like for a solver: the measurements behind docs/solvers.md.

1. The lattice moment of the Brookshaw Laplacian (Eq. 8) against ``delta``, in
   1D, 2D and 3D, the 2D deltas where it is exactly 1, the relative size of the
   off-diagonal entries of a row by lattice offset; the solution error of
   ``examples/poisson_2d.py`` at the paper's ``delta = 1.5`` and at the exact-moment delta.
2. Symmetry, sign pattern, diagonal dominance, M-matrix and the spectrum of the
   symmetric part of every example's system, plus the asymmetry left after the
   diagonal scaling ``diag(|r|^k) A`` in radial systems; a Cartesian lattice
   with one ghost layer (a truncated support) for comparison.
3. AMG-Krylov iterations to a relative residual of 1e-8 over the levels for
   the pyamg settings considered.

Run: ``python examples/solver_matrices.py [finest cells per unit length, default 256
[plateau's finest, default 1024 [plateau's levels, default 7]]]``
(prints markdown tables).
"""

from __future__ import annotations

import sys
import time

import heat_steady
import numpy as np
import poisson_2d
import poisson_radial
import pyamg
from _common import Problem, exact_moment_delta, lattice_moment, observed_orders
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree.solvers import STRENGTH, matrix_properties

#: Brackets of the 2D exact-moment deltas (from the moment table).
ROOT_BRACKETS = ((1.0, 1.1), (1.2, 1.3), (1.5, 1.6), (2.1, 2.25))


#: Support factors of the moment table.
DELTAS = np.round(np.arange(1.0, 3.01, 0.1), 2)


def moment_table(deltas=DELTAS):
    """``{dim: [(delta, moment), ...]}`` and the 2D exact-moment deltas with their row sizes."""
    table = {d: [(float(x), lattice_moment(d, float(x))) for x in deltas] for d in (1, 2, 3)}
    roots = []
    for bracket in ROOT_BRACKETS:
        delta = exact_moment_delta(2, bracket)
        p = sm.lattice([0.0, 0.0], [1.0, 1.0], 1.0, ghost_layers=int(np.ceil(2 * delta)) + 1)
        row = int(sm.Operators.from_particles(p, delta=delta).pattern.counts[0])
        roots.append((delta, lattice_moment(2, delta), row))
    return table, roots


def stencil_weights(dim: int, delta: float) -> list[tuple[tuple[int, ...], int, float]]:
    """Off-diagonal entries of a full-support Laplacian row relative to its diagonal.

    Returns ``[(offset class, count, |a_ij| / |a_ii|), ...]``, largest first; the
    offset class is the sorted absolute lattice offset, e.g. ``(0, 1)`` for the
    four nearest neighbours in 2D.
    """
    p = sm.lattice([0.0] * dim, [1.0] * dim, 1.0, ghost_layers=int(np.ceil(2 * delta)) + 1)
    lap = sm.Operators.from_particles(p, delta=delta).laplacian()
    row = lap[[0]]
    me = np.flatnonzero(p.interior)[0]
    offsets = np.sort(np.abs(np.rint(p.points[row.indices] - p.points[me])).astype(int), axis=1)
    ratio = np.abs(row.data) / abs(lap[0, me])
    keep = row.indices != me
    classes, inverse, counts = np.unique(offsets[keep], axis=0, return_inverse=True,
                                         return_counts=True)
    values = np.bincount(inverse.ravel(), weights=ratio[keep]) / counts
    order = np.argsort(-values)
    return [(tuple(int(c) for c in classes[k]), int(counts[k]), float(values[k])) for k in order]


def plateau(size: int, levels: int):
    """Errors of poisson_2d at delta = 1.5 and at the exact-moment delta."""
    exact = exact_moment_delta(2, (1.5, 1.6))
    return {f"{delta:.4f}": poisson_2d.main(size, levels, verbose=False,
                                            delta=delta)["cartesian 2D"]
            for delta in (1.5, exact)}


def _one_layer() -> Problem:
    base = poisson_2d.problems()["cartesian 2D"]
    return Problem(base.coords, base.upper, base.delta, base.operator, base.source, base.exact,
                   base.rules, ghost_layers=1)


def systems() -> dict[str, Problem]:
    """Every example's problem, and the Poisson problem with a truncated support."""
    out = {f"poisson_2d: {k}": v for k, v in poisson_2d.problems().items()}
    out["poisson_2d with 1 ghost layer"] = _one_layer()
    out.update({f"poisson_radial: {k}": v for k, v in poisson_radial.problems().items()})
    out.update({f"heat_steady: {k}": v for k, v in heat_steady.problems().items()})
    return out


def properties(n: int):
    """``{name: (MatrixProperties, asymmetry of diag(|r|^k) A or None)}`` at ``n`` cells/unit."""
    out = {}
    for name, prob in systems().items():
        a, _, p = prob.system(n)
        props = matrix_properties(a, spectrum=True)
        k = p.coords.metric_exponent
        scaled = None
        if k:
            w = np.abs(p.points[p.interior, 0]) ** k
            scaled = matrix_properties(sparse.diags_array(w) @ a).asymmetry
        out[name] = (props, scaled)
    return out


def _hierarchy(a, setting):
    ones = np.ones((a.shape[0], 1))
    if setting == "default":
        return pyamg.smoothed_aggregation_solver(a, B=ones)
    if setting == "symmetric 0.25":
        return pyamg.smoothed_aggregation_solver(a, B=ones, strength=("symmetric", {"theta": 0.25}))
    if setting == "classical 0.25":
        return pyamg.smoothed_aggregation_solver(a, B=ones, strength=STRENGTH)
    if setting == "classical 0.25 nonsymmetric":
        return pyamg.smoothed_aggregation_solver(a, B=ones, BH=ones.copy(), strength=STRENGTH,
                                                 symmetry="nonsymmetric")
    raise ValueError(setting)


#: (problem, pyamg setting, Krylov method, similarity scaling) compared in part 3.
AMG_RUNS = (
    ("poisson_2d: cartesian 2D", "default", "cg", False),
    ("poisson_2d: cartesian 2D", "symmetric 0.25", "cg", False),
    ("poisson_2d: cartesian 2D", "classical 0.25", "cg", False),
    ("poisson_radial: cylindrical r-z", "default", "cg", False),
    ("poisson_radial: cylindrical r-z", "classical 0.25", "cg", False),
    ("poisson_radial: cylindrical r-z", "classical 0.25", "fgmres", False),
    ("poisson_radial: cylindrical r-z", "classical 0.25 nonsymmetric", "fgmres", False),
    ("poisson_radial: cylindrical r-z", "classical 0.25", "cg", True),
    ("poisson_radial: spherical 1D", "classical 0.25", "fgmres", False),
    ("poisson_radial: spherical 1D", "classical 0.25 nonsymmetric", "fgmres", False),
    ("heat_steady: cylindrical r-z", "classical 0.25 nonsymmetric", "fgmres", False),
)


def amg_iterations(size: int, levels: int, maxiter: int = 100, repeat: int = 3):
    """Iterations and operator complexity per level, and times, for :data:`AMG_RUNS`.

    Right-hand sides are the examples' own; "similarity" solves the symmetric
    ``S A S^-1 (S x) = S b`` with ``S = diag(|r|^(k/2))``. The iteration count
    is the first at which the true relative residual ``||b - A x|| / ||b||``
    is at most 1e-8 (``None``: not within ``maxiter``), from a run with a
    monitoring callback; the times (setup, solve) are medians of ``repeat``
    runs without it, stopped by the Krylov method's own residual at 1e-8.
    """
    probs = systems()
    sizes = [size // 2**k for k in range(levels - 1, -1, -1)]
    out = []
    for name, setting, krylov, similarity in AMG_RUNS:
        rows = []
        for n in sizes:
            a, b, p = probs[name].system(n)
            s = np.ones(a.shape[0])
            if similarity:
                s = np.abs(p.points[p.interior, 0]) ** (p.coords.metric_exponent / 2)
            a_s = sparse.csr_array(sparse.diags_array(s) @ a @ sparse.diags_array(1.0 / s))
            # maxiter <= n: pyamg's fgmres warns (bypassing filters) when it clips it
            its = min(maxiter, a.shape[0])
            true_res = []

            def monitor(xk, a=a, b=b, s=s, out=true_res):
                out.append(np.linalg.norm(b - a @ (xk / s)) / np.linalg.norm(b))

            ml = _hierarchy(a_s, setting)
            ml.solve(s * b, tol=1e-12, maxiter=its, accel=krylov, callback=monitor)
            hit = next((i + 1 for i, r in enumerate(true_res) if r <= 1e-8), None)
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                ml = _hierarchy(a_s, setting)
                t1 = time.perf_counter()
                ml.solve(s * b, tol=1e-8, maxiter=its, accel=krylov)
                times.append((t1 - t0, time.perf_counter() - t1))
            setup, solve_time = np.median(np.array(times), axis=0)
            rows.append((n, a.shape[0], hit, ml.operator_complexity(), setup, solve_time))
        out.append(((name, setting, krylov, similarity), rows))
    return out


def main(size: int = 256, levels: int = 4, verbose: bool = True, plateau_size: int = 1024,
         plateau_levels: int = 7):
    """Run the three parts; print markdown tables when ``verbose``.

    The plateau comparison runs its own, longer sequence (``plateau_levels``
    lattices up to ``plateau_size`` cells per unit length): at delta = 1.5 the
    error first falls, then settles at the level set by the moment.

    Returns
    -------
    dict
        ``moments``, ``roots``, ``plateau``, ``properties`` (at ``size / 4``
        cells per unit length) and ``amg``.
    """
    table, roots = moment_table()
    weights = {(d, delta): stencil_weights(d, delta)
               for d, delta in ((1, 1.0), (1, 2.0), (2, roots[2][0]), (2, roots[3][0]))}
    flat = plateau(plateau_size, plateau_levels)
    props = properties(max(size // 4, 16))
    amg = amg_iterations(size, levels)
    if verbose:
        _print(table, roots, weights, flat, props, amg, max(size // 4, 16))
    return {"moments": table, "roots": roots, "weights": weights, "plateau": flat,
            "properties": props, "amg": amg}


def _print(table, roots, weights, flat, props, amg, n_props):
    print("### Lattice moment of the Brookshaw Laplacian, <Lap (x^2/2)> (1 = consistent)\n")
    print("| delta | 1D | 2D | 3D |\n| --- | --- | --- | --- |")
    for k in range(len(table[1])):
        print(f"| {table[1][k][0]:.1f} | " + " | ".join(f"{table[d][k][1]:.6f}" for d in (1, 2, 3))
              + " |")
    print("\n2D deltas where the moment is exactly 1:\n")
    print("| delta | moment - 1 | entries per row |\n| --- | --- | --- |")
    for delta, m, row in roots:
        print(f"| {delta:.10f} | {m - 1:.1e} | {row} |")
    print("\n### Off-diagonal entries relative to the diagonal, |a_ij| / |a_ii|, by lattice "
          "offset\n")
    print("| d | delta | offset (count): ratio |\n| --- | --- | --- |")
    for (d, delta), rows in weights.items():
        cells = ", ".join(f"{off} ({cnt}): {val:.4f}" for off, cnt, val in rows if val > 1e-6)
        print(f"| {d} | {delta:.4f} | {cells} |")
    print("\n### poisson_2d solution error (Eq. 36) against h\n")
    labels = list(flat)
    print("| h | " + " | ".join(f"delta = {lb}" for lb in labels) + " |")
    print("| --- |" + " --- |" * len(labels))
    for k, lv in enumerate(flat[labels[0]]):
        print(f"| {lv.h:.5f} | " + " | ".join(f"{flat[lb][k].error:.3e}" for lb in labels) + " |")
    print("| LSQ order | " + " | ".join(
        f"{observed_orders([v.h for v in flat[lb]], [v.error for v in flat[lb]])[0]:.2f}"
        for lb in labels) + " |")
    print(f"\n### Matrix properties at {n_props} cells per unit length\n")
    print("| system | n | nnz/row | asymmetry | diag(r^k) A asymmetry | diag sign | same-sign "
          "off-diag | min dominance | strict rows | M-matrix | eig of sym part |")
    print("| --- |" + " --- |" * 10)
    for name, (p, scaled) in props.items():
        sc = "-" if scaled is None else f"{scaled:.1e}"
        lo, hi = p.symmetric_part_eigenvalues
        print(f"| {name} | {p.shape[0]} | {p.nnz / p.shape[0]:.1f} | {p.asymmetry:.1e} | {sc} | "
              f"{p.diagonal_sign:+d} | {p.same_sign_offdiagonal:.1%} | {p.min_dominance:.4f} | "
              f"{p.strictly_dominant_rows:.1%} | {p.m_matrix} | [{lo:.3g}, {hi:.3g}] |")
    print("\n### AMG iterations to ||b - A x|| / ||b|| <= 1e-8 (operator complexity)\n")
    sizes = [r[0] for r in amg[0][1]]
    print("| system | pyamg setting | Krylov | " + " | ".join(f"n = {n}" for n in sizes)
          + f" | setup + solve s at n = {sizes[-1]} |")
    print("| --- | --- | --- |" + " --- |" * (len(sizes) + 1))
    for (name, setting, krylov, similarity), rows in amg:
        kr = krylov + (" on S A S^-1" if similarity else "")
        cells = [f"{'-' if it is None else it} ({oc:.2f})" for _, _, it, oc, _, _ in rows]
        setup, solve_time = rows[-1][4:]
        print(f"| {name} | {setting} | {kr} | " + " | ".join(cells)
              + f" | {setup:.3f} + {solve_time:.3f} |")


if __name__ == "__main__":
    sizes = [int(a) for a in sys.argv[1:4]]  # size, plateau size, plateau levels
    main(*sizes[:1], **dict(zip(("plateau_size", "plateau_levels"), sizes[1:], strict=False)))
