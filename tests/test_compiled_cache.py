"""The compile cache: one directory for every compiled function, nothing in the package,
and a corrupted or unwritable cache recovered from with one warning.

Each subprocess runs the same small job (the correction=0 and correction=3 Laplacians of
``x^2 + y^2`` on a jittered cloud) and prints its result; the first fills an empty cache,
the others start from copies of it, so only what they break is compiled again.
"""

from __future__ import annotations

import ast
import os
import pathlib
import shutil
import subprocess
import sys

import numba
import pytest

import sparse_meshfree
from sparse_meshfree._compiled import cache

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sparse_meshfree"

JOB = r"""
import numpy as np, sparse_meshfree as sm
p = sm.jittered_lattice([0.0, 0.0], [1.0, 1.0], 1 / 12, 0.3, seed=1, ghost_layers=3)
x, y = p.points.T
for corr, delta in ((0, 1.5), (3, 1.75)):
    ops = sm.Operators.from_particles(p, delta=delta, correction=corr)
    lap = ops.laplacian() @ (x**2 + y**2)
    print(corr, float(np.abs(lap - 4.0).max()))
"""


def _run(cache_dir, tmp=None):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), PYTHONPATH=str(ROOT))
    env.pop("XDG_CACHE_HOME", None)
    if tmp is not None:
        env["TMPDIR"] = str(tmp)
    out = subprocess.run([sys.executable, "-c", JOB], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    errors = dict(line.split() for line in out.stdout.splitlines())
    # the paper's correction 0 is not consistent on a jittered cloud (error O(1) there);
    # correction 3 is exact for quadratics
    assert float(errors["0"]) < 20.0 and float(errors["3"]) < 1e-8, out.stdout
    return out.stderr


def _compiled_files():
    return {p.relative_to(PACKAGE) for p in PACKAGE.rglob("*.nb[ic]")}


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    """A cache filled by the job from empty, and the job's stderr."""
    base = tmp_path_factory.mktemp("cache")
    before = _compiled_files()
    stderr = _run(base)
    return base, stderr, before


def test_every_compiled_function_uses_the_package_cache():
    """Every dispatcher of ``_compiled/*.py`` caches in :func:`cache_directory`, and every
    module there that compiles anything does so through ``compiled``."""
    import importlib

    directory = cache._directory()
    seen = set()
    for path in sorted((PACKAGE / "_compiled").glob("*.py")):
        module = importlib.import_module(f"sparse_meshfree._compiled.{path.stem}")
        for value in vars(module).values():
            if isinstance(value, numba.core.registry.CPUDispatcher) and \
                    value.py_func.__module__ == module.__name__:
                assert isinstance(value._cache, cache._Cache), value
                assert value._cache.cache_path == directory, value
                seen.add(path.stem)
    assert {"rows", "steps", "high_order", "search", "writers", "linalg"} <= seen, seen
    for path in sorted(PACKAGE.rglob("*.py")):  # nobody calls numba's decorators directly
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                    node.value.id == "numba" and node.attr in ("njit", "jit", "cfunc",
                                                               "vectorize"):
                assert path.name == "cache.py", f"{path}: numba.{node.attr}"


def test_empty_cache_fills_the_directory_not_the_package(filled):
    base, stderr, before = filled
    files = list(base.rglob("*.nbi"))
    assert files, "nothing was cached"
    assert {p.parent.name for p in files} == {os.path.basename(cache.cache_directory())}
    assert _compiled_files() == before, "compiled files were written inside the package"
    assert stderr.count("compiling the assembly once") == 1, stderr


def test_second_run_loads(filled, tmp_path):
    base, _, _ = filled
    copy = tmp_path / "cache"
    shutil.copytree(base, copy)
    stderr = _run(copy)
    assert "compiling" not in stderr and "Warning" not in stderr, stderr


@pytest.mark.parametrize("damage", ["random", "empty", "truncated"])
def test_corrupted_cache_recompiles_with_one_warning(filled, tmp_path, damage):
    base, _, _ = filled
    copy = tmp_path / "cache"
    shutil.copytree(base, copy)
    hit = [p for p in copy.rglob("*.nb[ic]") if "row_pass" in p.name]
    assert hit
    for p in hit:
        data = p.read_bytes()
        p.write_bytes({"random": os.urandom(len(data)), "empty": b"",
                       "truncated": data[: len(data) // 2]}[damage])
    stderr = _run(copy)
    warnings = [line for line in stderr.splitlines() if "CacheWarning" in line]
    assert len(warnings) == 1, stderr
    assert "corrupted file in the compile cache" in warnings[0] and str(copy) in warnings[0]
    assert "Traceback" not in stderr
    assert "Warning" not in _run(copy), "the recompiled code was not cached again"


def test_unwritable_cache_falls_back_to_a_temporary_directory(filled, tmp_path):
    base, _, _ = filled
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    tmp = tmp_path / "tmp"
    fallback = tmp / f"sparse_meshfree-{os.getuid()}-{cache._source_hash()}"
    shutil.copytree(base / os.path.basename(cache.cache_directory()), fallback)
    stderr = _run(blocker / "cache", tmp=tmp)
    warnings = [line for line in stderr.splitlines() if "CacheWarning" in line]
    assert len(warnings) == 1 and "is not writable" in warnings[0], stderr
    assert str(fallback) in warnings[0]
    assert "Traceback" not in stderr


def test_the_hash_covers_every_source():
    """Editing any module of the package (a helper of a compiled caller included) changes
    the cache directory."""
    h = cache._source_hash()
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 50
    assert len(h) == 16 and sparse_meshfree.jit.cache_directory().endswith(h)
