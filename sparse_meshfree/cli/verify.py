"""``sparse-meshfree verify``: a matrix-based convergence test against the paper's table."""

from __future__ import annotations

import json
from pathlib import Path

from ..files import atomic_write
from ..paper.comparison import compare, text_table
from ..paper.figures import plot_contours, plot_convergence, plot_profiles
from ..paper.problems import paper_problem
from ..paper.tables import get_table
from ..paper.verification import run_study
from ._progress import ProgressBar

GHOSTS = ("paper", "exact", "mirror")


def register(sub) -> None:
    """Add the ``verify`` command."""
    p = sub.add_parser(
        "verify", help="errors and orders of every operator against the paper's table",
        description="Assemble the operators on the paper's lattices, apply them to its test "
                    "functions (Eqs. 39-53) and compare the error norms (Eq. 36) and the "
                    "order p-hat (Eq. 38 between the two finest levels) with Table 2 (1D), "
                    "4 (2D) or 6 (3D).")
    p.add_argument("--dim", type=int, default=1, choices=[1, 2, 3],
                   help="which table: 1 (Table 2), 2 (Table 4), 3 (Table 6) (default: 1)")
    p.add_argument("--coords", default="cartesian",
                   choices=["cartesian", "cylindrical", "spherical"],
                   help="coordinate system (default: cartesian; the paper has cartesian, "
                        "cylindrical, spherical in 1D, cartesian and cylindrical in 2D, "
                        "cartesian in 3D)")
    p.add_argument("--delta", type=float, default=None,
                   help="support scale factor, l = delta h (default: the paper's: 1.0 in 1D, "
                        "1.5 in 2D, 2.0 in 3D)")
    p.add_argument("--h", type=float, nargs="+", default=None, metavar="H",
                   help="spacings, coarse to fine (default: the paper's levels)")
    p.add_argument("--ghosts", choices=GHOSTS, default="paper",
                   help="values of the ghosts beyond xi_1 = 0: the paper's set-up (mirror in "
                        "1D and radial systems), exact values, or mirror values (default: "
                        "paper)")
    p.add_argument("--max-pairs", type=int, default=1 << 22, metavar="N",
                   help="neighbour pairs per assembly block (bounds memory, ~170 B per pair; "
                        "default: %(default)s)")
    p.add_argument("--json", type=Path, default=None, metavar="PATH",
                   help='write {operator: {"h", "error", "relative_error", "order", "p_hat", '
                        '...}} (default: not written)')
    p.add_argument("--plots", type=Path, default=None, metavar="DIR",
                   help="write the error-vs-h figure and profiles (1D) or contours (2D) "
                        "(default: no figures)")
    p.set_defaults(func=run)


def mirror_for(table, coords: str, ghosts: str) -> bool:
    """Whether ghosts beyond ``xi_1 = 0`` carry mirror values."""
    if ghosts == "paper":
        return table.mirror_axis.get(coords, coords != "cartesian")
    return ghosts == "mirror"


def run(args) -> int:
    """Run the study, print the comparison, write JSON and figures."""
    table = get_table(args.dim)
    problem = paper_problem(args.dim)
    delta = table.deltas[0] if args.delta is None else args.delta
    hs = list(table.h) if args.h is None else args.h
    mirror = mirror_for(table, args.coords, args.ghosts)
    keep = {0} if args.plots is not None and args.dim < 3 else set()
    bars = {}

    def progress(i, done, total):
        if i not in bars:  # made at the level's start (done = 0): the true elapsed time
            bars[i] = ProgressBar(f"h = {hs[i]:<8g}", total, unit="rows")
        bars[i].update(done, total)
        if done >= total:
            bars.pop(i).close()

    try:
        study = run_study(problem, hs, delta, coords=args.coords, mirror_axis=mirror,
                          max_pairs=args.max_pairs, keep_samples=keep, progress=progress)
    finally:
        for bar in bars.values():
            bar.__exit__(KeyboardInterrupt, None, None)
    title = (f"Table {table.number} ({args.dim}D, {args.coords}, δ = {delta:g}, ghosts beyond "
             f"xi_1 = 0: {'mirror' if mirror else 'exact'} values)")
    print(text_table(compare(study, table), table, title))
    for lv in study.levels:
        print(f"  h = {lv.h:g}: M = {lv.n_targets}, {lv.n_pairs} pairs, {lv.blocks} blocks, "
              f"{lv.seconds:.1f} s")
    if args.json is not None:
        with atomic_write(args.json, "w") as fh:
            json.dump(study.to_json(), fh, indent=1)
        print(f"wrote {args.json}")
    if args.plots is not None:
        stem = f"{args.dim}d_{args.coords}_delta{delta:g}"
        written = [plot_convergence([study], args.plots / f"convergence_{stem}.png",
                                    table=table)]
        if args.dim == 1:
            written.append(plot_profiles(study, args.plots / f"profiles_{stem}.png"))
        elif args.dim == 2:
            written.append(plot_contours(study, args.plots / f"contours_{stem}.png",
                                         problem=problem))
        for path in written:
            print(f"wrote {path}")
    return 0
