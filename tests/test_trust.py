"""What is read and written can be trusted (issues 15 and 24).

Saved operators are validated in full before use; scene paths stay inside the scene's
directory; every file is written atomically and an interrupted writer leaves the previous
file; Ctrl-C is one line and exit status 130; solves whose result is wrong or not finite
say so; a request beyond the machine's memory is refused before it starts.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path

import numpy as np
import pyamg
import pytest
from _cache_jobs import run_job
from cases import SCENE_1D
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree import files, memory
from sparse_meshfree._compiled import cache
from sparse_meshfree._compiled.cache import ANNOUNCEMENT
from sparse_meshfree.cli import main
from sparse_meshfree.jit import stopwatch
from sparse_meshfree.memory import MemoryBudgetError
from sparse_meshfree.scenes import output as scene_output
from sparse_meshfree.scenes import storage
from sparse_meshfree.scenes.runner import run_scene, scene_memory
from sparse_meshfree.scenes.schema import SceneError, load_scene, parse_scene
from sparse_meshfree.scenes.storage import SavedOperatorError
from sparse_meshfree.solvers import ConvergenceError, ConvergenceWarning, direct_solve
from sparse_meshfree.solvers.base import SolveReport, require_finite

#: The one line a first compile writes to stderr (informational, not an error line).
COMPILING = ANNOUNCEMENT.split("(")[0]

ROOT = Path(__file__).resolve().parents[1]


# -- saved operators -----------------------------------------------------------------------
def _ops():
    p = sm.lattice([0.0], [1.0], 0.02, ghost_layers=3)
    return p, sm.Operators.from_particles(p, delta=1.0)


@pytest.fixture
def saved(tmp_path):
    """A valid saved Laplacian (and gradient) and a function that tampers with it."""
    _, ops = _ops()
    path = storage.save_operators(ops, tmp_path / "ops.npz", names=["laplacian", "gradient"])

    def tamper(change, redigest=True):
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        change(arrays)
        meta = json.loads(str(arrays["fingerprint"]))
        if redigest:  # a consistent digest: only the structural checks can catch it
            for name in ("laplacian", "gradient"):
                if f"{name}.data" in arrays and f"{name}.indptr" in arrays:
                    meta["matrices"][name] = storage.matrix_digest(
                        arrays[f"{name}.data"], arrays[f"{name}.indices"],
                        arrays[f"{name}.indptr"], arrays[f"{name}.shape"])
        arrays["fingerprint"] = np.array(json.dumps(meta))
        np.savez(path, **arrays)
        return path

    return path, tamper


def _set(key, fn):
    def change(a):
        a[key] = fn(a[key].copy())
    return change


def _pop(key):
    return lambda a: a.pop(key)


def _entry(k, value):
    def fn(x):
        x[k] = value
        return x
    return fn


def _swap_in_row(x):
    x[1], x[2] = x[2], x[1]  # row 0 of the 1D Laplacian holds three sorted columns
    return x


TAMPERED = {
    "index past the end": (_set("laplacian.indices", _entry(5, 56)), True,
                           r"'laplacian\.indices'\[5\] = 56 is outside the 56 columns"),
    "index 2^31-1": (_set("laplacian.indices", _entry(0, 2**31 - 1)), True,
                     r"is outside the 56 columns"),
    "negative index": (_set("laplacian.indices", _entry(3, -1)), True, r"= -1 is outside"),
    "indptr past nnz": (_set("laplacian.indptr", _entry(-1, 10**6)), True,
                        r"'laplacian\.indptr' must run from 0 to nnz = 150"),
    "indptr decreasing": (_set("laplacian.indptr", _entry(5, 0)), True,
                          r"'laplacian\.indptr' decreases at row"),
    "unsorted row": (_set("laplacian.indices", _swap_in_row), True,
                     r"not strictly increasing in row 0 \(not canonical CSR"),
    "NaN entry": (_set("laplacian.data", _entry(7, np.nan)), True,
                  r"'laplacian\.data' holds 1 non-finite entries \(first: entry 7"),
    "missing array": (_pop("laplacian.indptr"), False, r"array 'laplacian\.indptr' is missing"),
    "integer data": (_set("laplacian.data", lambda x: x.astype(np.int64)), True,
                     r"'laplacian\.data' must be a 1-D float64 array .* got dtype int64"),
    "complex data": (_set("laplacian.data", lambda x: x.astype(complex)), True,
                     r"got dtype complex128"),
    "float32 data": (_set("laplacian.data", lambda x: x.astype(np.float32)), True,
                     r"got dtype float32"),
    "wrong shape": (_set("laplacian.shape", lambda x: np.array([50, 57])), True,
                    r"'laplacian' has shape \(50, 57\); these operators need \(50, 56\)"),
    "float indices": (_set("laplacian.indices", lambda x: x.astype(float)), True,
                      r"'laplacian\.indices' must be a 1-D integer array"),
    "changed value": (_set("laplacian.data", lambda x: x * (1 + 1e-6)), False,
                      r"the arrays of 'laplacian' do not match the digest saved with them"),
    "changed index, same digest": (_set("gradient.indices", _swap_in_row), False,
                                   r"not strictly increasing|do not match the digest"),
    "unknown operator": (lambda a: a.update(names=np.array(["laplacian", "nosuch"])), False,
                         r"'names' must list distinct operators"),
}


@pytest.mark.parametrize("case", sorted(TAMPERED))
def test_tampered_saved_operators_are_one_line_errors(saved, case):
    path, tamper = saved
    change, redigest, match = TAMPERED[case]
    tamper(change, redigest)
    _, fresh = _ops()
    with pytest.raises(SavedOperatorError, match=match) as err:
        storage.load_operators(fresh, path)
    text = str(err.value)
    assert text.startswith(str(path)) and "\n" not in text
    assert fresh.assembled == ()  # nothing was loaded


def _drop_diagonals(rows):
    """Remove the diagonal entry of ``rows`` (target rows) of the saved Laplacian, leaving
    canonical CSR (the other entries shift down, indptr follows)."""
    def change(a):
        data, indices, indptr = (a[f"laplacian.{k}"] for k in ("data", "indices", "indptr"))
        _, ops = _ops()
        keep = np.ones(data.size, bool)
        for r in rows:
            cols = indices[indptr[r]:indptr[r + 1]]
            keep[indptr[r] + int(np.flatnonzero(cols == ops.targets[r])[0])] = False
        removed = np.cumsum(np.r_[0, ~keep])[indptr]
        a["laplacian.data"], a["laplacian.indices"] = data[keep], indices[keep]
        a["laplacian.indptr"] = indptr - removed
    return change


GEOMETRY_TAMPERED = {  # digests recomputed: only the checks against the particles catch them
    "every diagonal removed": (_drop_diagonals(range(50)),
                               r"'laplacian' row 0 \(target 3\) holds 2 entries where the "
                               r"particles give 3, and not its diagonal \(3\)"),
    "one diagonal removed": (_drop_diagonals([17]),
                             r"'laplacian' row 17 \(target 20\) holds 2 entries where the "
                             r"particles give 3, and not its diagonal"),
    "values doubled": (_set("laplacian.data", lambda x: 2 * x),
                       r"'laplacian' row \d+ \(target \d+\) differs from what the particles "
                       r"give: column \d+ holds .*, assembled .*values were changed"),
    "a diagonal changed": (_set("laplacian.data", _entry(40, 7.0)),
                           r"'laplacian' row 13 \(target 16\) sums to .*a Laplacian "
                           r"annihilates constants"),
    "gradient doubled": (_set("gradient.data", lambda x: 2 * x),
                         r"'gradient' row \d+ .* differs from what the particles give"),
}


@pytest.mark.parametrize("case", sorted(GEOMETRY_TAMPERED))
def test_saved_operators_checked_against_the_particles(saved, case):
    """Issue 24: a file edited and re-digested is refused (it used to load, then
    ``dissipation()`` segfaulted or its rows no longer summed to 0)."""
    path, tamper = saved
    change, match = GEOMETRY_TAMPERED[case]
    tamper(change)
    _, fresh = _ops()
    clock = stopwatch()  # the check's work: a pass it compiles on a cold cache is not timed
    with pytest.raises(SavedOperatorError, match=match) as err:
        storage.load_operators(fresh, path)
    assert clock() < 1.0
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)
    assert fresh.assembled == ()


@pytest.mark.parametrize("case", ["every diagonal removed", "values doubled"])
def test_tampered_cache_of_a_scene_run_is_reassembled(tmp_path, case, capsys):
    """The same through a scene's ``[cache]`` and the command line (it segfaulted, exit
    139): one warning line, the right answer, exit 0."""
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(CACHE_SCENE)
    first = run_scene(load_scene(scene_file), out_dir=False)
    with np.load(tmp_path / "ops.npz") as z:
        arrays = {k: z[k] for k in z.files}
    GEOMETRY_TAMPERED[case][0](arrays)
    meta = json.loads(str(arrays["fingerprint"]))
    meta["matrices"]["laplacian"] = storage.matrix_digest(
        *(arrays[f"laplacian.{k}"] for k in ("data", "indices", "indptr", "shape")))
    arrays["fingerprint"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "ops.npz", **arrays)
    with pytest.warns(UserWarning, match=r"cache\.file: .*ops\.npz: 'laplacian' row .*; "
                                         r"assembling anew"):
        again = run_scene(load_scene(scene_file), out_dir=False)
    assert again.loaded == () and again.levels[0].outputs["laplacian_f"]["error"] == \
        first.levels[0].outputs["laplacian_f"]["error"]


def test_adopted_matrix_without_diagonals_is_an_error_not_a_segfault():
    _, ops = _ops()
    lap = ops.laplacian().tocoo()
    keep = lap.col != ops.targets[lap.row]
    off = sparse.csr_array((lap.data[keep], (lap.row[keep], lap.col[keep])), shape=lap.shape)
    _, fresh = _ops()
    fresh.adopt({"laplacian": off})
    with pytest.raises(ValueError, match=r"the Laplacian's row 0 \(target 3\) has no "
                                         r"diagonal entry"):
        fresh.dissipation(1.0)


@pytest.mark.parametrize("content, match", [
    (b"PK\x03\x04garbage" * 10, r"not a readable saved-operator file"),
    (None, r"is a single \.npy array"),
    (b"", r"not a readable saved-operator file"),
])
def test_unreadable_saved_operators(tmp_path, content, match):
    path = tmp_path / "ops.npz"
    if content is None:
        with open(path, "wb") as fh:
            np.save(fh, np.ones(3))
    else:
        path.write_bytes(content)
    _, ops = _ops()
    with pytest.raises(SavedOperatorError, match=match):
        storage.load_operators(ops, path)


def test_no_fingerprint_is_not_a_saved_operator_file(tmp_path):
    np.savez(tmp_path / "x.npz", a=np.ones(3))
    _, ops = _ops()
    with pytest.raises(SavedOperatorError, match=r"x\.npz: not a saved-operator file \(it has "
                                                 r"no fingerprint\)"):
        storage.load_operators(ops, tmp_path / "x.npz")


def test_valid_file_loads_identical_matrices(saved):
    path, _ = saved
    _, ops = _ops()
    _, fresh = _ops()
    assert set(storage.load_operators(fresh, path)) == {"gradient", "laplacian"}
    for name in ("laplacian", "gradient"):
        a, b = ops.assemble(name)[name], fresh.assemble(name)[name]
        np.testing.assert_array_equal(a.toarray(), b.toarray())
        assert b.has_canonical_format and not b.indices.flags.writeable
    # an old-format file (no digests) is stale, not trusted: nothing loaded, no error
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["fingerprint"]))
    meta["format"] = 1
    meta.pop("matrices")
    arrays["fingerprint"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    _, other = _ops()
    assert storage.load_operators(other, path) == ()


CACHE_SCENE = SCENE_1D.replace("h = 0.1", "h = 0.02") + '[cache]\nfile = "ops.npz"\n'


def test_tampered_cache_warns_and_reassembles(tmp_path):
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(CACHE_SCENE)
    first = run_scene(load_scene(scene_file), out_dir=False)
    with np.load(tmp_path / "ops.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["laplacian.indices"] = arrays["laplacian.indices"].copy()
    arrays["laplacian.indices"][4] = 10**6
    np.savez(tmp_path / "ops.npz", **arrays)
    with pytest.warns(UserWarning, match=r"cache\.file: .*ops\.npz: 'laplacian\.indices'\[4\] = "
                                         r"1000000 is outside the 56 columns; assembling anew"):
        again = run_scene(load_scene(scene_file), out_dir=False)
    assert again.assembled == ("laplacian",) and again.loaded == ()
    assert again.levels[0].outputs["laplacian_f"]["error"] == \
        first.levels[0].outputs["laplacian_f"]["error"]
    # the reassembly replaced the bad cache with a valid one, which the next run loads
    third = run_scene(load_scene(scene_file), out_dir=False)
    assert third.loaded == ("laplacian",)


# -- paths -----------------------------------------------------------------------------------
BASE = 'name = "base"\n' + SCENE_1D


def _scene_file(directory, text=BASE, name="scene.toml"):
    path = Path(directory) / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("edit, match", [
    (('name = "base"', 'name = "../up"'), r"^name: '\.\./up' must be a plain file name"),
    (('name = "base"', 'name = "/tmp/x"'), r"^name: '/tmp/x' must be a plain file name"),
    (('name = "base"', 'name = ".."'), r"^name: '\.\.' must be a plain file name"),
    (('exact = "2"', 'exact = "2"\nname = "../../x"'),
     r"^outputs\[0\]\.name: '\.\./\.\./x' must be a plain file name"),
    (('exact = "2"', 'exact = "2"\nname = "summary"'),
     r"^outputs\[0\]\.name: 'summary' is taken by the files every run writes"),
    (("", '[output]\ndirectory = "/tmp/elsewhere"'),
     r"^output\.directory: '/tmp/elsewhere' is an absolute path; scene paths are relative to "
     r"the scene file's directory .*--allow-outside-paths"),
    (("", '[output]\ndirectory = "../out"'), r"^output\.directory: '\.\./out' leads to .*, "
                                             r"outside "),
    (("", '[output]\ndirectory = "a/../../out"'), r"^output\.directory: .* outside "),
    (("", '[cache]\nfile = "../ops.npz"'), r"^cache\.file: '\.\./ops\.npz' leads to"),
    (('f = "x**2"', 'f = {file = "../f.npz", key = "f"}'), r"^fields\.f\.file: '\.\./f\.npz'"),
    (("", '[particles]\nsource = "npz"\nfile = "/etc/points.npz"'),
     r"^particles\.file: '/etc/points\.npz' is an absolute path"),
])
def test_scene_paths_stay_inside(tmp_path, edit, match):
    old, new = edit
    text = BASE.replace(old, new) if old else BASE + "\n" + new + "\n"
    with pytest.raises(SceneError, match=match):
        load_scene(_scene_file(tmp_path, text))


def test_symlink_out_of_the_scene_directory_is_refused(tmp_path):
    inside, outside = tmp_path / "scene", tmp_path / "elsewhere"
    inside.mkdir()
    outside.mkdir()
    (inside / "out").symlink_to(outside)
    path = _scene_file(inside, BASE + '\n[output]\ndirectory = "out/run"\n')
    with pytest.raises(SceneError, match=r"output\.directory: 'out/run' leads to .*elsewhere"):
        load_scene(path)


def test_outside_paths_when_allowed(tmp_path, capsys):
    inside, outside = tmp_path / "scene", tmp_path / "elsewhere"
    inside.mkdir()
    path = _scene_file(inside, BASE + '\n[output]\ndirectory = "../elsewhere"\n')
    assert main(["run", str(path), "--no-plots"]) == 2
    assert "--allow-outside-paths" in capsys.readouterr().err
    assert main(["run", str(path), "--no-plots", "--allow-outside-paths"]) == 0
    assert (outside / "results.npz").exists()


def test_output_directory_is_relative_to_the_scene_file(tmp_path, monkeypatch):
    scene_dir, cwd = tmp_path / "scenes", tmp_path / "work"
    scene_dir.mkdir()
    cwd.mkdir()
    path = _scene_file(scene_dir, BASE + '\n[output]\ndirectory = "out"\nplots = false\n')
    monkeypatch.chdir(cwd)
    result = run_scene(load_scene(path))
    assert result.files[0] == scene_dir / "out" / "results.npz"
    assert (scene_dir / "out" / "summary.json").exists() and not list(cwd.iterdir())


def test_symlink_in_the_output_directory_is_not_followed(tmp_path):
    path = _scene_file(tmp_path, BASE + '\n[output]\ndirectory = "out"\nplots = false\n')
    run_scene(load_scene(path))
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    (tmp_path / "out" / "results.npz").unlink()
    (tmp_path / "out" / "results.npz").symlink_to(precious)  # planted in a results directory
    # not followed, and not replaced either: the manifest's digest is not the link's
    # (issue 24: only what the library wrote is replaced)
    with pytest.raises(SceneError, match=r"holds 'results\.npz', which is not the result of a "
                                         r"scene run \(its content is not what summary\.json "
                                         r"says this library wrote\)"):
        run_scene(load_scene(path))
    assert precious.read_text() == "keep me"
    assert (tmp_path / "out" / "results.npz").is_symlink()


def test_results_of_another_scene_are_replaced_not_mixed(tmp_path):
    out = tmp_path / "out"
    first = _scene_file(tmp_path, BASE.replace('exact = "2"', 'exact = "2"\nname = "lap"'),
                        "a.toml")
    second = _scene_file(tmp_path, BASE.replace('name = "base"', 'name = "other"'), "b.toml")
    run_scene(load_scene(first), out_dir=out, vtk=True)
    assert {"lap.png", "L0.vtu"} <= {p.name for p in out.iterdir()}
    said = []
    run_scene(load_scene(second), out_dir=out, progress=said.append)
    names = {p.name for p in out.iterdir()}
    assert "lap.png" not in names and "L0.vtu" not in names  # the first run's files are gone
    assert "laplacian_f.png" in names
    assert json.loads((out / "summary.json").read_text())["scene"] == "other"
    assert any("replacing the results of another scene, 'base'," in m for m in said), said
    assert any("removed 2 files of the previous run" in m for m in said), said


def test_foreign_files_in_the_output_directory_are_not_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.npz").write_text("not ours")
    with pytest.raises(SceneError, match=r"holds 'results\.npz', which is not the result of a "
                                         r"scene run"):
        run_scene(load_scene(_scene_file(tmp_path)), out_dir=out)
    assert (out / "results.npz").read_text() == "not ours"


# -- atomic writes -----------------------------------------------------------------------
def _no_temporaries(directory):
    return [p.name for p in Path(directory).rglob("*") if p.name.endswith(".tmp")]


def test_atomic_write_keeps_the_old_file_on_an_exception(tmp_path):
    target = tmp_path / "a.json"
    target.write_text("old")
    for exc in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(exc), files.atomic_write(target, "w") as fh:
            fh.write("partial")
            raise exc
        assert target.read_text() == "old" and not _no_temporaries(tmp_path)


def test_atomic_write_replaces_a_symlink_not_its_target(tmp_path):
    precious = tmp_path / "precious"
    precious.write_text("keep")
    link = tmp_path / "link"
    link.symlink_to(precious)
    with files.atomic_write(link, "w") as fh:
        fh.write("new")
    assert precious.read_text() == "keep" and link.read_text() == "new"
    assert not link.is_symlink() and oct(link.stat().st_mode & 0o777) != "0o600"


def test_staged_files_appear_together(tmp_path):
    with pytest.raises(KeyboardInterrupt), files.StagedFiles(tmp_path) as st:
        with st.open("a.txt", "w") as fh:
            fh.write("a")
        raise KeyboardInterrupt
    assert not list(tmp_path.iterdir())
    with files.StagedFiles(tmp_path, last="m.json") as st:
        for name in ("m.json", "b.txt"):
            with st.open(name, "w") as fh:
                fh.write(name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.txt", "m.json"]


def test_interrupted_results_leave_the_previous_ones(tmp_path, monkeypatch):
    """A run killed while writing (simulated by interrupting a plot) leaves the previous
    results.npz and summary.json as they were, and no temporary file."""
    path = _scene_file(tmp_path)
    out = tmp_path / "out"
    run_scene(load_scene(path), out_dir=out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(scene_output, "_plot_output", interrupted)
    scene = parse_scene(tomllib.loads(BASE.replace("h = 0.1", "h = 0.05")), base=tmp_path)
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, out_dir=out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not _no_temporaries(out)


def test_interrupted_cache_write_keeps_the_valid_cache(tmp_path, monkeypatch):
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(CACHE_SCENE)
    run_scene(load_scene(scene_file), out_dir=False)
    good = (tmp_path / "ops.npz").read_bytes()
    real = np.savez

    def savez_then_interrupt(file, **arrays):
        real(file, **arrays)
        raise KeyboardInterrupt

    monkeypatch.setattr(storage.np, "savez", savez_then_interrupt)
    changed = CACHE_SCENE.replace("delta = 1.0", "delta = 1.2")  # stale: assembled and saved
    scene_file.write_text(changed)
    with pytest.raises(KeyboardInterrupt):
        run_scene(load_scene(scene_file), out_dir=False)
    assert (tmp_path / "ops.npz").read_bytes() == good and not _no_temporaries(tmp_path)


# -- Ctrl-C ------------------------------------------------------------------------------
def test_ctrl_c_is_one_line_and_130(monkeypatch, capsys, tmp_path):
    from sparse_meshfree.cli import reproduce as reproduce_cmd

    def interrupted(**kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce_cmd, "reproduce", interrupted)
    assert main(["reproduce", "--out", str(tmp_path / "o")]) == 130
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]
    assert err == ["sparse-meshfree reproduce: interrupted (Ctrl-C); no partial files were left"]
    assert not (tmp_path / "o").exists()


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_on_the_main_job(tmp_path):
    """A real SIGINT to ``reproduce`` once its first table is out: status 130, one line on
    stderr, nothing written into its output directory."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # a job started in the background by a non-interactive shell (a CI runner, `cmd &`)
    # inherits SIGINT ignored, and Python then leaves it ignored: the child starts from the
    # default disposition, as it would from a terminal
    proc = subprocess.Popen([sys.executable, "-m", "sparse_meshfree", "reproduce", "--out",
                             str(tmp_path / "o")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                            preexec_fn=_default_sigint)
    deadline = time.monotonic() + 120
    for line in proc.stdout:
        if line.startswith("Table 2") or time.monotonic() > deadline:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    lines = [line for line in err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]
    assert proc.returncode == 130, err
    assert lines == ["sparse-meshfree reproduce: interrupted (Ctrl-C); no partial files were "
                     "left"], err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").rglob("*"))


# -- silent wrong answers ----------------------------------------------------------------
def test_parameter_named_like_a_coordinate_alias(tmp_path):
    text = BASE + "\n[parameters]\nxi1 = 3.0\n"
    with pytest.raises(SceneError, match=r"parameters\.xi1: clashes with a coordinate or "
                                         r"constant name"):
        load_scene(_scene_file(tmp_path, text))


POISSON = """
[domain]
lower = [0.0, 0.0]
upper = [1.0, 1.0]
[discretisation]
h = 0.1
delta = 1.5
[fields]
[problem]
type = "poisson"
source = "SOURCE"
exact = "0"
[problem.boundary]
dirichlet = "0"
"""


def test_neumann_wall_outside_the_domain_is_an_error(tmp_path):
    text = POISSON.replace("SOURCE", "1") + \
        "[[problem.boundary.neumann]]\naxis = 0\nposition = 2.0\n"
    with pytest.raises(SceneError, match=r"problem\.boundary\.neumann\[0\]: the wall xi_0 = 2\.0 "
                                         r"has no ghost particle beyond it"):
        run_scene(load_scene(_scene_file(tmp_path, text)), out_dir=False)


def test_direct_solve_of_a_singular_inconsistent_system_does_not_converge():
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 16, ghost_layers=4)
    bc = sm.BoundaryConditions(p)
    for axis in (0, 1):
        bc.neumann(axis, 0.0).neumann(axis, 1.0)  # constants in the null space
    a, b = bc.column_map().reduce(-sm.Operators.from_particles(p, delta=1.5).laplacian(), 1.0)
    with pytest.warns(ConvergenceWarning, match=r"relative residual .* > tol 1e-08: the matrix "
                                                r"is singular"):
        _, report = direct_solve(a, b)
    assert not report.converged and report.relative_residual > 0.1
    with pytest.raises(ConvergenceError):
        sm.make_solver(a, "direct").solve(b, on_failure="raise")
    with pytest.raises(ValueError, match=r"tol must be finite and > 0"):
        sm.make_solver(a, "direct").solve(b, tol=-1.0)


def test_non_finite_solutions_are_errors():
    report = SolveReport("cg+sa", True, 3, np.zeros(4), 0.0, 1e-8, 0.0, 0.0)
    with pytest.raises(ConvergenceError, match=r"the solution is not finite \(1 of 3 entries"):
        require_finite(np.array([1.0, np.nan, 2.0]), report)
    a = sm.make_solver(pyamg.gallery.poisson((10, 10), format="csr"), "cg")
    with pytest.raises(ValueError, match=r"rhs: its norm overflows float64"):
        a.solve(np.full(100, 1e300))


def test_overflowing_source_is_an_error_not_a_result(tmp_path, capsys):
    scene = _scene_file(tmp_path, POISSON.replace("SOURCE", "1e300"))
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if not line.startswith(COMPILING)]
    assert re.search(r"error: problem: rhs: its norm overflows float64", err[-1]), err
    assert not (tmp_path / "out").exists()


def test_non_finite_output_is_an_error(tmp_path):
    text = BASE.replace('f = "x**2"', 'f = "1e307 * x**2"')  # finite; its Laplacian is not
    with pytest.raises(SceneError, match=r"outputs\.laplacian_f: the result is not finite at "):
        run_scene(load_scene(_scene_file(tmp_path, text)), out_dir=False)


# -- memory --------------------------------------------------------------------------------
@pytest.fixture
def small_machine(tmp_path, monkeypatch):
    """The machine has 100 MB available (a patched /proc/meminfo, no cgroup limit)."""
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal: 1000000 kB\nMemAvailable: 97656 kB\n")
    monkeypatch.setattr(memory, "MEMINFO", meminfo)
    monkeypatch.setattr(memory, "CGROUP_FILES", ())
    return 97656 * 1024


def test_available_memory_reads_meminfo_and_cgroup(tmp_path, monkeypatch, small_machine):
    assert memory.available_memory() == (small_machine, f"MemAvailable of {memory.MEMINFO}")
    limit, usage = tmp_path / "limit", tmp_path / "usage"
    limit.write_text(str(60 * 2**20))
    usage.write_text(str(10 * 2**20))
    monkeypatch.setattr(memory, "CGROUP_FILES", ((limit, usage),))
    got = memory.available_memory()
    assert got[0] == 50 * 2**20 and "control group" in got[1]


def test_assembly_beyond_available_memory_fails_fast(small_machine):
    pts = np.random.default_rng(0).uniform(0, 1, (30000, 2))
    ops = sm.Operators(pts, 1 / 30000, h=1 / 173, delta=3000)  # every pair: 9e8 pairs
    t0 = time.perf_counter()
    with pytest.raises(MemoryBudgetError, match=r"(assembling laplacian|the neighbour search) "
                                                r"would need about "
                                                r"[0-9.]+ GiB, but the machine has 95\.37 MiB "
                                                r"available \(MemAvailable of "):
        ops.laplacian()
    assert time.perf_counter() - t0 < 1.0
    # with a budget too, the machine's figure is checked
    ops = sm.Operators(pts, 1 / 30000, h=1 / 173, delta=3000, memory_budget="1 TiB")
    with pytest.raises(MemoryBudgetError, match=r"available"):
        ops.laplacian()


def test_count_pass_refuses_a_sparse_cloud_before_storing_a_pair(small_machine):
    """Without a budget, the check of an irregular cloud runs on the search's count pass
    (exact, no k-d tree sample): it refuses before the pattern is stored."""
    n = 200_000
    pts = np.random.default_rng(0).uniform(0, 1, (n, 3))
    ops = sm.Operators(pts, 1 / n, h=n ** (-1 / 3), delta=1.5)  # ~113 neighbours a row
    with pytest.raises(MemoryBudgetError, match=r"assembling laplacian would need about "
                                                r"[0-9.]+ MiB, but the machine has 95\.37 MiB"):
        ops.laplacian()
    assert ops._pattern is None and ops._pair_estimate is None  # nothing stored, no sample
    est = ops.estimate_memory("laplacian")  # the count pass's exact count
    assert est.exact and est.n_pairs == int(ops._plan.indptr[-1])
    counts = sm.find_neighbours(pts, np.arange(n), ops.support_radius, method="kdtree").counts
    assert est.n_pairs == int(counts.sum())


def test_small_work_still_runs_on_a_small_machine(small_machine):
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 0.05, ghost_layers=3)
    assert sm.Operators.from_particles(p, delta=1.5).laplacian().nnz > 0


@pytest.mark.parametrize("edit", [
    ("h = 0.1", "h = 1e-9"),
    ("delta = 1.0", "delta = 1.0\n[particles]\nghost_layers = 100000000"),
])
def test_scene_checks_memory_before_it_starts(tmp_path, small_machine, capsys, edit):
    scene = _scene_file(tmp_path, BASE.replace(*edit))
    t0 = time.perf_counter()
    assert main(["run", str(scene), "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - t0 < 1.0
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if not line.startswith(COMPILING)]
    assert len(err) == 1 and re.search(r"error: discretisation\.h: the level h = .* would need "
                                       r"about .*, but the machine has 95\.37 MiB available",
                                       err[0]), err


def test_memory_command_states_what_is_available(capsys, small_machine):
    assert main(["memory", "--dim", "3", "--h", "0.01"]) == 0
    assert re.search(r"available: 95\.37 MiB \(MemAvailable of .*\): the estimate does NOT fit",
                     capsys.readouterr().out)



# -- issue 24: no foreign file deleted ---------------------------------------------------
def _tree(root):
    """Every file under ``root`` with its bytes (symlinks as their target)."""
    return {str(p.relative_to(root)): (p.read_bytes() if not p.is_symlink() else
                                       os.readlink(p))
            for p in Path(root).rglob("*") if p.is_file() or p.is_symlink()}


@pytest.mark.parametrize("written", [None, "forged"])
def test_a_foreign_file_is_never_deleted(tmp_path, capsys, written):
    """``run --out DIR`` where DIR holds someone else's summary.json listing their files
    (``thesis.tex``, ``../data.csv``) deleted them. Now: a foreign manifest is refused
    before anything is written; a forged one of this library's form (digests of those
    very files) still removes nothing, as only names a run writes can be removed."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("\\chapter{One}")
    (out / "data.csv").write_text("3,4")
    (tmp_path / "data.csv").write_text("1,2")
    listed = ["thesis.tex", "../data.csv", "data.csv"]
    manifest = {"scene": "theirs", "files": listed}
    if written:
        manifest.update(writer="sparse_meshfree", written={
            n: files.file_digest(out / n) for n in listed})
    (out / "summary.json").write_text(json.dumps(manifest))
    scene = _scene_file(tmp_path)
    before = {k: v for k, v in _tree(tmp_path).items() if k != "out/summary.json"}
    t0 = time.perf_counter()
    code = main(["run", str(scene), "--out", str(out), "--no-plots"])
    seconds = time.perf_counter() - t0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]
    after = _tree(tmp_path)
    err = [line for line in err if not line.startswith("  level")]  # progress
    assert all(after[k] == v for k, v in before.items()), "a file was changed or deleted"
    if written is None:
        assert code == 2 and len(err) == 1 and seconds < 1.0
        assert re.search(r"holds 'summary\.json', which is not the result of a scene run "
                         r"\(no summary\.json of a scene run lists it\)", err[0]), err
        assert set(after) == set(before) | {"out/summary.json"}
    else:  # a manifest of this library's form: the run goes ahead and removes nothing
        assert code == 0, err
        assert {"out/results.npz", "out/summary.json"} <= set(after)


def test_files_changed_since_a_run_are_left_alone(tmp_path):
    """Only files whose content is what the manifest says the library wrote are replaced
    or removed: an edited plot of the previous run stays, a results.npz edited by hand
    is not overwritten."""
    out = tmp_path / "out"
    first = _scene_file(tmp_path, BASE.replace('exact = "2"', 'exact = "2"\nname = "lap"'),
                        "a.toml")
    second = _scene_file(tmp_path, BASE.replace('name = "base"', 'name = "other"'), "b.toml")
    run_scene(load_scene(first), out_dir=out)
    (out / "lap.png").write_bytes(b"my annotated copy")
    run_scene(load_scene(second), out_dir=out)
    assert (out / "lap.png").read_bytes() == b"my annotated copy"  # kept: not as written
    summary = json.loads((out / "summary.json").read_text())
    assert summary["writer"] == "sparse_meshfree"
    assert summary["written"]["results.npz"] == files.file_digest(out / "results.npz")
    (out / "results.npz").write_bytes(b"edited")
    with pytest.raises(SceneError, match=r"holds 'results\.npz', which is not the result of a "
                                         r"scene run \(its content is not what summary\.json "
                                         r"says this library wrote\)"):
        run_scene(load_scene(second), out_dir=out)
    assert (out / "results.npz").read_bytes() == b"edited"


def test_a_foreign_cache_file_is_not_overwritten(tmp_path):
    (tmp_path / "thesis.npz").write_text("not a saved-operator file")
    path = _scene_file(tmp_path, BASE + '\n[cache]\nfile = "thesis.npz"\n')
    with pytest.warns(UserWarning, match=r"cache\.file: .*thesis\.npz: not a readable "
                                         r"saved-operator file .*leaving the file as it is"):
        result = run_scene(load_scene(path), out_dir=False)
    assert result.assembled == ("laplacian",)
    assert (tmp_path / "thesis.npz").read_text() == "not a saved-operator file"


# -- issue 24: impossible sizes refused before allocating -------------------------------
@pytest.fixture
def this_machine(tmp_path, monkeypatch):
    """24 GB, 22.8 GiB available (the figures of the machine the issue was found on)."""
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal: 24683768 kB\nMemAvailable: 23907000 kB\n")
    monkeypatch.setattr(memory, "MEMINFO", meminfo)
    monkeypatch.setattr(memory, "CGROUP_FILES", ())


def test_impossible_lattice_is_refused_at_once(this_machine):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"h=1e-09 with ghost_layers=0 gives a lattice of "
                                         r"1e\+09 particles .*about 33\.5 GiB to build; .*"
                                         r"22\.8 GiB available \(MemAvailable of "):
        sm.lattice([0], [1], h=1e-9)  # was 76 s and an OOM kill at 23 GB
    assert time.perf_counter() - t0 < 1.0


def test_memory_command_of_an_impossible_lattice(this_machine, capsys):
    assert main(["memory", "--dim", "1", "--h", "0.5"]) == 0  # the CLI's imports, untimed
    capsys.readouterr()
    t0 = time.perf_counter()
    assert main(["memory", "--dim", "1", "--h", "1e-9"]) == 2  # was OOM-killed
    assert time.perf_counter() - t0 < 1.0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]
    assert len(err) == 1 and re.search(r"sparse-meshfree memory: error: h=1e-09 .*GiB "
                                       r"available", err[0]), err


@pytest.mark.parametrize("dim, h", [(1, 1e-5), (2, 2e-3), (3, 2.5e-2)])
def test_lattice_bytes_bound_the_measured_peak(dim, h):
    import tracemalloc

    tracemalloc.start()
    try:
        n = sm.lattice([0.0] * dim, [1.0] * dim, h, ghost_layers=3).n
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    bound = sm.particles.lattice_bytes(dim, n)
    assert peak <= bound <= 1.6 * peak, (peak / n, bound / n)


def test_45000_points_at_delta_3000_are_refused_fast(this_machine):
    """2e9 pairs (22.7 GiB) against 22.8 GiB available used to pass the check, run past
    60 s and fail; the pairs are now counted from cell occupancies and 90 % of what is
    available is the most a step plans for."""
    pts = np.random.default_rng(0).uniform(0, 1, (45000, 2))
    ops = sm.Operators(pts, 1 / 45000, h=1 / 212, delta=3000)
    t0 = time.perf_counter()
    with pytest.raises(MemoryBudgetError, match=r"assembling laplacian would need about "
                                                r"22\.[0-9]+ GiB, but the machine has "
                                                r"22\.80 GiB available \(.*at most 90% of it"):
        ops.laplacian()
    assert time.perf_counter() - t0 < 10.0
    assert ops.estimate_memory().n_pairs == 45000**2


@pytest.mark.parametrize("dim, n, radius", [(1, 20000, 0.05), (2, 45000, 0.05),
                                            (3, 30000, 0.25), (2, 45000, 30.0)])
def test_pair_count_from_cells_is_close_to_the_exact_count(dim, n, radius):
    from scipy.spatial import cKDTree

    from sparse_meshfree.neighbours import estimate_pair_count

    pts = np.random.default_rng(dim).uniform(0, 1, (n, dim))
    targets = np.arange(n)
    t0 = time.perf_counter()
    got, exact = estimate_pair_count(pts, targets, radius)
    assert time.perf_counter() - t0 < 1.0 and not exact
    want = cKDTree(pts).query_ball_point(pts, radius, return_length=True).sum()
    assert abs(got / want - 1) < 0.05, got / want


# -- issue 24: a scene's estimate covers the whole run ----------------------------------
POISSON_SCENE = ROOT / "examples" / "scenes" / "poisson_2d.toml"


@pytest.mark.slow
def test_scene_estimate_covers_the_measured_peak(tmp_path):
    """One level of examples/scenes/poisson_2d.toml in a fresh process: the estimate of
    the whole run is within [1, 1.3] of the peak resident memory (all cases:
    benchmarks/bench_scene_memory.py)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from bench_scene_memory import measure
    finally:
        sys.path.pop(0)
    got = measure(str(POISSON_SCENE.relative_to(ROOT)), 1 / 512)
    assert 1.0 <= got["estimate"] / got["peak"] <= 1.3, got


def test_large_scene_is_refused_with_its_whole_run(this_machine, capsys):
    """h = 0.0002 (2.5e7 particles): the pattern and Laplacian alone are 10.6 GiB and used
    to 'fit'; with the solve's matrices and hierarchy it does not."""
    est = scene_memory(load_scene(POISSON_SCENE), 0.0002)
    assert est["problem"] > est["operators"] > 4 * 2**30 and est["total"] > 30 * 2**30
    t0 = time.perf_counter()
    assert main(["run", str(POISSON_SCENE), "--h", "0.0002", "--no-plots", "--out",
                 str(ROOT / "never-written")]) == 2
    assert time.perf_counter() - t0 < 1.0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]
    assert len(err) == 1 and re.search(r"discretisation\.h: the level h = 0\.0002 would need "
                                       r"about [0-9.]+ GiB .*the largest part: problem .*22\.80 "
                                       r"GiB available", err[0]), err
    assert not (ROOT / "never-written").exists()


# -- issue 24: transient scenes fail fast with a clear error ----------------------------
HEAT = """
name = "t"
[domain]
lower = [0.0]
upper = [1.0]
[discretisation]
h = 0.05
delta = 1.0
[problem]
type = "transient_heat"
conductivity = "1 + u**2"
exact = "sin(pi*x)*exp(-t)"
heat_source = "0"
[problem.time]
end = 0.1
steps = 4
"""

TRANSIENT_CASES = {
    "steps = 0": (("steps = 4", "steps = 0"), r"problem\.time\.steps: must be >= 1, got 0$"),
    "steps = 1e9 (a float)": (("steps = 4", "steps = 1e9\noutput_every = 1"),
                              r"problem\.time\.steps: must be an integer, got the float "
                              r"1000000000\.0 \(write 1000000000, not 1000000000\.0\)"),
    "1e9 records": (("steps = 4", "steps = 1000000000\noutput_every = 1"),
                    r"discretisation\.h: the level h = 0\.05 would need about [0-9.]+ GiB .*"
                    r"the largest part: records .*keep fewer records"),
    "rtol = atol = 1e-300": (("steps = 4", "adaptive = true\nrtol = 1e-300\natol = 1e-300"),
                             r"problem\.time\.rtol: = 1e-300 cannot be met in float64"),
    "rtol = tol": (("steps = 4", "adaptive = true\nrtol = 1e-8"),
                   r"problem\.time\.rtol: = 1e-08 is below 10 times problem\.time\.tol"),
    "-1 - u**2": (('"1 + u**2"', '"-1 - u**2"'),
                  r"problem: conductivity: lambda = -1\.[0-9]+ at particle 3 \(x = \(0\.025\)\) "
                  r"at t = [0-9.]+: it must be > 0 in the domain \(20 of 20 unknowns"),
    "0*u": (('"1 + u**2"', '"0*u"'), r"conductivity: lambda = -?0\.0 at particle 3 "),
    "-1": (('"1 + u**2"', '"-1"'), r"problem: conductivity: lambda = -1\.0 must be > 0$"),
}


@pytest.mark.parametrize("case", sorted(TRANSIENT_CASES))
def test_transient_scenes_fail_fast(tmp_path, capsys, this_machine, case):
    edit, match = TRANSIENT_CASES[case]
    scene = _scene_file(tmp_path, HEAT.replace(*edit))
    t0 = time.perf_counter()
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    seconds = time.perf_counter() - t0
    err = [line for line in capsys.readouterr().err.splitlines()
           if line.strip() and not line.startswith(("  level", COMPILING))]  # progress
    assert len(err) == 1 and re.search(match, err[0]), err
    assert "is missing" not in err[0] and seconds < 10.0
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("nonlinear, hint", [("newton", False), ("picard", True)])
def test_nonlinear_failure_hint_names_only_what_is_not_in_use(tmp_path, nonlinear, hint):
    text = HEAT.replace("steps = 4", f"steps = 1\nnonlinear = '{nonlinear}'\n"
                                     f"max_iterations = 1\ntol = 1e-14")
    with pytest.raises(SceneError, match=r"problem\.time: step to t = 0\.1 .*; try ") as err:
        run_scene(load_scene(_scene_file(tmp_path, text)), out_dir=False)
    assert ("nonlinear = 'newton'" in str(err.value)) == hint, str(err.value)


def test_adaptive_steps_that_cannot_meet_their_tolerances_stop():
    """A last resort besides the tolerance checks: 100,000 steps."""
    from sparse_meshfree.solvers import BoundaryConditions, HeatSystem, integrate, transient

    p = sm.lattice([0.0], [1.0], 1 / 16, ghost_layers=2)
    system = HeatSystem(sm.Operators.from_particles(p, delta=1.0),
                        BoundaryConditions(p).dirichlet(0.0), 1.0)
    with pytest.raises(ValueError, match=r"rtol=1e-08 is below 10 tol = 1e-07"):
        integrate(system, lambda x: np.sin(np.pi * x[:, 0]), end=0.1, adaptive=True,
                  rtol=1e-8)
    old = transient.MAX_ADAPTIVE_STEPS
    transient.MAX_ADAPTIVE_STEPS = 20
    try:
        with pytest.raises(ValueError, match=r"adaptive steps: \d+ steps and \d+ rejections "
                                             r"reached only t = .* \(at most 20\): rtol=1e-12"):
            integrate(system, lambda x: np.sin(np.pi * x[:, 0]), end=0.1, adaptive=True,
                      rtol=1e-12, tol=1e-14)
    finally:
        transient.MAX_ADAPTIVE_STEPS = old


# -- issue 24: a negative lambda is an error ----------------------------------------------
@pytest.mark.parametrize("lam, k", [(-1.0, 0), ("one", 7), ("nan", None)])
def test_negative_lambda_is_an_error(lam, k):
    _, ops = _ops()
    values = np.ones(ops.n_particles)
    if lam == "one":
        values[k] = -1e-3
    elif lam == "nan":
        values[4] = np.nan
    else:
        values = lam
    if lam == "nan":
        with pytest.raises(ValueError, match=r"lam must be finite"):
            ops.dissipation(values)
        return
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=rf"lam\[{k}\] = -[0-9.e-]+ is negative \(particle "
                                         rf"{k}; .*pass allow_negative=True"):
        ops.dissipation(values)
    assert time.perf_counter() - t0 < 1.0
    d = ops.dissipation(values, allow_negative=True)  # meant: Eq. 9 as written
    np.testing.assert_allclose(d @ np.ones(ops.n_particles), 0.0, atol=1e-9)


def test_negative_lambda_in_a_steady_heat_scene(tmp_path):
    text = POISSON.replace('type = "poisson"', 'type = "heat"\nconductivity = "x - 0.5"')\
        .replace("source", "heat_source").replace("SOURCE", "1")
    with pytest.raises(SceneError, match=r"problem\.conductivity: lam\[\d+\] = -[0-9.]+ is "
                                         r"negative"):
        run_scene(load_scene(_scene_file(tmp_path, text)), out_dir=False)


# -- issue 24: translation -------------------------------------------------------------------
@pytest.mark.parametrize("offset, refused", [(0.0, False), (1e6, False), (1e11, False),
                                             (1e13, True), (1e15, True)])
def test_far_translation_is_refused_not_wrong(offset, refused):
    """A cloud offset by 1e15 gave the Laplacian of x^2 + y^2 as 0 (exact 4) with exit 0."""
    h = 1 / 30
    p = sm.jittered_lattice([0, 0], [1, 1], h, 0.2, seed=1, ghost_layers=3)
    pts = np.array(p.points) + offset
    if refused:
        with pytest.raises(ValueError, match=r"points: coordinates up to [0-9.e+]+ are rounded "
                                             r"to [0-9.e-]+ in float64 .* times the spacing "
                                             r"h = 0\.0333 \(at most 0\.01 of it\)"):
            sm.Operators(pts, h * h, h=h, delta=1.5, targets=p.interior, correction=1)
        return
    ops = sm.Operators(pts, h * h, h=h, delta=1.5, targets=p.interior, correction=1)
    x = pts - offset  # the rounded cloud, seen from its own origin
    np.testing.assert_allclose(ops.laplacian() @ (x**2).sum(axis=1), 4.0, atol=1e-9)


def test_far_translation_in_a_scene_is_one_line(tmp_path, capsys):
    text = BASE.replace("lower = [0.0]", "lower = [1e15]")\
        .replace("upper = [1.0]", "upper = [1000000000000001.0]")
    assert main(["run", str(_scene_file(tmp_path, text)), "--out", str(tmp_path / "o")]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]
    assert len(err) == 1 and "points: coordinates up to 1e+15 are rounded" in err[0], err


def test_memory_command_of_a_scene_counts_the_whole_run(this_machine, capsys):
    """The issue's ``memory`` said a 10.6 GiB lattice estimate fitted; ``--scene`` prints
    the whole run's items, the figure ``run`` checks."""
    assert main(["memory", "--scene", str(POISSON_SCENE), "--h", "0.0002"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"0\.0002 +12,575,100 .* GiB +[0-9.]+ GiB", out), out
    assert "the estimate does NOT fit (at most 90% of it is used)" in out
    assert main(["memory", "--scene", str(POISSON_SCENE)]) == 0  # its own three levels
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 5 and lines[-1].endswith("the estimate fits (at most 90% of it is used)")


# -- the compile cache (issue 24): recovered from with one warning, never in the package ---
@pytest.mark.parametrize("damage", ["random", "empty", "truncated"])
def test_corrupted_cache_recompiles_with_one_warning(filled_cache, tmp_path, damage):
    base, _, _ = filled_cache
    copy = tmp_path / "cache"
    shutil.copytree(base, copy)
    hit = [p for p in copy.rglob("*.nb[ic]") if "row_loop" in p.name]
    assert hit
    for p in hit:
        data = p.read_bytes()
        p.write_bytes({"random": os.urandom(len(data)), "empty": b"",
                       "truncated": data[: len(data) // 2]}[damage])
    stderr = run_job(copy)
    warnings = [line for line in stderr.splitlines() if "CacheWarning" in line]
    assert len(warnings) == 1, stderr
    assert "corrupted file in the compile cache" in warnings[0] and str(copy) in warnings[0]
    assert "Traceback" not in stderr
    assert "Warning" not in run_job(copy), "the recompiled code was not cached again"


def test_unwritable_cache_falls_back_to_a_temporary_directory(filled_cache, tmp_path):
    base, _, _ = filled_cache
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    tmp = tmp_path / "tmp"
    fallback = tmp / f"sparse_meshfree-{os.getuid()}-{cache._source_hash()}"
    shutil.copytree(base / os.path.basename(cache.cache_directory()), fallback)
    stderr = run_job(blocker / "cache", tmp=tmp)
    warnings = [line for line in stderr.splitlines() if "CacheWarning" in line]
    assert len(warnings) == 1 and "is not writable" in warnings[0], stderr
    assert str(fallback) in warnings[0]
    assert "Traceback" not in stderr
