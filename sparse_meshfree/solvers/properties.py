"""What a solver needs to know about a square sparse matrix.

:func:`matrix_properties` measures symmetry, the sign pattern, diagonal
dominance, the M-matrix property and (optionally) the spectrum of the
symmetric part; :func:`check_solvable` refuses, before any set-up, the
matrices an iterative solver cannot solve (a zero row or diagonal entry, or a
connected component whose rows all sum to zero). The backends
(:mod:`~sparse_meshfree.solvers.amg`, ...) choose their settings from these.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.sparse import linalg as sla

__all__ = ["SYMMETRY_TOL", "ZERO_ROW_SUM", "MatrixProperties", "as_square_csr",
           "check_solvable", "matrix_properties", "same_shape_matrix"]

#: Relative Frobenius asymmetry ``||A - A^T|| / ||A||`` below which a matrix counts as symmetric.
SYMMETRY_TOL = 1e-10

@dataclass(frozen=True)
class MatrixProperties:
    """What a solver needs to know about a square sparse matrix.

    Sign-dependent entries refer to ``s A`` with ``s`` the sign of the
    diagonal (``diagonal_sign``), so ``L`` and ``-L`` report the same.

    Attributes
    ----------
    shape : tuple of int
    nnz : int
        Stored nonzeros.
    asymmetry : float
        ``||A - A^T||_F / ||A||_F``.
    structurally_symmetric : bool
        The pattern of ``A`` equals that of ``A^T``.
    diagonal_sign : int
        ``+1`` / ``-1`` when every diagonal entry is positive / negative, else 0.
    same_sign_offdiagonal : float
        Fraction of off-diagonal nonzeros with the sign of the diagonal (0 for a Z-matrix).
    dominance : (M,) float array
        Row-wise ``|a_ii| / sum_{j != i} |a_ij|`` (``inf`` for a row without off-diagonals).
    components : int
        Connected components of the matrix graph.
    dominant_in_every_component : bool
        Every connected component has a strictly diagonally dominant row.
    symmetric_part_eigenvalues : tuple of float or None
        Smallest and largest eigenvalue of ``s (A + A^T) / 2`` when computed
        (``spectrum=True``); the smallest positive means ``s A`` is positive
        definite (positive real in the nonsymmetric case).
    """

    shape: tuple[int, int]
    nnz: int
    asymmetry: float
    structurally_symmetric: bool
    diagonal_sign: int
    same_sign_offdiagonal: float
    dominance: np.ndarray = field(repr=False)
    components: int
    dominant_in_every_component: bool
    symmetric_part_eigenvalues: tuple[float, float] | None = None

    @property
    def symmetric(self) -> bool:
        """``asymmetry <= SYMMETRY_TOL``."""
        return self.asymmetry <= SYMMETRY_TOL

    @property
    def z_matrix(self) -> bool:
        """No off-diagonal entry has the sign of the diagonal (and the diagonal has one sign)."""
        return self.diagonal_sign != 0 and self.same_sign_offdiagonal == 0.0

    @property
    def min_dominance(self) -> float:
        """Smallest row dominance ratio (``>= 1``: weakly diagonally dominant)."""
        return float(self.dominance.min())

    @property
    def strictly_dominant_rows(self) -> float:
        """Fraction of rows with dominance ratio above ``1 + 1e-12``."""
        return float(np.mean(self.dominance > 1.0 + 1e-12))

    @property
    def m_matrix(self) -> bool:
        """``s A`` is a nonsingular M-matrix, by a sufficient test.

        A Z-matrix with positive diagonal that is weakly diagonally dominant in
        every row (to a relative 1e-12) and strictly in at least one row of
        every connected component (irreducibly diagonally dominant).
        """
        weak = bool(np.all(self.dominance >= 1.0 - 1e-12))
        return self.z_matrix and weak and self.dominant_in_every_component

    def summary(self) -> str:
        """One line of text."""
        eig = "" if self.symmetric_part_eigenvalues is None else \
            " eig(sym part) [{:.3g}, {:.3g}]".format(*self.symmetric_part_eigenvalues)
        return (f"n={self.shape[0]} nnz/row={self.nnz / self.shape[0]:.1f} "
                f"asymmetry={self.asymmetry:.2e} diag sign={self.diagonal_sign:+d} "
                f"same-sign offdiag={self.same_sign_offdiagonal:.2%} "
                f"min dominance={self.min_dominance:.4f} "
                f"strict rows={self.strictly_dominant_rows:.1%} "
                f"M-matrix={self.m_matrix}{eig}")


def as_square_csr(name: str, a) -> sparse.csr_array:
    """``a`` as a finite, canonical float64 ``csr_array`` (a copy where it had to change).

    Parameters
    ----------
    name : str
        Argument name, for the messages.
    a : (M, M) sparse matrix

    Returns
    -------
    (M, M) csr_array
    """
    if not sparse.issparse(a):
        raise TypeError(f"{name} must be a scipy.sparse matrix, got {type(a).__name__}")
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty square matrix, got shape {a.shape}")
    out = sparse.csr_array(a, dtype=np.float64)
    if not np.isfinite(out.data).all():
        k = int(np.flatnonzero(~np.isfinite(out.data))[0])
        raise ValueError(f"{name} must be finite, got {out.data[k]!r} among its entries")
    if not out.has_canonical_format:  # never change the caller's arrays in place
        out = out.copy()
        out.sum_duplicates()
    return out


#: A row counts as summing to zero when ``|sum_j a_ij| <= ZERO_ROW_SUM * sum_j |a_ij|``.
ZERO_ROW_SUM = 1e-10


def check_solvable(a: sparse.csr_array, props: MatrixProperties) -> None:
    """Raise ``ValueError`` for matrices AMG cannot solve: zero rows, zero diagonal, constants.

    * a row without nonzero entries (e.g. a zero conductivity) or a zero diagonal
      entry: the AMG smoothers divide by the diagonal;
    * a connected component in which every row sums to zero: the constants of that
      component are in the null space (only mirror, symmetry or Neumann ghosts,
      no Dirichlet row), the matrix is singular.
    """
    n = a.shape[0]
    row = np.repeat(np.arange(n), np.diff(a.indptr))
    abs_sum = np.bincount(row, weights=np.abs(a.data), minlength=n)
    diag = a.diagonal()
    empty = np.flatnonzero(abs_sum == 0.0)
    if empty.size:
        raise ValueError(f"matrix is singular: {empty.size} of its {n} rows are zero (first: "
                         f"row {int(empty[0])}); e.g. a zero conductivity or a target without "
                         f"neighbours")
    zero_diag = np.flatnonzero(diag == 0.0)
    if zero_diag.size:
        raise ValueError(f"matrix has {zero_diag.size} zero diagonal entries (first: row "
                         f"{int(zero_diag[0])}): the AMG smoothers divide by the diagonal; "
                         f"use method='direct'")
    sums = np.bincount(row, weights=a.data, minlength=n)
    balanced = np.abs(sums) <= ZERO_ROW_SUM * abs_sum
    if balanced.any():
        pattern = sparse.csr_array((np.ones_like(a.data), a.indices, a.indptr), shape=a.shape)
        n_comp, labels = csgraph.connected_components(pattern, directed=False)
        unbalanced = np.bincount(labels[~balanced], minlength=n_comp)
        singular = np.flatnonzero(unbalanced == 0)
        if singular.size:
            rows = np.flatnonzero(labels == singular[0])
            raise ValueError(
                f"matrix is singular: every row of {'one' if singular.size == 1 else singular.size}"
                f" of its {n_comp} connected components sums to zero (rows "
                f"{int(rows[0])}..{int(rows[-1])}, {rows.size} rows), so the constants there "
                f"are in its null space: the boundary has only mirror, symmetry or Neumann "
                f"ghosts; give it a Dirichlet part (BoundaryConditions.dirichlet)")


def matrix_properties(matrix, *, spectrum: bool = False) -> MatrixProperties:
    """Measure symmetry, sign pattern, diagonal dominance and (optionally) definiteness.

    Parameters
    ----------
    matrix : (M, M) sparse matrix
        E.g. ``A`` from :meth:`~sparse_meshfree.solvers.boundary.ColumnMap.reduce`.
    spectrum : bool, optional
        Also compute the extreme eigenvalues of the symmetric part
        ``s (A + A^T) / 2`` (ARPACK; the smallest by shift-invert, which
        factorises the matrix: meant for moderate sizes).

    Returns
    -------
    MatrixProperties

    Examples
    --------
    >>> from scipy import sparse
    >>> A = sparse.csr_array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]])
    >>> p = matrix_properties(A)
    >>> p.symmetric, p.z_matrix, p.m_matrix, p.min_dominance
    (True, True, True, 1.0)
    """
    a = as_square_csr("matrix", matrix)
    n = a.shape[0]
    diag = a.diagonal()
    sign = 1 if (diag > 0).all() else -1 if (diag < 0).all() else 0
    s = 1.0 if sign == 0 else float(sign)
    diff = a - a.T
    norm_a = sparse.linalg.norm(a)
    asym = float(sparse.linalg.norm(diff) / norm_a) if norm_a > 0 else 0.0
    pattern = sparse.csr_array((np.ones_like(a.data), a.indices, a.indptr), shape=a.shape)
    structural = (pattern != pattern.T).nnz == 0
    row = np.repeat(np.arange(n), np.diff(a.indptr))
    off = row != a.indices
    off_vals = s * a.data[off]
    same_sign = float(np.mean(off_vals > 0)) if off_vals.size else 0.0
    off_abs = np.bincount(row[off], weights=np.abs(a.data[off]), minlength=n)
    with np.errstate(divide="ignore"):
        dominance = np.where(off_abs > 0, np.abs(diag) / np.where(off_abs > 0, off_abs, 1.0),
                             np.inf)
    n_comp, labels = csgraph.connected_components(pattern, directed=False)
    strict = dominance > 1.0 + 1e-12
    strict_everywhere = bool(np.all(np.bincount(labels[strict], minlength=n_comp) > 0))
    eig = None
    if spectrum:
        eig = _symmetric_part_extremes(s * a)
    return MatrixProperties(a.shape, int(a.nnz), asym, bool(structural), sign, same_sign,
                            dominance, int(n_comp), strict_everywhere, eig)


def _symmetric_part_extremes(a: sparse.csr_array) -> tuple[float, float]:
    h = sparse.csc_array((a + a.T) * 0.5)
    n = h.shape[0]
    if n <= 400:
        w = np.linalg.eigvalsh(h.toarray())
        return float(w[0]), float(w[-1])
    hi = sla.eigsh(h, k=1, which="LA", return_eigenvectors=False)[0]
    lo = sla.eigsh(h, k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0]
    return float(lo), float(hi)



def same_shape_matrix(matrix, setup) -> tuple:
    """A new matrix for a solver's ``with_matrix``: ``(csr, sign of its diagonal)``.

    Parameters
    ----------
    matrix : sparse matrix
        The changed matrix.
    setup : (n, n) sparse matrix
        The matrix the solver was set up with.

    Returns
    -------
    a : (n, n) csr_array
    sign : int
        ``+1`` or ``-1`` when every diagonal entry has that sign, else 0.

    Raises
    ------
    ValueError
        If the shapes differ.
    """
    a = as_square_csr("matrix", matrix)
    if a.shape != setup.shape:
        raise ValueError(f"matrix must have the shape of the set-up's matrix, "
                         f"{setup.shape}, got {a.shape}")
    diag = a.diagonal()
    return a, 1 if (diag > 0).all() else -1 if (diag < 0).all() else 0
