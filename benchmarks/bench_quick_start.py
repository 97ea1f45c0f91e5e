"""The README's quick start as a newcomer meets it: its Python blocks, on an empty cache.

Each round runs the README's ```python blocks, in order, in one fresh interpreter with an
empty ``NUMBA_CACHE_DIR`` (everything they call is compiled), then again with the cache
it filled, and prints both wall times. ``--against DIR`` runs the same code (this
checkout's README) with another checkout's package at the same moment, each on its own
empty cache, and prints this checkout's time over the other's: on a shared machine that
is steadier than two runs minutes apart.

Run:  python benchmarks/bench_quick_start.py [--repeat 3] [--against DIR]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_blocks(readme: Path = ROOT / "README.md") -> list[str]:
    """The README's ```python blocks, in order (``tests/test_first_hour.py`` runs them)."""
    return re.findall(r"^```python\n(.*?)^```", readme.read_text(), flags=re.S | re.M)


def readme_code(readme: Path = ROOT / "README.md") -> str:
    """The README's ```python blocks, joined in order."""
    blocks = readme_blocks(readme)
    if not blocks:
        raise SystemExit(f"{readme} has no ```python block")
    return "\n".join(blocks)


def _start(code: str, root: Path, cache: str, cwd: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=cache,
               OPENBLAS_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-c", code], cwd=cwd, env=env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _timed(runs) -> list[float]:
    """Each run's wall time from now to its own end (a thread waits on each)."""
    t0 = time.perf_counter()

    def wait(run):
        err = run.communicate()[1]
        return time.perf_counter() - t0, run.returncode, err

    with ThreadPoolExecutor(len(runs)) as pool:
        done = list(pool.map(wait, runs))
    for _, code, err in done:
        if code:
            raise SystemExit(f"the quick start failed:\n{err[-2000:]}")
    return [t for t, _, _ in done]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--against", type=Path, help="root of another checkout, run beside this")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be at least 1, got {args.repeat}")
    roots = [ROOT]
    if args.against is not None:
        if not (args.against / "sparse_meshfree" / "__init__.py").is_file():
            ap.error(f"--against: {args.against} is not the root of a checkout of this "
                     "repository (no sparse_meshfree/__init__.py)")
        roots.append(args.against.resolve())
    code = readme_code()
    first = [[] for _ in roots]
    later = [[] for _ in roots]
    for k in range(args.repeat):
        with tempfile.TemporaryDirectory(prefix="sm-quick-start-") as tmp:
            caches = [tempfile.mkdtemp(dir=tmp) for _ in roots]
            # the first runs at the same moment; the later runs one after the other, so
            # that only the loading of each is timed
            times = _timed([_start(code, root, cache, tmp)
                            for root, cache in zip(roots, caches, strict=True)])
            for j, t in enumerate(times):
                first[j].append(t)
            for j, (root, cache) in enumerate(zip(roots, caches, strict=True)):
                later[j].append(_timed([_start(code, root, cache, tmp)])[0])
        line = ", ".join(f"{r.name}: empty cache {first[j][-1]:.1f} s, filled {later[j][-1]:.1f} s"
                         for j, r in enumerate(roots))
        print(f"round {k + 1}/{args.repeat}: {line}", file=sys.stderr, flush=True)
    print("| checkout | empty cache [s] (median) | filled cache [s] (median) |\n|---|---|---|")
    for j, r in enumerate(roots):
        print(f"| {r} | {statistics.median(first[j]):.1f} | {statistics.median(later[j]):.1f} |")
    if len(roots) == 2:
        ratios = [a / b for a, b in zip(first[0], first[1], strict=True)]
        print(f"\nempty cache, this / other per round: {', '.join(f'{x:.2f}' for x in ratios)}"
              f" (median {statistics.median(ratios):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
