"""A ball in r-z without ghosts: axisymmetric Poisson with particles on the axis.

``-Lap u = f`` in the unit ball, ``Lap u = u_rr + u_r / r + u_zz`` for an axisymmetric
``u = cos(1.1 r) sin(1.3 z + 0.4) + 0.3 r^2 z`` (even in r, as a field regular at the
axis is). The domain is the half-disc ``r^2 + z^2 < 1, r >= 0`` of the (r, z) plane,
filled by ``fill(..., coords="cylindrical")``: a row of particles sits on the axis
``r = 0`` (``p.axis``) and needs no condition; the sphere's particles get Dirichlet
rows; no ghost particle anywhere. The axis rows take the limit form ``2 u_rr + u_zz``,
which ``correction >= 2`` fits in the monomials even in r.

Corrections 3 and 1 at delta 1.75, the default solve (smoothed-aggregation AMG +
flexible GMRES) to 1e-10. ``benchmarks/bench_boundaries.py --section axis`` has the
full table (and the spherical ball in r), ``docs/boundaries.md`` the figures.

Writes ``sparse-meshfree-output/examples/rz_ball.png`` (the error of correction 3 on
the finest cloud, and the errors against h).

Run: ``python examples/rz_ball.py [finest cells per unit length, default 64]``
"""

from __future__ import annotations

import os
import sys

import numpy as np
from _common import OUTPUT

import sparse_meshfree as sm
from sparse_meshfree.bench.axis import domain, exact, source
from sparse_meshfree.convergence import convergence_slope
from sparse_meshfree.plotting import figure, save
from sparse_meshfree.solvers import BoundaryConditions


def solve(h: float, correction: int):
    """One level: the particles, the error at every particle, the iterations.

    Returns
    -------
    particles : Particles
    error : (N,) float array
        ``|u_h - u|``.
    iterations : int
    """
    ball, coords = domain("half-ball")
    p = sm.fill(ball, h, coords=coords, seed=0)
    bc = BoundaryConditions(p).dirichlet(exact, where=p.boundary)  # not the axis
    ops = sm.Operators.from_particles(p, delta=1.75, correction=correction,
                                      targets=bc.operator_targets)
    cmap = bc.column_map(operators=ops)
    a, b = cmap.reduce(-ops.laplacian(), source(p.points[ops.targets]))
    u, report = sm.make_solver(a).solve(b, tol=1e-10, maxiter=500)
    return p, np.abs(cmap.extend(u) - exact(p.points)), report.iterations


def main(size: int = 64, levels: int = 3, verbose: bool = True) -> dict:
    """Corrections 3 and 1 on ``levels`` fills, the finest at ``h = 1 / size``.

    Returns
    -------
    dict
        ``{correction: {"h", "error", "axis_error", "iterations", "order"}}`` (coarsest
        first) and ``"finest"``: ``(particles, error)`` of correction 3.
    """
    hs = [1.0 / (size // 2**k) for k in range(levels - 1, -1, -1)]
    out = {}
    for correction in (3, 1):
        runs = [solve(h, correction) for h in hs]
        errors = [float(e.max()) for _, e, _ in runs]
        out[correction] = {"h": hs, "error": errors,
                           "axis_error": [float(e[p.axis].max()) for p, e, _ in runs],
                           "iterations": [it for _, _, it in runs],
                           "order": convergence_slope(hs, errors)}
        if correction == 3:
            out["finest"] = runs[-1][:2]
    if verbose:
        print("unit ball in r-z, no ghosts, particles on the axis, Dirichlet on the sphere")
        for correction in (3, 1):
            r = out[correction]
            errs = ", ".join(f"{e:.2e}" for e in r["error"])
            axis = ", ".join(f"{e:.2e}" for e in r["axis_error"])
            print(f"  correction={correction}: max errors {errs} (order {r['order']:.2f}); "
                  f"on the axis {axis}; iterations {r['iterations']}")
    return out


def plot(out: dict, path: str):
    """The error of correction 3 over the finest cloud, and both corrections against h."""
    p, err = out["finest"]
    fig = figure(10, 4.6)
    left, right = fig.subplots(1, 2)
    logs = np.log10(np.maximum(err, 1e-300))
    sc = left.scatter(p.points[:, 0], p.points[:, 1], c=logs, vmin=logs.max() - 3.0,
                      s=max(0.5, 2e4 / p.n), cmap="viridis", linewidths=0)
    left.scatter(*p.points[p.axis].T, s=6, c="C3", label="on the axis")
    left.set_aspect("equal")
    left.set_xlabel("r")
    left.set_ylabel("z")
    left.set_title(f"log10 |u_h - u|, correction=3, h = 1/{round(1 / out[3]['h'][-1])}")
    left.legend(loc="lower right", fontsize=8)
    fig.colorbar(sc, ax=left)
    for correction, marker in ((3, "o"), (1, "s")):
        r = out[correction]
        right.loglog(r["h"], r["error"], marker=marker,
                     label=f"correction={correction} (order {r['order']:.2f})")
    right.set_xlabel("h")
    right.set_ylabel("max error")
    right.grid(True, which="both", alpha=0.3)
    right.legend()
    return save(fig, path)


if __name__ == "__main__":
    result = main(int(sys.argv[1]) if len(sys.argv) > 1 else 64)
    print(f"wrote {plot(result, os.path.join(OUTPUT, 'rz_ball.png'))}")
