"""The options of the commands that describe a unit lattice (``info``, ``memory``)."""

from __future__ import annotations

from ..coordinates import COORDINATE_SYSTEMS
from ..correction import CORRECTIONS, HighOrder
from ..kernels import KERNELS

#: ``--correction`` values: the orders of :data:`~sparse_meshfree.correction.CORRECTIONS`
#: as typed, ``none`` for the raw kernel.
CORRECTION_CHOICES = {"none": None, **{str(k): k for k in CORRECTIONS if k is not None}}

#: The orders whose delta defaults to their recommended one.
HIGH = tuple(k for k in CORRECTIONS if k is not None and issubclass(CORRECTIONS[k], HighOrder))


def add_lattice_options(p, *, dim: int, h: float, delta: float, coords: bool) -> None:
    """``--dim``, (``--coords``), ``--h``, ``--delta``, ``--kernel``, ``--correction``.

    ``--delta`` defaults to ``delta`` for corrections none, 0 and 1 and to
    :meth:`~sparse_meshfree.correction.HighOrder.recommended_delta` for 2, 3 and 4
    (:func:`resolve_lattice_options` fills it in).
    """
    p.add_argument("--dim", type=int, default=dim, choices=[1, 2, 3],
                   help=f"number of coordinates d (default: {dim})")
    if coords:
        p.add_argument("--coords", default="cartesian", choices=list(COORDINATE_SYSTEMS),
                       help="coordinate system (default: cartesian)")
    p.add_argument("--h", type=float, default=h,
                   help=f"lattice spacing on [0, 1]^d (default: {h:g})")
    p.add_argument("--delta", type=float, default=None,
                   help=f"support scale factor, l = delta h (default: {delta:g} for "
                        "corrections none, 0 and 1; for 2, 3 and 4 the order's recommended "
                        "delta, HighOrder.recommended_delta: "
                        + ", ".join(f"{CORRECTIONS[k].recommended_delta(2):g}" for k in HIGH)
                        + " in 2D)")
    p.add_argument("--kernel", default="cubic_spline", choices=list(KERNELS),
                   help="smoothing kernel (default: cubic_spline)")
    p.add_argument("--correction", default="0", choices=list(CORRECTION_CHOICES),
                   help="kernel correction: none (raw kernel), 0 (Shepard, the paper's), "
                        "1 (first order), 2, 3, 4 (polynomial reproduction of that degree; "
                        "more neighbours and more memory per row) (default: 0)")
    p.set_defaults(default_delta=delta)


def resolve_lattice_options(args):
    """The correction (an order or None) and delta of the parsed lattice options.

    Returns
    -------
    correction : int or None
    delta : float
    """
    correction = CORRECTION_CHOICES[args.correction]
    if args.delta is not None:
        return correction, args.delta
    if issubclass(CORRECTIONS[correction], HighOrder):
        return correction, CORRECTIONS[correction].recommended_delta(args.dim)
    return correction, args.default_delta
