"""``sparse-meshfree memory``: nonzeros and bytes per operator, before assembling anything."""

from __future__ import annotations

import numpy as np

from .. import Operators, lattice
from ..kernels import get_kernel
from ..registry import OPERATOR_NAMES


def register(sub) -> None:
    """Add the ``memory`` command."""
    p = sub.add_parser("memory", help="memory estimate of a lattice's operators (no assembly)")
    p.add_argument("--dim", type=int, default=3, choices=[1, 2, 3])
    p.add_argument("--h", type=float, default=0.01, help="lattice spacing on [0, 1]^d")
    p.add_argument("--delta", type=float, default=1.5)
    p.add_argument("--kernel", default="cubic_spline")
    p.add_argument("--dtype", default="float64", choices=["float64", "float32"])
    # no choices= here: argparse checks the value of an empty nargs="*" positional against
    # the choices as a whole, so every call without operators failed; estimate_memory
    # rejects unknown names itself
    p.add_argument("operators", nargs="*", metavar="OPERATOR",
                   help=f"any of {', '.join(OPERATOR_NAMES)} (default: laplacian)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the estimate table of a unit lattice with full-support ghost layers."""
    ghosts = int(np.ceil(get_kernel(args.kernel).radius * args.delta))
    p = lattice([0.0] * args.dim, [1.0] * args.dim, args.h, ghost_layers=ghosts)
    ops = Operators.from_particles(p, delta=args.delta, kernel=args.kernel,
                                   dtype=np.dtype(args.dtype))
    print(ops)
    print(ops.estimate_memory(*(args.operators or ["laplacian"])))
    return 0
