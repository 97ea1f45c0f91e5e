"""Boundaries without ghosts (issue 23): flux and Robin rows on a disc with an off-centre hole.

Prints the tables of ``docs/boundaries.md`` (markdown), from
:mod:`sparse_meshfree.bench.boundaries` (the disc with an off-centre hole filled by
``geometry.fill``, ``bench/_annulus.py``; ``u = sin(2x + 0.5) cos(1.5y) + 0.3 x^2 y``):

1. ``--section solves``: Dirichlet (or Robin ``2u + du/dn = g``) outside and a flux on
   the hole, corrections 3 and 1 at delta 1.75, h = 1/16 ... 1/128: max error of the
   direct solve, iterations to 1e-10 of the default solve (pyamg SA + flexible GMRES) and
   of GMRES + ILU, and the least-squares order over h = 1/16, 1/32, 1/64;
2. ``--section scaling``: the iterations with the boundary rows scaled to the operator's
   diagonal (the default), unscaled, and by 1/h;
3. ``--section support``: the boundary rows' delta (1.75, 2.0, 2.25) with the operator at
   1.75;
4. ``--section heat``: the time order of backward Euler, Crank-Nicolson and BDF2 with a
   time-dependent flux on the hole;
5. ``--section axis``: the axis without ghosts (:mod:`sparse_meshfree.bench.axis`): the
   r-z half-ball and the spherical ball, Dirichlet on the sphere, particles on ``r = 0``,
   corrections 3 and 1: max error (everywhere and on the axis), iterations of the default
   solve, of GMRES + ILU and, where petsc4py imports, of PETSc's GAMG and hypre, and the
   order over h = 1/16, 1/32, 1/64;
6. ``--section mesh``: Dirichlet Poisson in a unit icosphere written as STL and read with
   ``from_mesh`` (:mod:`sparse_meshfree.bench.mesh_poisson`), corrections 3 and 1, h = 1/8
   ... 1/32, the order over them; ``--mesh-finest 64`` adds h = 1/64 (885k particles, 115M
   nonzeros: about 4 min and 11 GB a correction) and the order over 1/16, 1/32, 1/64.

Run:  python benchmarks/bench_boundaries.py [--section solves|scaling|support|heat|axis|mesh|all]
      [--finest 128]
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sparse_meshfree.bench import boundaries as bb
from sparse_meshfree.convergence import convergence_slope

FIT = (1 / 16, 1 / 32, 1 / 64)


def _orders(rows) -> str:
    lines = ["", "| case | correction | delta | boundary delta | order (h = 1/16 ... 1/64) | "
             "max error at 1/64 |", "| --- | --- | --- | --- | --- | --- |"]
    for (case, corr, delta, bdelta), order in bb.orders(rows, FIT).items():
        at = [r.error for r in rows if (r.case, r.correction, r.delta, r.boundary_delta)
              == (case, corr, delta, bdelta) and round(1 / r.h) == 64]
        lines.append(f"| {case} | {corr} | {delta:g} | {bdelta:.3g} | {order:.2f} | "
                     f"{at[0]:.2e} |")
    return "\n".join(lines)


def solves(finest: int):
    hs = [1 / n for n in (16, 32, 64, 128) if n <= finest]
    rows = [bb.poisson(h, case, corr, 1.75) for corr in (3, 1) for case in bb.CASES
            for h in hs]
    print(bb.render(rows))
    print(_orders(rows))


def scaling(finest: int):
    hs = [1 / n for n in (32, 64, 128) if n <= finest]
    rows = [bb.poisson(h, case, 3, 1.75, boundary_scale=scale)
            for case in bb.CASES for h in hs for scale in ("diagonal", "none", 1 / h)]
    print(bb.render(rows))


def support(finest: int):
    rows = [bb.poisson(h, case, 3, 1.75, boundary_delta=bd)
            for case in bb.CASES for bd in (1.75, 2.0, 2.25) for h in FIT]
    print(bb.render(rows))
    print(_orders(rows))


def heat(finest: int):
    print("| scheme | steps | dt | max difference from 160 steps | order |")
    print("| --- | --- | --- | --- | --- |")
    for scheme in ("backward_euler", "crank_nicolson", "bdf2"):
        dts, errors = bb.heat_in_time((5, 10, 20), scheme=scheme)
        order = convergence_slope(dts, errors)
        for k, (dt, e) in enumerate(zip(dts, errors, strict=True)):
            print(f"| {scheme} | {round(0.5 / dt)} | {dt:.3g} | {e:.2e} | "
                  f"{f'{order:.2f}' if k == len(dts) - 1 else ''} |")


def axis(finest: int):
    from sparse_meshfree.bench import axis as ba
    solvers = ["auto", "ilu"]
    try:
        import petsc4py  # noqa: F401
        solvers += ["petsc", "petsc-hypre"]
    except ImportError:
        pass
    hs = [1 / n for n in (16, 32, 64, 128) if n <= finest]
    rows = [ba.poisson(h, shape, corr, 1.75, solvers=tuple(solvers))
            for shape in ba.SHAPES for corr in (3, 1) for h in hs]
    print(ba.render(rows))
    print("\n| shape | correction | order (h = 1/16 ... 1/64) | max error at 1/64 |")
    print("| --- | --- | --- | --- |")
    for shape in ba.SHAPES:
        for corr in (3, 1):
            pick = [r for r in rows if (r.shape, r.correction) == (shape, corr)
                    and any(abs(r.h - x) < 1e-12 for x in FIT)]
            order = convergence_slope([r.h for r in pick], [r.error for r in pick])
            print(f"| {shape} | {corr} | {order:.2f} | {pick[-1].error:.2e} |")


def mesh(mesh_finest: int = 32):
    from sparse_meshfree.bench import mesh_poisson as bm
    sphere = bm.sphere_from_stl()
    ns = [n for n in (8, 12, 16, 24, 32, 64) if n <= mesh_finest]
    rows = [bm.poisson(1 / n, corr, mesh=sphere) for corr in (3, 1) for n in ns]
    print(bm.render(rows))
    fits = [(f"1/8 ... 1/{ns[-1]}", ns)]
    if {16, 32, 64} <= set(ns):
        fits.append(("1/16, 1/32, 1/64", [16, 32, 64]))
    print("\n| correction | " + " | ".join(f"order (h = {name})" for name, _ in fits) + " |")
    print("| --- |" + " --- |" * len(fits))
    for corr in (3, 1):
        orders = []
        for _, use in fits:
            pick = [r for r in rows if r.correction == corr and round(1 / r.h) in use]
            orders.append(convergence_slope([r.h for r in pick], [r.error for r in pick]))
        print(f"| {corr} | " + " | ".join(f"{o:.2f}" for o in orders) + " |")


#: Each section, run with the parsed arguments (the 3D mesh has its own finest h).
SECTIONS = {"solves": lambda a: solves(a.finest), "scaling": lambda a: scaling(a.finest),
            "support": lambda a: support(a.finest), "heat": lambda a: heat(a.finest),
            "axis": lambda a: axis(a.finest), "mesh": lambda a: mesh(a.mesh_finest)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--section", default="all", choices=[*SECTIONS, "all"])
    ap.add_argument("--finest", type=int, default=128, help="finest 1/h (16, 32, 64, 128)")
    ap.add_argument("--mesh-finest", type=int, default=32, choices=[16, 32, 64],
                    help="finest 1/h of the 3D STL sphere (64: ~4 min and 11 GB a correction)")
    a = ap.parse_args()
    for name, fn in SECTIONS.items():
        if a.section in (name, "all"):
            print(f"\n## {name}\n")
            fn(a)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
