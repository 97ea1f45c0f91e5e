"""``sparse-meshfree memory``: nonzeros and bytes per operator, before assembling anything.

With ``--scene FILE`` it prints instead the estimate of a scene's whole run per level
(:func:`~sparse_meshfree.scenes.runner.scene_memory`: operators, the problem's matrices and
solver hierarchy, records, outputs), the figure ``run`` checks before it starts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import Operators, lattice
from ..kernels import get_kernel
from ..memory import USABLE_FRACTION, available_memory, format_bytes
from ..registry import OPERATOR_NAMES
from ._lattice import add_lattice_options, resolve_lattice_options


def register(sub) -> None:
    """Add the ``memory`` command."""
    p = sub.add_parser(
        "memory", help="memory estimate of a lattice's operators (no assembly)",
        description="Nonzeros and bytes of the neighbour pattern and of each operator of the "
                    "unit lattice [0, 1]^d with full-support ghost layers, counted before "
                    "anything is assembled, beside the memory the machine has available. "
                    "Its defaults (3D, h = 0.01, delta = 1.5, correction 0) are a large 3D "
                    "case; `info` defaults to a small 1D one. The higher corrections (2-4) "
                    "default to their recommended delta and need more workspace a row.")
    add_lattice_options(p, dim=3, h=0.01, delta=1.5, coords=False)
    p.add_argument("--dtype", default="float64", choices=["float64", "float32"],
                   help="matrix entries (default: float64)")
    # no choices= here: argparse checks the value of an empty nargs="*" positional against
    # the choices as a whole, so every call without operators failed; estimate_memory
    # rejects unknown names itself
    p.add_argument("operators", nargs="*", metavar="OPERATOR",
                   help=f"any of {', '.join(OPERATOR_NAMES)} (default: laplacian)")
    p.add_argument("--scene", type=Path, default=None, metavar="FILE",
                   help="estimate the whole run of this scene (every level, or those of "
                        "--h) instead of a unit lattice (default: none, the lattice)")
    p.set_defaults(func=run, h=None)  # None: 0.01 for the lattice, the scene's own levels


def _fits(total: int, avail) -> str:
    if avail is None:
        return ""
    fits = "fits" if total <= USABLE_FRACTION * avail[0] else "does NOT fit"
    return (f"available: {format_bytes(avail[0])} ({avail[1]}): the estimate {fits} (at most "
            f"{USABLE_FRACTION:.0%} of it is used)")


def _scene(args) -> int:
    """The whole-run estimate of each level of a scene."""
    from ..scenes.runner import scene_memory
    from ..scenes.schema import load_scene

    scene = load_scene(args.scene)
    levels = scene.h if args.h is None else [args.h]
    avail = available_memory()
    items = ("base", "particle_data", "operators", "problem", "records", "outputs")
    print(f"{'h':<12}{'particles':>12}{'pairs':>14}" + "".join(f"{k:>15}" for k in items)
          + f"{'total':>12}")
    worst = 0
    for h in levels:
        est = scene_memory(scene, h)
        worst = max(worst, est["total"])
        print(f"{h:<12g}{est['particles']:>12,}{est['pairs']:>14,}"
              + "".join(f"{format_bytes(est[k]):>15}" for k in items)
              + f"{format_bytes(est['total']):>12}")
    if avail is not None:
        print(_fits(worst, avail))
    return 0


def run(args) -> int:
    """Print the estimate table of a unit lattice with full-support ghost layers."""
    if args.scene is not None:
        return _scene(args)
    args.h = 0.01 if args.h is None else args.h
    correction, delta = resolve_lattice_options(args)
    ghosts = int(np.ceil(get_kernel(args.kernel).radius * delta))
    p = lattice([0.0] * args.dim, [1.0] * args.dim, args.h, ghost_layers=ghosts)
    ops = Operators.from_particles(p, delta=delta, kernel=args.kernel,
                                   dtype=np.dtype(args.dtype), correction=correction)
    print(ops)
    est = ops.estimate_memory(*(args.operators or ["laplacian"]))
    print(est)
    avail = available_memory()
    if avail is not None:
        print(_fits(est.total, avail))
    return 0
