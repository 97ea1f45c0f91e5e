"""Scenes: validation errors name the key path; runs assemble exactly what is needed."""

from __future__ import annotations

import json
from pathlib import Path

import meshio
import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.cli import main as cli_main
from sparse_meshfree.scenes import storage
from sparse_meshfree.scenes.expressions import Expression, ExpressionError
from sparse_meshfree.scenes.runner import run_scene
from sparse_meshfree.scenes.schema import SceneError, load_scene, parse_scene

SCENES = Path(__file__).resolve().parent.parent / "examples" / "scenes"

#: scene file -> (small resolution levels, operators that must be assembled)
EXPECTED = {
    "table2_cartesian.toml": ([0.1, 0.05], {"interpolation", "divergence", "laplacian",
                                            "dissipation"}),
    "table2_cylindrical.toml": ([0.1, 0.05], {"interpolation", "divergence", "laplacian",
                                              "dissipation"}),
    "table2_spherical.toml": ([0.1, 0.05], {"interpolation", "divergence", "laplacian",
                                            "dissipation"}),
    "table4_cartesian.toml": ([0.1, 0.05], {"interpolation", "curl", "divergence", "laplacian",
                                            "dissipation"}),
    "table4_cylindrical.toml": ([0.1, 0.05], {"interpolation", "curl", "divergence",
                                              "laplacian", "dissipation"}),
    "table6_delta20.toml": ([0.25, 0.125], {"interpolation", "gradient", "curl", "divergence",
                                            "laplacian", "dissipation"}),
    "table6_delta25.toml": ([0.25], {"interpolation", "gradient", "curl", "divergence",
                                     "laplacian", "dissipation"}),
    "interpolation_only.toml": ([0.1, 0.05], {"interpolation"}),
    "poisson_2d.toml": ([0.0625, 0.03125], {"laplacian"}),
    "poisson_2d_consistent.toml": ([0.0625, 0.03125], {"laplacian"}),
    "poisson_radial.toml": ([0.0625, 0.03125], {"laplacian"}),
    "heat_steady.toml": ([0.0625, 0.03125], {"dissipation"}),
    "transient_heat.toml": ([0.0625, 0.03125], {"dissipation"}),
    "poisson_disc_hole.toml": ([0.1, 0.05], {"laplacian"}),
}


def test_every_example_scene_is_covered():
    assert {p.name for p in SCENES.glob("*.toml")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_example_scene_runs_and_assembles_exactly(name, tmp_path):
    levels, wanted = EXPECTED[name]
    scene = load_scene(SCENES / name)
    assert set(scene.operators_needed) == wanted
    result = run_scene(scene, h=levels, out_dir=tmp_path, plots=False)
    assert set(result.assembled) == wanted
    assert set(result.skipped) == set(sm.assembly.OPERATOR_NAMES) - wanted
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["assembled"]) == wanted
    for lv in result.levels:
        for out in lv.outputs.values():
            assert np.isfinite(out["value"]).all()
            if out["exact"] is not None:
                assert out["relative_error"] < 0.5, (name, out["relative_error"])


@pytest.mark.parametrize("name", ["poisson_2d.toml", "poisson_radial.toml", "heat_steady.toml",
                                  "poisson_2d_consistent.toml"])
def test_problem_scenes_converge(name):
    """Solution error falls at second order over three levels; AMG converges."""
    scene = load_scene(SCENES / name)
    result = run_scene(scene, h=[1 / 16, 1 / 32, 1 / 64], out_dir=False)
    assert all(lv.problem["converged"] for lv in result.levels)
    assert result.orders["solution"]["slope"].value >= 1.8, result.orders
    assert result.orders["solution"]["p_hat"].value >= 1.8, result.orders


def test_poisson_scene_matches_the_example():
    """The scene and examples/poisson_2d.py solve the same system."""
    import sys

    sys.path.insert(0, str(SCENES.parent))
    try:
        import poisson_2d
    finally:
        sys.path.pop(0)
    levels = poisson_2d.main(size=32, levels=1, verbose=False)["cartesian 2D"]
    result = run_scene(load_scene(SCENES / "poisson_2d.toml"), h=[1 / 32], out_dir=False)
    assert result.levels[0].problem["error"] == pytest.approx(levels[0].error, rel=1e-6)


def test_interpolation_only_scene_builds_no_derivative(tmp_path):
    scene = load_scene(SCENES / "interpolation_only.toml")
    result = run_scene(scene, h=[0.1], out_dir=False)
    assert result.assembled == ("interpolation",)
    assert "gradient" in result.skipped and "laplacian" in result.skipped


def test_table2_scene_matches_direct_operator_use():
    """The scene path gives the same error as calling the operators by hand."""
    scene = load_scene(SCENES / "table2_cylindrical.toml")
    result = run_scene(scene, h=[0.02], out_dir=False)
    p = sm.lattice([0.0], [1.0], 0.02, ghost_layers=3, coords="cylindrical")
    ops = sm.Operators.from_particles(p, delta=1.0)
    r = p.points[:, 0]
    a = 2.5 * np.pi
    f = r**2 * np.sin(a * r)
    ri = r[p.interior]
    fp = 2 * ri * np.sin(a * ri) + a * ri**2 * np.cos(a * ri)
    fpp = 2 * np.sin(a * ri) + 4 * a * ri * np.cos(a * ri) - a * a * ri**2 * np.sin(a * ri)
    err = np.mean(np.abs(ops.laplacian() @ f - (fpp + fp / ri)))
    assert result.levels[0].outputs["laplacian"]["error"] == pytest.approx(err, rel=1e-12)


def test_cli_run_summary_json(tmp_path, capsys):
    out = tmp_path / "s.json"
    code = cli_main(["run", str(SCENES / "interpolation_only.toml"), "--h", "0.1", "0.05",
                     "--out", str(tmp_path / "res"), "--summary-json", str(out), "--vtk"])
    assert code == 0
    s = json.loads(out.read_text())
    assert s["assembled"] == ["interpolation"]
    assert "gradient" in s["skipped"]
    assert len(s["levels"]) == 2 and s["orders"]["interpolation_u"]["slope"]["value"] > 1.5
    assert s["orders"]["interpolation_u"]["p_hat"]["label"] == \
        "p-hat (Eq. 38, h = 0.1 -> 0.05)"
    text = capsys.readouterr().out
    assert "assembled: interpolation" in text and "skipped:" in text
    mesh = meshio.read(tmp_path / "res" / "L1.vtu")  # written through meshio
    with np.load(tmp_path / "res" / "results.npz") as z:
        np.testing.assert_allclose(mesh.points[:, 0], z["L1.points"][:, 0])
        np.testing.assert_allclose(mesh.point_data["interpolation_u"], z["L1.interpolation_u"])
    assert (tmp_path / "res" / "interpolation_u.png").exists()


# -- saving and reusing operators ---------------------------------------------
def _scene(**changes):
    data = {
        "domain": {"coords": "cartesian", "lower": [0.0, 0.0], "upper": [1.0, 1.0]},
        "discretisation": {"h": 0.1, "delta": 1.5},
        "fields": {"f": "sin(pi*x)*sin(pi*y)"},
        "outputs": [{"operator": "laplacian", "field": "f",
                     "exact": "-2*pi**2*sin(pi*x)*sin(pi*y)"}],
    }
    for path, value in changes.items():
        node = data
        keys = path.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is None:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    return data


def test_saved_operators_are_reused_and_invalidated(tmp_path):
    cache = "ops.npz"
    first = run_scene(parse_scene(_scene(**{"cache.file": cache}), base=tmp_path), out_dir=False)
    assert first.assembled == ("laplacian",) and first.loaded == ()
    written = (tmp_path / cache).stat().st_mtime_ns
    again = run_scene(parse_scene(_scene(**{"cache.file": cache}), base=tmp_path), out_dir=False)
    assert again.assembled == () and again.loaded == ("laplacian",)
    assert (tmp_path / cache).stat().st_mtime_ns == written  # a loaded cache is not rewritten
    assert again.levels[0].outputs["laplacian_f"]["error"] == \
        first.levels[0].outputs["laplacian_f"]["error"]
    changed = run_scene(parse_scene(_scene(**{"cache.file": cache,
                                              "discretisation.delta": 1.6}), base=tmp_path),
                        out_dir=False)
    assert changed.assembled == ("laplacian",) and changed.loaded == ()


def test_storage_roundtrip_and_dissipation_without_search(tmp_path):
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 0.1, ghost_layers=3)
    ops = sm.Operators.from_particles(p, delta=1.5)
    lam = np.linspace(1.0, 2.0, p.n)
    ref = ops.dissipation(lam).toarray()
    storage.save_operators(ops, tmp_path / "o.npz", names=["dissipation", "gradient"])
    fresh = sm.Operators.from_particles(p, delta=1.5)
    assert set(storage.load_operators(fresh, tmp_path / "o.npz")) == {"dissipation",
                                                                        "gradient"}
    np.testing.assert_array_equal(fresh.dissipation(lam).toarray(), ref)
    # the load ran the neighbour search to check the file's pattern against the particles
    # (issue 24: cheaper than checking every stored pair), and the dissipation shares it
    assert fresh._pattern is not None
    assert np.shares_memory(fresh.dissipation(lam).indices, fresh.pattern.indices)
    moved = sm.Operators(p.points + 1e-9, p.volumes, h=0.1, delta=1.5, targets=p.interior)
    assert storage.load_operators(moved, tmp_path / "o.npz") == ()
    other = sm.Operators.from_particles(p, delta=1.5, correction=1)
    assert storage.load_operators(other, tmp_path / "o.npz") == ()


# -- bad scenes ---------------------------------------------------------------
@pytest.mark.parametrize("changes, match", [
    ({"domain.colour": "red"}, r"domain\.colour: unknown key; allowed keys of domain: coords, "
                               r"lower, upper"),
    ({"solver": {}}, r"solver: unknown key; allowed keys: name, description, domain"),
    ({"domain.lower": None}, r"domain\.lower: is missing"),
    ({"discretisation": None}, r"discretisation: is missing"),
    ({"discretisation.h": -0.1}, r"discretisation\.h: must be > 0, got -0\.1"),
    ({"discretisation.h": [0.1, "x"]}, r"discretisation\.h\[1\]: must be a number"),
    ({"discretisation.kernel": "gauss"}, r"discretisation\.kernel: 'gauss' is not allowed; "
                                         r"allowed: cubic_spline, quintic_spline, wendland_c2"),
    ({"discretisation.correction": 7}, r"discretisation\.correction: 7 is not allowed; "
                                       r"allowed: none, 0"),
    ({"domain.coords": "polar"}, r"domain\.coords: 'polar' is not allowed; allowed: "
                                 r"cartesian, cylindrical, spherical"),
    ({"domain.coords": "spherical"}, r"domain\.lower: 2 coordinates are not supported in "
                                     r"spherical coordinates; allowed: cartesian: d = 1, 2, 3"),
    ({"domain.upper": [1.0]}, r"domain\.upper: has 1 entries but domain\.lower has 2"),
    ({"fields.f": "__import__('os').system('true')"}, r"fields\.f: unknown function"),
    ({"fields.f": "x.__class__"}, r"fields\.f: Attribute is not allowed"),
    ({"fields.f": "sin(pi*x"}, r"fields\.f: malformed expression"),
    ({"fields.f": "sin(q)"}, r"fields\.f: unknown name 'q'"),
    ({"fields.f": 3}, r"fields\.f: must be an expression string"),
    ({"fields.V": ["x", "y", "x"]}, r"fields\.V: a vector field needs 2 components, got 3"),
    ({"outputs": [{"operator": "laplacian", "field": "g"}]},
     r"outputs\[0\]\.field: 'g' is not a field; allowed: f"),
    ({"outputs": [{"operator": "hessian", "field": "f"}]},
     r"outputs\[0\]\.operator: 'hessian' is not allowed; allowed: interpolation, gradient"),
    ({"outputs": [{"operator": "divergence", "field": "f"}]},
     r"outputs\[0\]\.field: divergence needs a vector field, but 'f' is a scalar field"),
    ({"outputs": [{"operator": "dissipation", "field": "f"}]},
     r"outputs\[0\]\.lam: is missing"),
    ({"outputs": [{"operator": "gradient", "field": "f", "exact": "x"}]},
     r"outputs\[0\]\.exact: gradient of a 2D field has 2 component\(s\), got 1"),
    ({"outputs": [{"operator": "laplacian", "field": "f", "bogus": 1}]},
     r"outputs\[0\]\.bogus: unknown key"),
    ({"outputs": []}, r"outputs: the scene asks for nothing"),
    ({"problem": {"kind": "poisson"}}, r"problem\.kind: unknown key; allowed keys of problem"),
    ({"problem": {"source": "1"}}, r"problem\.type: is missing"),
    ({"problem": {"type": "wave"}}, r"problem\.type: 'wave' is not allowed; allowed: poisson, "
                                    r"heat"),
    ({"problem": {"type": "poisson", "exact": "x"}}, r"problem\.source: is missing \(required "
                                                     r"for type = 'poisson'\)"),
    ({"problem": {"type": "poisson", "source": "1"}}, r"problem\.boundary\.dirichlet: is "
                                                      r"missing"),
    ({"problem": {"type": "heat", "conductivity": "1", "heat_source": "1", "source": "1",
                  "exact": "x"}}, r"problem\.source: is not used by type = 'heat'"),
    ({"problem": {"type": "poisson", "source": "1", "exact": "x",
                  "boundary": {"axis": "symmetry"}}},
     r"problem\.boundary\.axis: there is no axis in cartesian coordinates"),
    ({"problem": {"type": "poisson", "source": "1", "exact": "x",
                  "boundary": {"neumann": [{"axis": 2, "position": 0.0}]}}},
     r"problem\.boundary\.neumann\[0\]\.axis: must be < 2, got 2"),
    ({"problem": {"type": "poisson", "source": "1", "exact": "eval(x)"}},
     r"problem\.exact: unknown function"),
    ({"problem": {"type": "poisson", "source": "1", "exact": "x",
                  "solver": {"method": "jacobi"}}},
     r"problem\.solver\.method: 'jacobi' is not allowed; allowed: auto, cg, gmres"),
    ({"parameters": {"pi": 3.0}}, r"parameters\.pi: clashes"),
])
def test_bad_scene_names_the_key(changes, match):
    with pytest.raises(SceneError, match=match):
        parse_scene(_scene(**changes))


def test_bad_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[domain\ncoords = 1")
    with pytest.raises(SceneError, match=r"not valid TOML"):
        load_scene(bad)
    with pytest.raises(FileNotFoundError):
        load_scene(tmp_path / "nope.toml")
    assert cli_main(["run", str(bad)]) == 2


def test_h_that_does_not_divide_the_domain():
    with pytest.raises(SceneError, match=r"discretisation\.h: h=0\.3 does not divide"):
        run_scene(parse_scene(_scene(**{"discretisation.h": 0.3})), out_dir=False)


def test_non_finite_field_is_an_error():
    scene = parse_scene(_scene(**{"fields.f": "1/(x - 0.55)"}))
    with pytest.raises(ExpressionError, match=r"fields\.f: .* is not finite"):
        run_scene(scene, out_dir=False)


def test_npz_particles_and_fields(tmp_path):
    p = sm.lattice([0.0, 0.0], [1.0, 1.0], 0.1, ghost_layers=3)
    np.savez(tmp_path / "cloud.npz", points=p.points, volumes=p.volumes, interior=p.interior)
    np.savez(tmp_path / "fields.npz", u=np.sin(np.pi * p.points[:, 0]))
    data = _scene(**{"particles.source": "npz", "particles.file": "cloud.npz",
                     "fields.f": {"file": "fields.npz", "key": "u"},
                     "outputs": [{"operator": "gradient", "field": "f",
                                  "exact": ["pi*cos(pi*x)", "0*y"]}]})
    result = run_scene(parse_scene(data, base=tmp_path), out_dir=False)
    assert result.assembled == ("gradient",)
    assert result.levels[0].outputs["gradient_f"]["relative_error"] < 0.05
    data["fields"]["f"] = {"file": "fields.npz", "key": "w"}
    with pytest.raises(SceneError, match=r"fields\.f\.key: 'w' is not in"):
        run_scene(parse_scene(data, base=tmp_path), out_dir=False)


@pytest.mark.parametrize("text", ["x**y", "where(x > 0.5, sin(x), -1)", "min(x, 2*y) % 1"])
def test_expression_matches_numpy(text):
    x, y = np.linspace(0.1, 1, 7), np.linspace(0.2, 0.9, 7)
    want = {"x**y": x**y, "where(x > 0.5, sin(x), -1)": np.where(x > 0.5, np.sin(x), -1),
            "min(x, 2*y) % 1": np.minimum(x, 2 * y) % 1}[text]
    np.testing.assert_allclose(Expression(text, ("x", "y")).evaluate({"x": x, "y": y}), want)


@pytest.mark.parametrize("text", ["(lambda: 1)()", "[x for x in y]", "x if y else 1", "{}",
                                  "open('f')", "sin.__call__(x)", "a := 1", "'s' * 3"])
def test_unsafe_expressions_rejected(text):
    with pytest.raises(ExpressionError):
        Expression(text, ("x", "y"))
