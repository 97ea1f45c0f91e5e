"""Shared test cases: small particle sets in every coordinate system, boundary systems.

Imported by the test modules (``from cases import CASES``) and by ``conftest.py``'s fixtures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import sparse_meshfree as sm


@dataclass
class Case:
    """A particle set with its operator parameters."""

    name: str
    points: np.ndarray
    volumes: np.ndarray
    h: float
    delta: float
    coords: str
    targets: np.ndarray

    def operators(self, **kw) -> sm.Operators:
        return sm.Operators(self.points, self.volumes, h=self.h, delta=self.delta,
                            coords=self.coords, targets=self.targets, **kw)


def _cloud(name, n, d, coords, delta, seed, axis_target=False):
    """Random cloud with random volumes; radial systems get ghosts beyond the axis."""
    rng = np.random.default_rng(seed)
    h = n ** (-1.0 / d)
    pts = rng.uniform(0.0, 1.0, size=(n, d))
    if coords != "cartesian":
        pts[: n // 6, 0] *= -0.3  # ghosts beyond the axis (columns only)
    if axis_target:
        pts[n // 6, 0] = 0.0
    vol = rng.uniform(0.5, 1.5, size=n) * h**d
    targets = np.flatnonzero(pts[:, 0] >= 0.0) if coords != "cartesian" else \
        np.sort(rng.choice(n, size=int(0.7 * n), replace=False))
    return Case(name, pts, vol, h, delta, coords, targets)


def _lattice(name, lower, upper, h, delta, coords, ghosts):
    p = sm.lattice(lower, upper, h, ghost_layers=ghosts, coords=coords)
    return Case(name, np.array(p.points), np.array(p.volumes), h, delta, coords,
                np.flatnonzero(p.interior))


CASES = {
    "cart1d-cloud": lambda: _cloud("cart1d-cloud", 40, 1, "cartesian", 1.6, 1),
    "cart2d-cloud": lambda: _cloud("cart2d-cloud", 70, 2, "cartesian", 1.4, 2),
    "cart3d-cloud": lambda: _cloud("cart3d-cloud", 120, 3, "cartesian", 1.2, 3),
    "cyl1d-cloud": lambda: _cloud("cyl1d-cloud", 40, 1, "cylindrical", 1.6, 4),
    "cyl2d-cloud": lambda: _cloud("cyl2d-cloud", 80, 2, "cylindrical", 1.4, 5),
    "sph1d-cloud": lambda: _cloud("sph1d-cloud", 40, 1, "spherical", 1.6, 6),
    "cyl1d-axis": lambda: _cloud("cyl1d-axis", 40, 1, "cylindrical", 1.6, 7, axis_target=True),
    "cyl2d-axis": lambda: _cloud("cyl2d-axis", 80, 2, "cylindrical", 1.4, 8, axis_target=True),
    "sph1d-axis": lambda: _cloud("sph1d-axis", 40, 1, "spherical", 1.6, 9, axis_target=True),
    "cart1d-lattice": lambda: _lattice("cart1d-lattice", [0.0], [1.0], 0.1, 1.0, "cartesian", 3),
    "cart2d-lattice": lambda: _lattice("cart2d-lattice", [0.0, 0.0], [1.0, 0.5], 0.125, 1.5,
                                       "cartesian", 4),
    "cart3d-lattice": lambda: _lattice("cart3d-lattice", [0.0] * 3, [1.0] * 3, 0.25, 1.2,
                                       "cartesian", 3),
    "cyl1d-lattice": lambda: _lattice("cyl1d-lattice", [0.0], [1.0], 0.1, 1.0, "cylindrical", 3),
    "cyl2d-lattice": lambda: _lattice("cyl2d-lattice", [0.0, 0.0], [1.0, 0.5], 0.125, 1.5,
                                      "cylindrical", 4),
    "sph1d-lattice": lambda: _lattice("sph1d-lattice", [0.0], [1.0], 0.1, 1.0, "spherical", 3),
}


def canonical(a) -> bool:
    """True when a CSR matrix has sorted, duplicate-free indices (checked independently)."""
    ptr, idx = a.indptr, a.indices
    row = np.repeat(np.arange(a.shape[0]), np.diff(ptr))
    same_row = row[1:] == row[:-1]
    return bool(np.all(idx[1:][same_row] > idx[:-1][same_row])
                and ptr[0] == 0 and ptr[-1] == len(idx) == len(a.data)
                and np.all(np.diff(ptr) >= 0) and (idx.size == 0 or
                                                   (idx.min() >= 0 and idx.max() < a.shape[1])))


# -- boundary conditions and solves (issue 4) -----------------------------------
@dataclass
class BoundarySystem:
    """A lattice with its boundary rules, operator and reduced square system."""

    particles: sm.Particles
    column_map: object
    operator: object
    matrix: object
    rhs: np.ndarray


def boundary_system(coords, upper, h, delta, rules) -> BoundarySystem:
    """-Laplacian on a ghosted lattice with the boundary ``rules``, reduced to a square system."""
    p = sm.lattice([0.0] * len(upper), upper, h, ghost_layers=int(np.ceil(2 * delta)),
                   coords=coords)
    cmap = rules(sm.BoundaryConditions(p)).column_map()
    op = -sm.Operators.from_particles(p, delta=delta).laplacian()
    rhs = np.random.default_rng(11).normal(size=int(p.interior.sum()))
    a, b = cmap.reduce(op, rhs)
    return BoundarySystem(p, cmap, op, a, b)


#: The smallest useful scene: a 1D Laplacian of x^2 (h = 0.1) with its exact value.
SCENE_1D = """
[domain]
lower = [0.0]
upper = [1.0]
[discretisation]
h = 0.1
delta = 1.0
[fields]
f = "x**2"
[[outputs]]
operator = "laplacian"
field = "f"
exact = "2"
"""
