"""Domains from meshes: :func:`from_mesh` (read with meshio) and :class:`TriangleMesh`.

A closed surface mesh (STL, OBJ, ...: its triangles and quads) or the boundary of a volume
mesh (Gmsh ``.msh``, VTK, ...: the faces of its tetrahedra or hexahedra that belong to one
cell only) gives a :class:`TriangleMesh` in 3D; in 2D a mesh of lines (or the boundary
edges of a triangle mesh) gives a :class:`~.polygon.Polygon` (several loops: the outer one
minus the others). meshio (a dependency) reads and writes some 40 mesh formats, so one
reader covers the CAD exports and the mesh generators users have.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
from scipy.spatial import cKDTree

from ..validation import as_float_array
from . import _mesh
from .base import Domain
from .pieces import Curve, Surface
from .polygon import Polygon

__all__ = ["FEATURE_ANGLE", "TriangleMesh", "from_mesh", "icosphere"]

#: Mesh edges whose two faces meet at more than this angle (degrees) are feature edges:
#: walked as curves, their particles' normals the bisector of the two faces.
FEATURE_ANGLE = 30.0
#: A generic ray direction for the parity test (no mesh edge is hit exactly).
RAY = np.array([0.5773502691896258, 0.5773502692896258, 0.5773502690896258])
RAY = RAY / np.linalg.norm(RAY)

_TETRA_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
_HEXA_FACES = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5],
                        [2, 3, 7, 6], [3, 0, 4, 7]])


class TriangleMesh(Domain):
    """The region inside a closed, consistently oriented triangle surface in 3D.

    Parameters
    ----------
    vertices : (V, 3) float array
    triangles : (T, 3) int array
        Vertex indices; the orientation is made outward (by the enclosed volume's sign).

    Examples
    --------
    >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    >>> tet = TriangleMesh(v, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> round(tet.measure, 12), tet.contains([[0.1, 0.1, 0.1], [1, 1, 1]]).tolist()
    (0.166666666667, [True, False])
    """

    dim = 3

    def __init__(self, vertices, triangles):
        v = as_float_array("vertices", vertices, ndim=2, shape=(None, 3)).copy()
        t = np.array(triangles)
        if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
            raise ValueError(f"triangles must be an (T, 3) integer array, got dtype {t.dtype} "
                             f"shape {t.shape}")
        if len(t) < 4 or t.min() < 0 or t.max() >= len(v):
            raise ValueError(f"triangles must index the {len(v)} vertices, at least 4 of them, "
                             f"got {len(t)} triangles with indices {t.min()}..{t.max()}")
        t = t.astype(np.int64)
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        volume = float(np.einsum("pa,pa->p", a, np.cross(b, c)).sum() / 6.0)
        if volume == 0.0:
            raise ValueError("triangles: the mesh encloses no volume (not closed?)")
        if volume < 0.0:
            t = t[:, ::-1].copy()
        self.vertices, self.triangles, self._volume = v, np.ascontiguousarray(t), abs(volume)
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        n = np.cross(b - a, c - a)
        area = np.linalg.norm(n, axis=1)
        if (area == 0.0).any():
            raise ValueError(f"triangles[{int(np.flatnonzero(area == 0)[0])}] is degenerate")
        self._face_normal = n / area[:, None]
        for arr in (self.vertices, self.triangles):
            arr.flags.writeable = False
        self._columns = self._column_grid()
        self._cells = self._cell_grid()

    def _column_grid(self):
        """Triangles bucketed by their shadow across :data:`RAY` (for the parity test)."""
        helper = np.array([1.0, 0.0, 0.0])
        u = np.cross(RAY, helper)
        u /= np.linalg.norm(u)
        basis = np.stack([u, np.cross(RAY, u)])
        uv = self.vertices @ basis.T
        tri = uv[self.triangles]  # (T, 3, 2)
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        pad = 1e-9 * self._scale
        lower = lo.min(axis=0) - pad
        side = max(1, min(1024, int(2 * np.sqrt(len(self.triangles)))))
        cell = float(np.max(hi.max(axis=0) + pad - lower)) / side
        shape = np.full(2, side, dtype=np.int64)
        first = np.clip(np.floor((lo - pad - lower) / cell).astype(np.int64), 0, side - 1)
        last = np.clip(np.floor((hi + pad - lower) / cell).astype(np.int64), 0, side - 1)
        ptr, items = _mesh.buckets(first, last, shape)
        return basis, lower, 1.0 / cell, shape, ptr, items

    def _cell_grid(self):
        """Triangles bucketed by their bounding boxes in 3D grids of cells 4x larger each
        (for the nearest point: a point searches the grid whose cells are about half its
        distance to the nearest vertex, so a few rings of cells hold the answer)."""
        tri = self.vertices[self.triangles]
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        lower, upper = self.bounds
        extent = float(np.max(upper - lower))
        cell = max(float(np.mean(np.max(hi - lo, axis=1))), extent / 128.0)
        grids = []
        while True:
            shape = np.maximum(1, np.ceil((upper - lower) / cell).astype(np.int64))
            first = np.clip(np.floor((lo - lower) / cell).astype(np.int64), 0, shape - 1)
            last = np.clip(np.floor((hi - lower) / cell).astype(np.int64), 0, shape - 1)
            ptr, items = _mesh.buckets(first, last, shape)
            grids.append((cell, (lower, 1.0 / cell, shape, ptr, items)))
            if shape.max() <= 2:
                break
            cell *= 4.0
        self._vertex_tree = cKDTree(self.vertices)
        return grids

    def write(self, path, *, file_format: str | None = None):
        """Write the surface with meshio (STL, OBJ, VTU, ...: by the extension).

        Parameters
        ----------
        path : str or os.PathLike
        file_format : str, optional
            meshio's name of the format, if not the extension's.

        Returns
        -------
        pathlib.Path
        """
        import pathlib

        import meshio

        path = pathlib.Path(path)
        if not path.parent.is_dir():
            raise FileNotFoundError(f"path: no directory {os.fspath(path.parent)!r}")
        meshio.write(path, meshio.Mesh(self.vertices, [("triangle", self.triangles)]),
                     file_format=file_format)
        return path

    def __repr__(self) -> str:
        return f"TriangleMesh({len(self.vertices)} vertices, {len(self.triangles)} triangles)"

    @property
    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def measure(self) -> float:
        return self._volume

    @property
    def _scale(self) -> float:
        lo, hi = self.bounds
        return float(np.max(hi - lo))

    def _nearest(self, x):
        x = np.ascontiguousarray(x, dtype=float)
        near = np.empty_like(x)
        which = np.zeros(len(x), dtype=np.int64)
        dist = np.empty(len(x))
        reach, _ = self._vertex_tree.query(x)  # the nearest triangle is no farther
        cells = np.array([c for c, _ in self._cells])
        level = np.clip(np.searchsorted(cells, 0.5 * reach, side="right") - 1, 0, len(cells) - 1)
        for k in np.unique(level):
            idx = np.flatnonzero(level == k)
            sub = np.ascontiguousarray(x[idx])
            n_k, w_k, d_k = np.empty_like(sub), np.zeros(len(idx), np.int64), np.empty(len(idx))
            _mesh.nearest_in_grid(sub, self.vertices, self.triangles, *self._cells[k][1], n_k,
                                  w_k, d_k)
            near[idx], which[idx], dist[idx] = n_k, w_k, d_k
        return near, which, dist

    def _contains(self, x):
        x = np.ascontiguousarray(x, dtype=float)
        count = np.zeros(len(x), dtype=np.int64)
        basis, lower, inv, shape, ptr, items = self._columns
        _mesh.crossings_in_columns(x, self.vertices, self.triangles, RAY, basis, lower, inv,
                                   shape, ptr, items, count)
        inside = count % 2 == 1
        tol = 1e-12 * self._scale
        lo, hi = self.bounds
        # the closed set: points on the surface belong to it (only those in the bounds can)
        out = np.flatnonzero(~inside & ((x >= lo - tol) & (x <= hi + tol)).all(axis=1))
        if len(out):
            _, _, dist = self._nearest(x[out])
            inside[out] = dist <= tol
        return inside

    def _distance(self, x):
        _, _, dist = self._nearest(x)
        return np.where(self._contains(x), -dist, dist)

    def _normal(self, x):
        near, which, dist = self._nearest(x)
        out = self._face_normal[which].copy()
        away = dist > 1e-12 * self._scale
        if away.any():
            sign = np.where(self._contains(x[away]), -1.0, 1.0)
            out[away] = sign[:, None] * (x[away] - near[away]) / dist[away, None]
        return out

    def feature_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Edges (E, 2) whose faces meet at more than :data:`FEATURE_ANGLE`, and the
        bisectors (E, 3) of their two faces' normals."""
        t = self.triangles
        edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        face = np.tile(np.arange(len(t)), 3)
        key = np.sort(edges, axis=1)
        order = np.lexsort((key[:, 1], key[:, 0]))
        key, face = key[order], face[order]
        pair = np.flatnonzero((key[1:] == key[:-1]).all(axis=1))
        n1, n2 = self._face_normal[face[pair]], self._face_normal[face[pair + 1]]
        cos = np.einsum("pa,pa->p", n1, n2)
        sharp = cos < math.cos(math.radians(FEATURE_ANGLE))
        bis = n1[sharp] + n2[sharp]
        bis /= np.linalg.norm(bis, axis=1)[:, None]
        return key[pair[sharp]], bis

    def boundary_pieces(self):
        pieces = []
        edges, bisectors = self.feature_edges()
        for (i, j), n in zip(edges, bisectors, strict=True):
            a, b = self.vertices[i], self.vertices[j]

            def point(t, a=a, b=b):
                t = np.asarray(t, dtype=float)[:, None]
                return (1.0 - t) * a + t * b

            def normal(t, n=n):
                return np.broadcast_to(n, (np.size(t), 3)).copy()

            pieces.append(Curve(point, normal, 0.0, 1.0))

        def project(x):
            near, which, _ = self._nearest(x)
            return near, self._face_normal[which].copy()

        def keep(x):
            return np.ones(len(x), dtype=bool)

        start = self.vertices[self.triangles[0]].mean(axis=0)
        pieces.append(Surface(project, keep, start))
        return pieces


def _boundary_faces(cells) -> np.ndarray:
    """Triangles (F, 3) of the faces of tetrahedra / hexahedra that belong to one cell."""
    faces = []
    for kind, data in cells:
        if kind == "tetra":
            faces.append(data[:, _TETRA_FACES].reshape(-1, 3))
        elif kind == "hexahedron":
            quads = data[:, _HEXA_FACES].reshape(-1, 4)
            faces.append(quads)
    if not faces:
        return np.zeros((0, 3), dtype=np.int64)
    tris = []
    for f in faces:
        key = np.sort(f, axis=1)
        _, index, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
        once = f[index[counts == 1]]
        tris.append(once if once.shape[1] == 3 else
                    np.concatenate([once[:, [0, 1, 2]], once[:, [0, 2, 3]]]))
    return np.concatenate(tris)


def _loops(edges: np.ndarray) -> list[np.ndarray]:
    """The closed vertex loops of a set of edges (E, 2), each vertex of degree 2."""
    nxt = {}
    for a, b in edges.tolist():
        nxt.setdefault(a, []).append(b)
        nxt.setdefault(b, []).append(a)
    bad = [v for v, w in nxt.items() if len(w) != 2]
    if bad:
        raise ValueError(f"the mesh's boundary lines do not form closed loops (vertex {bad[0]} "
                         f"has {len(nxt[bad[0]])} edges)")
    seen, loops = set(), []
    for start in nxt:
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        seen.add(start)
        while True:
            a, b = nxt[cur]
            step = b if a == prev else a
            if step == start:
                break
            loop.append(step)
            seen.add(step)
            prev, cur = cur, step
        loops.append(np.array(loop))
    return loops


def _polygon_domain(points2: np.ndarray, edges: np.ndarray) -> Domain:
    loops = [Polygon(points2[loop]) for loop in _loops(edges)]
    loops.sort(key=lambda p: -p.measure)
    domain = loops[0]
    for hole in loops[1:]:
        domain = domain - hole
    return domain


def icosphere(subdivisions: int = 3, *, radius: float = 1.0, center=(0.0, 0.0, 0.0)
              ) -> TriangleMesh:
    """The icosahedron refined ``subdivisions`` times, its vertices on a sphere.

    Each refinement splits every triangle into four at its edges' midpoints, pushed out
    to the sphere: ``20 * 4**subdivisions`` triangles (1280 for 3).

    Parameters
    ----------
    subdivisions : int, optional
        0 to 7.
    radius : float, optional
    center : (3,) float array, optional

    Returns
    -------
    TriangleMesh

    Examples
    --------
    >>> ico = icosphere(3)
    >>> len(ico.triangles), round(ico.measure, 3)  # 4 pi / 3 = 4.189
    (1280, 4.153)
    """
    if isinstance(subdivisions, bool) or not isinstance(subdivisions, (int, np.integer)) \
            or not 0 <= subdivisions <= 7:
        raise ValueError(f"subdivisions must be an integer in [0, 7], got {subdivisions!r}")
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a positive number, got {radius!r}")
    c = as_float_array("center", center, ndim=1, shape=(3,))
    g = (1.0 + 5.0**0.5) / 2.0
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g],
                  [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]])
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    v = v / np.linalg.norm(v, axis=1)[:, None]
    for _ in range(int(subdivisions)):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid = v[uniq[:, 0]] + v[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1)[:, None]
        m = len(v) + inv.reshape(3, -1)  # the midpoints of edges (0 1), (1 2), (2 0)
        v = np.concatenate([v, mid])
        f = np.concatenate([np.stack([f[:, 0], m[0], m[2]], 1),
                            np.stack([f[:, 1], m[1], m[0]], 1),
                            np.stack([f[:, 2], m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
    return TriangleMesh(c + radius * v, f)


def from_mesh(path, *, dim: int | None = None) -> Domain:
    """A domain from a mesh file, read with meshio.

    Parameters
    ----------
    path : str or os.PathLike
        STL, OBJ, PLY, OFF (closed surfaces), Gmsh ``.msh``, VTK/VTU (volume meshes: their
        boundary), or any format meshio reads.
    dim : {2, 3}, optional
        2: the mesh lies in the plane (z = 0 or two coordinates): its lines (or its
        triangles' boundary edges) are the boundary. Default: 2 when every z is 0.

    Returns
    -------
    Domain
        A :class:`TriangleMesh` (3D) or a :class:`~.polygon.Polygon` (2D; with holes a
        difference of polygons).
    """
    import meshio

    if not os.path.exists(path):
        raise FileNotFoundError(f"path: no mesh file {os.fspath(path)!r}")
    try:
        with warnings.catch_warnings():
            # meshio's STL reader sizes an ASCII file as if binary, in uint32 (overflows)
            warnings.simplefilter("ignore", RuntimeWarning)
            mesh = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds
        raise ValueError(f"path: meshio could not read {os.fspath(path)!r}: {exc}") from None
    pts = np.asarray(mesh.points, dtype=float)
    cells = [(c.type, np.asarray(c.data, dtype=np.int64)) for c in mesh.cells]
    flat = pts.shape[1] == 2 or np.all(pts[:, 2] == 0.0)
    if dim is None:
        dim = 2 if flat else 3
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    if dim == 2:
        lines = [d for k, d in cells if k == "line"]
        if lines:
            edges = np.concatenate(lines)
        else:
            tris = [d for k, d in cells if k == "triangle"]
            tris += [np.concatenate([d[:, [0, 1, 2]], d[:, [0, 2, 3]]]) for k, d in cells
                     if k == "quad"]
            if not tris:
                raise ValueError(f"path: {os.fspath(path)!r} has no lines, triangles or quads")
            t = np.concatenate(tris)
            e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
            key, counts = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
            edges = key[counts == 1]
        return _polygon_domain(pts[:, :2], edges)
    if pts.shape[1] != 3:
        raise ValueError(f"path: dim=3 needs 3D points, the mesh has {pts.shape[1]}")
    tris = _boundary_faces(cells)
    if not len(tris):
        tri = [d for k, d in cells if k == "triangle"]
        tri += [np.concatenate([d[:, [0, 1, 2]], d[:, [0, 2, 3]]]) for k, d in cells
                if k == "quad"]
        if not tri:
            raise ValueError(f"path: {os.fspath(path)!r} has no triangles, quads, tetrahedra or "
                             f"hexahedra")
        tris = np.concatenate(tri)
    used = np.unique(tris)
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    vertices = pts[used]
    triangles = remap[tris]
    # STL stores each triangle's corners anew: merge coincident vertices
    key, inverse = np.unique(np.round(vertices, 12), axis=0, return_inverse=True)
    return TriangleMesh(key, inverse.reshape(-1)[triangles])
