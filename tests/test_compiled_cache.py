"""The compile cache: one directory for every compiled function, nothing in the package
(the corrupted and unwritable caches are cases of ``tests/test_trust.py``).

The subprocesses run ``_cache_jobs.JOB``; the first fills an empty cache (the session
fixture ``filled_cache``), the others start from copies of it.
"""

from __future__ import annotations

import ast
import os
import pathlib
import shutil

import numba
import pytest
from _cache_jobs import compiled_files, run_job

import sparse_meshfree
from sparse_meshfree._compiled import cache

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sparse_meshfree"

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
    # nobody calls numba's decorators directly, except the benchmark worker's one function
    # that measures a process with numba and without this package (its ``floor`` task)
    floor = PACKAGE / "bench" / "_worker.py"
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        allowed = set()
        if path == floor:
            allowed = {id(node) for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef)
                       and fn.name == "_one_numba_function" for node in ast.walk(fn)}
            assert allowed, "the floor task's numba function moved: update this test"
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                    node.value.id == "numba" and node.attr in ("njit", "jit", "cfunc",
                                                               "vectorize"):
                assert path.name == "cache.py" or id(node) in allowed, \
                    f"{path}: numba.{node.attr}"


#: A small workload, run in a fresh process (the signatures of a test process also hold
#: whatever the other tests compiled): both compiled searches (the k-d tree of small
#: problems switched off), a fill pass on its own, the row passes that fill the pattern
#: and those that read it, every system of correction 3 and correction 1's renormalised
#: Laplacian. It prints, for every dispatcher of the package, its signatures and whether
#: one takes a literal or a dispatcher.
_WORKLOAD = r"""
import gc, json
import numba
import numpy as np
from numba.core import types
import sparse_meshfree as sm
import sparse_meshfree.neighbours
from sparse_meshfree.correction import FirstOrder

sparse_meshfree.neighbours.KDTREE_PAIRS = 0
p = sm.jittered_lattice([0.0, 0.0], [1.0, 1.0], 1 / 10, 0.3, seed=1, ghost_layers=3)
q = sm.lattice([0.0, 0.0], [1.0, 1.0], 1 / 10, ghost_layers=3)
for parts in (p, q):
    sm.find_neighbours(parts.points, np.arange(parts.n), 0.25)
    ops = sm.Operators.from_particles(parts, delta=1.5, correction=1)
    ops.pattern  # the fill pass on its own, then a stored-pattern pass
    ops.laplacian()
    sm.Operators.from_particles(parts, delta=1.5).assemble("gradient", "laplacian")
sm.Operators.from_particles(p, delta=1.75, correction=3).assemble(
    "interpolation", "gradient", "laplacian")
sm.Operators.from_particles(p, delta=1.5,
                            correction=FirstOrder(laplacian="renormalised")).laplacian()
out = {}
for obj in gc.get_objects():  # by type: isinstance fails on a dead weak proxy
    if issubclass(type(obj), numba.core.dispatcher.Dispatcher) and \
            getattr(obj.py_func, "__module__", "").startswith("sparse_meshfree"):
        out.setdefault(obj.py_func.__qualname__, []).extend(
            {"signature": str(sig),
             "literal": any(isinstance(t, types.Literal) for t in sig),
             "dispatcher": any(isinstance(t, types.Dispatcher) for t in sig)}
            for sig in obj.signatures)
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def workload_signatures(tmp_path_factory) -> dict:
    """``{qualname: [{"signature", "literal", "dispatcher"}, ...]}`` of every dispatcher of
    the package compiled by :data:`_WORKLOAD` in a fresh process on an empty cache (a
    compiled-only helper loaded from the cache inside its caller's code lists no
    signature of its own, so only a compile shows them all)."""
    import json
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(ROOT),
               NUMBA_CACHE_DIR=str(tmp_path_factory.mktemp("signatures")))
    env.pop("XDG_CACHE_HOME", None)
    out = subprocess.run([sys.executable, "-c", _WORKLOAD], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_no_compiled_function_takes_a_dispatcher(workload_signatures):
    """No compiled function of the package takes a compiled function as an argument: numba
    types such an argument by the dispatcher itself and cannot cache the function, which
    then compiles again in every process, silently (the fill pass did, 0.6 s a process,
    until the eighth session of issue 21). It is bound as a global instead
    (``cache.with_constants``). A kernel's row callback, a C callback of a fixed signature,
    is a first-class function type, which numba caches."""
    wrong = [f"{name}{s['signature']}" for name, sigs in workload_signatures.items()
             for s in sigs if s["dispatcher"]]
    assert not wrong, wrong
    # the functions called from Python have their signatures whether compiled or loaded
    # (a compiled-only helper loaded inside its caller's code has none of its own)
    assert {"_fill_rows_cells", "_fill_rows_lattice", "_count_cell_rows"} <= \
        set(workload_signatures)


def test_no_compiled_function_is_compiled_for_a_literal(workload_signatures):
    """No compiled function has a signature with a literal argument type. Numba types a
    call while the types of its caller are still provisional: a count that starts as
    ``n = 0`` is ``Literal[int](0)`` at first, and a compiled function called with it
    was compiled for that type and again for ``int64`` (the row sort and its Shell sort,
    in every first call with the cell search, until the eleventh session of issue 21).
    Such a variable starts as ``np.int64(0)``."""
    wrong = [f"{name}{s['signature']}" for name, sigs in workload_signatures.items()
             for s in sigs if s["literal"]]
    assert not wrong, wrong
    assert "fill_cell_row" in workload_signatures, sorted(workload_signatures)


def test_each_compiled_function_has_one_signature_in_a_workload(workload_signatures):
    """In a workload of float64 arrays every compiled function of the package has one
    signature: an array's writability or layout is part of numba's type, and a caller
    that passed a writable pattern where another passed a read-only one, or a strided
    vector where another passed a contiguous one, compiled the function twice (the fill
    pass on its own and the fused pass, ``gather``, ``lu_solve``, until the eleventh
    session of issue 21). The passes take the pattern through ``layout.read_only``."""
    twice = {name: [s["signature"] for s in sigs] for name, sigs in workload_signatures.items()
             if len({s["signature"] for s in sigs}) > 1}
    assert not twice, twice


def test_empty_cache_fills_the_directory_not_the_package(filled_cache):
    base, stderr, before = filled_cache
    files = list(base.rglob("*.nbi"))
    assert files, "nothing was cached"
    assert {p.parent.name for p in files} == {os.path.basename(cache.cache_directory())}
    assert compiled_files() == before, "compiled files were written inside the package"
    assert stderr.count("compiling the assembly once") == 1, stderr


def test_second_run_loads(filled_cache, tmp_path):
    base, _, _ = filled_cache
    copy = tmp_path / "cache"
    shutil.copytree(base, copy)
    stderr = run_job(copy)
    assert "compiling" not in stderr and "Warning" not in stderr, stderr


def test_the_hash_covers_every_source():
    """Editing any module of the package (a helper of a compiled caller included) changes
    the cache directory."""
    h = cache._source_hash()
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 50
    assert len(h) == 16 and sparse_meshfree.jit.cache_directory().endswith(h)


_TWO_KINDS = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from sparse_meshfree._compiled.cache import compiled
import twice
a = np.array([1.5])
assert twice.caller(a) == 3.0      # compiles (or loads) the compiled-only helper
copy = compiled(twice.twice)       # a Python-callable copy of the same function
print(copy(a))
"""


def test_compiled_only_code_is_cached_apart(tmp_path):
    """A ``python=False`` function and a Python-callable copy of it (the tests make such
    copies) keep separate cache files: numba's cache index is keyed on the signature
    alone, and the copy used to load the code without a wrapper, and crash, when the
    compiled-only one had been cached first. Both orders, an empty cache and a full one."""
    import subprocess
    import sys

    (tmp_path / "twice.py").write_text(
        "from sparse_meshfree._compiled.cache import compiled\n\n\n"
        "def twice(a):\n    return 2.0 * a[0]\n\n\n"
        "inner = compiled(python=False)(twice)\n\n\n"
        "@compiled\ndef caller(a):\n    return inner(a)\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=str(ROOT))
    for run in ("empty cache", "filled cache"):
        out = subprocess.run([sys.executable, "-c", _TWO_KINDS, str(tmp_path)], env=env,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0 and out.stdout.strip() == "3.0", (run, out.returncode,
                                                                     out.stderr[-2000:])
