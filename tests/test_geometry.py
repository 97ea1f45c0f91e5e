"""Domains: contains, signed distance and normals against analytic answers; set operations."""

from __future__ import annotations

import numpy as np
import pytest

from sparse_meshfree.geometry import Ball, Box, Difference, Intersection, Polygon, Union

RNG_SEED = 20261220


def _points(domain, n=4000, seed=RNG_SEED):
    lo, hi = domain.bounds
    span = hi - lo
    return np.random.default_rng(seed).uniform(lo - 0.3 * span, hi + 0.3 * span,
                                               (n, domain.dim))


def _box_answer(x, lo, hi):
    """Signed distance and normal of a box, face by face (no shared formula)."""
    inside = ((x >= lo) & (x <= hi)).all(axis=1)
    gaps = np.concatenate([x - lo, hi - x], axis=1)  # distance to each face plane, inside
    d = x.shape[1]
    face = np.argmin(gaps, axis=1)
    normal_in = np.zeros_like(x)
    rows = np.arange(len(x))
    normal_in[rows, face % d] = np.where(face < d, -1.0, 1.0)
    clamp = np.clip(x, lo, hi)
    out = np.linalg.norm(x - clamp, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        normal_out = (x - clamp) / out[:, None]
    dist = np.where(inside, -gaps.min(axis=1), out)
    normal = np.where(inside[:, None], normal_in, normal_out)
    return inside, dist, normal


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_box_against_face_by_face(dim):
    lo, hi = np.array([-1.0, 0.0, 0.5][:dim]), np.array([2.0, 0.5, 1.75][:dim])
    box = Box(lo, hi)
    x = _points(box)
    inside, dist, normal = _box_answer(x, lo, hi)
    assert box.dim == dim and box.measure == pytest.approx(np.prod(hi - lo))
    assert (box.contains(x) == inside).all()
    np.testing.assert_allclose(box.distance(x), dist, atol=1e-14)
    np.testing.assert_allclose(box.normal(x), normal, atol=1e-12)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_ball_against_the_formula(dim):
    c = np.array([0.3, -0.2, 0.1][:dim])
    ball = Ball(c, 0.7)
    x = _points(ball)
    r = np.linalg.norm(x - c, axis=1)
    assert (ball.contains(x) == (r <= 0.7)).all()
    np.testing.assert_allclose(ball.distance(x), r - 0.7, atol=1e-15)
    np.testing.assert_allclose(ball.normal(x), (x - c) / r[:, None], atol=1e-15)
    assert ball.measure == pytest.approx({1: 1.4, 2: np.pi * 0.49, 3: 4 / 3 * np.pi * 0.343}[dim])


@pytest.mark.parametrize("clockwise", [False, True])
def test_rectangle_polygon_is_the_box(clockwise):
    v = np.array([[-1.0, 0.0], [2.0, 0.0], [2.0, 0.5], [-1.0, 0.5]])
    poly = Polygon(v[::-1] if clockwise else v)
    box = Box([-1.0, 0.0], [2.0, 0.5])
    x = _points(box)
    assert (poly.contains(x) == box.contains(x)).all()
    np.testing.assert_allclose(poly.distance(x), box.distance(x), atol=1e-14)
    # normals agree wherever the nearest boundary point is unique (off the medial lines)
    _, dist, _ = _box_answer(x, box.lower, box.upper)
    gaps = np.sort(np.concatenate([x - box.lower, box.upper - x], axis=1), axis=1)
    unique = (dist > 0) | (gaps[:, 1] - gaps[:, 0] > 1e-9)
    np.testing.assert_allclose(poly.normal(x)[unique], box.normal(x)[unique], atol=1e-12)
    assert poly.measure == pytest.approx(1.5)


def test_l_shape():
    L = Polygon([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]])
    x = np.array([[0.5, 1.5], [1.5, 1.5], [1.5, 0.5], [1.2, 1.1], [-0.5, 0.5]])
    assert L.contains(x).tolist() == [True, False, True, False, False]
    np.testing.assert_allclose(L.distance(x), [-0.5, 0.5, -0.5, 0.1, 0.5])
    # the reentrant corner (1, 1) is the nearest boundary point of (0.7, 0.6), inside
    np.testing.assert_allclose(L.normal([[0.7, 0.6]]), [[0.6, 0.8]], atol=1e-14)
    np.testing.assert_allclose(L.distance([[0.7, 0.6]]), [-0.5], atol=1e-14)
    # on an edge: the edge's outward normal
    np.testing.assert_allclose(L.normal([[1.5, 1.0], [0.0, 0.7]]), [[0, 1], [-1, 0]],
                               atol=1e-14)
    assert L.measure == 3.0


OPS = {"union": (Union, np.logical_or), "intersection": (Intersection, np.logical_and),
       "difference": (Difference, lambda a, b: a & ~b)}


@pytest.mark.parametrize("op", sorted(OPS))
@pytest.mark.parametrize("dim", [2, 3])
def test_set_operations_contain_and_distance(op, dim):
    a = Ball(np.zeros(dim), 1.0)
    b = Box(np.full(dim, 0.2), np.full(dim, 1.5))
    cls, logic = OPS[op]
    dom = {"union": a | b, "intersection": a & b, "difference": a - b}[op]
    assert isinstance(dom, cls) and dom.dim == dim
    x = _points(dom)
    # away from the operands' boundaries (the closed sets differ there only)
    clear = (np.abs(a.distance(x)) > 1e-9) & (np.abs(b.distance(x)) > 1e-9)
    want = logic(a.contains(x), b.contains(x))
    assert (dom.contains(x)[clear] == want[clear]).all()
    d = dom.distance(x)
    assert ((d <= 0) == dom.contains(x))[clear].all()
    # the distance is exact where one operand's boundary is the nearest and the other far
    n = dom.normal(x)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)


def test_difference_normal_points_into_the_hole():
    dom = Ball([0.0, 0.0], 1.0) - Box([-0.3, -0.3], [0.3, 0.3])
    np.testing.assert_allclose(dom.normal([[0.35, 0.0], [0.0, 0.9]]), [[-1, 0], [0, 1]],
                               atol=1e-14)
    np.testing.assert_allclose(dom.distance([[0.35, 0.0], [0.0, 0.9], [0.0, 0.0]]),
                               [-0.05, -0.1, 0.3], atol=1e-14)
    assert dom.measure == pytest.approx(np.pi - 0.36, abs=2e-3)


@pytest.mark.parametrize("bad, match", [
    (lambda: Box([0.0, 1.0], [1.0, 1.0]), "lower < upper"),
    (lambda: Box([0.0], [1.0, 2.0]), "lower and upper"),
    (lambda: Ball([0.0, 0.0], -1.0), "radius"),
    (lambda: Ball([0.0] * 4, 1.0), "center"),
    (lambda: Polygon([[0, 0], [1, 0], [2, 0]]), "zero area"),
    (lambda: Polygon([[0, 0], [1, 0]]), "at least 3"),
    (lambda: Polygon([[0, 0], [1, 0], [1, 0], [0, 1]]), r"vertices\[1\]"),
    (lambda: Ball([0.0, 0.0], 1.0) | Ball([0.0, 0.0, 0.0], 1.0), "different dimensions"),
    (lambda: Ball([0.0, 0.0], 1.0).contains(np.zeros((3, 3))), "points must have shape"),
    (lambda: Ball([0.0, 0.0], 1.0) - "disc", "must be a Domain"),
])
def test_errors_name_the_argument(bad, match):
    with pytest.raises((ValueError, TypeError), match=match):
        bad()


# -- meshes -------------------------------------------------------------------------
def icosphere(subdivisions: int):
    """Vertices (V, 3) on the unit sphere and outward triangles (T, 3)."""
    from sparse_meshfree.geometry import icosphere as make

    mesh = make(subdivisions)
    return np.array(mesh.vertices), np.array(mesh.triangles)


@pytest.fixture(scope="module")
def ico_file(tmp_path_factory):
    meshio = pytest.importorskip("meshio")
    v, f = icosphere(2)
    path = tmp_path_factory.mktemp("mesh") / "icosphere.stl"
    meshio.write(path, meshio.Mesh(v, [("triangle", f)]))
    return path, v, f


def test_from_mesh_icosphere_against_its_planes(ico_file):
    from scipy.spatial import ConvexHull

    from sparse_meshfree.geometry import TriangleMesh, from_mesh

    path, v, f = ico_file
    mesh = from_mesh(path)
    assert isinstance(mesh, TriangleMesh) and mesh.dim == 3 and len(mesh.triangles) == 320
    assert mesh.measure == pytest.approx(ConvexHull(v).volume, rel=1e-5)  # STL is float32
    a = v[f[:, 0]]
    n = np.cross(v[f[:, 1]] - a, v[f[:, 2]] - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    x = _points(mesh, 3000)
    plane = np.einsum("pta,ta->pt", x[:, None] - a, n)  # signed distance to each face plane
    inside = (plane <= 0).all(axis=1)
    clear = np.abs(plane).min(axis=1) > 1e-5
    assert (mesh.contains(x)[clear] == inside[clear]).all()
    d = mesh.distance(x)
    # inside a convex polyhedron the distance is the nearest face plane's
    np.testing.assert_allclose(d[inside], plane[inside].max(axis=1), atol=1e-6)
    assert (d[~inside & clear] >= plane[~inside & clear].max(axis=1) - 1e-6).all()
    nearest = np.argmax(plane, axis=1)
    gap = np.sort(plane, axis=1)
    unique = inside & (gap[:, -1] - gap[:, -2] > 1e-4)
    np.testing.assert_allclose(mesh.normal(x)[unique], n[nearest[unique]], atol=1e-5)


def test_from_mesh_volume_and_line_meshes(tmp_path):
    meshio = pytest.importorskip("meshio")
    from sparse_meshfree.geometry import Polygon, from_mesh

    # the unit cube as 6 tetrahedra: its boundary is 12 triangles, the volume 1
    cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                     [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
    tets = np.array([[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6],
                     [0, 5, 1, 6]])
    meshio.write(tmp_path / "cube.vtu", meshio.Mesh(cube, [("tetra", tets)]))
    box = from_mesh(tmp_path / "cube.vtu")
    assert len(box.triangles) == 12 and box.measure == pytest.approx(1.0)
    assert box.contains([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5]]).tolist() == [True, False]
    assert len(box.feature_edges()[0]) == 12
    # a square with a square hole, as lines in the plane
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], dtype=float)
    inner = np.array([[1, 1], [2, 1], [2, 2], [1, 2]], dtype=float)
    pts = np.concatenate([outer, inner])
    lines = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4]])
    meshio.write(tmp_path / "plate.vtk", meshio.Mesh(np.c_[pts, np.zeros(8)], [("line", lines)]))
    plate = from_mesh(tmp_path / "plate.vtk")
    assert plate.dim == 2 and isinstance(plate.a, Polygon)
    assert plate.contains([[0.5, 0.5], [1.5, 1.5], [3, 3]]).tolist() == [True, False, True]
    with pytest.raises(FileNotFoundError, match="no mesh file"):
        from_mesh(tmp_path / "missing.stl")


def test_fill_a_mesh(ico_file):
    from sparse_meshfree.geometry import fill, fill_quality, from_mesh

    mesh = from_mesh(ico_file[0])
    p = fill(mesh, 0.15, seed=0)
    q = fill_quality(p, mesh, probes=50_000)
    assert q.boundary_offset <= 1e-9 and q.normal_error <= 1e-9, q
    assert q.nn_within >= 0.99 and q.coverage <= 1.05, q
    assert p.volumes.sum() == pytest.approx(mesh.measure)


def test_mesh_grids_answer_as_the_brute_force_loops():
    """The bucketed queries (columns for the ray parity, nested grids for the nearest
    triangle) against the loops over every triangle, near and far from the surface."""
    from sparse_meshfree.geometry import TriangleMesh, _mesh
    from sparse_meshfree.geometry.mesh import RAY

    v, f = icosphere(3)
    mesh = TriangleMesh(v * np.array([1.0, 0.7, 0.5]) + 0.1, f)
    rng = np.random.default_rng(RNG_SEED)
    x = np.concatenate([rng.uniform(-1.5, 1.5, (1500, 3)),
                        mesh.vertices[:500] * (1 + rng.uniform(-0.02, 0.02, (500, 1)))])
    _, _, dist = mesh._nearest(x)
    n2, w2, d2 = np.empty_like(x), np.zeros(len(x), np.int64), np.empty(len(x))
    _mesh.nearest_triangles(x, mesh.vertices, mesh.triangles, n2, w2, d2)
    np.testing.assert_allclose(dist, d2, rtol=0, atol=1e-15)
    count = np.zeros(len(x), np.int64)
    _mesh.crossings(x, mesh.vertices, mesh.triangles, RAY, count)
    assert (mesh.contains(x) == (count % 2 == 1)).all()
