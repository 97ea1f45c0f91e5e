"""``sparse-meshfree reproduce``: the paper's Tables 2, 4 and 6 and the report."""

from __future__ import annotations

import shlex
from pathlib import Path

from ..paper.comparison import compare, text_table
from ..paper.evidence import REPRODUCED, table_verdicts
from ..paper.report import checks, write_report
from ..paper.reproduction import DEFAULT_3D_DELTAS, DEFAULT_3D_LEVEL_COUNT, reproduce
from ..paper.tables import TABLES
from ._progress import ProgressBar

#: Where the report goes by default (relative to the working directory; gitignored).
DEFAULT_OUT = Path("sparse-meshfree-output")

#: Where ``--docs`` writes (the committed report), and with ``--full``.
DOCS, DOCS_FULL = Path("docs"), Path("docs/full")

_PAIRS = 1 << 22


def register(sub) -> None:
    """Add the ``reproduce`` command."""
    p = sub.add_parser(
        "reproduce", help="the paper's Tables 2, 4 and 6 and their report (verification.md)",
        description="Run every study behind the paper's Tables 2 (1D), 4 (2D) and 6 (3D), "
                    "print each table beside the printed values as soon as it is computed, "
                    "then one summary (what matched, what did not, where the report explains "
                    "it), and write the report (verification.md and figures/) into --out. "
                    "The default runs Table 6 at its coarsest level (h = 0.02) at both of the "
                    f"paper's deltas ({' and '.join(f'{d:g}' for d in DEFAULT_3D_DELTAS)}), "
                    "to keep the run within two minutes on a loaded 2-core machine; "
                    "--3d-levels N runs N levels at both deltas (1: h = 0.02, as the default; "
                    "2: and 0.0125), "
                    "--full runs every level (h = "
                    "0.008 at delta = 2.5 is about 1e9 pairs; the memory stays bounded by "
                    "--max-pairs). Nothing in the repository is written unless --docs is "
                    "given.")
    p.add_argument("--full", action="store_true",
                   help="every Table 6 level (h = 0.02, 0.0125, 0.01, 0.008; ~15 min)")
    p.add_argument("--3d-levels", dest="levels_3d", type=int, default=None,
                   choices=[1, 2, 3, 4], metavar="N",
                   help="Table 6 levels to run at both deltas, coarse first: 1-4 (default: "
                        f"{DEFAULT_3D_LEVEL_COUNT}, h = 0.02 at delta = "
                        f"{' and '.join(f'{d:g}' for d in DEFAULT_3D_DELTAS)}; --full is 4)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, default=None, metavar="DIR",
                       help=f"directory of verification.md and figures/ (default: "
                            f"./{DEFAULT_OUT}, which .gitignore covers)")
    where.add_argument("--docs", action="store_true",
                       help=f"regenerate the committed report instead: {DOCS}/verification.md "
                            f"and {DOCS}/figures/ ({DOCS_FULL}/ with --full)")
    p.add_argument("--max-pairs", type=int, default=_PAIRS, metavar="N",
                   help="neighbour pairs per assembly block (bounds memory, ~170 B per pair; "
                        "default: %(default)s)")
    p.add_argument("--dims", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3],
                   help="tables to run: 1 (Table 2), 2 (Table 4), 3 (Table 6) "
                        "(default: 1 2 3)")
    p.add_argument("--no-variants", action="store_true",
                   help="skip the investigation's variants (the report then lacks that evidence)")
    p.add_argument("--no-report", action="store_true",
                   help="print the tables and the summary only; write nothing")
    p.set_defaults(func=run)


def _out_dir(args) -> Path:
    if args.docs:
        return DOCS_FULL if args.full else DOCS
    return DEFAULT_OUT if args.out is None else args.out


def _options(args) -> str:
    """The non-default options, as they would be typed."""
    opts = ["--full"] if args.full else []
    if args.levels_3d is not None and not args.full:
        opts += ["--3d-levels", str(args.levels_3d)]
    if args.docs:
        opts.append("--docs")
    elif args.out is not None:
        opts += ["--out", str(args.out)]
    if args.max_pairs != _PAIRS:
        opts += ["--max-pairs", str(args.max_pairs)]
    if sorted(set(args.dims)) != [1, 2, 3]:
        opts += ["--dims", *map(str, sorted(set(args.dims)))]
    if args.no_variants:
        opts.append("--no-variants")
    return (" " + shlex.join(opts)) if opts else ""


def _pct(x: float) -> str:
    return f"{100 * x:.2g} %" if x < 0.01 else f"{100 * x:.1f} %"


def summary_lines(rep, report_path: Path | None) -> list[str]:
    """The closing summary: per table what matched, what did not, and where the report
    explains it; then the checks.

    Parameters
    ----------
    rep : Reproduction
    report_path : Path or None
        The report written (None: not written).

    Returns
    -------
    list of str
    """
    where = "the report" if report_path is None else str(report_path)
    lines = ["", "Summary (paper/ours = printed error over ours; matched: every level run within "
             f"{100 * REPRODUCED:g} % of the print)"]
    for v in table_verdicts(rep):
        lines.append(f"  {v.title}")
        if v.matched:
            worst = max(x for _, x in v.matched)
            lines.append(f"    matched:     {', '.join(n for n, _ in v.matched)} "
                         f"(within {_pct(worst)})")
        if v.near:
            lines.append("    near:        " + ", ".join(f"{n} (within {_pct(x)})"
                                                       for n, x in v.near))
        if v.unmatched:
            lines.append("    not matched: " + ", ".join(f"{n} (paper/ours {lo:.3f} to {hi:.3f})"
                                                       for n, lo, hi in v.unmatched))
            lines.append(f"                 why: {v.explanation.replace('verification.md', where)}")
        if v.ours_only:
            lines.append(f"    ours only:   {', '.join(v.ours_only)} (the paper prints no such "
                         f"row)")
    results = checks(rep)
    counts = {k: sum(1 for c in results if c.passed is k) for k in (True, False, None)}
    lines += ["", f"Checks: {counts[True]} passed, {counts[False]} failed, {counts[None]} not run"]
    for c in results:
        if c.passed is None:
            lines.append(f"  [not run] {c.name} (its tables were not run: --dims)")
            continue
        status = "pass" if c.passed else "FAIL"
        lines.append(f"  [{status}] {c.name}: {c.format(c.measured)} (target <= "
                     f"{c.format(c.target)}; {c.detail})")
    if 3 in rep.dims and not rep.full and not any(st.delta == 2.5 for st in rep.main(3)):
        lines.append("  skipped: Table 6 at delta = 2.5 (not in the default run: "
                     "--3d-levels 1 runs it at h = 0.02)")
    for s in rep.skipped:
        est = "?" if s.seconds is None else f"~{s.seconds:.0f} s"
        lines.append(f"  skipped: 3D delta={s.delta:g} h={s.h:g} ({s.pairs:.2e} pairs, {est}): "
                     f"{s.reason}")
    return lines


def run(args) -> int:
    """Run the reproduction, printing each table when done, then the summary and report."""
    out_dir = _out_dir(args)
    with ProgressBar("reproduce", unit="pairs") as bar:

        def progress(label, done, total):
            bar.update(done, total, label=f"reproduce {label}")

        def on_study(run_, study):
            if not run_.main:
                return
            table = TABLES[run_.dim]
            label = study.coords if run_.dim < 3 else f"δ = {study.delta:g}"
            bar.write(text_table(compare(study, table), table,
                                 f"\nTable {table.number} ({run_.dim}D, {label})"))

        rep = reproduce(full=args.full, variants=not args.no_variants, max_pairs=args.max_pairs,
                        dims=args.dims, levels_3d=args.levels_3d, progress=progress,
                        on_study=on_study)
    path = None
    if not args.no_report:
        command = "sparse-meshfree reproduce" + _options(args)
        path = write_report(rep, out_dir, command=command,
                            full_link=args.docs and not args.full)
    for line in summary_lines(rep, path):
        print(line)
    print(f"\ntotal {rep.seconds:.0f} s, peak RSS {rep.peak_memory_mib:.0f} MiB"
          + (f"; wrote {path} and {path.parent / 'figures'}/" if path else ""))
    return 0
