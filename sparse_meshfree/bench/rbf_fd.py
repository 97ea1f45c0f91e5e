"""RBF-FD operators: polyharmonic splines with polynomial augmentation (a peer baseline).

The method of Flyer, Fornberg, Bayona & Barnett, "On the role of polynomials in
RBF-FD approximations: I. Interpolation and accuracy", J. Comput. Phys. 321
(2016) 21-38, and Bayona, Flyer, Fornberg & Barnett, "... II. Numerical
solution of elliptic PDEs", J. Comput. Phys. 332 (2017) 257-273: at each
target ``x_c`` the stencil is its ``k`` nearest particles ``x_1..x_k`` (the
centre itself included), the basis the polyharmonic spline ``phi(r) = r^3``
centred at every stencil point plus all ``P`` monomials of total degree
``<= m``, and the weights ``w`` of a linear operator ``L`` solve the
saddle-point system

    [[A,   P], [w     ]   [L phi(|x - x_j|) at x_c]
     [P^T, 0]] [lambda] = [L p_l(x) at x_c       ]

with ``A_ij = phi(|x_i - x_j|)`` and ``P_il = p_l(x_i)`` (Flyer et al. 2016,
Eq. 5). The last block row makes the weights exact for every polynomial of
degree ``<= m``; the accuracy is set by ``m`` (order ``m - 1`` for the
Laplacian, ``m`` for the gradient), the RBF part keeps the overdetermined
stencil well posed. Coordinates are shifted to the centre and scaled by the
stencil radius (the distance of the ``k``-th neighbour) before the system is
built, so its condition number does not depend on ``h``; the weights are
scaled back (``s^-2`` for the Laplacian, ``s^-1`` for the gradient).

The stencil size follows the rule of Bayona et al. (2017, Sec. 4),
``k ~ 2 P`` with ``P = binom(m + d, d)``: in 2D 12, 20 and 30 for ``m = 2, 3,
4`` (:func:`default_stencil_size`). Issue 18 quotes "r^3 + cubic, 28 nearest"
and "r^3 + quartic, 45 nearest" (about 3 P); the accuracy study
(:mod:`~sparse_meshfree.bench.irregular`) passes those ``k`` explicitly.

The systems of a chunk of rows are stacked into one ``(chunk, k + P, k + P)``
array and solved by one batched :func:`numpy.linalg.solve` for every operator
at once (the Laplacian and the ``d`` gradient components are right-hand sides
of the same system); there is no Python loop over rows or pairs.

Rows and columns follow :class:`~sparse_meshfree.Operators`: rows are the
targets, columns all particles, the gradient is stacked component-major
(``(d*M, N)``, rows ``a*M .. (a+1)*M - 1`` hold ``d/dx_a``), so the same field
vectors apply (:meth:`~sparse_meshfree.registry.OperatorSpec.apply`).

BLAS threads: :func:`numpy.linalg.solve` hands each small system to LAPACK, and
a multi-threaded OpenBLAS parallelises systems of about 100 unknowns with spinning
threads. On a shared machine this can cost 3-400x (216 systems of 105 unknowns here:
0.023 s with ``OPENBLAS_NUM_THREADS=1``, 0.07-9.9 s with 2 threads and the other
core busy); set ``OPENBLAS_NUM_THREADS=1`` before numpy is imported when timing it
(``benchmarks/bench_irregular.py`` does).

Examples
--------
>>> import numpy as np
>>> from sparse_meshfree.clouds import jittered_lattice
>>> p = jittered_lattice([0.0, 0.0], [1.0, 1.0], 0.1, 0.3, seed=0)
>>> L = laplacian(p.points, degree=3)
>>> x, y = p.points.T
>>> L.shape, bool(np.allclose(L @ (x**3 + x * y), 6 * x))
((100, 100), True)
"""

from __future__ import annotations

import numbers

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..polynomials import basis_size, monomials
from ..registry import get_operator
from ..validation import as_float_array, index_array

__all__ = ["DEGREES", "OPERATORS", "RBFFDError", "default_stencil_size", "gradient",
           "laplacian", "operators", "stencils"]

#: Polynomial degrees ``m`` supported (the papers' range for r^3 splines).
DEGREES = (2, 3, 4)

#: Operators this builder assembles.
OPERATORS = ("laplacian", "gradient")

#: Bytes of the stacked saddle-point systems of one chunk of rows (bounds the temporaries).
CHUNK_BYTES = 32 * 2**20


class RBFFDError(ValueError):
    """A stencil's saddle-point system is singular (e.g. coincident or collinear points)."""


def default_stencil_size(dim: int, degree: int) -> int:
    """``k = 2 P``, twice the number of monomials (Bayona et al. 2017, Sec. 4).

    Examples
    --------
    >>> [default_stencil_size(2, m) for m in DEGREES], default_stencil_size(3, 3)
    ([12, 20, 30], 40)
    """
    return 2 * basis_size(dim, degree)


def _check(points, degree, k, targets, names):
    pts = as_float_array("points", points, ndim=2)
    n, dim = pts.shape
    if dim not in (1, 2, 3):
        raise ValueError(f"points must have 1, 2 or 3 coordinates, got shape {pts.shape}")
    if isinstance(degree, (bool, np.bool_)) or not isinstance(degree, numbers.Integral) \
            or int(degree) not in DEGREES:
        raise ValueError(f"degree must be one of {list(DEGREES)}, got {degree!r}")
    degree = int(degree)
    n_poly = basis_size(dim, degree)
    if k is None:
        k = default_stencil_size(dim, degree)
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, numbers.Integral):
        raise TypeError(f"k must be an integer, got {type(k).__name__}: {k!r}")
    k = int(k)
    if k <= n_poly:
        raise ValueError(f"k={k} must exceed the number of monomials of degree <= {degree} "
                         f"in {dim}D ({n_poly}); the papers use about {2 * n_poly}")
    if k > n:
        raise ValueError(f"k={k} exceeds the number of particles ({n})")
    idx = np.arange(n) if targets is None else index_array("targets", targets, n)
    bad = [o for o in names if o not in OPERATORS]
    if bad or not names:
        raise ValueError(f"operators must name some of {list(OPERATORS)}, got {names!r}")
    return pts, degree, k, idx


def stencils(points, k: int, targets=None, *, tree=None):
    """The ``k`` nearest particles of each target (itself first), by a k-d tree.

    Parameters
    ----------
    points : (N, d) float array
    k : int
    targets : (M,) int array or (N,) bool array, optional
        Default all particles.
    tree : scipy.spatial.cKDTree, optional
        A tree of ``points`` already built.

    Returns
    -------
    distances : (M, k) float array
        Increasing along each row.
    indices : (M, k) int array
    """
    pts = np.asarray(points, dtype=float)
    idx = np.arange(len(pts)) if targets is None else index_array("targets", targets, len(pts))
    tree = cKDTree(pts) if tree is None else tree
    dist, nb = tree.query(pts[idx], k=k)
    return dist.reshape(len(idx), k), nb.reshape(len(idx), k)


def _monomials(x: np.ndarray, exps: np.ndarray) -> np.ndarray:
    """``(c, k, P)`` values of the monomials ``exps`` at ``x`` of shape ``(c, k, d)``."""
    top = int(exps.max())
    powers = np.empty((*x.shape, top + 1))
    powers[..., 0] = 1.0
    for e in range(1, top + 1):  # a few powers, each a whole-array product
        powers[..., e] = powers[..., e - 1] * x
    out = powers[:, :, 0, exps[:, 0]]
    for a in range(1, x.shape[2]):
        out = out * powers[:, :, a, exps[:, a]]
    return out


def _rhs(local: np.ndarray, exps: np.ndarray, names) -> np.ndarray:
    """Right-hand sides ``(chunk, k + P, R)`` in scaled coordinates, one column per output."""
    c, _, dim = local.shape
    r = np.sqrt(np.einsum("ckd,ckd->ck", local, local))
    cols = []
    for name in names:
        if get_operator(name).order == 2:  # the Laplacian
            # Lap_x |x - x_j|^3 = 3 (d + 1) |x - x_j|; Lap x^a at 0 is 2 for a = 2 e_i, else 0
            poly = np.where((exps.sum(axis=1) == 2) & (exps.max(axis=1) == 2), 2.0, 0.0)
            cols.append(np.concatenate([3.0 * (dim + 1) * r, np.broadcast_to(poly, (c, len(poly)))],
                                       axis=1))
        else:
            for a in range(dim):
                # d/dx_a |x - x_j|^3 at x = 0 is -3 |x_j| x_ja; d/dx_a x^e at 0 is 1 for e = e_a
                e_a = np.eye(dim, dtype=int)[a]
                poly = np.all(exps == e_a, axis=1).astype(float)
                cols.append(np.concatenate([-3.0 * r * local[:, :, a],
                                            np.broadcast_to(poly, (c, len(poly)))], axis=1))
    return np.stack(cols, axis=2)


def _weights(pts, centres, nb, exps, names):
    """Weights ``(chunk, k, R)`` of one chunk of stencils, in physical units."""
    local = pts[nb] - centres[:, None, :]
    scale = np.sqrt(np.einsum("ckd,ckd->ck", local, local)).max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    local /= scale[:, None, None]
    c, k, _ = local.shape
    n_poly = len(exps)
    norms = np.einsum("ckd,ckd->ck", local, local)
    sq = norms[:, :, None] + norms[:, None, :] - 2.0 * (local @ local.transpose(0, 2, 1))
    r = np.sqrt(np.maximum(sq, 0.0))
    system = np.zeros((c, k + n_poly, k + n_poly))
    system[:, :k, :k] = r * r * r
    p = _monomials(local, exps)
    system[:, :k, k:] = p
    system[:, k:, :k] = p.transpose(0, 2, 1)
    rhs = _rhs(local, exps, names)
    try:
        sol = np.linalg.solve(system, rhs)
    except np.linalg.LinAlgError:
        sol = None
    ok = None if sol is None else np.isfinite(sol).all(axis=(1, 2))
    if sol is None or not ok.all():
        rank = np.linalg.matrix_rank(p)
        bad = np.flatnonzero((rank < n_poly) | (np.zeros(c, bool) if ok is None else ~ok))
        raise RBFFDError(
            f"the RBF-FD system is singular for {len(bad) or 'some'} stencil(s) of this chunk"
            + (f" (first: chunk row {bad[0]}, polynomial rank {rank[bad[0]]} < {n_poly})"
               if len(bad) else "")
            + ": coincident or (nearly) collinear/coplanar neighbours; increase k or lower "
              "degree")
    w = sol[:, :k, :]
    power = np.array([get_operator(n).order for n in names
                      for _ in range(get_operator(n).components(local.shape[2]))], dtype=float)
    return w / scale[:, None, None] ** power


def _csr(blocks: np.ndarray, nb: np.ndarray, n: int) -> sparse.csr_array:
    """Canonical CSR of ``(R, M, k)`` weights on stencils ``nb`` (M, k): shape ``(R*M, n)``."""
    r, m, k = blocks.shape
    order = np.argsort(nb, axis=1, kind="stable")
    cols = np.take_along_axis(nb, order, axis=1)
    data = np.take_along_axis(blocks, np.broadcast_to(order, blocks.shape), axis=2)
    itype = np.int32 if max(n, r * m * k) < 2**31 else np.int64
    indices = np.tile(cols.astype(itype).ravel(), r)
    indptr = np.arange(0, r * m * k + 1, k, dtype=itype)
    out = sparse.csr_array((data.ravel(), indices, indptr), shape=(r * m, n))
    out.has_sorted_indices = True
    out.has_canonical_format = True
    return out


def operators(points, names=OPERATORS, *, degree: int = 3, k: int | None = None,
              targets=None, chunk_bytes: int = CHUNK_BYTES) -> dict:
    """RBF-FD matrices of several operators from one stencil search and one solve per row.

    Parameters
    ----------
    points : (N, d) float array
        Particle coordinates (Cartesian), finite; d = 1, 2 or 3.
    names : sequence of {"laplacian", "gradient"}, optional
        Operators to assemble (default both).
    degree : {2, 3, 4}, optional
        Degree ``m`` of the polynomial augmentation (default 3).
    k : int, optional
        Stencil size, the centre included; must exceed the number of monomials
        ``P`` and not exceed N. Default ``2 P`` (:func:`default_stencil_size`).
    targets : (M,) int array or (N,) bool array, optional
        Rows (e.g. ``particles.interior``); default all particles. Columns are
        always all particles.
    chunk_bytes : int, optional
        Bytes of the stacked systems solved at once.

    Returns
    -------
    dict of str to scipy.sparse.csr_array
        ``"laplacian"``: ``(M, N)``; ``"gradient"``: ``(d*M, N)``, component-major.

    Raises
    ------
    ValueError
        Bad arguments (named in the message).
    RBFFDError
        A singular stencil system.
    """
    names = (names,) if isinstance(names, str) else tuple(names)
    pts, degree, k, idx = _check(points, degree, k, targets, names)
    n, dim = pts.shape
    exps = monomials(dim, degree)
    _, nb = stencils(pts, k, idx)
    size = k + len(exps)
    chunk = max(1, int(chunk_bytes) // (8 * (size * size + 3 * k * k)))
    widths = [get_operator(name).components(dim) for name in names]
    out = np.empty((sum(widths), len(idx), k))
    for start in range(0, len(idx), chunk):
        stop = min(start + chunk, len(idx))
        w = _weights(pts, pts[idx[start:stop]], nb[start:stop], exps, names)
        out[:, start:stop, :] = w.transpose(2, 0, 1)
    mats, first = {}, 0
    for name, width in zip(names, widths, strict=True):
        mats[name] = _csr(out[first:first + width], nb, n)
        first += width
    return mats


def laplacian(points, *, degree: int = 3, k: int | None = None, targets=None
              ) -> sparse.csr_array:
    """The RBF-FD Laplacian, ``(M, N)`` (see :func:`operators` for the arguments)."""
    return operators(points, ("laplacian",), degree=degree, k=k, targets=targets)["laplacian"]


def gradient(points, *, degree: int = 3, k: int | None = None, targets=None
             ) -> sparse.csr_array:
    """The RBF-FD gradient, ``(d*M, N)`` component-major (see :func:`operators`)."""
    return operators(points, ("gradient",), degree=degree, k=k, targets=targets)["gradient"]
