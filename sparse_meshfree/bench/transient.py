"""What a nonlinear time step costs: refills in place against a fresh assembly per iteration.

The problem: ``du/dt = div(lambda(u) grad u) + q`` in r-z on ``[0, 1] x [0, 0.5]``,
``lambda = 1 + 2u``, ``q = 4``, zero flux at the axis, ``u = 0`` on the other
ghosts, BDF2 with Newton (:func:`~sparse_meshfree.solvers.transient.integrate`).
Measured, side by side in one process:

* a step as the library takes it (the time of ``integrate`` over its steps),
  with its parts from the report: dissipation refills (``dissipation(lam,
  out=D)``), Newton terms (``dissipation_jacobian(..., out=J)``), folds of the
  stage matrix (:class:`~sparse_meshfree.solvers.folding.FoldPlan`), AMG set-ups
  (kept across iterations and steps, :class:`~sparse_meshfree.solvers.reuse.ReusingSolver`)
  and solves;
* the parts one iteration would need without the parameterised product, each
  timed alone (medians): a fresh assembly of the dissipation (a new
  ``Operators``: neighbour search, kernel values, the product), its Newton term,
  and the fold by a sparse product (``ColumnMap.fold``), and a new AMG set-up.

From these: the matrix update of one iteration (fresh against in place), a step
with a fresh assembly per iteration (the measured step with the in-place update
swapped for the fresh one), and a step with a new AMG set-up per iteration.
Timings are medians; ratios compare figures measured in the same run.

Run: ``python benchmarks/bench_transient.py [--preset small|full]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from .. import Operators, lattice
from ..moments import moment_crossing
from ..solvers.amg import AMGSolver
from ..solvers.boundary import BoundaryConditions
from ..solvers.coefficients import Coefficient
from ..solvers.folding import FoldPlan
from ..solvers.heat import HeatSystem
from ..solvers.transient import integrate
from ._util import environment, markdown_table, median_time

__all__ = ["COLUMNS", "SIZES", "markdown", "run"]

#: Cells per unit length of the r-z lattices, per preset.
SIZES = {"small": [64], "full": [128, 256]}

#: Steps measured (after a warm-up run) and their size.
STEPS, DT = 8, 2e-3


def _setup(cells: int):
    p = lattice([0.0, 0.0], [1.0, 0.5], 1.0 / cells, ghost_layers=4, coords="cylindrical")
    delta = moment_crossing(2, 1.5, 1.6)
    bc = BoundaryConditions(p).symmetry_axis().dirichlet(0.0)
    lam = Coefficient(lambda u, x, t: 1.0 + 2.0 * u, lambda u, x, t: np.full_like(u, 2.0),
                      uses_t=False, uses_x=False)
    return p, delta, bc, lam


def _initial(x):
    return np.cos(0.5 * np.pi * x[:, 0]) * np.sin(2.0 * np.pi * x[:, 1])


def _one(cells: int, steps: int, repeat: int) -> dict:
    p, delta, bc, lam = _setup(cells)
    ops = Operators.from_particles(p, delta=delta)
    warm = HeatSystem(ops, bc, lam, heat_source=4.0)
    integrate(warm, _initial, end=2 * DT, steps=2)  # compiles / loads the loops
    system = HeatSystem(ops, bc, lam, heat_source=4.0)
    t0 = time.perf_counter()
    res = integrate(system, _initial, end=steps * DT, steps=steps)
    total = time.perf_counter() - t0
    rep = res.report
    its = rep.nonlinear_iterations / rep.steps
    # the parts of one iteration, alone, at the final state
    u_all = system.column_map(res.t).extend(res.u)
    lam_all, lam_prime = 1.0 + 2.0 * u_all, np.full(p.n, 2.0)
    d = ops.dissipation(lam_all)
    jac = ops.dissipation_jacobian(lam_prime, u_all)
    cmap = system.column_map(res.t)
    plan = FoldPlan(d, cmap)
    stage = plan.matrix()
    a = 1.5 / DT
    t_d = median_time(lambda: ops.dissipation(lam_all, out=d), repeat)
    t_j = median_time(lambda: ops.dissipation_jacobian(lam_prime, u_all, out=jac), repeat)
    t_fold = median_time(lambda: plan.fold(d.data, plus=jac.data, scale=-1.0, diagonal=a,
                                           out=stage), repeat)
    holder = {}

    def fresh():
        holder["ops"] = Operators.from_particles(p, delta=delta)
        holder["d"] = holder["ops"].dissipation(lam_all)

    t_fresh = median_time(fresh, max(3, repeat // 2))
    fresh_ops, fresh_d = holder["ops"], holder["d"]
    t_fresh_j = median_time(lambda: fresh_ops.dissipation_jacobian(lam_prime, u_all), repeat)
    t_sparse_fold = median_time(lambda: (-cmap.fold(fresh_d + jac)).tocsr(), repeat)
    t_setup = median_time(lambda: AMGSolver(stage.copy()), max(3, repeat // 2))
    ours = t_d + t_j + t_fold
    refill_in_run = (rep.seconds["dissipation"] + rep.seconds["dissipation_jacobian"]
                     + rep.seconds["fold"]) / rep.steps
    fresh_update = t_fresh + t_fresh_j + t_sparse_fold
    step = total / rep.steps
    step_fresh = step + its * (fresh_update - ours)
    step_setups = step - rep.seconds["setup"] / rep.steps + its * t_setup
    return {
        "cells": cells, "unknowns": ops.n_targets, "nnz": int(d.nnz), "steps": rep.steps,
        "newton_per_step": its, "krylov_per_solve": rep.linear_iterations /
        max(rep.nonlinear_iterations, 1), "setups": rep.solver["setups"],
        "reuses": rep.solver["reuses"], "step": step,
        "step_refill": refill_in_run,
        "ratio_update_in_run": its * fresh_update / refill_in_run,
        "step_setup": rep.seconds["setup"] / rep.steps,
        "step_solve": rep.seconds["solve"] / rep.steps,
        "t_refill": t_d, "t_jacobian": t_j, "t_fold": t_fold, "t_fresh": t_fresh,
        "t_fresh_update": fresh_update, "t_sparse_fold": t_sparse_fold, "t_setup": t_setup,
        "ratio_assembly": t_fresh / t_d, "ratio_update": fresh_update / ours,
        "step_fresh": step_fresh, "ratio_step": step_fresh / step,
        "step_setups": step_setups, "ratio_reuse": step_setups / step,
        "ratio_literal": its * t_fresh / step,
    }


def run(preset: str = "small", *, cells=None, steps: int = STEPS, repeat: int = 7,
        progress=None) -> list[dict]:
    """One row per lattice size (see the module docstring for the columns).

    Parameters
    ----------
    preset : {"small", "full"}
    cells : list of int, optional
        Override the preset's sizes.
    steps : int, optional
    repeat : int, optional
        Repetitions of each timed part.
    progress : callable, optional

    Returns
    -------
    list of dict
    """
    rows = []
    for n in cells or SIZES[preset]:
        if progress:
            progress(f"transient: r-z {n} cells per unit length")
        rows.append(_one(n, steps, repeat))
    return rows


#: (key, header, format) of the tables.
COLUMNS = {
    "step": [("cells", "cells/unit", ""), ("unknowns", "unknowns", ","), ("nnz", "nnz", ","),
             ("newton_per_step", "Newton/step", ".1f"),
             ("krylov_per_solve", "Krylov/solve", ".1f"), ("setups", "AMG set-ups", ""),
             ("reuses", "reuses", ""), ("step", "step [s]", ".4f"),
             ("step_refill", "refills+folds", ".4f"), ("step_setup", "set-ups", ".4f"),
             ("step_solve", "solves", ".4f")],
    "iteration": [("cells", "cells/unit", ""), ("t_refill", "D refill [s]", ".4f"),
                  ("t_jacobian", "J refill [s]", ".4f"), ("t_fold", "fold [s]", ".4f"),
                  ("t_fresh", "fresh assembly [s]", ".4f"),
                  ("t_sparse_fold", "sparse-product fold [s]", ".4f"),
                  ("t_setup", "AMG set-up [s]", ".4f"),
                  ("ratio_assembly", "fresh / D refill", ".1f"),
                  ("ratio_update", "fresh update / in place", ".1f"),
                  ("ratio_update_in_run", "fresh update / in place (in the run)", ".1f")],
    "ratios": [("cells", "cells/unit", ""), ("step", "step [s]", ".4f"),
               ("step_fresh", "step, fresh assembly [s]", ".4f"),
               ("ratio_step", "ratio", ".2f"),
               ("step_setups", "step, set-up per iteration [s]", ".4f"),
               ("ratio_reuse", "ratio", ".2f"),
               ("ratio_literal", "Newton/step x fresh assembly / step", ".2f")],
}


def markdown(rows) -> str:
    """The three tables of a run, with the environment."""
    env = environment()
    head = ", ".join(f"{k} {v}" for k, v in env.items())
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    return "\n\n".join([f"Environment: {head}; OPENBLAS_NUM_THREADS {blas}.",
                        "A step and its parts (per step, from the report):",
                        markdown_table(rows, COLUMNS["step"]),
                        "One Newton iteration's matrix update, each part alone (medians):",
                        markdown_table(rows, COLUMNS["iteration"]),
                        "Steps compared:", markdown_table(rows, COLUMNS["ratios"])])


def main(argv=None) -> int:
    """``python -m sparse_meshfree.bench.transient [--preset P] [--cells N ...]``."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--preset", default="full", choices=sorted(SIZES))
    ap.add_argument("--cells", type=int, nargs="+", help="override the preset's sizes")
    a = ap.parse_args(argv)
    print(markdown(run(a.preset, cells=a.cells)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
