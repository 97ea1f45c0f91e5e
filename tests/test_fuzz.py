"""Malformed input at the public entry points: a ValueError or TypeError naming the argument.

``Operators`` (a table of bad arguments, and hypothesis fuzzing every argument with
garbage), the particle-set builders, the solvers, scene loading (bad files, every key
of a valid scene mutated by hypothesis) and the command line (exit status 2 with a
one-line message, never a traceback). Never a silent NaN: whatever is accepted
assembles to finite matrices.
"""

from __future__ import annotations

import copy
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from cases import SCENE_1D
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree._compiled.cache import ANNOUNCEMENT
from sparse_meshfree.cli import main
from sparse_meshfree.memory import MemoryBudgetError
from sparse_meshfree.scenes.expressions import Expression, ExpressionError
from sparse_meshfree.scenes.runner import run_scene
from sparse_meshfree.scenes.schema import SceneError, load_scene, parse_scene
from sparse_meshfree.solvers import AMGSolver, direct_solve, matrix_properties, solve

#: The one line a first compile writes to stderr (informational, not an error line).
COMPILING = ANNOUNCEMENT.split("(")[0]

FUZZ = settings(derandomize=True, max_examples=300, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])

PTS = np.random.default_rng(0).uniform(0.0, 1.0, (30, 2))
GOOD = {"points": PTS, "volumes": 1 / 30, "h": 0.2, "delta": 1.3}


def _operators(**kw):
    args = dict(GOOD, **kw)
    return sm.Operators(args.pop("points"), args.pop("volumes"), **args)


# -- Operators: a table of bad arguments -------------------------------------------------
@pytest.mark.parametrize("kw, error, match", [
    ({"points": [[1, 2], [3]]}, ValueError, r"points could not be read as an array"),
    ({"points": np.zeros((0, 2))}, ValueError, r"points must hold at least one particle"),
    ({"points": np.zeros((3, 0))}, ValueError, r"points of dimension 0 is not supported"),
    ({"points": np.zeros((2, 2, 2))}, ValueError, r"points must have 2 dimension\(s\)"),
    ({"points": [[1, "a"]]}, TypeError, r"points must hold real numbers"),
    ({"points": {"a": 1}}, TypeError, r"points must hold real numbers"),
    ({"points": PTS * 1e200}, ValueError, r"points: coordinates up to .* overflow"),
    ({"volumes": np.ones((30, 2))}, ValueError, r"volumes must have 1 dimension"),
    ({"volumes": np.full(30, np.inf)}, ValueError, r"volumes must be finite \(entry 0 is inf"),
    ({"volumes": "voronoi2"}, ValueError, r"volumes='voronoi2' is not a volume estimator"),
    ({"volumes": np.ones(30, dtype=complex)}, TypeError, r"volumes must be real"),
    ({"volumes": 1e-300}, ValueError, r"volumes\[0\] = 1e-300 is 1e-299 times h\^d"),
    ({"volumes": 1e40}, ValueError, r"volumes\[0\] = 1e\+40 is 1e\+41 times h\^d"),
    ({"h": [0.1]}, ValueError, r"h must have shape \(30,\), got \(1,\)"),
    ({"h": np.full(30, -0.1)}, ValueError, r"h must be positive, got h\[0\] = -0.1"),
    ({"h": 1e-300}, ValueError, r"h=1e-300 with delta=1.3: the smoothing length"),
    ({"delta": 1e300}, ValueError, r"h=0.2 with delta=1e\+300: the smoothing length"),
    ({"delta": np.nan}, ValueError, r"delta must be finite and > 0, got nan"),
    ({"coords": ""}, ValueError, r"coords='' is not a known coordinate system"),
    ({"kernel": object()}, TypeError, r"kernel must be a name or a Kernel, got object"),
    ({"correction": "1"}, TypeError, r"correction must be an integer order or None, got str"),
    ({"correction": np.float64(1.0)}, TypeError, r"correction must be an integer order"),
    ({"targets": []}, ValueError, r"targets selects no particle"),
    ({"targets": np.zeros(30, bool)}, ValueError, r"targets selects no particle"),
    ({"targets": [1.5]}, TypeError, r"targets must be integer indices or a boolean mask"),
    ({"targets": [[0, 1]]}, ValueError, r"targets must be a 1-D array of indices"),
    ({"targets": [[0], [1, 2]]}, ValueError, r"targets could not be read as an array"),
    ({"dtype": "garbage"}, TypeError, r"dtype must be float32 or float64, got 'garbage'"),
    ({"dtype": np.complex128}, ValueError, r"dtype must be float32 or float64"),
    ({"max_block_pairs": 1.5}, ValueError, r"max_block_pairs must be a positive integer"),
    ({"search": None}, ValueError, r"search must be one of"),
    ({"memory_budget": "lots"}, ValueError, r"memory_budget='lots' is not a byte count"),
    ({"memory_budget": [1]}, TypeError, r"memory_budget must be a byte count"),
    ({"pattern": "x"}, TypeError, r"pattern must be a NeighbourPattern, got str"),
])
def test_operators_bad_arguments(kw, error, match):
    with pytest.raises(error, match=match):
        _operators(**kw).laplacian()


@pytest.mark.parametrize("value", [np.int64(1), np.int32(0), None])
def test_numpy_integer_correction(value):
    """numpy integers are integers (they were a TypeError)."""
    ops = _operators(correction=value)
    assert ops.correction.order == (None if value is None else int(value))


def test_operator_methods_bad_arguments():
    ops = _operators()
    with pytest.raises(ValueError, match=r"unknown operator 'hessian'"):
        ops.assemble("hessian")
    with pytest.raises(ValueError, match=r"lam must have shape \(30,\)"):
        ops.dissipation([1.0, 2.0])
    with pytest.raises(TypeError, match=r"lam must be an array of numbers, got NoneType"):
        ops.dissipation(None)
    with pytest.raises(ValueError, match=r"out must be a matrix returned by this object"):
        ops.dissipation(1.0, out=ops.laplacian().copy())
    with pytest.raises(ValueError, match=r"matrices\['laplacian'\] must be a csr_array"):
        ops.adopt({"laplacian": np.zeros((30, 30))})
    for bad in ("x", None, PTS):
        with pytest.raises(TypeError, match=r"particles must be a Particles set"):
            sm.Operators.from_particles(bad, delta=1.0)


# -- Operators: hypothesis fuzzing every argument ----------------------------------------
GARBAGE = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 40), st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(max_magnitude=10), st.text(max_size=6),
    st.lists(st.floats(-2, 2), max_size=4), st.lists(st.lists(st.integers(-1, 2), max_size=3),
                                                     max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.sampled_from([np.array([[np.nan, 0.0]]), np.ones((30, 2)), np.ones(30, bool),
                     np.arange(30), -np.ones(30), np.ones((30, 1)), np.float32(0.5),
                     np.int64(2), "cylindrical", "spherical", "quintic_spline", "float32",
                     "number_density", "1 KiB", "kdtree", object()]),
)
ARGUMENTS = ("points", "volumes", "h", "delta", "coords", "kernel", "correction", "targets",
             "dtype", "max_block_pairs", "search", "memory_budget", "pattern")


@FUZZ
@given(st.sampled_from(ARGUMENTS), GARBAGE)
def test_operators_fuzz(name, value):
    """Any value for any argument: finite matrices, or a ValueError/TypeError naming it."""
    try:
        ops = _operators(**{name: value})
        mats = ops.assemble("gradient", "laplacian")
    except (ValueError, TypeError) as exc:
        assert re.search(rf"\b{name}\b", str(exc)), f"{name}={value!r}: {exc}"
        return
    except MemoryBudgetError:  # a budget of a few bytes is a budget
        assert name == "memory_budget"
        return
    for m in mats.values():
        assert np.isfinite(m.data).all(), f"{name}={value!r}: non-finite entries"


# -- particle sets ---------------------------------------------------------------------------
@pytest.mark.parametrize("call, error, match", [
    (lambda: sm.lattice("a", 1, 0.1), ValueError, r"lower must be a number or one number per"),
    (lambda: sm.lattice(0, [[1]], 0.1), ValueError, r"upper must have one entry per axis"),
    (lambda: sm.lattice(0, 1, 1e-12), ValueError, r"h=1e-12 with ghost_layers=0 gives a "
                                                  r"lattice of 1e\+12 particles"),
    (lambda: sm.lattice([0] * 3, [1] * 3, 1e-4), ValueError, r"gives a lattice of 1e\+12"),
    (lambda: sm.lattice(0, 1, 0.1, ghost_layers=10**10), ValueError, r"ghost_layers=10000000000"),
    (lambda: sm.lattice(0, 1e300, 1e-10), ValueError, r"h=1e-10 .* lattice of inf particles"),
    (lambda: sm.lattice(0, 1, 0.1, ghost_layers=2.5), TypeError, r"ghost_layers must be a non-"),
    (lambda: sm.lattice(0, np.nan, 0.1), ValueError, r"need finite lower < upper"),
    (lambda: sm.jittered_lattice(0, 1, 0.1, 0.5), ValueError, r"fraction must be in \[0, 0.5\)"),
    (lambda: sm.jittered_lattice(0, 1, 0.1, 0.2, seed="x"), TypeError, r"seed must be None, an"),
    (lambda: sm.Particles([[0.0]], 1.0, interior=[1]), ValueError, r"interior must be a boolean"),
    (lambda: sm.Particles([[0.0]], [1.0, 2.0]), ValueError, r"volumes must have shape \(1,\)"),
])
def test_particle_sets_bad_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call()


# -- solvers ---------------------------------------------------------------------------------
A = sparse.csr_array(sparse.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(6, 6)))


@pytest.mark.parametrize("call, error, match", [
    (lambda: solve(np.eye(3), np.ones(3)), TypeError, r"matrix must be a scipy.sparse matrix"),
    (lambda: solve(sparse.csr_array((3, 4)), np.ones(3)), ValueError, r"non-empty square matrix"),
    (lambda: solve(A, np.ones(5)), ValueError, r"rhs must have shape \(6,\)"),
    (lambda: solve(A, np.r_[np.ones(5), np.nan]), ValueError, r"rhs must be finite"),
    (lambda: solve(A * np.inf, np.ones(6)), ValueError, r"matrix must be finite"),
    (lambda: solve(A, np.ones(6), method="lu"), ValueError, r"method must be one of"),
    (lambda: solve(A, np.ones(6), tol=0), ValueError, r"tol must be finite and > 0"),
    (lambda: solve(A, np.ones(6), maxiter=0), ValueError, r"maxiter must be a positive"),
    (lambda: solve(A, np.ones(6), on_failure="x"), ValueError, r"on_failure must be one of"),
    (lambda: solve(A, np.ones(6), x0=np.ones(2)), ValueError, r"x0 must have shape \(6,\)"),
    (lambda: direct_solve(sparse.csr_array((6, 6)), np.ones(6)), ValueError,
     r"matrix is singular"),
    (lambda: matrix_properties("A"), TypeError, r"matrix must be a scipy.sparse matrix"),
    (lambda: AMGSolver(sparse.csr_array((6, 6))), ValueError, r"rows are zero"),
])
def test_solver_bad_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call()


# -- boundary conditions -------------------------------------------------------------------
BC_LATTICE = sm.lattice([0.0, 0.0], [1.0, 1.0], 0.25, ghost_layers=2)


@pytest.mark.parametrize("call, error, match", [
    (lambda bc: sm.BoundaryConditions("x"), TypeError, r"particles must be a Particles set"),
    (lambda bc: bc.neumann(5, 0.0), ValueError, r"axis must be an integer in \[0, 2\), got 5"),
    (lambda bc: bc.neumann(0, "a"), TypeError, r"position must be a number, got str"),
    (lambda bc: bc.neumann(0, np.nan), ValueError, r"position must be finite, got nan"),
    (lambda bc: bc.neumann(0, 0.37), ValueError, r"xi_0 = 0.37 cuts the domain: .* from 0.125 "
                                                 r"to 0.875\)"),
    (lambda bc: bc.dirichlet("x"), TypeError, r"values must be a number or a callable"),
    (lambda bc: bc.dirichlet(np.ones(3)), ValueError, r"values must have shape \(64,\)"),
    (lambda bc: bc.dirichlet(np.nan).column_map(), ValueError, r"values must be finite"),
    (lambda bc: bc.mirror(0, 0.0, parity=2), ValueError, r"parity must be 1 or -1, got 2"),
    (lambda bc: bc.symmetry_axis(), ValueError, r"symmetry_axis needs cylindrical or spherical"),
    (lambda bc: bc.column_map(), ValueError, r"48 ghost particles have no boundary rule"),
])
def test_boundary_bad_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call(sm.BoundaryConditions(BC_LATTICE))


# -- expressions -----------------------------------------------------------------------------
@FUZZ
@given(st.text(alphabet="xyz0123456789.+-*/%()<=>,eE _abcdfghilnoprstw'", max_size=30))
def test_expression_fuzz(text):
    """Any text: parsed and evaluated to finite values, or an ExpressionError (a ValueError)."""
    x = np.linspace(-1.0, 2.0, 7)
    try:
        out = Expression(text, ("x", "y"), where="fields.f").evaluate({"x": x, "y": x})
    except ExpressionError as exc:
        assert str(exc).startswith("fields.f"), exc
        return
    assert out.shape == (7,) and np.isfinite(out).all()


# -- scenes ------------------------------------------------------------------------------------
SCENE = {
    "name": "fuzz",
    "domain": {"coords": "cylindrical", "lower": [0.0, 0.0], "upper": [1.0, 0.5]},
    "discretisation": {"h": [0.25], "delta": 1.5, "kernel": "cubic_spline", "correction": 0},
    "particles": {"source": "lattice", "ghost_layers": 4},
    "parameters": {"k": 2.0},
    "fields": {"f": "cos(k*r)*z", "V": ["r", "z"], "lam": "1 + r"},
    "outputs": [{"operator": "laplacian", "field": "f", "exact": "0"},
                {"operator": "divergence", "field": "V", "exact": "3"},
                {"operator": "dissipation", "field": "f", "lam": "lam", "name": "d"}],
    "problem": {"type": "poisson", "source": "1", "exact": "r",
                "boundary": {"axis": "symmetry",
                             "neumann": [{"axis": 1, "position": 0.0, "flux": "0"}]},
                "solver": {"tol": 1e-8, "maxiter": 50, "method": "auto"}},
    "output": {"plots": False, "vtk": False},
}


def _key_paths(d, prefix=()):
    if isinstance(d, dict):
        items = d.items()
    elif isinstance(d, list):
        items = enumerate(d)
    else:
        return
    for k, v in items:
        yield (*prefix, k)
        yield from _key_paths(v, (*prefix, k))


KEY_PATHS = list(_key_paths(SCENE))
KEY_PATH_START = re.compile(r"^(\w+|'[^']*'|\"[^\"]*\")(\[\d+\])?"
                            r"(\.(\w+|'[^']*'|\"[^\"]*\")(\[\d+\])?)*: ")


def _mutate(scene, mutations):
    d = copy.deepcopy(scene)
    for path, op, value in mutations:
        node = d
        try:
            for k in path[:-1]:
                node = node[k]
            if op == "set":
                node[path[-1]] = value
            elif op == "delete":
                del node[path[-1]]
            elif isinstance(node, dict):
                node["zz_unknown"] = value
        except (KeyError, IndexError, TypeError, ValueError):  # e.g. del on an array
            pass
    return d


@settings(derandomize=True, max_examples=600, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(KEY_PATHS), st.sampled_from(["set", "delete", "add"]),
                          GARBAGE | st.sampled_from(["1/0", "__import__('os')", "r**", "polar",
                                                     "npz", "heat", "gauss", "-1", "nan"])),
                min_size=1, max_size=3))
def test_scene_fuzz(mutations):
    """A valid scene with up to three keys replaced, deleted or added: valid, or a
    SceneError / ExpressionError (ValueErrors) whose message starts with the key path."""
    data = _mutate(SCENE, mutations)
    try:
        parse_scene(data)
    except (SceneError, ExpressionError) as exc:
        assert KEY_PATH_START.match(str(exc)), str(exc)


def test_mutated_scenes_that_parse_also_run():
    """A sample of mutated scenes that parse: they run (tiny h), or fail with a ValueError."""
    rng = np.random.default_rng(8)
    garbage = [None, True, -1, 0, 3, 0.3, 1e9, "x", "0", [], [0.5], {"a": 1}]
    ran = 0
    for _ in range(150):
        muts = [(KEY_PATHS[rng.integers(len(KEY_PATHS))], "set",
                 garbage[rng.integers(len(garbage))])]
        try:
            scene = parse_scene(_mutate(SCENE, muts))
        except ValueError:
            continue
        try:
            run_scene(scene, out_dir=False)
            ran += 1
        except ValueError as exc:
            assert str(exc), muts
    assert ran >= 5


def _write_scene(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


BASE_TOML = SCENE_1D


@pytest.fixture
def npz_files(tmp_path):
    """Good and bad .npz / .npy files next to the scenes."""
    (tmp_path / "corrupt.npz").write_bytes(b"PK\x03\x04garbage" * 10)
    np.savez(tmp_path / "fields.npz", f=np.ones(16), text=np.array(["a"] * 16))
    np.savez(tmp_path / "objects.npz", f=np.array([None] * 16, dtype=object))
    np.save(tmp_path / "plain.npy", np.ones(16))
    np.savez(tmp_path / "interior.npz", points=np.ones((4, 1)), volumes=np.ones(4),
             interior=np.array([2, 0, 1, 1]))
    return tmp_path


@pytest.mark.parametrize("replace, add, match", [
    (("f = \"x**2\"", "f = {file = \"corrupt.npz\", key = \"f\"}"), "",
     r"fields\.f\.file: .*corrupt\.npz is not a readable \.npz file"),
    (("f = \"x**2\"", "f = {file = \"plain.npy\", key = \"f\"}"), "",
     r"fields\.f\.file: .*plain\.npy is a single \.npy array"),
    (("f = \"x**2\"", "f = {file = \"objects.npz\", key = \"f\"}"), "",
     r"fields\.f: array 'f' in .* cannot be read \(Object arrays"),
    (("f = \"x**2\"", "f = {file = \"fields.npz\", key = \"text\"}"), "",
     r"fields\.f: array 'text' in .* must hold real numbers, got dtype <U1"),
    (("f = \"x**2\"", "f = {file = \".\", key = \"f\"}"), "",
     r"fields\.f\.file: .* cannot be read"),
    (("f = \"x**2\"", "f = {file = \"nope.npz\", key = \"f\"}"), "",
     r"fields\.f\.file: .*nope\.npz does not exist"),
    (None, "\n[particles]\nsource = \"npz\"\nfile = \"corrupt.npz\"\n",
     r"particles\.file: .*corrupt\.npz is not a readable \.npz file"),
    (None, "\n[particles]\nsource = \"npz\"\nfile = \"interior.npz\"\n",
     r"particles\.file: 'interior' in .* must be booleans \(or 0/1\), got values \[0, 1, 2\]"),
])
def test_scene_files_bad(npz_files, replace, add, match):
    text = BASE_TOML if replace is None else BASE_TOML.replace(*replace)
    scene = load_scene(_write_scene(npz_files, text + add))
    with pytest.raises(SceneError, match=match):
        run_scene(scene, out_dir=False)


def test_scene_file_unreadable(tmp_path):
    with pytest.raises(SceneError, match=r"cannot read the scene file"):
        load_scene(tmp_path)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00name = 1")
    with pytest.raises(SceneError, match=r"binary\.toml: not a UTF-8 text file"):
        load_scene(binary)


def test_corrupt_cache_is_ignored(npz_files):
    """A [cache] file that is not a saved-operator file: a warning, then a fresh assembly."""
    scene = load_scene(_write_scene(npz_files, BASE_TOML + "\n[cache]\nfile = \"corrupt.npz\"\n"))
    with pytest.warns(UserWarning, match=r"cache\.file: .*corrupt\.npz: not a readable "
                                         r"saved-operator file .*; assembling anew"):
        result = run_scene(scene, out_dir=False)
    assert result.assembled == ("laplacian",)


# -- the command line ----------------------------------------------------------------------------
def _cli(capsys, argv):
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, [line for line in err.splitlines() if line.strip()
            and not line.startswith(COMPILING)]


def _scene_argv(tmp_path, text):
    return ["run", _write_scene(tmp_path, text), "--out", tmp_path / "out", "--no-plots"]


CLI_CASES = {
    # argument parsing (argparse), one line instead of usage + error
    "no command": ([], r"sparse-meshfree: error: a command is required: bench, compare, info, "
                       r"memory, reproduce, run, verify"),
    "unknown command": (["nosuch"], r"argument COMMAND: invalid choice: 'nosuch'"),
    "unknown option": (["--bogus"], r"unrecognized arguments: --bogus"),
    "run without scene": (["run"], r"the following arguments are required: scene"),
    "--h not a number": (["run", "x.toml", "--h", "abc"], r"argument --h: invalid float"),
    "--dim 4": (["info", "--dim", "4"], r"argument --dim: invalid choice: 4"),
    "--preset": (["bench", "--preset", "x"], r"argument --preset: invalid choice: 'x'"),
    # values the parser accepts and the library rejects
    "info --h 0": (["info", "--h", "0"], r"h must be finite and > 0, got 0.0"),
    "info --h nan": (["info", "--h", "nan"], r"h must be finite and > 0, got nan"),
    "info --h 0.3": (["info", "--h", "0.3"], r"h=0.3 does not divide the side 1.0"),
    "info --h 1e-12": (["info", "--h", "1e-12"], r"gives a lattice of 1e\+12 particles"),
    "info --delta 1e9": (["info", "--delta", "1e9"], r"ghost_layers=3000000000 gives a lattice"),
    "info --delta -1": (["info", "--delta", "-1"], r"ghost_layers must be >= 0, got -3|delta"),
    "info --kernel": (["info", "--kernel", "gauss"], r"argument --kernel: invalid choice: 'gauss'"),
    "info spherical 2D": (["info", "--coords", "spherical", "--dim", "2"],
                          r"coords='spherical' with points of dimension 2"),
    "memory hessian": (["memory", "hessian"], r"unknown operator 'hessian'"),
    "memory --h 1e-5": (["memory", "--h", "1e-5"], r"gives a lattice of 1e\+15 particles"),
    "memory --delta nan": (["memory", "--delta", "nan"], r"cannot convert float NaN|delta"),
    "compare --cases": (["compare", "--cases", "nosuch"], r"--cases: unknown \['nosuch'\]"),
    "compare --schemes": (["compare", "--schemes", ","], r"--schemes: unknown ','"),
    "run missing file": (["run", "/nonexistent/x.toml"], r"No such file or directory"),
    "verify --dim 4": (["verify", "--dim", "4"], r"argument --dim: invalid choice: 4"),
    "verify spherical 2D": (["verify", "--dim", "2", "--coords", "spherical"],
                            r"coords='spherical' with points of dimension 2"),
    "verify --h 0": (["verify", "--dim", "1", "--h", "0"], r"h must be finite and > 0, got 0.0"),
    "verify --h 0.3": (["verify", "--dim", "1", "--h", "0.3"], r"h=0.3 does not divide"),
    "verify --delta -1": (["verify", "--dim", "1", "--delta", "-1"],
                          r"delta must be finite and > 0, got -1.0"),
    "verify --delta nan": (["verify", "--dim", "1", "--delta", "nan"],
                           r"delta must be finite and > 0, got nan"),
    "verify --coords": (["verify", "--dim", "1", "--coords", "polar"],
                        r"argument --coords: invalid choice: 'polar'"),
    "reproduce --dims 5": (["reproduce", "--dims", "5"], r"argument --dims: invalid choice: 5"),
}


@pytest.mark.parametrize("name", sorted(CLI_CASES))
def test_cli_errors(capsys, name):
    """Exit status 2 and one line on stderr that names the argument; no traceback."""
    argv, match = CLI_CASES[name]
    code, lines = _cli(capsys, argv)
    assert code == 2
    assert len(lines) == 1, lines
    assert re.search(match, lines[0]) and lines[0].startswith("sparse-meshfree"), lines[0]


SCENE_CLI_CASES = {
    "bad TOML": ("[domain\nx = 1", r"not valid TOML"),
    "h = 0": (BASE_TOML.replace("h = 0.1", "h = 0"), r"discretisation\.h: must be > 0, got 0"),
    "h = nan": (BASE_TOML.replace("h = 0.1", "h = nan"), r"discretisation\.h: must be a number"),
    "h does not divide": (BASE_TOML.replace("h = 0.1", "h = 0.3"),
                          r"discretisation\.h: h=0\.3 does not divide"),
    "ghost layers": (BASE_TOML + "\n[particles]\nghost_layers = 1000000000000\n",
                     r"discretisation\.h: the level h = 0\.1 with particles\.ghost_layers = "
                     r"1000000000000 would need about .* but the machine has .* available"),
    "negative radius": (BASE_TOML.replace("[domain]", "[domain]\ncoords = \"spherical\"")
                        .replace("lower = [0.0]", "lower = [-1.0]"),
                        r"domain\.lower: the radius must start at >= 0"),
    "log(x)": (BASE_TOML.replace('"x**2"', '"log(x)"'), r"fields\.f: 'log\(x\)' is not finite"),
    "import": (BASE_TOML.replace('"x**2"', "\"__import__('os')\""),
               r"fields\.f: unknown function '__import__'"),
    "huge lam": (BASE_TOML.replace('"laplacian"', '"dissipation"').replace('exact = "2"',
                                                                           'lam = "1e308"'),
                 r"lam: the dissipation overflows float64"),
    "zero conductivity": (BASE_TOML + '\n[problem]\ntype = "heat"\nconductivity = "0"\n'
                                      'heat_source = "1"\nexact = "x"\n',
                          r"problem: matrix is singular: \d+ of its 10 rows are zero"),
    "pure Neumann": (BASE_TOML + '\n[problem]\ntype = "poisson"\nsource = "1"\nexact = "x"\n'
                                 '[[problem.boundary.neumann]]\naxis = 0\nposition = 0\n'
                                 '[[problem.boundary.neumann]]\naxis = 0\nposition = 1\n',
                     r"problem: matrix is singular: .* constants there are in its null space"),
    "maxiter 0": (BASE_TOML + '\n[problem]\ntype = "poisson"\nsource = "1"\nexact = "x"\n'
                              '[problem.solver]\nmaxiter = 0\n',
                  r"problem\.solver\.maxiter: must be >= 1, got 0"),
}


@pytest.mark.parametrize("name", sorted(SCENE_CLI_CASES))
def test_cli_scene_errors(tmp_path, capsys, name):
    text, match = SCENE_CLI_CASES[name]
    code, lines = _cli(capsys, _scene_argv(tmp_path, text))
    errors = [line for line in lines if ": error: " in line]
    assert code == 2 and len(errors) == 1 and lines[-1] == errors[0], lines
    assert errors[0].startswith("sparse-meshfree run: error: ")
    assert re.search(match, errors[0]), errors[0]


def test_cli_unwritable_outputs(tmp_path, capsys):
    """--out on a file, --summary-json on a directory: one line, the path named."""
    scene = _write_scene(tmp_path, BASE_TOML)
    (tmp_path / "taken").write_text("")
    for extra in (["--out", tmp_path / "taken"],
                  ["--out", tmp_path / "out", "--summary-json", tmp_path]):
        code, lines = _cli(capsys, ["run", scene, "--no-plots", *extra])
        assert code == 2 and re.search(r"error: .*" + re.escape(str(tmp_path)), lines[-1]), lines
        assert re.search(r"is a (file|directory), not a", lines[-1]), lines


def test_cli_non_convergence_is_one_warning_line(tmp_path, capsys):
    """A problem that does not converge: the run finishes, one warning line says so."""
    text = BASE_TOML + ('\n[problem]\ntype = "poisson"\nsource = "1"\nexact = "x"\n'
                        '[problem.solver]\nmaxiter = 1\ntol = 1e-30\n')
    code, lines = _cli(capsys, _scene_argv(tmp_path, text))
    warned = [line for line in lines if "warning" in line]
    assert code == 0 and len(warned) == 1
    assert re.search(r"sparse-meshfree run: warning: cg\+sa did not converge: .* \(maxiter 1\)",
                     warned[0])


def test_cli_memory_default_operator(capsys):
    """``memory`` without operators estimates the Laplacian (it was a usage error)."""
    assert main(["memory", "--dim", "2", "--h", "0.05"]) == 0
    assert "laplacian" in capsys.readouterr().out


def test_cli_process_has_no_traceback(tmp_path):
    """The real process: exit status 2, one line on stderr, no traceback, also on a fresh
    installation (an empty cache): the CLI compiles nothing before it reads its file (an
    import-time kernel evaluation in ``paper/evidence.py`` once compiled the kernel and
    wrote the compile note first)."""
    out = subprocess.run([sys.executable, "-m", "sparse_meshfree", "run",
                          str(tmp_path / "missing.toml")], capture_output=True, text=True,
                         cwd=str(tmp_path), env={"PYTHONPATH": str(_repo_root()),
                                                 "NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr, out.stderr
    assert "missing.toml" in out.stderr


def _repo_root():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]
