"""Each example at a small size: solution order >= 1.8 over >= 3 levels, AMG iterations
to 1e-8 growing by less than 1.5x from the coarsest to the finest level."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
sys.path.insert(0, str(EXAMPLES))

_common = importlib.import_module("_common")

#: (example, finest cells per unit length, levels); the coarsest level has
#: 32 cells per unit length (16 across the 2D domains' short side).
RUNS = [("poisson_2d", 128, 3), ("poisson_radial", 128, 3), ("heat_steady", 128, 3),
        ("poisson_irregular", 128, 3)]


@pytest.fixture(scope="module", params=RUNS, ids=[r[0] for r in RUNS])
def results(request):
    name, size, levels = request.param
    return name, importlib.import_module(name).main(size=size, levels=levels, verbose=False)


def test_solution_order(results):
    name, cases = results
    for case, levels in cases.items():
        h = [lv.h for lv in levels]
        err = [lv.error for lv in levels]
        slope, pairwise = _common.observed_orders(h, err)
        fitted = np.polyfit(np.log(h), np.log(err), 1)[0]  # the same slope, independently
        assert len(levels) >= 3
        assert fitted == pytest.approx(slope)
        assert slope >= 1.8 and pairwise.min() >= 1.8, (
            f"{name} / {case}: observed order {slope:.3f} (least squares), Eq. 38 between "
            f"levels {np.round(pairwise, 3).tolist()}, errors {err}")
        assert levels[-1].error < 2e-3 * max(1.0, levels[0].error), f"{name} / {case}: {err}"


def test_iterations_and_residuals(results):
    name, cases = results
    for case, levels in cases.items():
        its = [lv.iterations for lv in levels]
        growth = its[-1] / its[0]
        assert growth < 1.5, f"{name} / {case}: AMG iterations {its} grow {growth:.2f}x"
        for lv in levels:
            assert lv.residual <= 1e-8, f"{name} / {case}: residual {lv.residual:.2e}"
            if lv.direct_difference is not None:  # small levels are cross-checked with SuperLU
                assert lv.direct_difference < 1e-6, f"{name} / {case}: {lv.direct_difference}"


def test_delta_is_where_the_lattice_moment_is_one():
    delta = _common.exact_moment_delta(2, (1.5, 1.6))
    assert abs(_common.lattice_moment(2, delta) - 1.0) < 1e-12
    assert abs(_common.lattice_moment(1, 1.0) - 1.0) < 1e-12
    assert _common.lattice_moment(2, 1.5) == pytest.approx(1.00327, abs=1e-5)  # the notes' value


def test_paper_delta_shows_the_convergence_block():
    """At delta = 1.5 the lattice moment is 1.0033: the error stops falling (it grows from
    h = 1/128 to 1/256), so the order check above would fail there."""
    poisson_2d = importlib.import_module("poisson_2d")
    levels = poisson_2d.main(size=256, levels=3, verbose=False, delta=1.5)["cartesian 2D"]
    err = [lv.error for lv in levels]
    slope, pairwise = _common.observed_orders([lv.h for lv in levels], err)
    assert slope < 1.8 and pairwise[-1] < 0.0, f"order {slope:.3f}, {pairwise}, errors {err}"
    floor = (1.0 - 1.0 / _common.lattice_moment(2, 1.5)) * (2 / np.pi) ** 2  # mean |u| = 4/pi^2
    assert 0.3 * floor < err[-1] < floor, f"error {err[-1]:.3e} against the floor {floor:.3e}"


def test_solver_matrices_script():
    """The measurements behind docs/solvers.md, at a small size."""
    sm_script = importlib.import_module("solver_matrices")
    out = sm_script.main(size=32, levels=3, verbose=False, plateau_size=64, plateau_levels=3)
    props = out["properties"]
    for name, (p, scaled) in props.items():
        assert p.m_matrix, name
        if scaled is not None:
            assert not p.symmetric and scaled < 1e-12, name
    assert props["poisson_2d: cartesian 2D"][0].symmetric
    assert not props["poisson_2d with 1 ghost layer"][0].symmetric
    for delta, moment, _ in out["roots"]:
        assert abs(moment - 1.0) < 1e-12, delta


def test_transient_heat_example():
    """Temporal orders 1, 2, 2 in r-z (nonlinear lambda); the heated cylinder against its
    independent 1D radial reference and the Kirchhoff steady solution."""
    example = importlib.import_module("transient_heat")
    out = example.main(size=16, verbose=False)
    for scheme, order in (("backward_euler", 1), ("crank_nicolson", 2), ("bdf2", 2)):
        got = out["axis"][scheme]
        assert abs(got["order"] - order) < 0.15, (scheme, got["order"], got["pairwise"])
        rows = got["rows"]
        assert all(r["reuses"] > 3 * r["setups"] for r in rows), rows
    cy = out["cylinder"]
    assert cy["steady_error"] < 3e-3, cy["steady_error"]
    late = [r["max_difference"] for r in cy["rows"] if r["t"] >= 0.1]
    assert max(late) < 3e-3, cy["rows"]
    assert max(r["z_spread"] for r in cy["rows"]) < 1e-8  # no z dependence appears
    assert cy["rejected"] < cy["steps"] / 5 and cy["step_sizes"][1] > 1e3 * cy["step_sizes"][0]


@pytest.mark.slow
def test_transient_heat_example_at_64():
    """The example as docs/transient.md quotes it (h = 1/64)."""
    out = importlib.import_module("transient_heat").main(size=64, verbose=False)
    for scheme, order in (("backward_euler", 1), ("crank_nicolson", 2), ("bdf2", 2)):
        assert abs(out["axis"][scheme]["order"] - order) < 0.35, out["axis"][scheme]
    cy = out["cylinder"]
    assert cy["steady_error"] < 3e-4 and max(r["max_difference"] for r in cy["rows"]) < 1.5e-3


def test_annulus_flux_example():
    """Flux and Robin rows without ghosts (issue 23): correction 3 near order 3, correction 1
    near order 1, at a small size."""
    out = importlib.import_module("annulus_flux").main(size=32, levels=3, verbose=False)
    for case in ("dirichlet", "robin"):
        third, first = out[(case, 3)], out[(case, 1)]
        assert third["order"] >= 2.5, (case, third)
        assert 0.8 <= first["order"] <= 1.3, (case, first)
        assert third["error"][-1] < first["error"][-1] / 50, (case, third, first)
        assert max(third["iterations"]) <= 100, third


def test_rz_ball_reaches_order_3_at_the_axis():
    """The ball in r-z without ghosts (issue 23): correction 3 near order 3 with particles on
    the axis, correction 1 near order 2, the default solve in few iterations."""
    out = importlib.import_module("rz_ball").main(size=32, levels=2, verbose=False)
    third, first = out[3], out[1]
    assert third["order"] >= 2.8, third
    assert 1.5 <= first["order"] <= 2.5, first
    assert third["axis_error"][-1] <= third["error"][-1]
    assert max(third["iterations"] + first["iterations"]) <= 100, (third, first)


def test_sphere_heat_reads_its_stl_and_writes_a_series(tmp_path, monkeypatch):
    """3D heat on a mesh read from an STL file the example writes (issue 23): Robin rows on
    the surface, BDF2's time order, the XDMF series readable by meshio."""
    meshio = pytest.importorskip("meshio")
    mod = importlib.import_module("sphere_heat")
    monkeypatch.setattr(mod, "OUTPUT", str(tmp_path))
    out = mod.main(size=6, verbose=False)
    assert (tmp_path / "sphere.stl").is_file()
    assert 1.8 <= out["order"] <= 2.3, out
    assert max(out["error"]) < 1e-2, out
    with meshio.xdmf.TimeSeriesReader(str(out["files"][0])) as reader:
        points, _ = reader.read_points_cells()
        assert reader.num_steps == 21 and len(points) == out["particles"].n
        t, data, _ = reader.read_data(reader.num_steps - 1)
        assert t == pytest.approx(0.5) and {"u", "error", "normals"} <= set(data)


#: Every script of examples/ with its smallest arguments (as typed after the script's name),
#: and the figure it writes under ./sparse-meshfree-output/examples/ (None: none).
SCRIPTS = {"poisson_2d.py": (["32"], "poisson_2d.png"),
           "poisson_radial.py": (["32"], "poisson_radial.png"),
           "heat_steady.py": (["32"], "heat_steady.png"),
           "poisson_irregular.py": (["32"], "poisson_irregular.png"),
           "solver_matrices.py": (["32", "64", "3"], None),
           "transient_heat.py": (["16"], "transient_heat.png"),
           "transient_orders.py": (["32"], None),  # 16: one spatial level, no order
           "annulus_flux.py": (["32"], None),
           "graded_disc.py": (["32"], "graded_disc.png"),
           "rz_ball.py": (["32"], "rz_ball.png"),
           "sphere_heat.py": (["6"], "sphere_heat.png")}


def test_every_script_is_listed():
    assert sorted(SCRIPTS) == sorted(p.name for p in EXAMPLES.glob("[!_]*.py"))


@pytest.fixture(scope="module")
def example_copy(tmp_path_factory):
    """A git repository holding a copy of examples/ and the .gitignore, nothing changed."""
    import shutil
    import subprocess

    repo = tmp_path_factory.mktemp("examples-copy")
    shutil.copytree(EXAMPLES, repo / "examples",
                    ignore=shutil.ignore_patterns("__pycache__", "*.png"))
    shutil.copy2(EXAMPLES.parent / ".gitignore", repo / ".gitignore")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "copy"]):
        subprocess.run(git + args, cwd=repo, check=True, capture_output=True)
    return repo


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_script_writes_only_under_the_output_directory(script, example_copy, monkeypatch,
                                                       capsys):
    """The script run as ``python examples/SCRIPT ARGS`` from the root of a checkout (its
    copy): afterwards ``git status`` shows no change, and what it wrote is under the
    gitignored ./sparse-meshfree-output/."""
    import runpy
    import subprocess

    args, figure = SCRIPTS[script]
    monkeypatch.chdir(example_copy)
    monkeypatch.setattr(sys, "argv", [f"examples/{script}", *args])
    runpy.run_path(str(example_copy / "examples" / script), run_name="__main__")
    capsys.readouterr()
    status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"],
                            cwd=example_copy, capture_output=True, text=True, check=True).stdout
    assert status == "", status
    ignored = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=example_copy,
                             capture_output=True, text=True, check=True).stdout.split("\n")
    assert set(filter(None, ignored)) <= {"!! sparse-meshfree-output/",
                                          "!! examples/__pycache__/"}, ignored
    if figure is not None:
        assert (example_copy / "sparse-meshfree-output" / "examples" / figure).stat().st_size


def test_graded_disc(tmp_path, monkeypatch):
    """examples/graded_disc.py at its smallest size: the fill's figures and the solve."""
    monkeypatch.chdir(tmp_path)  # it writes under ./sparse-meshfree-output/
    out = importlib.import_module("graded_disc").main(size=32, verbose=False)
    q = out["quality"]
    assert q.nn_within >= 0.99 and q.coverage <= 1.0, q
    assert q.boundary_offset <= 1e-9 and q.normal_error <= 1e-3, q
    assert out["error"] < 1e-3 and out["iterations"] < 50, out  # 6.6e-4 in 8 iterations
    assert (tmp_path / "sparse-meshfree-output" / "examples" / "graded_disc.npz").exists()
