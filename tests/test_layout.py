"""The package's layers: imports point one way, no cycles, moved paths still import.

The import graph is read from the source with ``ast`` (nothing is imported to build it):
every ``import`` and ``from ... import`` of a ``sparse_meshfree`` module, relative ones
resolved, ``from pkg import name`` counted as an import of ``pkg.name`` when that is a
module. The package's face (``sparse_meshfree/__init__.py``, which re-exports the public
names of every layer) and the stand-ins of the 0.1.0 paths (``_moved.py``) are not layers.
"""

from __future__ import annotations

import ast
import importlib
import pathlib
import warnings

import numpy as np
import pytest

import sparse_meshfree as sm

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sparse_meshfree"

#: Each layer and the layers it may import (core <- solvers <- distributed, paper, scenes <-
#: cli, bench; scenes run distributed under mpiexec).
ALLOWED = {
    "core": {"core"},
    "solvers": {"core", "solvers"},
    "distributed": {"core", "solvers", "distributed"},
    "paper": {"core", "solvers", "paper"},
    "scenes": {"core", "solvers", "distributed", "scenes"},
    "cli": {"core", "solvers", "distributed", "paper", "scenes", "cli", "bench"},
    "bench": {"core", "solvers", "distributed", "paper", "scenes", "bench"},
}
FACE = {"sparse_meshfree", "sparse_meshfree._moved", "sparse_meshfree.__main__"}


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ALLOWED else "core"


def _imported_names(module: str):
    """``(imported module, name or None)`` for every import of a sparse_meshfree module."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "sparse_meshfree":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                yield (sub, None) if sub in MODULES else (target, alias.name)
        elif isinstance(node, ast.Import):
            yield from ((a.name, None) for a in node.names
                        if a.name.split(".")[0] == "sparse_meshfree")


def _imports(module: str) -> set[str]:
    return {t for t, _ in _imported_names(module)} & set(MODULES)


GRAPH = {m: _imports(m) for m in MODULES}


def test_the_graph_sees_the_package():
    assert len(MODULES) > 50 and "sparse_meshfree.operators" in GRAPH
    assert "sparse_meshfree.registry" in GRAPH["sparse_meshfree.assembly"]


def test_no_import_cycle():
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(m, path):
        state[m] = 1
        for t in sorted(GRAPH[m]):
            if state.get(t) == 1:
                cycle = [*path[path.index(t):], t]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t, [*path, t])
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [m])


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_imports_point_one_way(layer):
    bad = [f"{m} imports {t}" for m, ts in GRAPH.items() if m not in FACE and _layer(m) == layer
           for t in ts if t not in FACE and _layer(t) not in ALLOWED[layer]]
    assert not bad, "\n".join(bad)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_private_names_stay_in_their_layer():
    bad = [f"{m} -> {t} {name or ''}" for m in MODULES if m not in FACE
           for t, name in _imported_names(m) if t in MODULES and _layer(t) != _layer(m)
           and t not in FACE and (any(_private(p) for p in t.split(".")) or _private(name or ""))]
    assert not bad, "\n".join(sorted(set(bad)))


@pytest.mark.parametrize("name", ["solvers", "distributed", "paper", "scenes", "cli", "bench"])
def test_layers_are_packages(name):
    module = importlib.import_module(f"sparse_meshfree.{name}")
    assert hasattr(module, "__path__") and module.__doc__


def _imported(path: pathlib.Path) -> set[str]:
    """Top-level names of every module a file imports."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module.split(".")[0])
    return out


def test_tools_and_tests_keep_to_themselves():
    """Tools never import the tests; tests share cases through cases.py, not conftest."""
    test_modules = {p.stem for p in (ROOT / "tests").glob("*.py")} | {"tests"}
    for path in (ROOT / "tools").glob("*.py"):
        assert not _imported(path) & test_modules, path.name
    for path in (ROOT / "tests").rglob("*.py"):
        assert "conftest" not in _imported(path), path.name


def test_no_global_matplotlib_state():
    """Figures use matplotlib's object API: no matplotlib.use, no pyplot."""
    for path in [*PACKAGE.rglob("*.py"), *(ROOT / "examples").glob("*.py")]:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "use" and \
                    getattr(node.value, "id", None) == "matplotlib":
                pytest.fail(f"{path.name} calls matplotlib.use")
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] + [getattr(node, "module", "") or ""]
                assert not any("pyplot" in n for n in names), f"{path.name} imports pyplot"


# -- the registry and Operators.apply ---------------------------------------------------
def _fields(n, d, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=n), rng.normal(size=(n, d)), rng.uniform(1, 2, n)


@pytest.mark.parametrize("name", sm.OPERATOR_NAMES)
@pytest.mark.parametrize("coords, dim", [("cartesian", 1), ("cartesian", 2), ("cartesian", 3),
                                         ("cylindrical", 2), ("spherical", 1)])
def test_apply_is_matrix_times_stacked_field(name, coords, dim):
    spec = sm.OPERATORS[name]
    if dim not in spec.dims:
        pytest.skip(f"no {name} in {dim}D")
    p = sm.lattice([0.0] * dim, [1.0] * dim, 1 / {1: 12, 2: 8, 3: 5}[dim], ghost_layers=3,
                   coords=coords)
    ops = sm.Operators.from_particles(p, delta=1.3)
    f, v, lam = _fields(p.n, dim)
    field = v if spec.input_rank else f
    got = ops.apply(name, field, lam=lam if spec.parameter else None)
    mat = ops.dissipation(lam) if spec.parameter else getattr(ops, name)()
    want = mat @ (v.T.ravel() if spec.input_rank else f)
    assert mat.shape == ops.expected_shape(name)
    if spec.output_rank:
        c = spec.components(dim)
        assert got.shape == (ops.n_targets, c)
        want = want.reshape(c, -1).T
    else:
        assert got.shape == (ops.n_targets,)
    np.testing.assert_array_equal(got, want)


def test_apply_refuses_what_does_not_fit():
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 0.25, ghost_layers=3)
    ops = sm.Operators.from_particles(p, delta=1.3)
    f, _, lam = _fields(p.n, 2)
    with pytest.raises(ValueError, match=r"the divergence acts on a vector field, one row per "
                                         r"particle, of shape \(100, 2\)"):
        ops.apply("divergence", f)
    with pytest.raises(ValueError, match="needs lam"):
        ops.apply("dissipation", f)
    with pytest.raises(ValueError, match="only taken by the dissipation"):
        ops.apply("laplacian", f, lam=lam)
    with pytest.raises(ValueError, match="unknown operator"):
        ops.apply("hessian", f)
    one_d = sm.Operators.from_particles(sm.lattice([0.0], [1.0], 0.25, ghost_layers=3),
                                        delta=1.3)
    with pytest.raises(ValueError, match="the curl needs 2 or 3 coordinates"):
        one_d.apply("curl", np.ones((10, 1)))


def test_registry_drives_shapes_and_memory():
    for name, spec in sm.OPERATORS.items():
        for d in spec.dims:
            r, c, nb = spec.blocks(d)
            assert sm.memory.operator_blocks(name, d) == (r, c, nb)
            assert spec.shape(d, 7, 11) == (r * 7, c * 11)
    from sparse_meshfree.scenes.schema import OUTPUT_RANKS

    assert OUTPUT_RANKS["curl"] == ("vector", "vector")
    assert OUTPUT_RANKS["gradient"] == ("scalar", "vector")


# -- the 0.1.0 module paths --------------------------------------------------------------
MOVED_NAMES = [
    ("sparse_meshfree.boundary", "BoundaryConditions", "sparse_meshfree.solvers.boundary"),
    ("sparse_meshfree.solve", "AMGSolver", "sparse_meshfree.solvers"),
    ("sparse_meshfree.solve", "STRENGTH", "sparse_meshfree.solvers"),
    ("sparse_meshfree.problems", "paper_problem", "sparse_meshfree.paper.problems"),
    ("sparse_meshfree.verification", "run_study", "sparse_meshfree.paper.verification"),
    ("sparse_meshfree.investigation", "lattice_moments", "sparse_meshfree.paper.investigation"),
    ("sparse_meshfree.report", "checks", "sparse_meshfree.paper.report"),
    ("sparse_meshfree.scene", "load_scene", "sparse_meshfree.scenes.schema"),
    ("sparse_meshfree.scene_run", "run_scene", "sparse_meshfree.scenes.runner"),
    ("sparse_meshfree.storage", "save_operators", "sparse_meshfree.scenes.storage"),
    ("sparse_meshfree.expressions", "Expression", "sparse_meshfree.scenes.expressions"),
]


@pytest.mark.parametrize("old, name, home", MOVED_NAMES)
def test_moved_paths_import_with_a_deprecation_warning(old, name, home):
    module = importlib.import_module(old)
    with pytest.warns(DeprecationWarning, match=f"import {name} from {home}"):
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(home), name)


def test_solve_is_the_function_even_after_importing_the_old_module():
    import sparse_meshfree.solve  # noqa: F401  (the 0.1.0 module path)

    assert callable(sm.solve) and sm.solve.__module__ == "sparse_meshfree.solvers.blackbox"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from sparse_meshfree.paper import TABLES  # the 0.1.0 names of sparse_meshfree.paper
    assert 2 in TABLES


def test_every_public_name_of_0_1_0_is_still_there():
    names_010 = ["LAPLACIAN_SCHEMES", "AMGSolver", "BoundaryConditions", "ColumnMap",
                 "ConvergenceError", "ConvergenceWarning", "CoordinateSystem", "Correction",
                 "CubicSpline", "Diagnostics", "FirstOrder", "Kernel", "MatrixProperties",
                 "MemoryBudgetError", "MemoryEstimate", "NeighbourPattern", "NoCorrection",
                 "Operators", "Particles", "QuinticSpline", "Shepard", "SolveReport",
                 "WendlandC2", "convergence_slope", "direct_solve", "error_norm",
                 "estimate_volumes", "find_neighbours", "get_coordinate_system",
                 "get_correction", "get_kernel", "jittered_lattice", "lattice",
                 "matrix_properties", "max_magnitude", "mirror_images", "observed_orders",
                 "relative_error", "split_components", "stack_components"]
    assert not [n for n in names_010 if not hasattr(sm, n)]
    assert sorted(sm.__all__) == sorted(set(sm.__all__))


# -- the compiled layer: one description per concept --------------------------------------
def _compiled_functions(tree: ast.AST):
    """Functions decorated with ``compiled`` (or numba's decorators) in a module's AST."""
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                name = ast.unparse(dec.func if isinstance(dec, ast.Call) else dec)
                if name in ("compiled", "numba.njit", "numba.jit", "njit", "jit"):
                    yield node
                    break


COMPILED = [(path, fn) for path in sorted(PACKAGE.rglob("*.py"))
            for fn in _compiled_functions(ast.parse(path.read_text()))]


def test_compiled_functions_take_at_most_12_parameters():
    assert len(COMPILED) > 50
    wide = [f"{p.relative_to(ROOT)}:{fn.lineno} {fn.name} ({len(fn.args.args)})"
            for p, fn in COMPILED if len(fn.args.args) > 12]
    assert not wide, "a function of more than 12 parameters is a missing structure: " + \
        ", ".join(wide)


def _constant_indices(fn: ast.FunctionDef, name: str) -> set[str]:
    out = set()
    for node in ast.walk(fn):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and \
                node.value.id == name:
            sl = node.slice
            if isinstance(sl, ast.Constant) or (isinstance(sl, ast.Tuple) and all(
                    isinstance(e, ast.Constant) for e in sl.elts)):
                out.add(ast.unparse(sl))
    return out


def test_no_parameter_array_read_by_magic_index():
    """A parameter read at 4 or more constant indices is a packed array: use a named tuple."""
    magic = [f"{p.relative_to(ROOT)}:{fn.lineno} {fn.name}({a.arg}[{', '.join(sorted(idx))}])"
             for p, fn in COMPILED for a in fn.args.args
             if len(idx := _constant_indices(fn, a.arg)) >= 4]
    assert not magic, ", ".join(magic)


def _is_inlined(fn: ast.FunctionDef) -> bool:
    """Decorated ``compiled(inline="always")``: numba copies it into its callers."""
    return any(isinstance(dec, ast.Call) and any(
        k.arg == "inline" and isinstance(k.value, ast.Constant) and k.value.value == "always"
        for k in dec.keywords) for dec in fn.decorator_list)


def _literal(node: ast.AST) -> bool:
    """An int or bool constant (``-1`` too): numba types it as a literal."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        node = node.operand
    return isinstance(node, ast.Constant) and isinstance(node.value, (bool, int))


def test_no_compiled_call_passes_a_literal():
    """Compiled code calls a compiled function (one numba compiles on its own, not
    inlined) with variables, never an int or bool constant: numba compiles the callee
    once for each literal it is called with (``f(x, True)`` and ``f(x, False)`` are two
    compiles, and a third for a variable). Write ``np.int64(0)``, ``np.True_``. The
    provisional literal of a count that starts as ``n = 0`` is checked at run time
    (``tests/test_compiled_cache.py``)."""
    called = {fn.name for _, fn in COMPILED if not _is_inlined(fn)}
    assert {"gather", "sort_pairs", "shepard_gradients", "brookshaw_weights"} <= called
    found = []
    for path, fn in COMPILED:
        for node in ast.walk(fn):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                    node.func.id in called and any(_literal(a) for a in node.args):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert not found, "\n".join(found)


def _operator_name_comparisons(path: pathlib.Path):
    names = set(sm.OPERATOR_NAMES)
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        for part in (node.left, *node.comparators):
            values = []
            if isinstance(part, ast.Constant):
                values = [part.value]
            elif isinstance(part, (ast.Set, ast.List, ast.Tuple)):
                values = [e.value for e in part.elts if isinstance(e, ast.Constant)]
            if names & {v for v in values if isinstance(v, str)}:
                yield f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}"
                break


def test_no_operator_name_is_compared_outside_the_registry():
    """Code asks the operator's spec (``parameter``, ``piece``, ``system``, ``dims``), never
    its name."""
    found = [hit for path in sorted(PACKAGE.rglob("*.py")) if path.name != "registry.py"
             for hit in _operator_name_comparisons(path)]
    assert not found, "\n".join(found)


def test_the_pass_dispatches_from_the_registry():
    """The row pass's writer dispatch is generated from the registry: one call per operator
    with a writer, in the registry's order."""
    from sparse_meshfree._compiled import rows, structures
    from sparse_meshfree.registry import OPERATORS

    with_writer = [n for n, spec in OPERATORS.items() if spec.writer is not None]
    assert list(structures.OPERATOR_SLOTS) == with_writer
    source = rows._write_row_source()
    for slot, name in enumerate(with_writer):
        assert f"write_{name}(outs.{name}, nnz, row, prm)" in source
        assert f"bad |= {1 << slot}" in source
    assert list(structures.Outputs._fields) == with_writer
