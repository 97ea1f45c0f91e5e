"""``sparse-meshfree info``: what an operator set would be, before assembling it."""

from __future__ import annotations

import numpy as np

from .. import Operators, lattice
from ._lattice import add_lattice_options, resolve_lattice_options


def register(sub) -> None:
    """Add the ``info`` command."""
    p = sub.add_parser(
        "info", help="neighbour counts and sizes for a lattice",
        description="Run the neighbour search of the unit lattice [0, 1]^d with ghost layers "
                    "and print its sizes and pairs per row (no operator is assembled). Its "
                    "defaults (1D, h = 0.02, delta = 1.0, correction 0) are the paper's "
                    "Table 2 set-up; `memory` defaults to a large 3D case. The higher "
                    "corrections (2-4) default to their recommended delta, so more "
                    "neighbours a row.")
    add_lattice_options(p, dim=1, h=0.02, delta=1.0, coords=True)
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the pattern statistics of a unit lattice with ghost layers."""
    correction, delta = resolve_lattice_options(args)
    ghosts = int(np.ceil(delta * 3))
    p = lattice([0.0] * args.dim, [1.0] * args.dim, args.h, ghost_layers=ghosts,
                coords=args.coords)
    ops = Operators.from_particles(p, delta=delta, kernel=args.kernel, correction=correction)
    pat = ops.pattern
    print(ops)
    print(f"pairs: {pat.nnz} ({pat.nnz / ops.n_targets:.1f} per row, "
          f"min {pat.counts.min()}, max {pat.counts.max()})")
    return 0
