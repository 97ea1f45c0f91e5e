"""Dirichlet Poisson in a unit sphere read from an STL file with from_mesh (issue 23)."""

from __future__ import annotations

import pytest

from sparse_meshfree.convergence import convergence_slope

pytest.importorskip("meshio")

HS = (1 / 8, 1 / 12, 1 / 16)


@pytest.fixture(scope="module")
def rows():
    from sparse_meshfree.bench import mesh_poisson as bm

    sphere = bm.sphere_from_stl()
    assert len(sphere.triangles) == 1280
    return {c: [bm.poisson(h, c, mesh=sphere) for h in HS] for c in (3, 1)}


def test_correction_3_converges_at_order_2_5_or_more(rows):
    errors = [r.error for r in rows[3]]
    assert convergence_slope(HS, errors) >= 2.5, errors
    assert errors[-1] < 1e-6, errors


def test_correction_1_is_second_order_and_far_less_accurate(rows):
    first, third = [r.error for r in rows[1]], [r.error for r in rows[3]]
    assert 1.5 <= convergence_slope(HS, first) <= 2.5, first
    assert first[-1] > 100 * third[-1]


def test_the_default_solve_converges_in_few_iterations(rows):
    its = [r.iterations for c in rows for r in rows[c]]
    assert all(0 < i <= 100 for i in its), its
