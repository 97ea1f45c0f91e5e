"""A graded cloud with a per-particle smoothing length, beside treverhines-rbf's RBF-FD.

The cloud: the unit square with a spacing that grows 4x along x, ``s(x) = h0 (1 + 3 x)``
(columns at the local spacing, each column's points evenly spread over ``[0, 1]``, the
inner ones jittered by ``jitter s``), particles on the four sides kept on them (the
Dirichlet rows of the Poisson problem, no ghosts). ``Operators(h=s)`` gives each row its
own support (``l_i = delta s_i``, the gather support); the peer is
``rbf.pde.fd.weight_matrix`` (treverhines-rbf, ``phs3`` + degree 4) with ``k`` = our
median nonzeros a row, on the same points.

Measured (:func:`study`): the neighbours a row (median, maximum); the rows at least three
spacings from the boundary that reach full degree; the mean Laplacian error of the
manufactured field of :mod:`~sparse_meshfree.bench.irregular_solves` at the interior
rows, ours against RBF-FD's; the max error of the Dirichlet Poisson problem (direct
solves for both, so the figures are the discretisations'; the default ``solve``'s
iterations beside); and the assembly's seconds per nonzero on this cloud against a
uniform cloud of the same size and kind (a jittered lattice beside the columns, a fill at
one spacing beside the graded fill; medians of ``repeat`` runs, alternating);
and, for comparison, one ``h`` for every row (the largest spacing, the smallest).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.sparse.linalg import spsolve

from ..clouds import jittered_lattice
from ..geometry import Box, fill
from ..operators import Operators
from ..particles import Particles
from ..solvers.base import make_solver
from .irregular_solves import exact, field, source

__all__ = ["CLOUDS", "filled_square", "graded_square", "rbf_laplacian", "study"]


def graded_square(h0: float, *, grading: float = 4.0, jitter: float = 0.15, seed: int = 0):
    """Points of the unit square at the spacing ``s(x) = h0 (1 + (grading - 1) x)``.

    Parameters
    ----------
    h0 : float
        The finest spacing (at ``x = 0``).
    grading : float, optional
        Coarsest over finest spacing.
    jitter : float, optional
        Random displacement of the inner points, in units of their spacing.
    seed : int, optional

    Returns
    -------
    points : (N, 2) float array
    spacing : (N,) float array
    boundary : (N,) bool array
        On a side of the square.
    """
    rng = np.random.default_rng(seed)
    rate = grading - 1.0
    xs = [0.0]
    while xs[-1] < 1.0:
        xs.append(xs[-1] + h0 * (1.0 + rate * xs[-1]))
    xs = np.array(xs) / xs[-1]  # the last column on x = 1
    cols = []
    for x in xs:
        s = h0 * (1.0 + rate * x)
        y = np.linspace(0.0, 1.0, max(2, round(1.0 / s)) + 1)
        cols.append(np.column_stack([np.full(len(y), x), y, np.full(len(y), s)]))
    a = np.vstack(cols)
    pts, s = a[:, :2].copy(), a[:, 2].copy()
    boundary = (pts[:, 0] == 0.0) | (pts[:, 0] == 1.0) | (pts[:, 1] == 0.0) | \
        (pts[:, 1] == 1.0)
    pts[~boundary] += rng.uniform(-jitter, jitter, (int((~boundary).sum()), 2)) * \
        s[~boundary, None]
    return pts, s, boundary


def rbf_laplacian(points, targets, k: int, degree: int = 4):
    """treverhines-rbf's RBF-FD Laplacian (``phs3`` + ``degree``, ``k`` nearest), ``(M, N)``.

    Parameters
    ----------
    points : (N, 2) float array
    targets : (M,) int array
    k : int
    degree : int, optional

    Returns
    -------
    (M, N) csr_array
    """
    from rbf.pde.fd import weight_matrix
    from scipy import sparse

    w = weight_matrix(points[targets], points, k, [(2, 0), (0, 2)], phi="phs3", order=degree)
    return sparse.csr_array(w)


def _timed_pair(first, second, repeat):
    """Median seconds of ``first()`` and of ``second()``, run alternately (``repeat`` each,
    after one untimed call of each), and their last results."""
    first(), second()
    times = ([], [])
    outs = [None, None]
    for _ in range(repeat):
        for k, fn in enumerate((first, second)):
            t0 = time.perf_counter()
            outs[k] = fn()
            times[k].append(time.perf_counter() - t0)
    return statistics.median(times[0]), outs[0], statistics.median(times[1]), outs[1]


def filled_square(h0: float, *, grading: float = 4.0, seed: int = 0):
    """:func:`~sparse_meshfree.geometry.fill` of the unit square at ``s(x) = h0 (1 +
    (grading - 1) x)``: the same three arrays as :func:`graded_square`, and the volumes.

    Returns
    -------
    points : (N, 2) float array
    spacing : (N,) float array
    boundary : (N,) bool array
    volumes : (N,) float array
    """
    rate = grading - 1.0
    p = fill(Box([0.0, 0.0], [1.0, 1.0]), lambda x: h0 * (1.0 + rate * x[:, 0]), seed=seed)
    return p.points, np.asarray(p.h, dtype=float), p.boundary.copy(), p.volumes


#: The clouds of :func:`study`: columns at the local spacing (:func:`graded_square`) or
#: ``geometry.fill`` (:func:`filled_square`).
CLOUDS = ("columns", "fill")


def study(h0: float = 1 / 128, *, correction: int = 3, delta: float = 1.75,
          repeat: int = 3, seed: int = 0, cloud: str = "columns") -> dict:
    """The graded-cloud figures (see the module docstring).

    Parameters
    ----------
    h0 : float, optional
    correction : int, optional
    delta : float, optional
    repeat : int, optional
        Assembly timings (medians).
    seed : int, optional
    cloud : {"columns", "fill"}, optional
        The points: :func:`graded_square` or :func:`filled_square`.

    Returns
    -------
    dict
    """
    if cloud not in CLOUDS:
        raise ValueError(f"cloud must be one of {CLOUDS}, got {cloud!r}")
    if cloud == "fill":
        pts, s, boundary, volumes = filled_square(h0, seed=seed)
    else:
        pts, s, boundary = graded_square(h0, seed=seed)
        volumes = s**2
    n = len(pts)
    inner = np.flatnonzero(~boundary)
    p = Particles(pts, volumes, interior=~boundary)
    ops = Operators.from_particles(p, delta=delta, h=s, correction=correction)
    lap = ops.laplacian()
    counts = np.diff(lap.indptr)
    k = int(np.median(counts))
    degree = ops.diagnostics().degree["laplacian"]
    dist = np.minimum.reduce([pts[inner, 0], 1 - pts[inner, 0], pts[inner, 1],
                              1 - pts[inner, 1]]) / s[inner]
    deep = dist >= 3.0
    f, _, lap_f = field(pts)
    ours = np.abs(lap @ f - lap_f[inner])
    rbf = rbf_laplacian(pts, inner, k)
    theirs = np.abs(rbf @ f - lap_f[inner])
    u_bc = exact(pts[boundary])

    def poisson(matrix):
        a = -matrix[:, inner]
        b = source(pts[inner]) + matrix[:, np.flatnonzero(boundary)] @ u_bc
        return a.tocsr(), b

    a, b = poisson(lap)
    u = spsolve(a.tocsc(), b)
    _, report = make_solver(a).solve(b, tol=1e-10, maxiter=500, on_failure="ignore")
    ar, br = poisson(rbf)
    ur = spsolve(ar.tocsc(), br)
    truth = exact(pts[inner])
    # one h for every row: the largest spacing (full degree, many neighbours), the smallest
    one = {}
    for label, h in (("largest", float(s.max())), ("smallest", float(s.min()))):
        o = Operators.from_particles(p, delta=delta, h=h, correction=correction)
        lo = o.laplacian()
        c = np.diff(lo.indptr)
        one[label] = {"nnz median": float(np.median(c)), "nnz max": int(c.max()),
                      "laplacian error": float(np.abs(lo @ f - lap_f[inner]).mean()),
                      "rows below degree": int((o.diagnostics().degree["laplacian"]
                                                < o.correction.laplacian_degree).sum())}
    # seconds per nonzero: this cloud against a uniform cloud of the same size and kind (a
    # jittered lattice beside the columns; a fill at one spacing beside the graded fill,
    # whose Poisson-disk rows hold fewer neighbours than a lattice's at the same spacing)
    if cloud == "fill":
        square = Box([0.0, 0.0], [1.0, 1.0])
        hu = 1.0 / np.sqrt(n)
        for _ in range(2):  # N ~ 1 / s^2: two corrections give the same N to a few per cent
            uniform = fill(square, hu, seed=seed)
            hu *= np.sqrt(uniform.n / n)
        uniform = fill(square, hu, seed=seed)
        hu = float(hu)
    else:
        uniform = jittered_lattice([0.0, 0.0], [1.0, 1.0], 1.0 / round(np.sqrt(n)), 0.15,
                                   seed=seed)
        hu = float(uniform.h)
    t_graded, nnz_g, t_uniform, nnz_u = _timed_pair(
        lambda: Operators(pts, volumes, h=s, delta=delta, correction=correction
                          ).laplacian().nnz,
        lambda: Operators(uniform.points, uniform.volumes, h=hu, delta=delta,
                          correction=correction).laplacian().nnz, repeat)
    return {"cloud": cloud, "N": n, "h0": h0, "correction": correction, "delta": delta,
            "nnz median": float(np.median(counts)), "nnz max": int(counts.max()),
            "deep rows": int(deep.sum()),
            "deep rows at full degree": float((degree[deep] >= ops.correction.laplacian_degree)
                                              .mean()),
            "laplacian error ours": float(ours.mean()),
            "laplacian error rbf-fd": float(theirs.mean()), "rbf-fd k": k,
            "poisson max error ours": float(np.abs(u - truth).max()),
            "poisson max error rbf-fd": float(np.abs(ur - truth).max()),
            "default solve iterations": int(report.iterations),
            "default solve converged": bool(report.converged),
            "ns per nonzero graded": 1e9 * t_graded / nnz_g,
            "ns per nonzero uniform": 1e9 * t_uniform / nnz_u, "uniform N": len(uniform.points),
            "uniform nnz a row": nnz_u / len(uniform.points),
            "one h": one}
