"""Shared fixtures: the small particle sets and boundary systems of ``cases.py``."""

from __future__ import annotations

import pytest
from cases import CASES, BoundarySystem, Case, boundary_system


@pytest.fixture(params=sorted(CASES))
def case(request) -> Case:
    """Every small particle set."""
    return CASES[request.param]()


@pytest.fixture
def cartesian_system() -> BoundarySystem:
    """-Laplacian on a 2D Cartesian lattice, Dirichlet ghosts (symmetric M-matrix)."""
    return boundary_system("cartesian", [1.0, 0.5], 1 / 24, 1.52, lambda bc: bc.dirichlet(0.0))


@pytest.fixture
def radial_system() -> BoundarySystem:
    """-Laplacian in cylindrical r-z, axis mirror + Dirichlet ghosts (nonsymmetric)."""
    return boundary_system("cylindrical", [1.0, 0.5], 1 / 24, 1.52,
                            lambda bc: bc.symmetry_axis().dirichlet(0.0))
