"""A disc with an off-centre hole, no ghosts: Dirichlet (or Robin) outside, a flux on the hole.

``-Lap u = f`` with ``u = sin(2x + 0.5) cos(1.5y) + 0.3 x^2 y`` on the unit disc less the
disc of radius 0.3 at (0.3, 0.1), filled by ``fill(Ball([0, 0], 1) - Ball([0.3, 0.1], 0.3),
h)``: boundary particles sit on both circles with their outward normals;
their operator rows are replaced by the boundary rows of
:class:`~sparse_meshfree.solvers.BoundaryConditions`:

* outside ``u = g`` (``dirichlet(where=)``) or ``2u + du/dn = g`` (``robin``);
* on the hole ``du/dn = g`` (``flux``), ``n . <grad u>`` from the corrected gradient.

``correction=3`` at delta 1.75 (the boundary rows at ``8/7`` of it, the default) against
``correction=1``; the default solve (smoothed-aggregation AMG + flexible GMRES) to 1e-10.
``docs/boundaries.md`` has the full table (``benchmarks/bench_boundaries.py``).

Run: ``python examples/annulus_flux.py [finest cells per unit length, default 64]``
"""

from __future__ import annotations

import sys

from sparse_meshfree.bench.boundaries import CASES, poisson
from sparse_meshfree.convergence import convergence_slope


def main(size: int = 64, levels: int = 3, verbose: bool = True) -> dict:
    """Both boundary set-ups and corrections 3 and 1 on ``levels`` clouds.

    Returns
    -------
    dict
        ``{(case, correction): {"h", "error", "iterations", "order"}}``, coarsest first.
    """
    hs = [1.0 / (size // 2**k) for k in range(levels - 1, -1, -1)]
    out = {}
    for correction in (3, 1):
        for case in CASES:
            rows = [poisson(h, case, correction, 1.75, solvers=("auto",)) for h in hs]
            errors = [r.error for r in rows]
            out[(case, correction)] = {
                "h": hs, "error": errors, "iterations": [r.iterations["auto"] for r in rows],
                "order": convergence_slope(hs, errors)}
    if verbose:
        print("annulus, u = sin(2x + 0.5) cos(1.5y) + 0.3 x^2 y, flux on the hole")
        for (case, correction), r in out.items():
            errs = ", ".join(f"{e:.2e}" for e in r["error"])
            print(f"  {case:9s} outside, correction={correction}: max errors {errs} "
                  f"(order {r['order']:.2f}), iterations {r['iterations']}")
    return out


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 64)
