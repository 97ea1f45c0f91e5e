"""Scale-out benchmark: a 3D Poisson problem assembled and solved on P MPI ranks (PETSc).

Run it once per rank count, then make the tables of ``docs/scale-out.md`` from the JSON files:

    bash tools/mpi.sh exec -n 1 python benchmarks/bench_scaleout.py --cells 64 --json p1.json
    bash tools/mpi.sh exec -n 2 python benchmarks/bench_scaleout.py --cells 64 --json p2.json
    bash tools/mpi.sh run python benchmarks/bench_scaleout.py --report p1.json p2.json
    bash tools/mpi.sh run python benchmarks/bench_scaleout.py --calibrate --cells 52

Each rank builds only its range of the lattice (``lattice(part=...)``), so no process ever
holds every particle. Per rank it records the time of each step of the assembly (repartition,
halo, the local ``Operators``, the PETSc matrix), the boundary-condition fold, the PETSc
solves (CG + GAMG, CG + hypre BoomerAMG) to a relative residual of 1e-8 with their
iterations, and the peak resident memory; on one rank it also solves the same matrix with
the serial pyamg backend. ``--report`` prints the markdown tables, the strong-scaling
ratios and the projection to 1e8 and 1e9 particles from the measured per-rank figures.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from pathlib import Path

TOL = 1e-8


def _rss_mib() -> float:
    """Peak resident memory of this process so far (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure(cells: int, delta: float, repeats: int) -> dict:
    """Assemble and solve on ``MPI.COMM_WORLD``; this rank's figures."""
    from mpi4py import MPI

    import sparse_meshfree as sm
    from sparse_meshfree.distributed import DistributedOperators
    from sparse_meshfree.solvers import AMGSolver, PETScSolver

    comm = MPI.COMM_WORLD
    h = 1.0 / cells
    layers = math.ceil(2 * delta)
    rss0 = _rss_mib()
    part = sm.lattice([0.0] * 3, [1.0] * 3, h, ghost_layers=layers, part=(comm.rank, comm.size))
    out = {"rank": comm.rank, "ranks": comm.size, "cells": cells, "delta": delta,
           "rss_start_mib": rss0}
    steps = []
    for _ in range(repeats):
        comm.barrier()
        t0, c0 = time.perf_counter(), time.process_time()
        ops = DistributedOperators(part.points, part.volumes, h=h, delta=delta,
                                   targets=part.interior, comm=comm)
        lap = ops.laplacian()
        cpu = time.process_time() - c0
        comm.barrier()
        total = time.perf_counter() - t0
        steps.append({**ops.timings, "total": total, "cpu": cpu})
        if len(steps) < repeats:
            lap.destroy()
            del ops
    # the fastest repeat: on a shared machine other work only ever adds time
    out["assembly"] = min(steps, key=lambda s: s["total"])
    out["assembly_runs"] = [s["total"] for s in steps]
    info = lap.getInfo(lap.InfoType.LOCAL)
    out.update(n_particles=ops.n_particles, n_targets=ops.n_targets, n_owned=ops.n_owned,
               n_halo=ops.n_halo, n_owned_targets=ops.n_owned_targets,
               local_nnz=int(info["nz_used"]), mallocs=int(lap.getInfo()["mallocs"]),
               global_nnz=int(lap.getInfo(lap.InfoType.GLOBAL_SUM)["nz_used"]),
               rss_assembled_mib=_rss_mib())
    comm.barrier()
    t0 = time.perf_counter()
    a, b = ops.column_map(lambda bc: bc.dirichlet(0.0)).reduce("laplacian", 1.0, scale=-1.0)
    comm.barrier()
    out["fold_seconds"] = time.perf_counter() - t0
    solves = {}
    for pc in ("gamg", "hypre"):
        comm.barrier()
        t0 = time.perf_counter()
        solver = PETScSolver(a, preconditioner=pc)
        x, report = solver.solve(b, tol=TOL)
        comm.barrier()
        solves[pc] = {"method": report.method, "iterations": report.iterations,
                      "setup_seconds": report.setup_time, "solve_seconds": report.solve_time,
                      "total_seconds": time.perf_counter() - t0,
                      "relative_residual": report.relative_residual,
                      "converged": report.converged, "levels": report.levels,
                      "operator_complexity": report.operator_complexity}
        solver.ksp.destroy()
        x.destroy()
    out["rss_solved_mib"] = _rss_mib()
    if comm.size == 1:  # the same matrix, serial pyamg
        matrix = ops.gather(a)
        rhs = ops.gather_vector(b)
        t0 = time.perf_counter()
        x, report = AMGSolver(matrix).solve(rhs, tol=TOL)
        solves["pyamg"] = {"method": report.method, "iterations": report.iterations,
                           "setup_seconds": report.setup_time,
                           "solve_seconds": report.solve_time,
                           "total_seconds": time.perf_counter() - t0,
                           "relative_residual": report.relative_residual,
                           "converged": report.converged, "levels": report.levels,
                           "operator_complexity": report.operator_complexity}
    out["solves"] = solves
    return out


def _serial_assembly(cells: int, delta: float, core) -> float:
    """Seconds of one serial Laplacian assembly (search done before), pinned to ``core``."""
    import os

    import sparse_meshfree as sm

    if core is not None:
        os.sched_setaffinity(0, {core})
    p = sm.lattice([0.0] * 3, [1.0] * 3, 1.0 / cells, ghost_layers=math.ceil(2 * delta))
    ops = sm.Operators.from_particles(p, delta=delta)
    _ = ops.pattern
    t0 = time.perf_counter()
    ops.laplacian()
    return time.perf_counter() - t0


def calibrate(cells: int, delta: float) -> str:
    """What two cores give here now: one serial assembly alone, then two at once (no MPI).

    Two independent processes that do not communicate at all; their slowdown against one
    alone is the parallel capacity the machine offers at that moment (other users' load,
    shared memory bandwidth), the ceiling of any 2-rank speed-up measured then.
    """
    from concurrent.futures import ProcessPoolExecutor

    alone = _serial_assembly(cells, delta, None)
    with ProcessPoolExecutor(2) as pool:
        both = list(pool.map(_serial_assembly, [cells, cells], [delta, delta], [0, 1]))
    ceiling = 2 * alone / max(both)
    return (f"serial assembly of the {cells}^3 Laplacian: {alone:.2f} s alone, "
            f"{both[0]:.2f} s and {both[1]:.2f} s as two processes at once on cores 0 and 1: "
            f"two cores give {ceiling:.2f}x one core's throughput here now")


def _row(cells):
    return "| " + " | ".join(cells) + " |"


def report(paths: list[Path]) -> str:
    """The markdown of ``docs/scale-out.md``'s measured sections, from the JSON files."""
    runs = {}
    for p in paths:
        ranks = json.loads(Path(p).read_text())
        runs[ranks[0]["ranks"]] = ranks
    lines = []
    first = runs[min(runs)][0]
    lines.append(f"3D Poisson, {first['cells']}^3 interior particles (h = 1/{first['cells']}), "
                 f"delta = {first['delta']}, N = {first['n_particles']:,} particles with ghosts, "
                 f"M = {first['n_targets']:,} unknowns, {first['global_nnz']:,} Laplacian "
                 f"nonzeros ({first['global_nnz'] / first['n_targets']:.1f} a row).\n")
    lines.append("**Assembly** (DistributedOperators + laplacian(): wall seconds of the slowest "
                 "rank in the fastest of the repeats, and CPU seconds of the busiest rank):\n")
    lines.append(_row(["ranks", "repartition", "halo", "local Operators", "PETSc Mat",
                       "PETSc Mat / local", "total", "speed-up", "CPU s", "CPU speed-up",
                       "mallocs"]))
    lines.append(_row(["---"] * 11))
    base = None
    for p in sorted(runs):
        worst = {k: max(r["assembly"].get(k, 0.0) for r in runs[p])
                 for k in ("partition", "halo", "assemble", "petsc", "total", "cpu")}
        base = (worst["total"], worst["cpu"]) if base is None else base
        lines.append(_row([str(p)] + [f"{worst[k]:.2f}" for k in
                                      ("partition", "halo", "assemble", "petsc")]
                          + [f"{_matrix_share(runs[p]):.2f}x", f"{worst['total']:.2f}"]
                          + [f"{base[0] / worst['total']:.2f}x", f"{worst['cpu']:.2f}",
                             f"{base[1] / worst['cpu']:.2f}x",
                             str(runs[p][0]["mallocs"])]))
    lines.append("\n**Per rank** (particles owned and halo, Laplacian rows and nonzeros, peak "
                 "resident memory: at start, after assembly, after the solves):\n")
    lines.append(_row(["ranks", "rank", "owned", "halo", "rows", "nonzeros", "RSS start MiB",
                       "RSS assembled MiB", "RSS solved MiB"]))
    lines.append(_row(["---"] * 9))
    for p in sorted(runs):
        for r in runs[p]:
            lines.append(_row([str(p), str(r["rank"]), f"{r['n_owned']:,}", f"{r['n_halo']:,}",
                               f"{r['n_owned_targets']:,}", f"{r['local_nnz']:,}",
                               f"{r['rss_start_mib']:.0f}", f"{r['rss_assembled_mib']:.0f}",
                               f"{r['rss_solved_mib']:.0f}"]))
    lines.append("\n**Solves** to a relative residual of 1e-8 (seconds, slowest rank; "
                 "boundary fold included in neither):\n")
    lines.append(_row(["ranks", "backend", "iterations", "set-up", "solve", "total",
                       "speed-up", "levels", "complexity"]))
    lines.append(_row(["---"] * 9))
    base = {}
    for p in sorted(runs):
        for name in ("pyamg", "gamg", "hypre"):
            rs = [r["solves"][name] for r in runs[p] if name in r["solves"]]
            if not rs:
                continue
            tot = max(s["total_seconds"] for s in rs)
            base.setdefault(name, tot)
            s = rs[0]
            lines.append(_row([str(p), s["method"], str(s["iterations"]),
                               f"{max(x['setup_seconds'] for x in rs):.2f}",
                               f"{max(x['solve_seconds'] for x in rs):.2f}", f"{tot:.2f}",
                               f"{base[name] / tot:.2f}x", str(s["levels"] or "-"),
                               "-" if s["operator_complexity"] is None
                               else f"{s['operator_complexity']:.2f}"]))
    lines.append("\n" + projection(runs))
    return "\n".join(lines)


def _matrix_share(ranks: list) -> float:
    """The PETSc matrix step over the local assembly, the largest over the ranks."""
    return max(r["assembly"].get("petsc", 0.0) / max(r["assembly"]["assemble"], 1e-300)
               for r in ranks)


def projection(runs: dict) -> str:
    """Memory and time per rank at 1e8 and 1e9 particles, from the largest run (per rank)."""
    p = max(runs)
    rs = runs[p]
    # memory: the growth of the peak RSS during assembly and solve, per local particle
    local = [r["n_owned"] + r["n_halo"] for r in rs]
    grown = [(r["rss_solved_mib"] - r["rss_start_mib"]) * 2**20 for r in rs]
    per_particle = max(g / n for g, n in zip(grown, local, strict=True))
    t_row = max(r["assembly"]["total"] / r["n_owned_targets"] for r in rs)
    s_row = {name: max(r["solves"][name]["total_seconds"] / r["n_owned_targets"] for r in rs)
             for name in ("gamg", "hypre")}
    nnz_row = rs[0]["global_nnz"] / rs[0]["n_targets"]
    delta, cells = rs[0]["delta"], rs[0]["cells"]
    layers = 2 * delta  # halo depth in particle spacings: the support radius
    out = [f"**Projection** from the {p}-rank run: {per_particle:.0f} bytes of peak memory per "
           f"local particle (owned + halo), {1e6 * t_row:.2f} us of assembly and "
           f"{1e6 * s_row['gamg']:.2f} / {1e6 * s_row['hypre']:.2f} us of GAMG / hypre solve "
           f"per row, {nnz_row:.0f} nonzeros a row. A rank holding a cube of n^3 rows "
           f"has a halo of (n + 2 x {layers:g})^3 - n^3 particles.\n",
           _row(["particles", "ranks", "rows per rank", "halo per rank", "memory per rank GiB",
                 "nonzeros in all", "assembly s", "GAMG solve s", "hypre solve s"]),
           _row(["---"] * 9)]
    for n_total in (1e8, 1e9):
        for per_rank in (1e6, 4e6):
            ranks = n_total / per_rank
            n = per_rank ** (1 / 3)
            halo = (n + 2 * layers) ** 3 - n ** 3
            mem = per_particle * (per_rank + halo) / 2**30
            out.append(_row([f"{n_total:.0e}", f"{ranks:,.0f}", f"{per_rank:.0e}",
                             f"{halo:,.0f}", f"{mem:.1f}", f"{n_total * nnz_row:.1e}",
                             f"{t_row * per_rank:.1f}", f"{s_row['gamg'] * per_rank:.1f}",
                             f"{s_row['hypre'] * per_rank:.1f}"]))
    out.append(f"\n(From h = 1/{cells}; times assume the per-row costs measured here stay "
               f"constant: no network and no growth of the AMG iteration counts with size, "
               f"so they are lower bounds for the solves.)")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=48, help="interior particles per axis")
    ap.add_argument("--delta", type=float, default=1.5)
    ap.add_argument("--repeats", type=int, default=3, help="assemblies (the fastest reported)")
    ap.add_argument("--json", type=Path, help="write every rank's figures here (rank 0)")
    ap.add_argument("--report", type=Path, nargs="+", help="print the tables of these runs")
    ap.add_argument("--calibrate", action="store_true",
                    help="one serial assembly alone, then two at once (no MPI): the speed-up "
                         "two cores can give on this machine now")
    args = ap.parse_args(argv)
    if args.calibrate:
        print(calibrate(args.cells, args.delta))
        return 0
    if args.report:
        print(report(args.report))
        return 0
    from mpi4py import MPI

    mine = measure(args.cells, args.delta, args.repeats)
    every = MPI.COMM_WORLD.gather(mine, root=0)
    if MPI.COMM_WORLD.rank == 0:
        text = json.dumps(every, indent=1)
        if args.json:
            args.json.write_text(text)
        print(text)
        print(f"PETSc matrix step / local assembly: {_matrix_share(every):.3f} "
              f"(slowest rank; {len(every)} ranks)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
