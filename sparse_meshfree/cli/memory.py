"""``sparse-meshfree memory``: nonzeros and bytes per operator, before assembling anything."""

from __future__ import annotations

import numpy as np

from .. import Operators, lattice
from ..kernels import get_kernel
from ..memory import available_memory, format_bytes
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
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the estimate table of a unit lattice with full-support ghost layers."""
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
        fits = "fits" if est.total <= avail[0] else "does NOT fit"
        print(f"available: {format_bytes(avail[0])} ({avail[1]}): the estimate {fits}")
    return 0
