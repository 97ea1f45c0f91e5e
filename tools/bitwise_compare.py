"""Check that the assembled matrices are bit-for-bit those of another checkout.

Builds one set of inputs here (random clouds with random volumes, ghosted and jittered
lattices, in every coordinate system and dimension, and the paper's 2D lattices), then
assembles every operator from them with both source trees, each in its own interpreter,
for the corrections 0, None, 1 (both consistent Laplacians), 2, 3 and 4 and the three kernels, and
compares the CSR arrays byte for byte. Only the public API of 0.1.0 is used, so any
checkout since then can be the reference.

Run:  python tools/bitwise_compare.py /path/to/reference/checkout
      (e.g. a worktree of 65871b2: git worktree add /tmp/ref 65871b2)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

DUMP = r'''
import logging, sys, numpy as np
logging.disable(logging.WARNING)  # fallback rows of the sparse clouds are expected
sys.path.insert(0, sys.argv[1])
import sparse_meshfree as sm
from sparse_meshfree.correction import FirstOrder
inputs = np.load(sys.argv[2])
names = ["interpolation", "gradient", "curl", "divergence", "laplacian"]
corrections = {"0": 0, "None": None, "1ls": FirstOrder(laplacian="least_squares"),
               "1ren": FirstOrder(laplacian="renormalised"), "2": 2, "3": 3, "4": 4}
out = {}
for case in sorted({k.split("/")[0] for k in inputs.files}):
    g = {k.split("/")[1]: inputs[k] for k in inputs.files if k.split("/")[0] == case}
    coords, kernels = str(g["coords"]), str(g["kernels"]).split(",")
    for cname, corr in corrections.items():
        for kern in kernels:
            ops = sm.Operators(g["points"], g["volumes"], h=float(g["h"]),
                               delta=float(g["delta"]), coords=coords, targets=g["targets"],
                               correction=corr, kernel=kern)
            mats = ops.assemble(*[n for n in names if n != "curl" or g["points"].shape[1] > 1])
            mats["dissipation"] = ops.dissipation(g["lam"])
            for n, a in mats.items():
                for part in ("data", "indices", "indptr"):
                    out[f"{case}/{cname}/{kern}/{n}/{part}"] = getattr(a, part)
np.savez(sys.argv[3], **out)
'''

KERNELS = "cubic_spline,quintic_spline,wendland_c2"


def _case(out: dict, name: str, points, volumes, h, delta, coords, targets, kernels=KERNELS):
    n = len(points)
    for key, value in (("points", points), ("volumes", volumes), ("h", h), ("delta", delta),
                       ("coords", coords), ("targets", targets), ("kernels", kernels),
                       ("lam", np.linspace(1.0, 2.0, n))):
        out[f"{name}/{key}"] = np.asarray(value)


def inputs() -> dict[str, np.ndarray]:
    """Every input set, keyed ``case/array``."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import sparse_meshfree as sm

    out = {}
    rng = np.random.default_rng(2026)
    for coords, dims in (("cartesian", (1, 2, 3)), ("cylindrical", (1, 2)), ("spherical", (1,))):
        for d in dims:
            n = {1: 40, 2: 80, 3: 150}[d]
            h = n ** (-1.0 / d)
            pts = rng.uniform(0.0, 1.0, size=(n, d))
            if coords != "cartesian":
                pts[: n // 6, 0] *= -0.3  # ghosts beyond the axis (columns only)
                pts[n // 6, 0] = 0.0  # a target on the axis
            targets = np.flatnonzero(pts[:, 0] >= 0.0)
            _case(out, f"{coords}{d}d-cloud", pts, rng.uniform(0.5, 1.5, n) * h**d, h,
                  1.6 - 0.15 * d, coords, targets)
            p = sm.lattice([0.0] * d, [1.0] * d, 1 / {1: 10, 2: 8, 3: 4}[d], ghost_layers=3,
                           coords=coords)
            _case(out, f"{coords}{d}d-lattice", p.points, p.volumes, p.h, 1.3, coords,
                  np.flatnonzero(p.interior))
            j = sm.jittered_lattice([0.0] * d, [1.0] * d, p.h, 0.3, seed=d, coords=coords)
            _case(out, f"{coords}{d}d-jittered", j.points, j.volumes, j.h, 1.5, coords,
                  np.arange(j.n))
    for coords in ("cartesian", "cylindrical"):
        p = sm.lattice([0, 0], [1, 0.5], 0.01, ghost_layers=4, coords=coords)
        _case(out, f"paper2d-{coords}", p.points, p.volumes, 0.01, 1.5, coords,
              np.flatnonzero(p.interior), kernels="cubic_spline")
    return out


def dump(tree: Path, inputs_file: Path, target: Path) -> None:
    subprocess.run([sys.executable, "-c", DUMP, str(tree), str(inputs_file), str(target)],
                   check=True, cwd=tempfile.gettempdir())


def main(reference: str) -> int:
    here = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        src, a, b = (Path(tmp) / f for f in ("inputs.npz", "reference.npz", "here.npz"))
        np.savez(src, **inputs())
        dump(Path(reference).resolve(), src, a)
        dump(here, src, b)
        ra, rb = np.load(a), np.load(b)
        if set(ra.files) != set(rb.files):
            print("different sets of matrices:", sorted(set(ra.files) ^ set(rb.files))[:5])
            return 1
        bad = [k for k in ra.files
               if ra[k].dtype != rb[k].dtype or ra[k].tobytes() != rb[k].tobytes()]
        print(f"{len(ra.files)} arrays compared: " + ("bit-for-bit identical" if not bad else
                                                      f"{len(bad)} differ, e.g. {bad[:3]}"))
        groups: dict[str, list[str]] = {}
        for k in bad:  # case/correction/kernel/operator/part -> per case and correction
            case, corr, kern, op, part = k.split("/")
            groups.setdefault(f"{case} correction={corr}", []).append(f"{kern}/{op}/{part}")
        for name, items in sorted(groups.items()):
            ops = sorted({i.split("/")[1] for i in items})
            print(f"  {name}: {len(items)} arrays ({', '.join(ops)})")
        return 1 if bad else 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", help="path of the reference checkout (e.g. a worktree of "
                                      "65871b2)")
    sys.exit(main(ap.parse_args().reference))
