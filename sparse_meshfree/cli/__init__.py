"""Command line: ``sparse-meshfree <command> ...``.

Each command is one module of this package exposing ``register(subparsers)``,
which adds its sub-parser and sets ``func`` (called with the parsed arguments,
returning an exit code). Modules are discovered, so a new command is one new
file here.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
import warnings

from .. import __version__
from ..memory import MemoryBudgetError
from ..solvers.base import ConvergenceError

__all__ = ["build_parser", "main", "sub_commands"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every discovered command."""
    parser = _Parser(
        prog="sparse-meshfree",
        description="Meshfree (SPH/RKPM) derivative operators as sparse matrices.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="log progress (-v: info, -vv: debug)")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    0 on success, 2 for an error (one line on stderr naming the argument, file or scene
    key), 130 when interrupted with Ctrl-C (one line; no partial files left).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (one line, status 2), --help (status 0)
        return int(exc.code or 0)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        print(f"sparse-meshfree: error: a command is required: "
              f"{', '.join(sorted(sub_commands(parser)))} (see sparse-meshfree --help)",
              file=sys.stderr)
        return 2
    prefix = f"sparse-meshfree {args.command}"

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        print(f"{prefix}: warning: {' '.join(str(message).split())}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = one_line_warning
        try:
            return int(args.func(args) or 0)
        except KeyboardInterrupt:
            # every writer goes through files.atomic_write / StagedFiles, which removed
            # its temporary files on the way up: nothing partial is left behind
            end_bar = "\n" if sys.stderr.isatty() else ""  # below a progress bar, if any
            print(f"{end_bar}{prefix}: interrupted (Ctrl-C); no partial files were left",
                  file=sys.stderr)
            return 130
        except (ValueError, TypeError, OSError, MemoryError, ConvergenceError) as exc:
            # bad input, unreadable or unwritable files, sizes beyond memory: one line
            lines = str(exc).strip().splitlines() or [type(exc).__name__]
            # MemoryBudgetError says what was needed and what is available itself
            what = "out of memory: " if isinstance(exc, MemoryError) \
                and not isinstance(exc, MemoryBudgetError) else ""
            print(f"{prefix}: error: {what}{lines[0]}", file=sys.stderr)
            if len(lines) > 1:
                logging.getLogger(__name__).info("%s", "\n".join(lines[1:]))
            return 2


def sub_commands(parser: argparse.ArgumentParser) -> list[str]:
    """Names of the parser's commands."""
    for action in parser._subparsers._group_actions:
        if isinstance(action, argparse._SubParsersAction):
            return list(action.choices)
    return []  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
