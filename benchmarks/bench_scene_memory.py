"""A scene's memory estimate against the peak resident memory of its run.

Each case runs in a fresh process (``run_scene`` without plots, results written to a
temporary directory) and reports its peak resident set (``ru_maxrss``) beside
``scenes.runner.scene_memory``'s estimate of the whole run, which is what
``check_scene_memory`` compares with the available memory before a scene starts.

Run:  SPARSE_MESHFREE_THREADS=1 python benchmarks/bench_scene_memory.py [--quick]
      (about 4 min, 6 GB at most; --quick: the two smallest cases of each scene, 40 s)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: (scene file, h of the single level run)
CASES = [
    ("examples/scenes/poisson_2d.toml", h) for h in (1 / 128, 1 / 512, 1 / 2048)
] + [
    ("examples/scenes/heat_steady.toml", h) for h in (1 / 64, 1 / 256, 1 / 1024)
] + [
    ("examples/scenes/transient_heat.toml", h) for h in (1 / 64, 1 / 256, 1 / 512)
]

_CHILD = """
import json, resource, sys
from sparse_meshfree.scenes.runner import run_scene, scene_memory
from sparse_meshfree.scenes.schema import load_scene
scene = load_scene(sys.argv[1])
h = float(sys.argv[2])
est = scene_memory(scene, h)
run_scene(scene, h=h, out_dir=sys.argv[3], plots=False)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"estimate": est["total"], "items": est, "peak": peak}))
"""


def measure(scene: str, h: float) -> dict:
    """Estimate and peak resident bytes of one scene run at one h (a fresh process)."""
    env = {**os.environ, "PYTHONPATH": ROOT}
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.run([sys.executable, "-c", _CHILD, os.path.join(ROOT, scene),
                               repr(h), out], capture_output=True, text=True, env=env,
                              check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the two smallest cases of each scene")
    a = ap.parse_args()
    cases = CASES
    if a.quick:
        seen: dict = {}
        cases = [c for c in CASES if seen.setdefault(c[0], []).append(c) or len(seen[c[0]]) <= 2]
    print("| scene | h | particles | estimate | measured peak RSS | estimate / peak |")
    print("|---|---|---|---|---|---|")
    for scene, h in cases:
        got = measure(scene, h)
        est, peak = got["estimate"], got["peak"]
        print(f"| {os.path.basename(scene)} | 1/{round(1 / h)} | {got['items']['particles']:,} "
              f"| {est / 2**20:.0f} MiB | {peak / 2**20:.0f} MiB | {est / peak:.2f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
