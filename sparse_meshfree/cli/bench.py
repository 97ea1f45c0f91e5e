"""``sparse-meshfree bench``: what the operators cost, and what accuracy costs.

Runs a small version of every benchmark (seconds) and prints the tables;
``--preset full`` runs the sizes of ``docs/performance.md`` (minutes, up to
1e6 particles and about 6 GiB), ``--write`` writes the report and its plots.
"""

from __future__ import annotations

import sys
import time

from ._progress import ProgressBar


def register(sub) -> None:
    """Add the ``bench`` command."""
    from ..bench.report import PRESETS, SECTIONS

    p = sub.add_parser(
        "bench", help="benchmarks: assembly, SpMV, dissipation, accuracy/cost",
        description="Time the neighbour search and assembly, the sparse products, the "
                    "new-lambda dissipation and the accuracy against cost (findiff as the "
                    "peer baseline when installed: pip install '.[bench]'), and print the "
                    "tables. The small preset takes about a minute; full is the sizes of "
                    "docs/performance.md (minutes, up to 1e6 particles and about 6 GiB). A "
                    "figure beyond its target is flagged.")
    p.add_argument("--preset", default="small", choices=PRESETS,
                   help="small: about a minute (default); full: the sizes of "
                        "docs/performance.md")
    p.add_argument("--only", nargs="+", choices=SECTIONS, metavar="SECTION",
                   help=f"run only these sections, from: {', '.join(SECTIONS)} (default: all)")
    p.add_argument("--write", metavar="PATH",
                   help="also write the markdown report there (plots in img/ beside it; "
                        "with --only, an existing report keeps its other sections; "
                        "default: print only)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the benchmarks, print the report."""
    from ..bench.report import run_all

    t0 = time.perf_counter()
    with ProgressBar("bench", unit="sections") as bar:

        def progress(message):
            bar.write(f"[{time.perf_counter() - t0:7.1f} s] {message}", file=sys.stderr)

        def on_section(done, total, name):
            bar.update(done, total, label=f"bench {name}")

        text = run_all(args.preset, only=args.only, write=args.write, progress=progress,
                       on_section=on_section)
    print(text)
    if args.write:
        print(f"wrote {args.write}", file=sys.stderr)
    return 0
