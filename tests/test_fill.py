"""fill: boundary particles and normals, spacing, maximality, determinism, Particles fields."""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.geometry import Ball, Box, Polygon, fill, fill_quality


def graded(h0):
    """4x across the unit disc: h0 at x = -1, 4 h0 at x = 1."""
    return lambda x: h0 * (1.0 + 1.5 * (x[:, 0] + 1.0))


@pytest.fixture(scope="module")
def graded_disc():
    disc = Ball([0.0, 0.0], 1.0)
    return disc, fill(disc, graded(1 / 64), seed=3)


def test_graded_disc_quality(graded_disc):
    disc, p = graded_disc
    q = fill_quality(p, disc, probes=400_000)
    assert q.nn_within >= 0.99, q
    assert 0.5 <= q.nn_min and q.nn_max <= 1.5, q
    assert q.coverage <= 1.0, f"a point is {q.coverage:.4f} spacings from every particle"
    assert q.boundary_offset <= 1e-9, q
    assert q.normal_error <= 1e-3, q
    # the spacing is the one asked for: h is s at the particle
    np.testing.assert_allclose(p.h, graded(1 / 64)(p.points), rtol=1e-12)


def test_graded_disc_boundary_is_on_the_circle(graded_disc):
    _, p = graded_disc
    xb = p.points[p.boundary]
    r = np.linalg.norm(xb, axis=1)
    np.testing.assert_allclose(r, 1.0, rtol=1e-9)
    np.testing.assert_allclose(p.normals[p.boundary], xb / r[:, None], atol=1e-3)
    assert (p.normals[~p.boundary] == 0).all()
    # the gaps along the circle follow the spacing
    angle = np.sort(np.arctan2(xb[:, 1], xb[:, 0]))
    gaps = np.diff(np.concatenate([angle, angle[:1] + 2 * np.pi]))
    mid = angle + 0.5 * gaps
    s = graded(1 / 64)(np.stack([np.cos(mid), np.sin(mid)], axis=1))
    assert np.abs(gaps / s - 1.0).max() < 0.05


def test_same_seed_same_particles():
    disc = Ball([0.0, 0.0], 1.0) - Box([-0.3, -0.3], [0.3, 0.3])
    a, b = fill(disc, 0.05, seed=7), fill(disc, 0.05, seed=7)
    c = fill(disc, 0.05, seed=8)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.normals, b.normals)
    assert a.n != c.n or not np.array_equal(a.points, c.points)


def test_polygon_corners_and_bisectors():
    v = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    L = Polygon(v)
    p = fill(L, 0.1, seed=0)
    xb, nb = p.points[p.boundary], p.normals[p.boundary]
    np.testing.assert_allclose(L.distance(xb), 0.0, atol=1e-12)
    for k, corner in enumerate(v):
        hit = np.flatnonzero(np.linalg.norm(xb - corner, axis=1) < 1e-12)
        assert len(hit) == 1, f"corner {corner} has {len(hit)} particles"
        e_in, e_out = corner - v[k - 1], v[(k + 1) % len(v)] - corner
        n_in = np.array([e_in[1], -e_in[0]]) / np.linalg.norm(e_in)
        n_out = np.array([e_out[1], -e_out[0]]) / np.linalg.norm(e_out)
        bisector = (n_in + n_out) / np.linalg.norm(n_in + n_out)
        np.testing.assert_allclose(nb[hit[0]], bisector, atol=1e-12)
    smooth = np.linalg.norm(xb[:, None] - v[None], axis=2).min(axis=1) > 1e-9
    np.testing.assert_allclose(nb[smooth], L.normal(xb[smooth]), atol=1e-12)
    q = fill_quality(p, L, probes=200_000)
    assert q.nn_within >= 0.99 and q.coverage <= 1.0, q
    assert p.volumes.sum() == pytest.approx(3.0, rel=1e-12)


def test_difference_has_corners_where_the_boundaries_cross():
    # the disc minus a square poking out of it: the circle is cut at y = +-0.5
    dom = Ball([0.0, 0.0], 1.0) - Box([0.5, -0.5], [2.0, 0.5])
    p = fill(dom, 0.05, seed=1)
    xb, nb = p.points[p.boundary], p.normals[p.boundary]
    np.testing.assert_allclose(dom.distance(xb), 0.0, atol=1e-12)
    for corner in ([np.sqrt(0.75), 0.5], [np.sqrt(0.75), -0.5]):
        dist = np.linalg.norm(xb - corner, axis=1)
        assert dist.min() < 1e-9, f"no particle at the corner {corner}: nearest {dist.min()}"
    for corner in ([0.5, 0.5], [0.5, -0.5]):
        assert np.linalg.norm(xb - corner, axis=1).min() < 1e-12
    interior = ~p.boundary
    assert dom.contains(p.points[interior]).all()
    away = np.linalg.norm(xb[:, None] - np.array([[0.5, 0.5], [0.5, -0.5], [np.sqrt(0.75), 0.5],
                                                   [np.sqrt(0.75), -0.5]])[None],
                          axis=2).min(axis=1) > 1e-6
    np.testing.assert_allclose(nb[away], dom.normal(xb[away]), atol=1e-9)


@pytest.mark.parametrize("domain", [Ball([0.0, 0.0, 0.0], 1.0),
                                    Box([0, 0, 0], [1.0, 0.5, 0.75])], ids=["ball", "box"])
def test_3d(domain):
    p = fill(domain, 0.1, seed=2)
    q = fill_quality(p, domain, probes=200_000)
    assert q.nn_within >= 0.99, q
    assert q.boundary_offset <= 1e-9, q
    assert q.coverage <= 1.05, q  # 3D has no gap pass: holes a few per cent over s remain
    if isinstance(domain, Ball):
        assert q.normal_error <= 1e-3, q
    else:  # corners: (+-1, +-1, +-1) / sqrt(3)
        xb, nb = p.points[p.boundary], p.normals[p.boundary]
        corners = np.meshgrid(*zip(domain.lower, domain.upper, strict=True), indexing="ij")
        for corner in np.stack(corners, -1).reshape(-1, 3):
            k = np.flatnonzero(np.linalg.norm(xb - corner, axis=1) < 1e-12)
            assert len(k) == 1
            np.testing.assert_allclose(np.abs(nb[k[0]]), 1 / np.sqrt(3), atol=1e-12)
        face = (np.abs(domain.distance(xb)) < 1e-12) & (np.sum(np.isclose(xb, domain.lower)
                                                               | np.isclose(xb, domain.upper),
                                                               axis=1) == 1)
        np.testing.assert_allclose(nb[face], domain.normal(xb[face]), atol=1e-12)


def test_cylindrical_axis_is_marked_not_boundary():
    p = fill(Box([0.0, 0.0], [1.0, 2.0]), 0.1, coords="cylindrical", seed=0)
    on_axis = p.points[:, 0] == 0.0
    assert (p.axis == on_axis).all() and p.axis.sum() == 21
    corners = on_axis & ((p.points[:, 1] == 0.0) | (p.points[:, 1] == 2.0))
    assert (p.boundary[on_axis] == corners[on_axis]).all()
    np.testing.assert_allclose(p.normals[corners], [[0, -1], [0, 1]][::1] if
                               p.points[corners][0, 1] == 0.0 else [[0, 1], [0, -1]])
    assert (p.normals[on_axis & ~corners] == 0).all()
    assert (p.points[:, 0] >= 0).all() and p.coords.name == "cylindrical"


def test_spherical_1d():
    p = fill(Box([0.0], [1.0]), lambda x: 0.02 + 0.05 * x[:, 0], coords="spherical", seed=0)
    assert p.axis.tolist().count(True) == 1 and p.points[p.axis, 0].tolist() == [0.0]
    assert p.boundary.sum() == 1 and p.points[p.boundary, 0].tolist() == [1.0]
    assert p.normals[p.boundary, 0].tolist() == [1.0]
    gaps = np.diff(np.sort(p.points[:, 0]))
    assert 0.02 * 0.9 < gaps.min() and gaps.max() < 0.07 * 1.05
    assert p.volumes.sum() == pytest.approx(1.0)


def test_volumes_add_up_to_the_domain():
    disc = Ball([0.0, 0.0], 1.0)
    p = fill(disc, 0.05, seed=0, volumes="voronoi")
    assert p.volumes.sum() == pytest.approx(np.pi, rel=1e-3)
    b = sm.estimate_volumes(p.points, domain=disc, h=p.h)
    assert np.array_equal(b, p.volumes)
    # a lattice-sized cell inside, about half of it at the boundary
    inner = disc.distance(p.points) < -2 * p.h
    assert 0.8 < np.median(b[inner] / p.h[inner] ** 2) < 1.2
    assert 0.3 < np.median(b[p.boundary] / p.h[p.boundary] ** 2) < 0.8


@pytest.mark.parametrize("kwargs, match", [
    (dict(domain="disc", spacing=0.1), "domain must be"),
    (dict(spacing=-0.1), "spacing must be finite and > 0"),
    (dict(spacing=lambda x: np.ones(3)), r"spacing\(points\) must return shape"),
    (dict(spacing=lambda x: -np.ones(len(x))), "spacing must be finite and > 0"),
    (dict(spacing=1e-5), "more than"),
    (dict(spacing=0.1, coords="spherical"), "spherical"),
    (dict(spacing=0.1, volumes="mass"), "volume source"),
    (dict(domain=Ball([0.0, 0.0], 1.0), spacing=0.1, coords="cylindrical"), "r >= 0"),
])
def test_fill_errors(kwargs, match):
    args = {"domain": Ball([0.5, 0.5], 0.5), **kwargs}
    with pytest.raises((ValueError, TypeError), match=match):
        fill(args.pop("domain"), args.pop("spacing"), **args)


def test_particles_fields_are_validated_and_read_only():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    p = sm.Particles(pts, 0.5, h=np.array([0.1, 0.2, 0.3]), boundary=np.array([1, 0, 0], bool),
                     normals=[[-1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    for name in ("h", "boundary", "normals", "axis"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(p, name)[0] = 0
    grid = sm.lattice([0.0], [1.0], 0.25)
    assert grid.h == 0.25 and not grid.axis.any() and not grid.boundary.any()
    with pytest.raises(ValueError, match=r"h must have shape"):
        sm.Particles(pts, 0.5, h=np.ones(2))
    with pytest.raises(ValueError, match=r"h must be > 0, got h\[1\]"):
        sm.Particles(pts, 0.5, h=np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="boundary must be a boolean array"):
        sm.Particles(pts, 0.5, boundary=np.ones(3))
    with pytest.raises(ValueError, match="normals must have shape"):
        sm.Particles(pts, 0.5, normals=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="has no axis"):
        sm.Particles(pts, 0.5, axis=np.array([True, False, False]))


def test_half_disc_on_the_axis_has_its_corners_once():
    """The circle meets the axis where it is tangent to the box's top and bottom: one
    particle at each corner, on r = 0, none a near-duplicate."""
    half = Ball([0.0, 0.0], 1.0) & Box([0.0, -1.0], [1.0, 1.0])
    p = fill(half, 0.05, coords="cylindrical", seed=0)
    q = fill_quality(p, half, probes=100_000)
    assert q.nn_min > 0.9 and q.boundary_offset <= 1e-9, q
    corners = p.axis & p.boundary
    np.testing.assert_allclose(np.sort(p.points[corners], axis=0), [[0.0, -1.0], [0.0, 1.0]],
                               atol=1e-15)
    assert (p.points[corners, 0] == 0.0).all()
    np.testing.assert_allclose(np.abs(p.normals[corners]), [[0.0, 1.0]] * 2, atol=1e-6)


@pytest.mark.slow
def test_a_million_particles_in_a_ball_within_40_seconds():
    """Issue 22's speed target (2-core machine; about 15-19 s measured, see docs/geometry.md)."""
    import time

    ball = Ball([0.0, 0.0, 0.0], 1.0)
    fill(ball, 0.25, seed=0)  # compiled code loaded
    t = time.perf_counter()
    p = fill(ball, 0.015, seed=0)
    elapsed = time.perf_counter() - t
    assert p.n >= 1_000_000 and elapsed <= 40.0, (p.n, elapsed)


def test_the_benchmark_runs_at_a_small_size(capsys):
    """benchmarks/bench_fill.py prints its figures (tiny sizes, without treverhines-rbf)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_fill.py"
    spec = importlib.util.spec_from_file_location("bench_fill", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    bench.main(["--h0", "32", "--skip-rbf", "--ball-spacing", "0.2", "--volumes-h0", "32"])
    out = capsys.readouterr().out
    assert "nearest neighbour / s in [0.5, 1.5]: 100.000 %" in out
    assert "3D unit ball, spacing 0.2" in out and "clipped Voronoi" in out
