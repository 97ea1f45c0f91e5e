"""Boundary rules on assembled matrices: Dirichlet ghosts, mirrors, folding, reduction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse

import sparse_meshfree as sm
from sparse_meshfree.solvers.boundary import BoundaryConditions, ColumnMap, mirror_images


def _box(coords="cartesian", upper=(1.0, 0.5), h=0.125, layers=3):
    return sm.lattice([0.0] * len(upper), list(upper), h, ghost_layers=layers, coords=coords)


def test_mirror_images_lattice():
    p = _box(upper=(1.0,), h=0.25, layers=2)
    img = mirror_images(p.points, 0, 0.0, p.ghost)
    x = p.points[:, 0]
    ghosts = np.flatnonzero(p.ghost & (x < 0))
    np.testing.assert_allclose(x[img[ghosts]], -x[ghosts])
    assert (img[p.ghost & (x > 1)] >= 0).sum() == 0  # beyond x = 1: images would be at x < -1
    assert (img[p.interior] == -1).all()


def test_column_map_structure_cylindrical_corners():
    """Axis rule first: corner ghosts (r < 0, z < 0) map to the Dirichlet ghost at (|r|, z)."""
    p = _box("cylindrical")
    values = lambda x: 1.0 + x[:, 0] ** 2 + 3.0 * x[:, 1]  # noqa: E731
    cmap = BoundaryConditions(p).symmetry_axis().dirichlet(values).column_map()
    r, z = p.points.T
    unknown_of = np.full(p.n, -1)
    unknown_of[cmap.unknowns] = np.arange(cmap.n_unknowns)
    P = cmap.matrix.toarray()
    inside_z = (z > 0) & (z < 0.5)
    for g in np.flatnonzero(p.ghost):
        image = np.flatnonzero(np.isclose(r, -r[g]) & np.isclose(z, z[g]))
        if r[g] < 0 and inside_z[g]:  # an axis ghost whose image is an unknown
            expect = np.zeros(cmap.n_unknowns)
            expect[unknown_of[image[0]]] = 1.0
            np.testing.assert_array_equal(P[g], expect)
            assert cmap.offset[g] == 0.0
        elif r[g] < 0:  # corner: the image is a Dirichlet ghost
            assert not P[g].any()
            assert cmap.offset[g] == pytest.approx(values(p.points[image])[0])
        else:  # Dirichlet ghost
            assert not P[g].any()
            assert cmap.offset[g] == pytest.approx(values(p.points[[g]])[0])
    np.testing.assert_array_equal(P[cmap.unknowns], np.eye(cmap.n_unknowns))


@pytest.mark.parametrize("rules", ["neumann", "dirichlet_wall", "two_walls"])
def test_mirrors_reproduce_linear_fields(rules):
    """Even mirrors with a flux offset and odd mirrors with a wall value are exact for linear u."""
    p = _box()
    a, b, c = 0.7, -1.3, 0.4
    u = lambda x: a + b * x[:, 0] + c * x[:, 1]  # noqa: E731
    bc = BoundaryConditions(p)
    if rules == "neumann":        # outward normal at x = 0 is -x: du/dn = -b
        bc.neumann(axis=0, position=0.0, flux=-b)
    elif rules == "dirichlet_wall":
        bc.dirichlet_wall(axis=0, position=0.0, value=u)
    else:                         # a corner of two walls: chains of two reflections
        bc.neumann(axis=0, position=0.0, flux=-b).neumann(axis=1, position=0.0, flux=-c)
    cmap = bc.dirichlet(u).column_map()
    np.testing.assert_allclose(cmap.extend(u(p.points[p.interior])), u(p.points), atol=1e-13)


def test_even_corner_of_two_mirrors():
    p = _box()
    cmap = BoundaryConditions(p).neumann(0, 0.0).neumann(1, 0.0).dirichlet(0.0).column_map()
    x, y = p.points.T
    corner = np.flatnonzero((x < 0) & (y < 0))
    P = cmap.matrix
    for g in corner:
        (col,) = P[[g]].indices
        np.testing.assert_allclose(p.points[cmap.unknowns[col]], [-x[g], -y[g]])


def test_fold_and_lift_equal_the_full_product():
    """operator @ (P u + c) == fold(operator) @ u + lift(operator), for any operator."""
    rng = np.random.default_rng(5)
    p = _box("cylindrical")
    cmap = (BoundaryConditions(p).symmetry_axis().dirichlet_wall(1, 0.5, 2.0)
            .dirichlet(rng.normal(size=p.n)).column_map())
    op = sparse.random_array((37, p.n), density=0.2, rng=rng, format="csr")
    u = rng.normal(size=cmap.n_unknowns)
    folded = cmap.fold(op)
    np.testing.assert_allclose(folded @ u + cmap.lift(op), op @ cmap.extend(u), atol=1e-12)
    assert folded.has_sorted_indices and folded.shape == (37, cmap.n_unknowns)


def test_reduce_quadratic_exact_in_1d():
    """delta = 1 in 1D is the 3-point stencil, exact for quadratics; mirror + Dirichlet."""
    p = sm.lattice([0.0], [1.0], 0.05, ghost_layers=2)
    u = lambda x: 3.0 - 2.0 * x[:, 0] ** 2  # noqa: E731   u'(0) = 0, -u'' = 4
    cmap = BoundaryConditions(p).neumann(0, 0.0).dirichlet(u).column_map()
    a, b = cmap.reduce(-sm.Operators.from_particles(p, delta=1.0).laplacian(), 4.0)
    np.testing.assert_allclose(sparse.linalg.spsolve(a.tocsc(), b), u(p.points[p.interior]),
                               rtol=0, atol=1e-10)


def test_radial_fold_keeps_row_sums():
    """Mirror folding moves weight onto the images: rows of unknowns far from the
    Dirichlet ghosts keep a zero row sum (the axis rows included)."""
    p = _box("cylindrical", upper=(1.0, 1.0), h=1 / 16)
    cmap = BoundaryConditions(p).symmetry_axis().dirichlet(0.0).column_map()
    a = cmap.fold(sm.Operators.from_particles(p, delta=1.52).laplacian())
    r, z = p.points[p.interior].T
    far = (r < 0.7) & (z > 0.3) & (z < 0.7)
    scale = abs(a.diagonal()).max()
    assert np.abs(a.sum(axis=1)[far]).max() <= 1e-12 * scale
    assert far[r < 0.1].any()


def test_first_rule_wins():
    p = _box()
    x = p.points[:, 0]
    one = BoundaryConditions(p).dirichlet(1.0, where=x < 0).dirichlet(2.0).column_map()
    assert set(one.offset[p.ghost & (x < 0)]) == {1.0}
    assert set(one.offset[p.ghost & (x > 0)]) == {2.0}
    two = BoundaryConditions(p).dirichlet(2.0).neumann(0, 0.0).column_map()  # nothing left
    assert set(two.offset[p.ghost]) == {2.0}


@pytest.mark.parametrize("build, match", [
    (lambda p: BoundaryConditions(p).neumann(0, 0.0), r"ghost particles have no boundary rule"),
    (lambda p: BoundaryConditions(p).mirror(0, 0.5), r"cuts the domain"),
    (lambda p: BoundaryConditions(p).mirror(0, 0.0, parity=2), r"parity must be 1 or -1"),
    (lambda p: BoundaryConditions(p).mirror(2, 0.0), r"axis must be an integer in \[0, 2\)"),
    (lambda p: BoundaryConditions(p).symmetry_axis(), r"needs cylindrical or spherical"),
    (lambda p: BoundaryConditions(p).dirichlet(np.ones(3)), r"values must have shape \(\d+,\)"),
    (lambda p: BoundaryConditions(p).dirichlet(lambda x: x), r"values must return one value"),
    (lambda p: BoundaryConditions(p).dirichlet(np.nan), r"values must be finite"),
    (lambda p: BoundaryConditions(p).dirichlet("a"), r"values must be a number or a callable"),
    (lambda p: BoundaryConditions(p).mirror(1, -0.1), r"has no mirror image"),
])
def test_bad_rules(build, match):
    p = _box()
    with pytest.raises((ValueError, TypeError), match=match):
        build(p).column_map()


def test_bad_operator_and_rhs(cartesian_system):
    cmap: ColumnMap = cartesian_system.column_map
    with pytest.raises(ValueError, match=r"one column per particle"):
        cmap.fold(sparse.eye_array(4, format="csr"))
    with pytest.raises(TypeError, match=r"operator must be a scipy.sparse matrix"):
        cmap.fold(np.eye(4))
    with pytest.raises(ValueError, match=r"one row per unknown"):
        cmap.reduce(cartesian_system.operator[:3], np.zeros(3))
    with pytest.raises(ValueError, match=r"rhs must have shape"):
        cmap.reduce(cartesian_system.operator, np.zeros(3))
    with pytest.raises(TypeError, match=r"particles must be a Particles set"):
        BoundaryConditions(np.zeros((3, 2)))
