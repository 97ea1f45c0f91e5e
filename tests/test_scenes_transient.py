"""Scenes with ``[problem] type = "transient_heat"``: what is assembled and refilled for each
kind of conductivity, what summary.json and results.npz hold, and the scene's errors."""

from __future__ import annotations

import json
from pathlib import Path

import meshio
import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.scenes.runner import run_scene
from sparse_meshfree.scenes.schema import SceneError, load_scene, parse_scene

SCENES = Path(__file__).resolve().parent.parent / "examples" / "scenes"

#: u = exp(-t) cos(pi x / 2) on [0, 1] x [0, 0.5] (zero flux at x = 0), for any
#: lambda(x, t) built so that q = u_t - div(lambda grad u) is exact; here lambda depends on
#: nothing, on x, on t, or on u (q then written with u_x = -(pi/2) exp(-t) sin(pi x / 2)).
U = "exp(-t)*cos(pi*x/2)"
UX = "(-(pi/2)*exp(-t)*sin(pi*x/2))"
UXX = f"(-(pi/2)**2*{U})"
CONDUCTIVITIES = {
    # name: (conductivity, its x-derivative as an expression, operators, refills)
    "constant": ("2.5", "0", {"laplacian"}),
    "space": ("1 + x**2", "2*x", {"dissipation"}),
    "time": ("1 + t*x", "t", {"dissipation"}),
    "solution": ("1 + u**2", f"2*{U}*{UX}", {"dissipation"}),
}


def _scene(kind, steps=4, nonlinear="newton", **time):
    lam, lam_x, _ = CONDUCTIVITIES[kind]
    lam_exact = lam.replace("u", f"({U})")
    source = f"-{U} - ({lam_exact})*{UXX} - ({lam_x})*{UX}"
    return parse_scene({
        "name": f"transient_{kind}",
        "domain": {"lower": [0.0, 0.0], "upper": [1.0, 0.5]},
        "discretisation": {"h": 0.0625, "delta": 1.5217376244},
        "problem": {"type": "transient_heat", "conductivity": lam, "heat_source": source,
                    "exact": U, "boundary": {"neumann": [{"axis": 0, "position": 0.0}]},
                    "time": {"end": 0.2, "nonlinear": nonlinear, **time,
                             **({"steps": steps} if steps else {})}},
    })


@pytest.mark.parametrize("kind", sorted(CONDUCTIVITIES))
def test_each_conductivity_assembles_and_refills_what_it_needs(kind, tmp_path):
    scene = _scene(kind)
    wanted = CONDUCTIVITIES[kind][2]
    assert set(scene.operators_needed) == wanted
    result = run_scene(scene, out_dir=tmp_path, plots=False)
    assert set(result.assembled) == wanted
    assert set(result.skipped) == set(sm.OPERATOR_NAMES) - wanted
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["assembled"]) == wanted
    pr = summary["levels"][0]["problem"]
    assert pr["time_steps"] == 4 and pr["operators"] == sorted(wanted)
    refills = pr["refills"]
    # BDF2: a backward-Euler first step, then BDF2: two stage matrices at a fixed dt
    if kind == "constant":  # the Laplacian times 2.5: nothing refilled
        assert refills["dissipation"] == 0 and refills["fold"] == 2
    elif kind == "space":  # assembled once
        assert refills["dissipation"] == 1 and refills["fold"] == 2
    elif kind == "time":  # once per time level t_1 ... t_4
        assert refills["dissipation"] == 4 and refills["fold"] == 4
    else:  # per evaluated iterate; the Newton term per iteration
        assert refills["dissipation"] == pr["nonlinear_iterations"] + 4
        assert refills["dissipation_jacobian"] == pr["nonlinear_iterations"]
    if kind != "solution":
        assert refills["dissipation_jacobian"] == 0 and pr["nonlinear_iterations"] == 4
    assert pr["solver"]["solves"] == pr["nonlinear_iterations"] and pr["solver_setups"] >= 1
    if kind in ("constant", "space"):  # the BDF2 matrix solved with the first step's set-up
        assert (pr["solver_setups"], pr["solver_reuses"]) == (1, 1)
    assert pr["error"] < 2e-3 and refills["boundary"] == 4  # the Dirichlet ghosts use t
    assert summary["levels"][0]["operators"].keys() == wanted


def test_transient_scene_outputs(tmp_path):
    scene = load_scene(SCENES / "transient_heat.toml")
    result = run_scene(scene, h=[0.0625], out_dir=tmp_path, vtk=True)
    pr = result.levels[0].problem
    with np.load(tmp_path / "results.npz") as z:
        np.testing.assert_array_equal(z["L0.solution"], pr["solution"])
        times, series, z_points = z["L0.times"], z["L0.series"], z["L0.points"]
        np.testing.assert_array_equal(series[-1], z["L0.solution"])
        assert times[0] == 0.0 and times[-1] == 0.25 and len(times) == 5  # every 2 of 8 steps
        assert series.shape == (5, len(z["L0.points"]))
        assert z["L0.series_error"][-1] == pytest.approx(pr["error"])
    with meshio.xdmf.TimeSeriesReader(tmp_path / "L0.xdmf") as reader:  # through meshio
        points, _ = reader.read_points_cells()
        assert reader.num_steps == len(times)
        for k in range(reader.num_steps):
            t, point_data, _ = reader.read_data(k)
            assert t == times[k]
            np.testing.assert_allclose(point_data["solution"], series[k])
    np.testing.assert_allclose(points[:, :z_points.shape[1]], z_points)
    mesh = meshio.read(tmp_path / "L0.vtu")
    np.testing.assert_allclose(mesh.point_data["solution"], pr["solution"])
    assert (tmp_path / "history.png").stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    pr = summary["levels"][0]["problem"]
    assert pr["time_steps"] == 8 and pr["nonlinear_iterations"] >= 8
    assert pr["refills"]["dissipation_jacobian"] == pr["nonlinear_iterations"]
    assert pr["error"] < 1e-2


def test_transient_scene_converges_in_space():
    """The example scene: nonlinear r-z, second order in h at a fixed small dt."""
    result = run_scene(load_scene(SCENES / "transient_heat.toml"), h=[1 / 16, 1 / 32, 1 / 64],
                       out_dir=False)
    assert result.orders["solution"]["slope"].value >= 1.9, result.orders


def test_picard_and_adaptive_scenes():
    newton = run_scene(_scene("solution"), out_dir=False).levels[0].problem
    picard = run_scene(_scene("solution", nonlinear="picard"), out_dir=False).levels[0].problem
    assert picard["error"] == pytest.approx(newton["error"], rel=1e-3)
    assert picard["nonlinear_iterations"] > newton["nonlinear_iterations"]
    adaptive = run_scene(_scene("solution", steps=None, adaptive=True, rtol=1e-4),
                         out_dir=False).levels[0].problem
    assert adaptive["adaptive"] and adaptive["time_steps"] > 2 and adaptive["error"] < 2e-3


@pytest.mark.parametrize("change, match", [
    ({"time": {"end": 1.0}}, r"problem\.time\.steps: is missing"),
    ({"time": {"end": 0.0, "steps": 2}}, r"problem\.time\.end: must be after time\.start"),
    ({"time": {"end": 1.0, "adaptive": True, "scheme": "crank_nicolson"}},
     r"problem\.time\.adaptive: needs scheme = 'bdf2'"),
    ({"time": {"end": 1.0, "steps": 2, "scheme": "rk4"}}, r"problem\.time\.scheme: 'rk4' is not"),
    ({"time": {"end": 1.0, "steps": 2, "nonlinear": "jfnk"}}, r"problem\.time\.nonlinear"),
    ({"time": {"end": 1.0, "steps": 2, "output_every": 0}},
     r"problem\.time\.output_every: must be >= 1"),
    ({"time": None}, r"problem\.time: is missing"),
    ({"source": "1"}, r"problem\.source: is not used by type = 'transient_heat'"),
    ({"initial": "u + 1", "exact": None}, r"problem\.initial: unknown name 'u'"),
    ({"exact": "x", "initial": None, "conductivity": "1 + w"},
     r"problem\.conductivity: unknown name 'w'"),
])
def test_bad_transient_scene_names_the_key(change, match):
    problem = {"type": "transient_heat", "conductivity": "1 + u", "exact": "x + t",
               "time": {"end": 1.0, "steps": 2}}
    problem.update(change)
    problem = {k: v for k, v in problem.items() if v is not None}
    with pytest.raises(SceneError, match=match):
        parse_scene({"domain": {"lower": [0.0], "upper": [1.0]},
                     "discretisation": {"h": 0.1, "delta": 1.0}, "problem": problem})


def test_parameters_may_not_be_called_t_or_u():
    with pytest.raises(SceneError, match=r"parameters\.t: clashes with the name of the time"):
        parse_scene({"domain": {"lower": [0.0], "upper": [1.0]},
                     "discretisation": {"h": 0.1, "delta": 1.0}, "parameters": {"t": 1.0},
                     "problem": {"type": "transient_heat", "conductivity": "1", "exact": "x",
                                 "time": {"end": 1.0, "steps": 2}}})
