"""Running a scene under ``mpiexec -n P``: the serial run's outputs, from distributed operators.

:func:`run_scene_distributed` is :func:`~sparse_meshfree.scenes.runner.run_scene`
on MPI ranks. Each rank builds its share of each level's particles (a range of
the lattice, or of the ``.npz`` file's arrays, which every rank reads),
:class:`~sparse_meshfree.distributed.DistributedOperators` repartitions them
and assembles only the operators the scene needs, outputs are evaluated as
PETSc products on the owned particles, and the problem is solved with the
scene's boundary rules on each rank's columns and a PETSc backend
(``[problem.solver] method``: ``"petsc"`` or ``"petsc-hypre"``; the pyamg names
``auto``/``cg``/``gmres`` become ``"petsc"``, which picks CG or GMRES the same way).

Rank 0 then gathers what the serial run writes, in the serial numbering: the
particles, every output at the targets and the solution, and computes the
errors, orders and files with the serial code. That is where a distributed run
stops fitting: rank 0 holds every particle's coordinates and each output at the
targets, about ``(d + 2 + sum of output components) * 8`` bytes a particle
(64 bytes in 3D with one scalar output: 6.4 GB at 1e8 particles), beside its
own share. Saved operators (``[cache]``, ``--save-operators``) are not written.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..distributed import DistributedOperators
from ..distributed.exchange import gather_records
from ..particles import Particles
from ..registry import get_operator
from ..solvers.base import make_solver
from .geometry import operator_h
from .namespace import Namespace
from .problems import boundary_rules, problem_result, problem_terms
from .runner import (
    LevelResult,
    field_values,
    level_particles,
    output_entry,
    resolutions,
    scene_result,
)
from .schema import Scene, SceneError

__all__ = ["PETSC_METHODS", "run_scene_distributed"]

log = logging.getLogger(__name__)

#: The backend a distributed solve uses for each ``[problem.solver] method``.
PETSC_METHODS = {"auto": "petsc", "cg": "petsc", "gmres": "petsc", "petsc": "petsc",
                 "petsc-hypre": "petsc-hypre"}


def _gathered_particles(ops, comm, h) -> Particles | None:
    """The whole particle set on rank 0, in the serial order (None elsewhere)."""
    rec = np.zeros(ops.n_owned, dtype=[("i", np.int64), ("x", np.float64, (ops.dim,)),
                                       ("b", np.float64), ("t", np.bool_)])
    rec["i"], rec["x"], rec["b"] = ops.serial_index, ops.points, ops.volumes
    rec["t"][ops.target_particles] = True
    got = gather_records(comm, rec)
    if got is None:
        return None
    got = got[np.argsort(got["i"])]
    return Particles(got["x"], got["b"], coords=ops.coords_name, interior=got["t"], h=h)


def _solve(scene, ops, fields, ns_owned):
    """The scene's problem on the distributed operators; the solution on rank 0."""
    name, lam, (rhs_text, rhs_where) = problem_terms(scene, fields, ns_owned)
    rhs = Namespace(scene, ops.target_points).evaluate(rhs_text, rhs_where)
    def rules(bc):  # the serial rules, on the particles of each rank's columns
        return boundary_rules(scene, bc.particles, lambda points: Namespace(scene, points),
                              bc=bc)

    a, b = ops.column_map(rules).reduce(name, rhs, lam=lam, scale=-1.0)
    sol = scene.problem["solver"]
    method = PETSC_METHODS.get(sol["method"])
    if method is None:
        raise SceneError(f"problem.solver.method: {sol['method']!r} does not run distributed; "
                         f"use one of {sorted(PETSC_METHODS)}")
    try:
        solver = make_solver(a, method)
    except ValueError as exc:
        raise SceneError(f"problem: {exc}") from None
    x, report = solver.solve(b, tol=sol["tol"], maxiter=sol["maxiter"], on_failure="warn")
    u = ops.gather_vector(x, kind="targets")
    for obj in (solver.ksp, a, b, x):
        obj.destroy()
    return u, report


def run_scene_distributed(scene: Scene, *, comm=None, h=None, out_dir=None, plots=None,
                          vtk=None, progress=None):
    """Run a scene on the ranks of ``comm`` (collective); the result on rank 0.

    Parameters
    ----------
    scene : Scene
    comm : mpi4py.MPI.Intracomm, optional
        Default ``MPI.COMM_WORLD``.
    h, out_dir, plots, vtk, progress
        As in :func:`~sparse_meshfree.scenes.runner.run_scene` (rank 0 writes;
        ``progress`` is called on rank 0).

    Returns
    -------
    SceneResult or None
        On rank 0 the serial run's result (same levels, outputs, errors, files);
        None on the other ranks. Its levels' ``operators`` give the global
        nonzeros and the bytes of the serial CSR of that many entries.
    """
    from ..solvers.petsc import mpi_module
    comm = mpi_module().COMM_WORLD if comm is None else comm
    root = comm.rank == 0
    say = (progress or (lambda msg: None)) if root else (lambda msg: None)
    if scene.cache:
        log.warning("scene %r: [cache] is not read or written by a distributed run", scene.name)
    levels_h = resolutions(scene, h)
    needed = scene.operators_needed
    levels = []
    for k, hk in enumerate(levels_h):
        part = level_particles(scene, hk, part=(comm.rank, comm.size))
        # a fill's spacing varies: each particle's travels with it
        hop = operator_h(part, hk)
        t0 = time.perf_counter()
        ops = DistributedOperators(part.points, part.volumes, h=hop, delta=scene.delta,
                                   coords=scene.coords, kernel=scene.kernel,
                                   correction=scene.correction, targets=part.interior,
                                   comm=comm)
        neighbour_seconds = time.perf_counter() - t0
        say(f"level {k + 1}/{len(levels_h)}: h={hk:g}, N={ops.n_particles}, "
            f"M={ops.n_targets}, {comm.size} ranks; assembling {', '.join(needed) or 'nothing'}")
        t0 = time.perf_counter()
        mats = ops.assemble(*needed) if needed else {}
        assembly_seconds = time.perf_counter() - t0
        info = {name: ops.matrix_info(mat) for name, mat in mats.items()}
        ns_owned = Namespace(scene, ops.points)
        fields = {name: field_values(scene, name, ns_owned, rows=ops.serial_index,
                                      n_rows=ops.n_particles) for name in scene.fields}
        values = {}
        for out in scene.outputs:
            lam = None
            if get_operator(out.operator).parameter is not None:
                lam = fields[out.lam] if out.lam in fields else \
                    ns_owned.evaluate(out.lam, "lam")
            vec = ops.apply(out.operator, fields[out.field], lam=lam,
                            allow_negative=True)  # an output, not a solve (Eq. 44's lam)
            values[out.name] = ops.gather_vector(vec)
            vec.destroy()
        solved = _solve(scene, ops, fields, ns_owned) if scene.problem is not None else None
        particles = _gathered_particles(ops, comm, hk)
        if not root:
            continue
        targets = np.flatnonzero(particles.interior)
        lv = LevelResult(h=hk, particles=particles, targets=targets,
                         neighbour_seconds=neighbour_seconds, assembly_seconds=assembly_seconds)
        for name, mat_info in info.items():
            nnz = int(mat_info["nz_used"])
            rows = mats[name].getSize()[0]
            lv.operators[name] = {"nnz": nnz, "bytes": 12 * nnz + 4 * (rows + 1),
                                  "source": "assembled"}
        ns_t = Namespace(scene, particles.points[targets])
        for out in scene.outputs:
            lv.outputs[out.name] = output_entry(out, values[out.name], ns_t)
        if solved is not None:
            lv.problem = problem_result(scene, solved[0], solved[1], particles.points[targets])
        levels.append(lv)
    if not root:
        return None
    return scene_result(scene, levels_h, levels, set(needed), set(), out_dir, plots, vtk)
