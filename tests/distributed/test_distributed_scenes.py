"""Scenes under MPI: the distributed run gives the serial run's summary and outputs."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from _mpi_helpers import verdict

from sparse_meshfree.scenes.distributed import run_scene_distributed
from sparse_meshfree.scenes.runner import run_scene
from sparse_meshfree.scenes.schema import load_scene


def _scene(name: str, coords: str, extra: str = "") -> str:
    """The head of a two-level 2D scene on [0, 1] x [0, 0.5]."""
    return (f'name = "{name}"\n[domain]\ncoords = "{coords}"\nlower = [0.0, 0.0]\n'
            f'upper = [1.0, 0.5]\n[discretisation]\nh = [0.0625, 0.03125]\n'
            f'delta = 1.5217376244\n{extra}')


SCENES = {
    "outputs-and-heat-rz": _scene("heat_rz_small", "cylindrical") + '''
[fields]
lam = "1 + r**2/2 + sin(2*pi*z)/4"
f = "cos(r) * exp(z)"
v = ["r**2", "r*z"]
[[outputs]]
operator = "gradient"
field = "f"
exact = ["-sin(r) * exp(z)", "cos(r) * exp(z)"]
[[outputs]]
operator = "divergence"
field = "v"
exact = "3*r + r"
[[outputs]]
operator = "dissipation"
field = "f"
lam = "lam"
[[outputs]]
operator = "interpolation"
field = "f"
exact = "cos(r) * exp(z)"
[problem]
type = "heat"
conductivity = "lam"
heat_source = "1 + r**2"
exact = "cos(r)"
[problem.solver]
tol = 1e-12
maxiter = 400
''',
    "poisson-2d-consistent": _scene("poisson_small", "cartesian", "correction = 1\n") + '''
[fields]
f = "x**2 * y"
[[outputs]]
operator = "laplacian"
field = "f"
exact = "2*y"
[problem]
type = "poisson"
source = "40*pi**2 * cos(2*pi*x) * sin(6*pi*y)"
exact = "cos(2*pi*x) * sin(6*pi*y)"
[problem.solver]
tol = 1e-12
method = "petsc-hypre"
''',
}


def _errors(summary: dict) -> dict:
    """Every error of a summary, by level and name."""
    out = {}
    for k, lv in enumerate(summary["levels"]):
        for name, o in lv["outputs"].items():
            out[(k, name)] = o["error"]
        if "problem" in lv:
            out[(k, "solution")] = lv["problem"]["error"]
            out[(k, "max_error")] = lv["problem"]["max_error"]
    return out


def _same_errors(got: dict, want: dict, tol: float = 1e-10) -> str | None:
    eg, ew = _errors(got), _errors(want)
    if eg.keys() != ew.keys():
        return f"different entries: {sorted(eg)} vs {sorted(ew)}"
    for key, w in ew.items():
        g = eg[key]
        if (g is None) != (w is None) or (w is not None and abs(g - w) > tol):
            return f"{key}: distributed {g!r}, serial {w!r}"
    for a, b in zip(got["levels"], want["levels"], strict=True):
        if (a["n_particles"], a["n_targets"]) != (b["n_particles"], b["n_targets"]) or \
                {k: v["nnz"] for k, v in a["operators"].items()} != \
                {k: v["nnz"] for k, v in b["operators"].items()}:
            return f"sizes differ at h = {a['h']}"
    return None


@pytest.mark.parametrize("name", sorted(SCENES))
def test_distributed_scene_gives_the_serial_summary(comm, tmp_path_factory, name):
    tmp = tmp_path_factory.mktemp("scene", numbered=True) if comm.rank == 0 else None
    tmp = comm.bcast(None if tmp is None else str(tmp))
    if comm.rank == 0:
        with open(os.path.join(tmp, "scene.toml"), "w") as fh:
            fh.write(SCENES[name])
    comm.barrier()
    scene = load_scene(os.path.join(tmp, "scene.toml"))
    got = run_scene_distributed(scene, comm=comm, out_dir=os.path.join(tmp, "d"), plots=False)

    def check():
        want = run_scene(scene, out_dir=os.path.join(tmp, "s"), plots=False)
        msg = _same_errors(got.summary(), want.summary())
        if msg:
            return msg
        a = np.load(os.path.join(tmp, "d", "results.npz"))
        b = np.load(os.path.join(tmp, "s", "results.npz"))
        if a.files != b.files:
            return f"results.npz holds {a.files}, serial {b.files}"
        for key in a.files:
            scale = max(float(np.abs(b[key]).max()), 1.0)
            tol = 1e-9 if "solution" in key and "exact" not in key else 1e-12
            if a[key].shape != b[key].shape or np.abs(a[key] - b[key]).max() > tol * scale:
                return f"results.npz[{key!r}] differs"
        return None

    verdict(comm, check)


def test_mpiexec_run_reproduces_the_serial_summary(comm, tmp_path):
    """``mpiexec -n 2 sparse-meshfree run`` against the serial command (from one rank)."""
    if comm.size > 1 or shutil.which("mpiexec") is None:
        pytest.skip("launches its own mpiexec -n 2: run from a single process")
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENES["outputs-and-heat-rz"])
    # the settings of tools/mpi.sh, without the variables of the job this test runs in
    keep = ("OMPI_ALLOW_RUN_AS_ROOT", "OMPI_MCA_btl", "OMPI_MCA_mpi_yield_when_idle")
    env = {k: v for k, v in os.environ.items()
           if k.startswith(keep) or not k.startswith(("OMPI_", "PMIX", "PMI_", "OPAL_", "ORTE_"))}
    base = [sys.executable, "-m", "sparse_meshfree", "run", str(scene), "--no-plots"]
    serial = subprocess.run([*base, "--out", str(tmp_path / "s"), "--summary-json",
                             str(tmp_path / "s.json")], env=env, capture_output=True,
                            text=True, timeout=300)
    assert serial.returncode == 0, serial.stderr
    dist = subprocess.run(["mpiexec", "--oversubscribe", "-n", "2", *base, "--out",
                           str(tmp_path / "d"), "--summary-json", str(tmp_path / "d.json")],
                          env=env, capture_output=True, text=True, timeout=300)
    assert dist.returncode == 0, dist.stderr
    assert "distributed: 2 MPI ranks" in dist.stdout
    got = json.loads((tmp_path / "d.json").read_text())
    want = json.loads((tmp_path / "s.json").read_text())
    msg = _same_errors(got, want)
    assert msg is None, msg
