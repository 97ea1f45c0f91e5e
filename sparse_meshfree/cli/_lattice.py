"""The options of the commands that describe a unit lattice (``info``, ``memory``)."""

from __future__ import annotations

from ..coordinates import COORDINATE_SYSTEMS
from ..kernels import KERNELS


def add_lattice_options(p, *, dim: int, h: float, delta: float, coords: bool) -> None:
    """``--dim``, (``--coords``), ``--h``, ``--delta``, ``--kernel`` with these defaults."""
    p.add_argument("--dim", type=int, default=dim, choices=[1, 2, 3],
                   help=f"number of coordinates d (default: {dim})")
    if coords:
        p.add_argument("--coords", default="cartesian", choices=list(COORDINATE_SYSTEMS),
                       help="coordinate system (default: cartesian)")
    p.add_argument("--h", type=float, default=h,
                   help=f"lattice spacing on [0, 1]^d (default: {h:g})")
    p.add_argument("--delta", type=float, default=delta,
                   help=f"support scale factor, l = delta h (default: {delta:g})")
    p.add_argument("--kernel", default="cubic_spline", choices=list(KERNELS),
                   help="smoothing kernel (default: cubic_spline)")
