"""``sparse-meshfree reproduce``: the paper's Tables 2, 4 and 6 and the report."""

from __future__ import annotations

import shlex
from pathlib import Path

from ..paper.comparison import compare, text_table
from ..paper.report import checks, write_report
from ..paper.reproduction import reproduce
from ..paper.tables import TABLES
from ._progress import ProgressBar


def register(sub) -> None:
    """Add the ``reproduce`` command."""
    p = sub.add_parser(
        "reproduce", help="the paper's Tables 2, 4 and 6 and docs/verification.md",
        description="Run every study behind the paper's Tables 2 (1D), 4 (2D) and 6 (3D), "
                    "print the tables beside the printed values, and write the report "
                    "(verification.md and figures/) into --out. The default runs the 3D "
                    "table at h = 0.02 and 0.0125 (minutes on 2 cores); --full runs every "
                    "level (h = 0.008 at delta = 2.5 is about 1e9 pairs; it takes a while but "
                    "the memory stays bounded by --max-pairs).")
    p.add_argument("--full", action="store_true", help="every 3D level (h = 0.01, 0.008 too)")
    p.add_argument("--out", type=Path, default=Path("docs"),
                   help="directory of verification.md and figures/ (default: docs)")
    p.add_argument("--max-pairs", type=int, default=1 << 22,
                   help="neighbour pairs per assembly block (bounds memory, ~170 B per pair)")
    p.add_argument("--dims", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3],
                   help="tables to run: 1 (Table 2), 2 (Table 4), 3 (Table 6); default all")
    p.add_argument("--no-variants", action="store_true",
                   help="skip the investigation's variants (the report then lacks that evidence)")
    p.add_argument("--no-report", action="store_true", help="print the tables only")
    p.set_defaults(func=run)


def _options(args) -> str:
    """The non-default options, as they would be typed."""
    opts = ["--full"] if args.full else []
    if args.out != Path("docs"):
        opts += ["--out", str(args.out)]
    if args.max_pairs != 1 << 22:
        opts += ["--max-pairs", str(args.max_pairs)]
    if sorted(set(args.dims)) != [1, 2, 3]:
        opts += ["--dims", *map(str, sorted(set(args.dims)))]
    if args.no_variants:
        opts.append("--no-variants")
    return (" " + shlex.join(opts)) if opts else ""


def run(args) -> int:
    """Run the reproduction, print the tables and checks, write the report."""
    bars: dict[str, ProgressBar] = {}

    def progress(label, done, total):
        if label not in bars:
            bars[label] = ProgressBar(f"{label:<34}")
        bars[label].update(done, total)
        if done >= total:
            bars.pop(label).close()

    rep = reproduce(full=args.full, variants=not args.no_variants, max_pairs=args.max_pairs,
                    dims=args.dims, progress=progress)
    for dim, table in TABLES.items():
        for st in rep.main(dim):
            label = st.coords if dim < 3 else f"δ = {st.delta:g}"
            print(text_table(compare(st, table), table,
                             f"\nTable {table.number} ({dim}D, {label})"))
    print()
    for c in checks(rep):
        status = "not run" if c.passed is None else ("pass" if c.passed else "FAIL")
        print(f"[{status}] {c.name}: {c.measured!r} (target <= {c.target:g}; {c.detail})")
    for s in rep.skipped:
        est = "?" if s.seconds is None else f"~{s.seconds:.0f} s"
        print(f"skipped: 3D delta={s.delta:g} h={s.h:g} ({s.pairs:.2e} pairs, {est}): "
              f"{s.reason}")
    print(f"total {rep.seconds:.0f} s, peak RSS {rep.peak_memory_mib:.0f} MiB")
    if not args.no_report:
        command = "sparse-meshfree reproduce" + _options(args)
        path = write_report(rep, args.out, command=command)
        print(f"wrote {path}")
    return 0
