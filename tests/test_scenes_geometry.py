"""Scenes whose [domain] names a geometry: parsed, filled, solved; malformed ones refused."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from sparse_meshfree.geometry import Ball, Difference, Polygon, TriangleMesh
from sparse_meshfree.scenes.runner import level_particles, run_scene
from sparse_meshfree.scenes.schema import SceneError, parse_scene

POISSON = {
    "discretisation": {"h": [0.1, 0.05], "delta": 1.75, "correction": 3},
    "problem": {"type": "poisson", "source": "-4", "exact": "x**2 + y**2",
                "boundary": {"dirichlet": "x**2 + y**2"}},
}


def _scene(domain, **extra):
    return {"domain": domain, **copy.deepcopy(POISSON), **extra}


DISC_WITH_HOLE = {
    "geometry": "plate - hole", "spacing": "h * (1.5 + x)",
    "shapes": {"plate": {"geometry": "ball", "center": [0.0, 0.0], "radius": 1.0},
               "hole": {"geometry": "box", "lower": [-0.2, -0.2], "upper": [0.2, 0.2]}},
}


def test_a_set_operation_scene_is_filled_and_solved():
    scene = parse_scene(_scene(DISC_WITH_HOLE))
    assert isinstance(scene.domain, Difference) and scene.particles["source"] == "fill"
    assert scene.lower == [-1.0, -1.0] and scene.upper == [1.0, 1.0]
    p = level_particles(scene, 0.05)
    np.testing.assert_allclose(p.h, 0.05 * (1.5 + p.points[:, 0]), rtol=1e-12)
    assert (p.interior == ~p.boundary).all()
    result = run_scene(scene, out_dir=False)
    errors = [lv.problem["error"] for lv in result.levels]
    # u is quadratic: correction=3 reproduces it to round-off and the solver tolerance
    assert max(errors) < 1e-6, errors


@pytest.mark.parametrize("domain, kind", [
    ({"geometry": "ball", "center": [0.0, 0.0], "radius": 1.0}, Ball),
    ({"geometry": "polygon", "vertices": [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]},
     Polygon),
])
def test_primitive_scenes(domain, kind):
    scene = parse_scene(_scene(domain))
    assert isinstance(scene.domain, kind) and scene.spacing is None
    p = level_particles(scene, 0.1)
    assert np.all(p.h == 0.1) and p.boundary.any()


def test_a_mesh_scene(tmp_path):
    meshio = pytest.importorskip("meshio")
    cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                     [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
    tets = np.array([[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6],
                     [0, 5, 1, 6]])
    meshio.write(tmp_path / "part.vtu", meshio.Mesh(cube, [("tetra", tets)]))
    data = _scene({"mesh": "part.vtu"})
    data["problem"]["exact"] = data["problem"]["boundary"]["dirichlet"] = "x**2 + y**2 + z**2"
    data["problem"]["source"] = "-6"
    scene = parse_scene(data, base=tmp_path)
    assert isinstance(scene.domain, TriangleMesh) and scene.dim == 3
    p = level_particles(scene, 0.25)
    assert p.boundary.sum() > 0 and p.volumes.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("domain, extra, match", [
    ({"geometry": "torus"}, {}, r"domain.geometry: 'torus' is not a shape"),
    ({"geometry": "ball", "center": [0.0, 0.0]}, {}, r"domain.radius: is missing"),
    ({"geometry": "ball", "center": [0.0, 0.0], "radius": -1.0}, {}, r"domain.radius"),
    ({"geometry": "a + b", "shapes": DISC_WITH_HOLE["shapes"]}, {}, "only shape names"),
    ({"geometry": "plate - ring", "shapes": DISC_WITH_HOLE["shapes"]}, {}, "'ring' is not a shape"),
    ({"geometry": "ball", "center": [0, 0], "radius": 1, "shapes": DISC_WITH_HOLE["shapes"]}, {},
     "domain.shapes: declared"),
    ({"lower": [0.0, 0.0], "upper": [1.0, 1.0], "spacing": "h"}, {}, "domain.spacing: needs a"),
    ({"geometry": "ball", "center": [0, 0], "radius": 1}, {"particles": {"source": "lattice"}},
     "particles.source"),
    ({"geometry": "ball", "center": [0, 0], "radius": 1, "spacing": "h * q"}, {},
     "domain.spacing"),
    ({"mesh": "../outside.stl"}, {}, "domain.mesh"),
    ({"mesh": "missing.stl"}, {}, "no mesh file"),
    ({"coords": "cylindrical", "geometry": "ball", "center": [0, 0], "radius": 1}, {},
     "radius must start at >= 0"),
    ({"upper": [1.0, 1.0]}, {}, "domain.lower: is missing"),
])
def test_malformed_geometry_scenes(domain, extra, match, tmp_path):
    with pytest.raises(SceneError, match=match):
        parse_scene(_scene(domain, **extra), base=tmp_path)


def test_a_spacing_that_is_not_positive_is_a_scene_error():
    domain = {"geometry": "ball", "center": [0, 0], "radius": 1, "spacing": "h * x"}
    scene = parse_scene(_scene(domain))
    with pytest.raises(SceneError, match=r"domain\.spacing: spacing must be finite and > 0"):
        level_particles(scene, 0.1)


def test_the_example_geometry_scene_converges():
    """examples/scenes/poisson_disc_hole.toml: a graded fill of a disc with a hole, third
    order or better (3.84 measured over h = 0.05 ... 0.0125)."""
    from pathlib import Path

    from sparse_meshfree.scenes.schema import load_scene

    path = Path(__file__).resolve().parents[1] / "examples" / "scenes" / "poisson_disc_hole.toml"
    result = run_scene(load_scene(path), out_dir=False)
    assert all(lv.problem["converged"] for lv in result.levels)
    assert result.orders["solution"]["slope"].value >= 3.5, result.orders
    assert result.levels[-1].problem["error"] < 1e-5, result.levels[-1].problem["error"]
