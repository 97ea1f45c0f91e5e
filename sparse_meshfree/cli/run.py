"""``sparse-meshfree run SCENE.toml``: run a scene, assembling only what it needs."""

from __future__ import annotations

import json
import os
import sys
import textwrap
from pathlib import Path

from ..files import atomic_write
from ..scenes.runner import run_scene
from ..scenes.schema import load_scene
from ._progress import ProgressBar


def register(sub) -> None:
    """Add the ``run`` command."""
    p = sub.add_parser("run", help="run a scene file (TOML)",
                       description="Run a scene: assemble only the operators its outputs and "
                                   "problem need, apply them, write results (see "
                                   "docs/scenes.md). Before anything runs, the memory every "
                                   "level needs is compared with what the machine has.")
    p.add_argument("scene", type=Path, help="scene file (.toml)")
    p.add_argument("--h", type=float, nargs="+", default=None, metavar="H",
                   help="override the scene's resolution(s) (default: the scene's "
                        "[discretisation] h)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="results directory (default: the scene's [output] directory, relative "
                        "to the scene file, or results/<name> in the working directory)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--vtk", action="store_true", help="also write legacy VTK files")
    p.add_argument("--save-operators", type=Path, default=None, metavar="PATH",
                   help="save the last level's assembled operators to this .npz (its size "
                        "is announced first when it is above 100 MB; default: not saved, "
                        "unless the scene has a [cache] file)")
    p.add_argument("--summary-json", type=Path, default=None, metavar="PATH",
                   help='write {"assembled": [...], "skipped": [...], ...} here (default: '
                        'only summary.json in the results directory)')
    p.add_argument("--allow-outside-paths", action="store_true",
                   help="let the scene's paths (particles.file, fields.*.file, cache.file, "
                        "output.directory) be absolute or lead outside the scene file's "
                        "directory (refused by default)")
    p.add_argument("--distributed", action="store_true",
                   help="run on MPI ranks with PETSc (automatic under mpiexec -n P, P > 1; "
                        "needs mpi4py and petsc4py: docs/scale-out.md)")
    p.set_defaults(func=run)


#: Environment variables in which MPI launchers give the number of ranks.
_MPI_SIZE = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS")


def under_mpiexec() -> bool:
    """True when launched by ``mpiexec -n P`` with ``P > 1`` (read from the environment)."""
    for key in _MPI_SIZE:
        try:
            if int(os.environ.get(key, "1")) > 1:
                return True
        except ValueError:
            continue
    return False


def _mib(nbytes):
    return nbytes / 2**20


def _value(v, seconds: bool = False) -> str:
    """One value of a problem's record as text: numbers, flags, names, nested records."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" + (" s" if seconds else "")
    if isinstance(v, dict):
        if set(v) == {"min", "max"}:
            return f"{_value(v['min'])} to {_value(v['max'])}"
        inner = [f"{k.replace('_', ' ')} {_value(x, seconds or k.endswith('seconds'))}"
                 for k, x in v.items() if x is not None and not hasattr(x, "shape")]
        return "(" + ", ".join(inner) + ")" if inner else "(none)"
    if isinstance(v, (list, tuple)):
        return ", ".join(_value(x) for x in v) or "(none)"
    return str(v)


def problem_text(problem: dict, width: int = 100) -> str:
    """The ``problem:`` lines of ``run``: the solve's record as readable text.

    Parameters
    ----------
    problem : dict
        A level's ``problem`` record (:func:`~sparse_meshfree.scenes.problems.problem_result`
        or the transient one); arrays and empty entries are left out.
    width : int
        Lines are wrapped to this many characters.

    Returns
    -------
    str
        E.g. ``  problem: method cg; iterations 12; converged yes; relative residual
        3.1e-09; ...``, nested records in parentheses (``solver (solves 19, setups 1,
        reuses 18)``).
    """
    repeated = {"solver_setups", "solver_reuses"} if "solver" in problem else set()
    items = [f"{k.replace('_', ' ')} {_value(v, k.endswith('seconds'))}"
             for k, v in problem.items() if v is not None and not hasattr(v, "shape")
             and k not in ("exact", "series", *repeated)]
    return textwrap.fill("; ".join(items), width=width, initial_indent="  problem: ",
                         subsequent_indent="           ", break_long_words=False)


def run(args) -> int:
    """Run the scene and print what was assembled and skipped."""
    scene = load_scene(args.scene, allow_outside=args.allow_outside_paths)
    bars = []

    def say(message):
        if bars:
            bars[-1].write("  " + message, file=sys.stderr)
        else:
            print("  " + message, file=sys.stderr, flush=True)
        if message.startswith("level "):  # a level starts: its bar's clock starts now
            if bars:
                bars.pop().close()
            bars.append(ProgressBar(message.split(";")[0], unit="rows"))

    def work(done, total):
        if bars:
            bars[-1].update(done, total)

    options = dict(h=args.h, out_dir=args.out, plots=not args.no_plots,
                   vtk=True if args.vtk else None)
    if args.distributed or under_mpiexec():
        from ..scenes.distributed import run_scene_distributed
        from ..solvers.petsc import mpi_module

        if args.save_operators:
            print("--save-operators is not available in a distributed run", file=sys.stderr)
            return 2
        comm = mpi_module().COMM_WORLD
        if comm.rank == 0:
            print(f"distributed: {comm.size} MPI ranks, PETSc solves")
        result = run_scene_distributed(
            scene, comm=comm, progress=lambda msg: print("  " + msg, file=sys.stderr,
                                                         flush=True), **options)
        if result is None:  # not rank 0: rank 0 prints and writes
            return 0
    else:
        try:
            result = run_scene(scene, save_operators_to=args.save_operators, progress=say,
                               work=work, **options)
        finally:
            for bar in bars:
                bar.close()
    print(f"scene {scene.name!r}: {scene.dim}D {scene.coords}, delta={scene.delta:g}, "
          f"kernel={scene.kernel}, correction={scene.correction}")
    print(f"needs: {', '.join(scene.operators_needed)}")
    for lv in result.levels:
        print(f"h={lv.h:g}: N={lv.particles.n}, M={len(lv.targets)}, neighbour search "
              f"{lv.neighbour_seconds:.3f} s, assembly {lv.assembly_seconds:.3f} s")
        for name, info in lv.operators.items():
            print(f"  {name:13s} {info['source']:9s} nnz={info['nnz']:>11d}  "
                  f"{_mib(info['bytes']):9.2f} MiB")
        for name, out in lv.outputs.items():
            if out["error"] is not None:
                rel = out["relative_error"]
                print(f"  {name:24s} error {out['error']:.4e}"
                      + (f"  relative {100 * rel:.3f} %" if rel is not None else ""))
        if lv.problem:
            print(problem_text(lv.problem))
    for name, orders in result.orders.items():
        shown = [str(o) for o in (orders["p_hat"], orders["slope"]) if o is not None]
        if shown:
            print(f"order of {name}: {'; '.join(shown)}")
    print(f"assembled: {', '.join(result.assembled) or '(none)'}")
    if result.loaded:
        print(f"loaded:    {', '.join(result.loaded)}")
    print(f"skipped:   {', '.join(result.skipped) or '(none)'}")
    if result.files:
        print(f"wrote {len(result.files)} files to {result.files[0].parent}")
    if args.summary_json:
        with atomic_write(args.summary_json, "w") as fh:
            json.dump(result.summary(), fh, indent=2)
    return 0
