"""Shared fixtures: the small particle sets and boundary systems of ``cases.py``."""

from __future__ import annotations

import pytest
from _cache_jobs import compiled_files, run_job
from cases import CASES, BoundarySystem, Case, boundary_system


@pytest.fixture(scope="session")
def filled_cache(tmp_path_factory):
    """A compile cache filled by ``_cache_jobs.JOB`` from empty: ``(directory, the job's
    stderr, the package's compiled files before)``."""
    base = tmp_path_factory.mktemp("cache")
    before = compiled_files()
    return base, run_job(base), before


@pytest.fixture
def compiled_search(monkeypatch):
    """``search="auto"`` without its small-problem k-d tree (``KDTREE_PAIRS = 0``): the
    lattice or cell search, and the assembly that fills the pattern in its first pass,
    on the small clouds of a test."""
    import sparse_meshfree.neighbours

    monkeypatch.setattr(sparse_meshfree.neighbours, "KDTREE_PAIRS", 0)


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
