"""``sparse-meshfree info``: what an operator set would be, before assembling it."""

from __future__ import annotations

import numpy as np

from .. import Operators, lattice
from ..kernels import KERNELS


def register(sub) -> None:
    """Add the ``info`` command."""
    p = sub.add_parser(
        "info", help="neighbour counts and sizes for a lattice",
        description="Run the neighbour search of the unit lattice [0, 1]^d with ghost layers "
                    "and print its sizes and pairs per row (no operator is assembled). Its "
                    "defaults (1D, h = 0.02, delta = 1.0) are the paper's Table 2 set-up; "
                    "`memory` defaults to a large 3D case.")
    p.add_argument("--dim", type=int, default=1, choices=[1, 2, 3],
                   help="number of coordinates d (default: 1)")
    p.add_argument("--coords", default="cartesian",
                   choices=["cartesian", "cylindrical", "spherical"],
                   help="coordinate system (default: cartesian)")
    p.add_argument("--h", type=float, default=0.02,
                   help="lattice spacing on [0, 1]^d (default: 0.02)")
    p.add_argument("--delta", type=float, default=1.0,
                   help="support scale factor, l = delta h (default: 1.0)")
    p.add_argument("--kernel", default="cubic_spline", choices=list(KERNELS),
                   help="smoothing kernel (default: cubic_spline)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the pattern statistics of a unit lattice with ghost layers."""
    ghosts = int(np.ceil(args.delta * 3))
    p = lattice([0.0] * args.dim, [1.0] * args.dim, args.h, ghost_layers=ghosts,
                coords=args.coords)
    ops = Operators.from_particles(p, delta=args.delta, kernel=args.kernel)
    pat = ops.pattern
    print(ops)
    print(f"pairs: {pat.nnz} ({pat.nnz / ops.n_targets:.1f} per row, "
          f"min {pat.counts.min()}, max {pat.counts.max()})")
    return 0
