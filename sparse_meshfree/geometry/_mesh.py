"""Compiled point-triangle queries: the nearest point of a triangle mesh, ray parity."""

from __future__ import annotations

import numpy as np

from ..jit import compiled

__all__ = ["buckets", "crossings", "crossings_in_columns", "nearest_in_grid",
           "nearest_triangles"]


@compiled
def _closest(px, py, pz, a, b, c):
    """The point of triangle (a, b, c) nearest to p (Ericson, Real-Time Collision
    Detection, 5.1.5)."""
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    apx, apy, apz = px - a[0], py - a[1], pz - a[2]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return a[0], a[1], a[2]
    bpx, bpy, bpz = px - b[0], py - b[1], pz - b[2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return b[0], b[1], b[2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a[0] + v * abx, a[1] + v * aby, a[2] + v * abz
    cpx, cpy, cpz = px - c[0], py - c[1], pz - c[2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return c[0], c[1], c[2]
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a[0] + w * acx, a[1] + w * acy, a[2] + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2]))
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return a[0] + abx * v + acx * w, a[1] + aby * v + acy * w, a[2] + abz * v + acz * w


@compiled
def nearest_triangles(points, vertices, triangles, near, which, dist):
    """For each point: the nearest point of the mesh, its triangle, the distance."""
    for p in range(points.shape[0]):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        best = np.inf
        for t in range(triangles.shape[0]):
            a = vertices[triangles[t, 0]]
            b = vertices[triangles[t, 1]]
            c = vertices[triangles[t, 2]]
            qx, qy, qz = _closest(px, py, pz, a, b, c)
            d2 = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
            if d2 < best:
                best = d2
                near[p, 0], near[p, 1], near[p, 2] = qx, qy, qz
                which[p] = t
        dist[p] = np.sqrt(best)


@compiled
def crossings(points, vertices, triangles, direction, out):
    """``out[p]`` = how many triangles a ray from ``points[p]`` along ``direction`` crosses
    (Moller-Trumbore); odd inside a closed mesh."""
    dx, dy, dz = direction[0], direction[1], direction[2]
    for p in range(points.shape[0]):
        ox, oy, oz = points[p, 0], points[p, 1], points[p, 2]
        count = 0
        for t in range(triangles.shape[0]):
            a = vertices[triangles[t, 0]]
            b = vertices[triangles[t, 1]]
            c = vertices[triangles[t, 2]]
            e1x, e1y, e1z = b[0] - a[0], b[1] - a[1], b[2] - a[2]
            e2x, e2y, e2z = c[0] - a[0], c[1] - a[1], c[2] - a[2]
            hx, hy, hz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
            det = e1x * hx + e1y * hy + e1z * hz
            if det == 0.0:
                continue
            inv = 1.0 / det
            sx, sy, sz = ox - a[0], oy - a[1], oz - a[2]
            u = (sx * hx + sy * hy + sz * hz) * inv
            if u < 0.0 or u > 1.0:
                continue
            qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
            v = (dx * qx + dy * qy + dz * qz) * inv
            if v < 0.0 or u + v > 1.0:
                continue
            if (e2x * qx + e2y * qy + e2z * qz) * inv > 0.0:
                count += 1
        out[p] = count


def buckets(lo_cells: np.ndarray, hi_cells: np.ndarray, shape: np.ndarray):
    """CSR lists ``(ptr, items)`` of the items overlapping each cell of a grid.

    ``lo_cells``, ``hi_cells`` (T, k) int arrays: the first and last cell of each item
    along each of the k axes (clipped to ``shape``); cells are numbered C-order.
    """
    span = hi_cells - lo_cells + 1
    count = np.prod(span, axis=1)
    item = np.repeat(np.arange(len(span)), count)
    local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    flat = np.zeros(len(item), dtype=np.int64)
    for a in range(span.shape[1]):
        inner = np.prod(span[:, a + 1:], axis=1)
        index = lo_cells[item, a] + (local // inner[item]) % span[item, a]
        flat = flat * shape[a] + index
    order = np.argsort(flat, kind="stable")
    ptr = np.zeros(int(np.prod(shape)) + 1, dtype=np.int64)
    np.add.at(ptr, flat + 1, 1)
    return np.cumsum(ptr), item[order].astype(np.int64)


@compiled
def _crosses(ox, oy, oz, d, a, b, c):
    """Moller-Trumbore: the ray ``o + t d``, ``t > 0``, crosses triangle (a, b, c)."""
    e1x, e1y, e1z = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    e2x, e2y, e2z = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    hx, hy, hz = d[1] * e2z - d[2] * e2y, d[2] * e2x - d[0] * e2z, d[0] * e2y - d[1] * e2x
    det = e1x * hx + e1y * hy + e1z * hz
    if det == 0.0:
        return False
    inv = 1.0 / det
    sx, sy, sz = ox - a[0], oy - a[1], oz - a[2]
    u = (sx * hx + sy * hy + sz * hz) * inv
    if u < 0.0 or u > 1.0:
        return False
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = (d[0] * qx + d[1] * qy + d[2] * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return False
    return (e2x * qx + e2y * qy + e2z * qz) * inv > 0.0


@compiled
def crossings_in_columns(points, vertices, triangles, direction, basis, lower, inv_cell,
                         shape, ptr, items, out):
    """``out[p]``: how many triangles the ray from ``points[p]`` along ``direction`` crosses,
    testing only the triangles whose projection across the ray (``basis`` (2, 3)) overlaps
    the point's column of the grid."""
    e1, e2 = basis[0], basis[1]  # two axes across the ray
    for p in range(points.shape[0]):
        ox, oy, oz = points[p, 0], points[p, 1], points[p, 2]
        u = ox * e1[0] + oy * e1[1] + oz * e1[2]
        w = ox * e2[0] + oy * e2[1] + oz * e2[2]
        i = int(np.floor((u - lower[0]) * inv_cell))
        j = int(np.floor((w - lower[1]) * inv_cell))
        count = 0
        if 0 <= i < shape[0] and 0 <= j < shape[1]:
            cell = i * shape[1] + j
            for m in range(ptr[cell], ptr[cell + 1]):
                t = items[m]
                if _crosses(ox, oy, oz, direction, vertices[triangles[t, 0]],
                            vertices[triangles[t, 1]], vertices[triangles[t, 2]]):
                    count += 1
        out[p] = count


@compiled
def nearest_in_grid(points, vertices, triangles, lower, inv_cell, shape, ptr, items, near,
                    which, dist):
    """The nearest point of the mesh to each point, searching the grid's cells in rings
    about the point's own until no unseen triangle can be nearer."""
    cell = 1.0 / inv_cell
    for p in range(points.shape[0]):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        c0 = min(max(int(np.floor((px - lower[0]) * inv_cell)), 0), shape[0] - 1)
        c1 = min(max(int(np.floor((py - lower[1]) * inv_cell)), 0), shape[1] - 1)
        c2 = min(max(int(np.floor((pz - lower[2]) * inv_cell)), 0), shape[2] - 1)
        best = np.inf
        top = max(shape[0], max(shape[1], shape[2]))
        for ring in range(top + 1):
            # after ring r every unseen triangle is at least r cells away
            for i in range(max(c0 - ring, 0), min(c0 + ring, shape[0] - 1) + 1):
                for j in range(max(c1 - ring, 0), min(c1 + ring, shape[1] - 1) + 1):
                    face = abs(i - c0) == ring or abs(j - c1) == ring
                    # the shell only: inside it, just the two cells k = c2 -+ ring
                    k = max(c2 - ring, 0)
                    while k <= min(c2 + ring, shape[2] - 1):
                        flat = (i * shape[1] + j) * shape[2] + k
                        if face or k == c2 + ring:
                            k += 1
                        else:
                            k = c2 + ring
                        for m in range(ptr[flat], ptr[flat + 1]):
                            t = items[m]
                            qx, qy, qz = _closest(px, py, pz, vertices[triangles[t, 0]],
                                                  vertices[triangles[t, 1]],
                                                  vertices[triangles[t, 2]])
                            d2 = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
                            if d2 < best:
                                best = d2
                                near[p, 0], near[p, 1], near[p, 2] = qx, qy, qz
                                which[p] = t
            if best < np.inf and best <= (ring * cell) ** 2:
                break
        dist[p] = np.sqrt(best)
