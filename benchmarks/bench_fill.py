"""Node generation: the quality and speed of ``sparse_meshfree.fill``, beside treverhines-rbf.

Prints, in order:

Our times are the best of 3 runs (1 for the ball), treverhines-rbf's of one.

1. a 4x-graded disc (``s = h0 (1 + 3 (x + 1) / 2)`` on the unit disc): particles, time,
   nearest-neighbour distance / s, coverage (every point within a spacing of a particle),
   boundary particles' offset from the circle and their normals' error;
2. the same spacing on the same domain (the disc as a 256-gon, the domain treverhines-rbf
   takes) with ``rbf.pde.nodes.poisson_disc_nodes`` and with ``fill``: time per particle;
3. a 3D unit ball of about 1e6 particles (``--ball-spacing``): time;
4. the volumes: the Laplacian error of ``correction=3`` at delta 1.75 on a graded disc
   with the spacing volumes and with the domain-clipped Voronoi volumes.

Run:  SPARSE_MESHFREE_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_fill.py
      [--h0 256] [--rbf-h0 128] [--ball-spacing 0.015] [--volumes-h0 64] [--skip-rbf]
      [--skip-3d]   (h0 given as 1/h0)
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import sparse_meshfree as sm
from sparse_meshfree.geometry import Ball, Polygon, fill, fill_quality


def timed_fill(domain, spacing, seed: int = 0, repeat: int = 3):
    """The particles and the best of ``repeat`` times (s) of ``fill`` (after one warm-up)."""
    fill(domain, 0.25 * float(np.max(domain.bounds[1] - domain.bounds[0])), seed=seed)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        p = fill(domain, spacing, seed=seed)
        best = min(best, time.perf_counter() - t)
    return p, best


def graded(h0: float):
    """The 4x-graded spacing over the unit disc: ``h0`` at x = -1, ``4 h0`` at x = 1."""
    return lambda x: h0 * (1.0 + 1.5 * (x[:, 0] + 1.0))


def disc_quality(h0: float, seed: int = 0) -> None:
    disc = Ball([0.0, 0.0], 1.0)
    p, elapsed = timed_fill(disc, graded(h0), seed)
    q = fill_quality(p, disc, probes=2_000_000)
    exact_n = p.points[p.boundary] / np.linalg.norm(p.points[p.boundary], axis=1)[:, None]
    print(f"4x-graded disc, h0 = 1/{1 / h0:g}: {p.n} particles ({int(p.boundary.sum())} on "
          f"the boundary) in {elapsed:.2f} s ({elapsed / p.n * 1e6:.1f} us a particle)")
    print(f"  nearest neighbour / s in [0.5, 1.5]: {100 * q.nn_within:.3f} % "
          f"(min {q.nn_min:.3f}, max {q.nn_max:.3f})")
    print(f"  coverage max_x min_k |x - x_k| / s_k on {q.probes} probes: {q.coverage:.4f} "
          f"(<= 1: maximal)")
    print(f"  boundary: max | |x| - 1 | = {q.boundary_offset:.2e}, max |n - x/|x|| = "
          f"{np.abs(p.normals[p.boundary] - exact_n).max():.2e}")


def side_by_side(h0: float, seed: int = 0) -> None:
    vertices = np.stack([np.cos(2 * np.pi * np.arange(256) / 256),
                         np.sin(2 * np.pi * np.arange(256) / 256)], axis=1)
    polygon = Polygon(vertices)
    s = graded(h0)
    p, ours = timed_fill(polygon, s, seed)
    ours /= p.n
    q = fill_quality(p, polygon, probes=1_000_000)
    print(f"same spacing (h0 = 1/{1 / h0:g}) on the disc as a 256-gon:")
    print(f"  sparse_meshfree.fill: {p.n} particles, {ours * 1e6:.1f} us a particle, "
          f"nn / s in [0.5, 1.5]: {100 * q.nn_within:.2f} %, coverage {q.coverage:.3f}")
    try:
        from rbf.pde.nodes import poisson_disc_nodes
    except ImportError as exc:
        print(f"  treverhines-rbf: not installed ({exc}); pip install treverhines-rbf")
        return
    simplices = np.stack([np.arange(256), (np.arange(256) + 1) % 256], axis=1)
    np.random.seed(seed)  # noqa: NPY002 - rbf draws from numpy's global generator
    t = time.perf_counter()
    nodes, _groups, _ = poisson_disc_nodes(s, (vertices, simplices))
    theirs = (time.perf_counter() - t) / len(nodes)
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(nodes).query(nodes, k=2)
    ratio = dist[:, 1] / s(nodes)
    within = np.mean((ratio >= 0.5) & (ratio <= 1.5))
    print(f"  treverhines-rbf poisson_disc_nodes: {len(nodes)} nodes, {theirs * 1e6:.1f} us a "
          f"node, nn / s in [0.5, 1.5]: {100 * within:.2f} %")
    pd, on_disc = timed_fill(Ball([0.0, 0.0], 1.0), s, seed)
    on_disc /= pd.n
    print(f"  fill is {theirs / ours:.0f}x faster per particle on the polygon; on the disc "
          f"as a Ball ({pd.n} particles, {on_disc * 1e6:.1f} us a particle) "
          f"{theirs / on_disc:.0f}x")


def ball_speed(spacing: float, seed: int = 0) -> None:
    ball = Ball([0.0, 0.0, 0.0], 1.0)
    p, elapsed = timed_fill(ball, spacing, seed, repeat=1)
    q = fill_quality(p, ball, probes=1_000_000)
    print(f"3D unit ball, spacing {spacing:g}: {p.n} particles ({int(p.boundary.sum())} on "
          f"the sphere) in {elapsed:.1f} s ({elapsed / p.n * 1e6:.1f} us a particle, "
          f"serial)")
    print(f"  nearest neighbour / s in [0.5, 1.5]: {100 * q.nn_within:.3f} % (min "
          f"{q.nn_min:.3f}, max {q.nn_max:.3f}); coverage {q.coverage:.4f} (no gap pass in 3D); "
          f"boundary offset {q.boundary_offset:.1e}, normal error {q.normal_error:.1e}")


def volumes(h0: float, seed: int = 0) -> None:
    disc = Ball([0.0, 0.0], 1.0)
    p = fill(disc, graded(h0), seed=seed)
    voronoi = sm.estimate_volumes(p.points, domain=disc, h=p.h)

    def f(x):
        return np.sin(2 * x[:, 0]) * np.cos(x[:, 1]) + x[:, 0] ** 2 * x[:, 1]

    def lap(x):
        return -5 * np.sin(2 * x[:, 0]) * np.cos(x[:, 1]) + 2 * x[:, 1]

    far = disc.distance(p.points) < -3 * p.h.max()
    print(f"volumes on the 4x-graded disc, h0 = 1/{1 / h0:g} ({p.n} particles): sums "
          f"{p.volumes.sum():.6f} (spacing), {voronoi.sum():.6f} (clipped Voronoi), "
          f"pi = {math.pi:.6f}")
    for name, b in (("spacing", p.volumes), ("clipped Voronoi", voronoi)):
        ops = sm.Operators(p.points, b, h=p.h, delta=1.75, correction=3)  # each one's h
        err = np.abs(ops.laplacian() @ f(p.points) - lap(p.points))
        print(f"  {name:16s} Laplacian error (correction=3, delta 1.75, h = s per particle): "
              f"mean "
              f"{err.mean():.3e}, mean beyond 3 h of the boundary {err[far].mean():.3e}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h0", type=float, default=256, help="1/h0 of the quality disc")
    ap.add_argument("--rbf-h0", type=float, default=128, help="1/h0 of the side-by-side disc")
    ap.add_argument("--ball-spacing", type=float, default=0.015)
    ap.add_argument("--volumes-h0", type=float, default=64)
    ap.add_argument("--skip-rbf", action="store_true")
    ap.add_argument("--skip-3d", action="store_true")
    a = ap.parse_args(argv)
    disc_quality(1 / a.h0)
    if not a.skip_rbf:
        side_by_side(1 / a.rbf_h0)
    if not a.skip_3d:
        ball_speed(a.ball_spacing)
    volumes(1 / a.volumes_h0)


if __name__ == "__main__":
    main()
