"""A scene's domain as a geometry, and its particles from :func:`~sparse_meshfree.fill`.

``[domain]`` names a geometry with ``geometry`` (or ``mesh``), in one of these forms::

    [domain]                      # a disc
    geometry = "ball"
    center = [0.0, 0.0]
    radius = 1.0
    spacing = "h * (1 + 1.5 * (x + 1))"   # optional; h is the level's discretisation.h

    [domain]                      # a polygon
    geometry = "polygon"
    vertices = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]

    [domain]                      # a mesh file (STL, OBJ, Gmsh .msh, VTK, ...)
    mesh = "part.stl"

    [domain]                      # set operations of named shapes: | & -
    geometry = "plate - hole"
    [domain.shapes.plate]
    geometry = "box"
    lower = [0.0, 0.0]
    upper = [2.0, 1.0]
    [domain.shapes.hole]
    geometry = "ball"
    center = [1.0, 0.5]
    radius = 0.25

``geometry = "box"`` with ``lower``/``upper`` fills the box; without ``geometry`` a scene
is the lattice of the box as before. The particles of such a scene come from ``fill``
(no ghosts: its boundary particles carry the Dirichlet values).
"""

from __future__ import annotations

import ast

import numpy as np

from ..geometry import Ball, Box, Domain, Polygon, fill, from_mesh
from ..particles import Particles
from .expressions import Expression

__all__ = ["PRIMITIVES", "SHAPE_KEYS", "GeometryError", "build_domain", "fill_scene",
           "operator_h"]

#: The primitive geometries and the keys each needs.
PRIMITIVES = {"box": ("lower", "upper"), "ball": ("center", "radius"),
              "polygon": ("vertices",), "mesh": ("mesh",)}
#: Every key a shape table may hold.
SHAPE_KEYS = ("geometry", "lower", "upper", "center", "radius", "vertices", "mesh")


class GeometryError(ValueError):
    """A geometry that cannot be built; the message starts with the key path."""


def _primitive(where: str, spec: dict, resolve) -> Domain:
    kind = spec.get("geometry") or ("mesh" if spec.get("mesh") else None)
    if kind not in PRIMITIVES:
        raise GeometryError(f"{where}.geometry: {kind!r} is not a geometry; allowed: "
                            f"{', '.join(PRIMITIVES)} or an expression of [domain.shapes]")
    for key in PRIMITIVES[kind]:
        if spec.get(key) is None:
            raise GeometryError(f"{where}.{key}: is missing (geometry = {kind!r} needs "
                                f"{', '.join(PRIMITIVES[kind])})")
    try:
        if kind == "box":
            return Box(spec["lower"], spec["upper"])
        if kind == "ball":
            return Ball(spec["center"], spec["radius"])
        if kind == "polygon":
            return Polygon(spec["vertices"])
        return from_mesh(resolve(spec["mesh"]))
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise GeometryError(f"{where}: {exc}") from None


_OPS = {ast.BitOr: "__or__", ast.BitAnd: "__and__", ast.Sub: "__sub__"}


def _combine(where: str, text: str, shapes: dict) -> Domain:
    try:
        tree = ast.parse(text, mode="eval").body
    except SyntaxError:
        raise GeometryError(f"{where}: {text!r} is not an expression of shape names and "
                            f"| & -") from None

    def walk(node):
        if isinstance(node, ast.Name):
            if node.id not in shapes:
                raise GeometryError(f"{where}: {node.id!r} is not a shape; allowed: "
                                    f"{', '.join(shapes) or '(no [domain.shapes] declared)'}")
            return shapes[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            a, b = walk(node.left), walk(node.right)
            try:
                return getattr(a, _OPS[type(node.op)])(b)
            except ValueError as exc:
                raise GeometryError(f"{where}: {exc}") from None
        raise GeometryError(f"{where}: only shape names, |, & and - (and parentheses) are "
                            f"allowed, got {ast.unparse(node)!r}")

    return walk(tree)


def build_domain(spec: dict, resolve) -> Domain:
    """The domain of a validated ``[domain]`` table.

    Parameters
    ----------
    spec : dict
        ``geometry``, ``mesh``, the primitive's keys and ``shapes`` (name -> shape table).
    resolve : callable str -> path
        Resolves a mesh file name against the scene's directory.

    Returns
    -------
    Domain

    Raises
    ------
    GeometryError
        Naming the key path.
    """
    kind = spec.get("geometry") or ("mesh" if spec.get("mesh") else None)
    shapes = spec.get("shapes") or {}
    if kind in PRIMITIVES:
        if shapes:
            raise GeometryError(f"domain.shapes: declared, but geometry = {kind!r} does not "
                                f"use them; name them in geometry, e.g. \"{' - '.join(shapes)}\"")
        return _primitive("domain", spec, resolve)
    built = {name: _primitive(f"domain.shapes.{name}", s, resolve) for name, s in shapes.items()}
    return _combine("domain.geometry", kind, built)


def fill_scene(scene, h: float) -> Particles:
    """The particles of one level of a scene with a geometry: ``fill`` at ``spacing``.

    Parameters
    ----------
    scene : Scene
        With ``scene.domain`` set.
    h : float
        The level's ``discretisation.h`` (the name ``h`` in ``[domain] spacing``).

    Returns
    -------
    Particles
        Seeded (the same particles on every run and every rank).

    Raises
    ------
    GeometryError
        When the spacing is not positive or gives too many particles.
    """
    if scene.spacing is None:
        spacing = h
    else:
        names = (*scene.coordinate_names, *scene.parameters, "h")
        ex = Expression(scene.spacing, names, where="domain.spacing")
        axes = scene.coordinate_names

        def spacing(x):
            values = dict(scene.parameters, h=h)
            for a in range(x.shape[1]):
                values[axes[a]] = values[axes[x.shape[1] + a]] = x[:, a]
            return ex.evaluate(values, shape=(len(x),))

    try:
        return fill(scene.domain, spacing, coords=scene.coords, seed=0)
    except ValueError as exc:
        raise GeometryError(f"domain.spacing: {exc}") from None


def operator_h(particles: Particles, h: float):
    """The spacing of a level's operators: ``h``, or a fill's per-particle spacing ``(N,)``
    (each row then takes its own support, see ``docs/graded.md``)."""
    return h if np.ndim(particles.h) == 0 else np.asarray(particles.h)
