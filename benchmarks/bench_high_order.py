"""The higher-order corrections on jittered clouds: support rule, operator orders, solves.

Prints the tables of ``docs/higher-order.md`` (markdown):

1. ``--section support``: the largest condition number of each correction system over
   every row of a 45 %-jittered cloud with ghosts, per order, dim and delta (the rule
   behind ``HighOrder.recommended_delta``);
2. ``--section orders``: mean Laplacian and gradient errors and observed orders on
   30 %-jittered 2D clouds (ghost values exact), f = sin(pi x) sin(pi y) + exp(x) y,
   h = 1/16 .. 1/128;
3. ``--section solves``: Poisson and heat (BDF2) solves with and without ghosts
   (:mod:`sparse_meshfree.bench.irregular_solves`), iterations per solver setting.

Run:  python benchmarks/bench_high_order.py [--section support|orders|solves|all]
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import sparse_meshfree as sm
from sparse_meshfree.bench.irregular_solves import heat, operator_errors, poisson, render
from sparse_meshfree.correction import CORRECTIONS

HS = (1 / 16, 1 / 32, 1 / 64, 1 / 128)


def _jittered(dim, h, delta, fraction, seed=0):
    return sm.jittered_lattice([0.0] * dim, [1.0] * dim, h, fraction, seed=seed,
                               ghost_layers=int(np.ceil(2 * delta)) + 1)


def support():
    """Worst condition number per system, order, dim and delta (45 % jitter, ghosts)."""
    print("| dim | correction | delta | pairs/row | interpolation | gradient | laplacian |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for dim, h in ((1, 1 / 32), (2, 1 / 16), (3, 1 / 8)):
        for order in (2, 3, 4):
            for delta in (1.25, 1.5, 1.75, 2.0):
                p = _jittered(dim, h, delta, 0.45)
                corr = CORRECTIONS[order](max_condition=1e300)
                ops = sm.Operators.from_particles(p, delta=delta, correction=corr)
                dg = ops.diagnostics()
                worst = [np.nanmax(dg.condition[n]) for n in ("interpolation", "gradient",
                                                              "laplacian")]
                print(f"| {dim} | {order} | {delta:g} | {ops.pattern.nnz / ops.n_targets:.1f} | "
                      + " | ".join(f"{c:.1e}" for c in worst) + " |")


#: The strict degree-3 Laplacian of correction=3 (its default is degree 4).
STRICT3 = sm.correction.ThirdOrder(laplacian_degree=3)


def orders(schemes=((0, 2.2), (1, 1.5), (2, 1.5), (3, 1.5), (3, 1.75), (3, 2.0),
                    (STRICT3, 1.5), (STRICT3, 1.75), (STRICT3, 2.0), (4, 1.5), (4, 1.75),
                    (4, 2.0))):
    """Mean errors at h = 1/128 and observed orders between successive h."""
    print("| correction | delta | pairs/row | Laplacian error, h = 1/128 | Laplacian orders | "
          "gradient error, h = 1/128 | gradient orders |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for order, delta in schemes:
        e = operator_errors(order, delta, HS)
        el, eg, ol, og = e["laplacian"], e["gradient"], e["laplacian_orders"], \
            e["gradient_orders"]
        name = order if isinstance(order, int) else \
            f"{order.order} (laplacian_degree={order.laplacian_degree})"
        print(f"| {name} | {delta:g} | {e['nnz_per_row']:.1f} | {el[-1]:.2e} | "
              f"{', '.join(f'{o:.2f}' for o in ol)} | {eg[-1]:.2e} | "
              f"{', '.join(f'{o:.2f}' for o in og)} |")


def solves():
    """Poisson (every solver setting) and heat, with and without ghosts."""
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for setup in ("boundary", "ghosts"):
            for corr, delta in ((1, 1.5), (3, 1.5), (3, 1.75), (3, 2.0)):
                for method in ("gmres", "cg", "direct"):
                    if (method == "cg" and corr == 1) or (delta == 1.5 and corr == 3
                                                          and method != "gmres"):
                        continue
                    rows += [poisson(h, setup, corr, delta, method=method) for h in HS]
        for setup in ("boundary", "ghosts"):
            for corr, delta in ((1, 1.5), (3, 1.75)):
                # dt ~ h^2: BDF2's O(dt^2) stays below the spatial error of correction=3
                rows += [heat(h, setup, corr, delta, steps=round(10 * (16 * h) ** -2))
                         for h in HS[:3]]
    print(render(rows))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--section", default="all", choices=("support", "orders", "solves", "all"))
    a = ap.parse_args()
    for name, fn in (("support", support), ("orders", orders), ("solves", solves)):
        if a.section in (name, "all"):
            print(f"\n## {name}\n")
            fn()
