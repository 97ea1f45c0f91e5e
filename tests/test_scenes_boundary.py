"""Scenes with ``[[boundary]]`` rules of boundary particles without ghosts (issue 23)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from sparse_meshfree.scenes.runner import run_scene
from sparse_meshfree.scenes.schema import SceneError, parse_scene

SCENE = """
name = "box_rows"
[domain]
lower = [0.0, 0.0]
upper = [1.0, 1.0]
[discretisation]
h = 0.0625
delta = 2.0
correction = 3
[particles]
ghost_layers = 0
[problem]
type = "{kind}"
exact = "{exact}"
{problem}
[problem.solver]
tol = 1e-12
[[boundary]]
type = "dirichlet"
where = "x < 0.05"
[[boundary]]
type = "flux"
where = "x > 0.95"
normal = ["1", "0"]
value = "{dx}"
[[boundary]]
type = "robin"
where = "y > 0.95"
alpha = "2"
beta = "1"
normal = ["0", "1"]
value = "2*({exact}) + {dy}"
[[boundary]]
type = "flux"
where = "y < 0.05"
normal = ["0", "-1"]
value = "-({dy})"
"""

# a cubic u: -Lap u = 3 y - 4 x
POISSON = dict(kind="poisson", problem='source = "3*y - 4*x"',
               exact="x**3/3 + x*y*y - y**3/2 + x*y", dx="x*x + y*y + y",
               dy="2*x*y - 1.5*y*y + x")


def _parse(text, name="box_rows.toml"):
    return parse_scene(tomllib.loads(text), source=name)


def _scene(**kw):
    return _parse(SCENE.format(**{**POISSON, **kw}))


def test_poisson_with_flux_and_robin_rows():
    """Dirichlet, flux and Robin rows on a box without ghosts; correction 3 is exact for a
    cubic, so the solve is."""
    result = run_scene(_scene(), out_dir=False)
    pr = result.levels[0].problem
    assert pr["converged"] and pr["iterations"] <= 100
    assert pr["max_error"] < 1e-9, pr["max_error"]  # a cubic: exact for correction 3


def test_transient_scene_with_a_time_dependent_flux():
    text = SCENE.format(kind="transient_heat", exact="exp(-t)*(x*x + y)",
                        problem='conductivity = "1"\nheat_source = "-exp(-t)*(x*x + y + 2)"\n'
                                '[problem.time]\nend = 0.1\nsteps = 4',
                        dx="exp(-t)*2*x", dy="exp(-t)")
    result = run_scene(_parse(text, "box_heat.toml"), out_dir=False)
    pr = result.levels[0].problem
    # quadratic in space (exact for correction 3): the error is BDF2's in time alone
    assert pr["max_error"] < 1e-3, pr["max_error"]


@pytest.mark.parametrize("change, match", [
    (("type = \"robin\"\nwhere = \"y > 0.95\"\nalpha = \"2\"", "type = \"robin\"\n"
      "where = \"y > 0.95\""), r"boundary\[2\]\.alpha: is missing"),
    (("normal = [\"1\", \"0\"]", "normal = [\"1\"]"), r"boundary\[1\]\.normal: must be 2"),
    (("where = \"x < 0.05\"", "where = \"q < 0.05\""), r"boundary\[0\]\.where"),
    (("where = \"x < 0.05\"", "where = \"x < 0.05\"\nalpha = \"1\""),
     r"boundary\[0\]\.alpha: only a robin rule"),
])
def test_bad_boundary_entries(change, match):
    text = SCENE.format(**POISSON).replace(*change)
    with pytest.raises(SceneError, match=match):
        _parse(text, "bad.toml")


def test_a_rule_that_selects_nothing_names_its_entry():
    text = SCENE.format(**POISSON).replace('where = "x > 0.95"', 'where = "x > 2"')
    with pytest.raises(SceneError, match=r"boundary\[1\]: flux: where selects no"):
        run_scene(_parse(text, "bad.toml"), out_dir=False)


def test_rows_replace_the_operator_rows():
    """A wrong flux value changes the solution: the rows are used."""
    good = run_scene(_scene(), out_dir=False).levels[0].problem
    bad = run_scene(_scene(dx="x*x + y*y + y + 1"), out_dir=False).levels[0].problem
    assert np.abs(bad["solution"] - good["solution"]).max() > 1e-2
