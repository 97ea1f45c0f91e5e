"""Scenes layer: TOML scene files run end to end.

* :mod:`~sparse_meshfree.scenes.schema`: the scene file's keys and their checks
  (:func:`load_scene`, :class:`SceneError`);
* :mod:`~sparse_meshfree.scenes.expressions`: the small safe expression language;
* :mod:`~sparse_meshfree.scenes.namespace`: what the expressions see;
* :mod:`~sparse_meshfree.scenes.runner`: :func:`run_scene` (assembles only what
  the scene needs);
* :mod:`~sparse_meshfree.scenes.problems`: Poisson and steady heat through the
  solver seam;
* :mod:`~sparse_meshfree.scenes.output`, :mod:`~sparse_meshfree.scenes.storage`:
  results (npz, plots, VTK) and saved operators.

This layer imports the core and the solvers; the core never imports it.
"""

from .runner import LevelResult, SceneResult, run_scene
from .schema import Scene, SceneError, load_scene, parse_scene

__all__ = ["LevelResult", "Scene", "SceneError", "SceneResult", "load_scene", "parse_scene",
           "run_scene"]
