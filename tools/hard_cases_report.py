"""The figures of docs/hard-cases.md: near-coincident pairs, the axis, scale, indefinite solves.

Each table compares the library with its guard and with the guard switched off (the
behaviour before issue 8), by setting the module constant to a value that disables it:
``pairs.COINCIDENCE_TOLERANCE = 1e-140`` (only exact coincidences are special) and
``coordinates.AXIS_TOLERANCE = 0`` (only ``r = 0`` is on the axis).

Run:  python tools/hard_cases_report.py     (about 10 s, 0.2 GB; the axis cases are those of
      tests/test_hard_cases.py, from sparse_meshfree.paper.analytic)
      python tools/hard_cases_report.py --refusals   (issue 24: what each refusal costs and
      what checking a saved-operator file costs against assembling it; about 30 s, 0.6 GB)
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import warnings

import numpy as np
from scipy import sparse

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import sparse_meshfree as sm
from sparse_meshfree import coordinates, pairs
from sparse_meshfree.paper.analytic import axis_lattice, regular_axis_fields
from sparse_meshfree.solvers import AMGSolver, direct_solve

logging.disable(logging.WARNING)


@contextlib.contextmanager
def guard(module, name, off):
    """Temporarily switch a guard constant off (``off=True``)."""
    old = getattr(module, name)
    if off:
        setattr(module, name, {"COINCIDENCE_TOLERANCE": 1e-140, "AXIS_TOLERANCE": 0.0}[name])
    try:
        yield
    finally:
        setattr(module, name, old)


def near_coincident():
    """Dirichlet Poisson on a 30 %-jittered 2D lattice with 20 particles duplicated at s l."""
    h = 1 / 32
    p = sm.lattice([0, 0], [1, 1], h, ghost_layers=4)
    rng = np.random.default_rng(3)
    base = np.array(p.points) + rng.uniform(-0.3 * h, 0.3 * h, p.points.shape)
    inside = np.array(p.interior)
    print("## Near-coincident pairs (paper's scheme, 2D, h = 1/32, delta = 1.5)\n")
    print("| separation / l | guard | max entry / median | diagonal sign | AMG iterations "
          "| mean solution error |")
    print("|---|---|---|---|---|---|")
    for s in (None, 1e-12, 1e-6, 1e-3, 1e-2, 3e-2, 0.1):
        for off in (True, False) if s is not None else (False,):
            rng = np.random.default_rng(5)
            count = 0 if s is None else 20
            pick = rng.choice(np.flatnonzero(inside), count, replace=False)
            step = rng.normal(size=(count, 2))
            step *= (s or 0.0) * 1.5 * h / np.maximum(np.linalg.norm(step, axis=1), 1e-300)[:, None]
            pts = np.vstack([base, base[pick] + step])
            ins = np.r_[inside, np.ones(count, bool)]
            u = np.sin(np.pi * pts[:, 0]) * np.sin(2 * np.pi * pts[:, 1])
            with guard(pairs, "COINCIDENCE_TOLERANCE", off):
                lap = sm.Operators(pts, h * h, h=h, delta=1.5, targets=ins).laplacian()
            t, g = np.flatnonzero(ins), np.flatnonzero(~ins)
            a = sparse.csr_array(-lap[:, t])
            b = 5 * np.pi**2 * u[t] + lap[:, g] @ u[g]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                solver = AMGSolver(a)
                _, rep = solver.solve(b, tol=1e-8, maxiter=200)
            x, _ = direct_solve(a, b)
            ratio = np.abs(a.data).max() / np.median(np.abs(a.data))
            label = "no duplicates" if s is None else f"{s:g}"
            print(f"| {label} | {'off' if off else 'on'} | {ratio:.3g} | "
                  f"{solver.properties.diagonal_sign:+d} | "
                  f"{rep.iterations}{'' if rep.converged else ' (not converged)'} | "
                  f"{np.abs(x - u[t]).mean():.3e} |")


def axis():
    """Errors at the target nearest the axis, r = s h, for regular fields."""
    h = 0.05
    print("\n## Targets at and next to the axis (h = 0.05, delta = 1.5, vertex-centred in r)\n")
    print("f = cos 3r cos 2z, V = (sin 3r, 0); max |error| at the target at r = s h, and "
          "the largest matrix entry\n")
    print("| system | mirrors | s | correction | guard | divergence error | Laplacian error "
          "| max entry |")
    print("|---|---|---|---|---|---|---|---|")
    for coords, dim in (("spherical", 1), ("cylindrical", 2)):
        k = {"cylindrical": 1, "spherical": 2}[coords]
        for mirrors in (True, False):
            for s in (0.0, 1e-12, 1e-4, 0.1, 0.5):
                for corr, off in ((0, True), (0, False), (1, False)):
                    if off and s == 0.0:
                        continue
                    pts, inside = axis_lattice(dim, h, s * h, mirrors, 1.5)
                    with guard(coordinates, "AXIS_TOLERANCE", off):
                        ops = sm.Operators(pts, h**dim, h=h, delta=1.5, coords=coords,
                                           targets=inside, correction=corr)
                        mats = ops.assemble("divergence", "laplacian")
                    f, lap, v, div = regular_axis_fields(pts, k)
                    t = ops.targets
                    near = pts[t, 0] == pts[t, 0].min()
                    ed = np.abs(mats["divergence"] @ v.T.ravel() - div[t])[near].max()
                    el = np.abs(mats["laplacian"] @ f - lap[t])[near].max()
                    mx = max(np.abs(m.data).max() for m in mats.values())
                    print(f"| {coords} {dim}D | {'yes' if mirrors else 'no'} | {s:g} | {corr} | "
                          f"{'off' if off else 'on'} | {ed:.3g} | {el:.3g} | {mx:.3g} |")


def scale():
    """Relative errors of the same jittered problem at length scales 1e-8, 1, 1e8."""
    print("\n## Scale (20 %-jittered 2D lattice with ghosts, Voronoi volumes, h0 = 1/16)\n")
    print("| coords | correction | scale | gradient rel. error | Laplacian rel. error |")
    print("|---|---|---|---|---|")
    for coords in ("cartesian", "cylindrical"):
        for corr in (0, 1):
            for sc in (1e-8, 1.0, 1e8):
                h0 = 1 / 16
                p = sm.lattice([0.0, 0.0], [1.0, 1.0], h0, ghost_layers=4, coords=coords)
                pts0 = np.array(p.points) + np.random.default_rng(0).uniform(
                    -0.2 * h0, 0.2 * h0, p.points.shape)
                if coords != "cartesian":
                    pts0[p.interior, 0] = np.abs(pts0[p.interior, 0])
                ops = sm.Operators(pts0 * sc, None, h=h0 * sc, delta=1.5, coords=coords,
                                   targets=p.interior, correction=corr)
                x, y = pts0.T
                f = np.cos(2 * x) * np.cos(3 * y)
                gx = -2 * np.sin(2 * x) * np.cos(3 * y)
                lap = -13 * f + (gx / x if coords != "cartesian" else 0)
                t = p.interior
                g = sm.split_components(ops.gradient() @ f, 2)[:, 0] * sc
                lp = ops.laplacian() @ f * sc**2
                print(f"| {coords} | {corr} | {sc:g} | "
                      f"{np.abs(g - gx[t]).mean() / np.abs(gx[t]).max():.10e} | "
                      f"{np.abs(lp - lap[t]).mean() / np.abs(lap[t]).max():.10e} |")


def indefinite():
    """-Lap - c I on a 2D Dirichlet lattice: CG breakdown, GMRES continuation, direct check."""
    p = sm.lattice([0, 0], [1, 1], 1 / 32, ghost_layers=3)
    cmap = sm.BoundaryConditions(p).dirichlet(0.0).column_map()
    a, b = cmap.reduce(-sm.Operators.from_particles(p, delta=1.52).laplacian(),
                       np.ones(int(p.interior.sum())))
    lam = np.sort(sparse.linalg.eigsh(sparse.csc_array(a), k=2, sigma=0.0,
                                      return_eigenvectors=False))
    print("\n## Indefinite solves: -Lap - c I, 2D Dirichlet lattice h = 1/32, "
          f"smallest eigenvalues of -Lap {lam[0]:.4g}, {lam[1]:.4g}\n")
    print("| c | method chosen | converged | iterations | difference from SuperLU |")
    print("|---|---|---|---|---|")
    for c in (0.0, 25.0, 50.0, 100.0, 300.0):
        m = sparse.csr_array(a - c * sparse.eye_array(a.shape[0]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x, rep = AMGSolver(m).solve(b, tol=1e-8, maxiter=200)
        xd, _ = direct_solve(m, b)
        print(f"| {c:g} | {rep.method} | {rep.converged} | {rep.iterations} | "
              f"{np.linalg.norm(x - xd) / np.linalg.norm(xd):.1e} |")


def _timed(fn):
    """``(seconds, the one-line error or None)`` of ``fn()``, stderr captured."""
    import io
    import time

    err = io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fn()
        message = None
    except (ValueError, MemoryError) as exc:
        message = str(exc)
    seconds = time.perf_counter() - t0
    lines = [ln for ln in err.getvalue().splitlines() if "error:" in ln]
    return seconds, message or (lines[-1] if lines else None)


def saved_file_checks():
    """What checking a saved file against the particles costs, beside assembling it."""
    import functools
    import itertools
    import json
    import tempfile
    import time

    from sparse_meshfree.neighbours import find_neighbours
    from sparse_meshfree.scenes import storage

    print("\n## Loading saved operators: checks against the particles (2D, delta = 1.5, "
          "Laplacian + gradient)\n")
    print("| cloud | correction | N | pairs | assemble | search anew | check each pair's "
          "distance instead | load with every check | tampered file refused |")
    print("|---|---|---|---|---|---|---|---|---|")
    clouds = (("lattice", sm.lattice([0, 0], [1, 1], 1 / 400, ghost_layers=4)),
              ("30 % jittered", sm.jittered_lattice([0, 0], [1, 1], 1 / 400, 0.3, seed=0,
                                                    ghost_layers=4)))
    for (name, p), corr in itertools.product(clouds, (0, 3)):
        delta = 1.5 if corr == 0 else 1.75
        sm.Operators.from_particles(p, delta=delta, correction=corr).assemble(
            "laplacian", "gradient")  # compile / warm
        ops = sm.Operators.from_particles(p, delta=delta, correction=corr)
        t0 = time.perf_counter()
        mats = ops.assemble("laplacian", "gradient")
        t_asm = time.perf_counter() - t0
        t0 = time.perf_counter()
        find_neighbours(p.points, ops.targets, ops.support_radius, spacing=ops.h)
        t_search = time.perf_counter() - t0
        lap = mats["laplacian"]
        t0 = time.perf_counter()  # the alternative: every stored pair within the support
        rows = np.repeat(np.arange(ops.n_targets), np.diff(lap.indptr))
        d2 = ((p.points[lap.indices] - p.points[ops.targets[rows]]) ** 2).sum(axis=1)
        assert (d2 < ops.support_radius**2).all()
        t_pairs = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            path = storage.save_operators(ops, f"{tmp}/o.npz", names=["laplacian", "gradient"])
            fresh = sm.Operators.from_particles(p, delta=delta, correction=corr)
            t0 = time.perf_counter()
            storage.load_operators(fresh, path)
            t_load = time.perf_counter() - t0
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
            arrays["laplacian.data"] = 2 * arrays["laplacian.data"]
            meta = json.loads(str(arrays["fingerprint"]))
            meta["matrices"]["laplacian"] = storage.matrix_digest(
                *(arrays[f"laplacian.{k}"] for k in ("data", "indices", "indptr", "shape")))
            arrays["fingerprint"] = np.array(json.dumps(meta))
            np.savez(path, **arrays)
            other = sm.Operators.from_particles(p, delta=delta, correction=corr)
            t_bad, _ = _timed(functools.partial(storage.load_operators, other, path))
        print(f"| {name} | {corr} | {p.n} | {ops.pattern.nnz} | {t_asm:.2f} s | "
              f"{t_search:.2f} s | {t_pairs:.2f} s (and no count of missing pairs) | "
              f"{t_load:.2f} s | {t_bad:.2f} s |")


def refusals():
    """Each impossible or hostile request of issue 24, and how long its refusal takes."""
    import pathlib
    import tempfile

    from sparse_meshfree import memory
    from sparse_meshfree.cli import main as cli

    root = pathlib.Path(__file__).resolve().parents[1]
    tmp = pathlib.Path(tempfile.mkdtemp())
    meminfo = tmp / "meminfo"  # the machine of the issue: 24 GB, 22.8 GiB available
    meminfo.write_text("MemTotal: 24683768 kB\nMemAvailable: 23907000 kB\n")
    memory.MEMINFO, memory.CGROUP_FILES = meminfo, ()
    heat = (root / "tests" / "test_trust.py").read_text().split('HEAT = """')[1].split('"""')[0]

    def scene(text, name):
        path = tmp / f"{name}.toml"
        path.write_text(text)
        return str(path)

    def run(text, name, *extra):
        code = cli(["run", scene(text, name), "--out", str(tmp / f"out-{name}"), "--no-plots",
                    *extra])
        assert code == 2, code

    foreign = tmp / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("keep")
    (foreign / "summary.json").write_text('{"scene": "x", "files": ["thesis.tex", "../d.csv"]}')
    pts = np.random.default_rng(0).uniform(0, 1, (45000, 2))
    p = sm.lattice([0.0], [1.0], 0.02, ghost_layers=3)
    lam = np.ones(p.n)
    lam[7] = -1e-3
    cloud = sm.jittered_lattice([0, 0], [1, 1], 1 / 30, 0.2, seed=1, ghost_layers=3)
    cases = [
        ("`lattice([0], [1], h=1e-9)`", lambda: sm.lattice([0], [1], h=1e-9)),
        ("`memory --dim 1 --h 1e-9`", lambda: cli(["memory", "--dim", "1", "--h", "1e-9"])),
        ("45,000 points at delta = 3000 (2e9 pairs), no budget",
         lambda: sm.Operators(pts, 1 / 45000, h=1 / 212, delta=3000).laplacian()),
        ("poisson_2d scene at --h 0.0002", lambda: run(
            (root / "examples/scenes/poisson_2d.toml").read_text(), "big", "--h", "0.0002")),
        ("`run --out DIR`, DIR holding a foreign summary.json", lambda: cli(
            ["run", scene(heat, "heat"), "--out", str(foreign), "--no-plots"])),
        ("transient: steps = 1000000000, output_every = 1", lambda: run(
            heat.replace("steps = 4", "steps = 1000000000\noutput_every = 1"), "records")),
        ("transient: adaptive, rtol = atol = 1e-300", lambda: run(
            heat.replace("steps = 4", "adaptive = true\nrtol = 1e-300\natol = 1e-300"), "tol")),
        ("transient: conductivity -1 - u**2", lambda: run(
            heat.replace('"1 + u**2"', '"-1 - u**2"'), "neg")),
        ("transient: conductivity 0*u", lambda: run(heat.replace('"1 + u**2"', '"0*u"'),
                                                     "zero")),
        ("transient: steps = 0", lambda: run(heat.replace("steps = 4", "steps = 0"), "steps")),
        ("`dissipation(lam)`, one lam < 0",
         lambda: sm.Operators.from_particles(p, delta=1.0).dissipation(lam)),
        ("a cloud offset by 1e15", lambda: sm.Operators(
            np.array(cloud.points) + 1e15, 1 / 900, h=1 / 30, delta=1.5,
            targets=cloud.interior)),
    ]
    print("\n## Refusals (issue 24; available memory as on the machine of the issue, "
          "22.8 GiB)\n")
    print("| request | seconds | the one line |")
    print("|---|---|---|")
    for label, fn in cases:
        seconds, message = _timed(fn)
        text = (message or "").replace("|", "\\|")
        print(f"| {label} | {seconds:.2f} | {text[:160]}{'...' if len(text) > 160 else ''} |")
    assert (foreign / "thesis.tex").read_text() == "keep"


if __name__ == "__main__":
    if "--refusals" in sys.argv:
        refusals()
        saved_file_checks()
        raise SystemExit(0)
    near_coincident()
    axis()
    scale()
    indefinite()
