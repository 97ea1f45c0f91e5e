"""This checkout's Laplacian against another checkout's, alternating in one process.

Timings of two processes minutes apart differ by 2-3x on this shared machine (other
virtual machines take its cores: ``vmstat``'s ``st`` column). This benchmark takes both
packages into one process instead: it copies the other checkout's ``sparse_meshfree/``
into a temporary folder under the name ``sm_other`` (every ``sparse_meshfree`` in its
sources renamed, so that the two do not share modules or compile caches: the copy's
compiled code is cached in ``sm_other/`` beside this package's cache), and times the
Laplacian of the 3D jittered cloud with each in turn, in ``--rounds`` rounds whose order
alternates: on a stored pattern (the row pass alone) and with the search (what
``Operators(...).laplacian()`` does, the search fused into the pass). The process keeps
freed memory (as ``bench_reused_memory.py``), so that the first touch of fresh memory,
which varies from call to call by 10x, stays out of both. It prints each round and the
median over the rounds of this / other, and whether the two give the same matrices.

Run:  python benchmarks/bench_side_by_side.py --checkout DIR [--cells 80] [--rounds 6]
"""

from __future__ import annotations

import argparse
import gc
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sparse_meshfree.bench._util import rerun_keeping_freed_memory  # noqa: E402

#: The other checkout's package name in this process.
OTHER = "sm_other"


def import_other(checkout: Path, folder: Path):
    """The package of ``checkout`` imported as :data:`OTHER` (copied into ``folder``)."""
    src = checkout / "sparse_meshfree"
    if not (src / "__init__.py").is_file():
        raise SystemExit(f"--checkout {checkout}: no sparse_meshfree/__init__.py there")
    dst = folder / OTHER
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    for path in dst.rglob("*.py"):
        path.write_text(path.read_text().replace("sparse_meshfree", OTHER))
    sys.path.insert(0, str(folder))
    return __import__(OTHER)


def measure(other, cells: int, rounds: int) -> dict:
    """Seconds per round of each package and call, and whether the matrices agree."""
    import numpy as np

    import sparse_meshfree as this
    from sparse_meshfree.bench._worker import _cloud

    pts, vol, h = _cloud(cells, 0.3)
    warm = _cloud(8, 0.3)
    packages = {"this": this, "other": other}
    for m in packages.values():  # compile or load both passes outside the timings
        m.Operators(*warm[:2], h=warm[2], delta=1.5, search="cells").laplacian()
        m.Operators(*warm[:2], h=warm[2], delta=1.5, search="cells",
                    pattern=m.Operators(*warm[:2], h=warm[2], delta=1.5,
                                        search="cells").pattern).laplacian()
    patterns = {k: m.Operators(pts, vol, h=h, delta=1.5).pattern for k, m in packages.items()}
    times = {(k, what): [] for k in packages for what in ("stored", "fused")}
    first = {}
    print(f"{len(pts):,} particles (3D, 30 % jitter, delta 1.5); seconds per call:")
    for rnd in range(rounds):
        order = list(packages) if rnd % 2 == 0 else list(packages)[::-1]
        line = []
        for k in order:
            m = packages[k]
            for what in ("stored", "fused"):
                gc.collect()
                pattern = {"pattern": patterns[k]} if what == "stored" else {}
                t = time.perf_counter()
                lap = m.Operators(pts, vol, h=h, delta=1.5, **pattern).laplacian()
                times[k, what].append(time.perf_counter() - t)
                line.append(f"{k} {what} {times[k, what][-1]:.3f}")
                if rnd == 0 and what == "fused":
                    first[k] = lap
                del lap
        print(f"round {rnd + 1}: " + ", ".join(line), flush=True)
    a, b = first["this"], first["other"]
    same = (np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
            and np.array_equal(a.data, b.data))
    return {"times": times, "same": same}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkout", type=Path, required=True,
                    help="the other checkout (a worktree of another commit)")
    ap.add_argument("--cells", type=int, default=80, help="particles per axis (80: 512k)")
    ap.add_argument("--rounds", type=int, default=6)
    args = ap.parse_args(argv)
    if args.cells < 8 or args.rounds < 1:
        ap.error(f"--cells must be >= 8 and --rounds >= 1, got {args.cells} and {args.rounds}")
    rc = rerun_keeping_freed_memory(__file__, ["--checkout", str(args.checkout.resolve()),
                                               "--cells", str(args.cells),
                                               "--rounds", str(args.rounds)])
    if rc is not None:
        return rc
    with tempfile.TemporaryDirectory() as folder:
        res = measure(import_other(args.checkout.resolve(), Path(folder)), args.cells,
                      args.rounds)
    t = res["times"]
    for what, label in (("stored", "Laplacian on a stored pattern"),
                        ("fused", "Laplacian with the search")):
        ratios = [x / y for x, y in zip(t["this", what], t["other", what], strict=True)]
        print(f"{label}, this / {args.checkout}: median {statistics.median(ratios):.2f} "
              f"(rounds {', '.join(f'{r:.2f}' for r in ratios)})")
    print(f"the same matrix: {res['same']}")
    return 0 if res["same"] else 1


if __name__ == "__main__":
    sys.exit(main())
