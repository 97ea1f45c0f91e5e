"""Folding matrices of one fixed pattern by a column map, in place.

:meth:`ColumnMap.fold <sparse_meshfree.solvers.boundary.ColumnMap.fold>` turns an
``(M, N)`` operator ``K`` into the square ``K @ P`` with one sparse product, which
allocates a new matrix each time. A time step or a nonlinear iteration refills
``K`` (the dissipation of Eq. 9, its Newton term) on the same pattern many
times: :class:`FoldPlan` works out once where each entry of ``K`` goes in
``K @ P`` (mirror columns onto their images, times the parity; Dirichlet
columns dropped), and then writes ``s K @ P + diag(a)`` into a matrix it owns
with one weighted gather-and-sum pass (:func:`~sparse_meshfree.segments.segment_sums`,
a fused loop with numba): no sparse product and no new allocation per refill. The
folded pattern always holds the diagonal, so adding ``diag(a)`` (e.g. ``rho_c / dt``)
is in place.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from ..segments import segment_sums
from ..validation import as_float_array, finite_scalar

__all__ = ["FoldPlan"]


class FoldPlan:
    """Where the entries of ``K`` (fixed pattern) go in ``K @ P``, for in-place refills.

    Parameters
    ----------
    pattern : (M, N) csr_array
        A matrix with the pattern of every ``K`` to fold (canonical CSR, e.g. the
        Laplacian); its values are not used.
    column_map : ColumnMap
        ``u_all = P u + c``, ``P`` of shape ``(N, M)``.

    Attributes
    ----------
    shape : tuple of int
        ``(M, M)``.
    nnz : int
        Entries of the folded pattern (the diagonal included).

    Examples
    --------
    >>> import numpy as np
    >>> from sparse_meshfree import Operators, lattice
    >>> from sparse_meshfree.solvers import BoundaryConditions
    >>> p = lattice([0.0], [1.0], 0.1, ghost_layers=2)
    >>> cmap = BoundaryConditions(p).mirror(0, 0.0).dirichlet(0.0).column_map()
    >>> L = Operators.from_particles(p, delta=1.0).laplacian()
    >>> plan = FoldPlan(L, cmap)
    >>> A = plan.fold(L.data, scale=-1.0, diagonal=5.0)
    >>> bool(np.allclose(A.toarray(), (-cmap.fold(L) + 5.0 * np.eye(10))))
    True
    """

    def __init__(self, pattern, column_map):
        if not isinstance(pattern, sparse.csr_array):
            raise TypeError(f"pattern must be a csr_array, got {type(pattern).__name__}")
        p = column_map.matrix
        m, n = pattern.shape
        if n != p.shape[0] or m != p.shape[1]:
            raise ValueError(f"pattern must have shape ({column_map.n_unknowns}, "
                             f"{column_map.n_particles}) for this column map, got "
                             f"{pattern.shape}")
        self.shape = (m, m)
        self._source_nnz = pattern.nnz
        rows = np.repeat(np.arange(m, dtype=np.int64), np.diff(pattern.indptr))
        cols = pattern.indices.astype(np.int64)
        per = np.diff(p.indptr)[cols]  # P entries of each K entry's column
        src = np.repeat(np.arange(pattern.nnz, dtype=np.int64), per)
        first = np.repeat(p.indptr[cols].astype(np.int64) - np.cumsum(per) + per, per)
        pos = first + np.arange(len(src), dtype=np.int64)
        weight = np.asarray(p.data, dtype=float)[pos]
        key = rows[src] * m + p.indices[pos].astype(np.int64)
        diag = np.arange(m, dtype=np.int64) * (m + 1)  # every diagonal, weight 0 if absent
        key = np.concatenate([key, diag])
        src = np.concatenate([src, np.zeros(m, dtype=np.int64)])
        weight = np.concatenate([weight, np.zeros(m)])
        order = np.argsort(key, kind="stable")
        key, self._weight = key[order], weight[order]
        small = pattern.nnz < 2**31 - 1
        self._src = src[order].astype(np.int32) if small else src[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        unique = key[starts]
        self._starts = starts
        self._buffer = np.empty(len(key))
        index = np.int32 if m < 2**31 - 1 and len(unique) < 2**31 - 1 else np.int64
        indices = (unique % m).astype(index)
        indptr = np.searchsorted(unique, np.arange(m + 1, dtype=np.int64) * m).astype(index)
        self._diagonal = np.searchsorted(unique, diag)
        self.nnz = len(unique)
        self._keys = unique
        self._transpose = None
        indices.flags.writeable = False
        indptr.flags.writeable = False
        self._indices, self._indptr = indices, indptr

    def asymmetry(self, matrix) -> float:
        """``||A - A^T||_F / ||A||_F`` of a matrix on the folded pattern, without a transpose.

        Parameters
        ----------
        matrix : (M, M) csr_array
            From :meth:`matrix` or :meth:`fold`.

        Returns
        -------
        float
            0 for a zero matrix.
        """
        self._check_out(matrix)
        if self._transpose is None:  # where each entry's transpose sits (-1: not stored)
            m = self.shape[0]
            flipped = (self._keys % m) * m + self._keys // m
            at = np.minimum(np.searchsorted(self._keys, flipped), self.nnz - 1)
            self._transpose = np.where(self._keys[at] == flipped, at, -1)
        data = matrix.data
        norm = float(np.linalg.norm(data))
        if norm == 0.0:
            return 0.0
        mirror = np.where(self._transpose >= 0, data[self._transpose], 0.0)
        # an entry whose transpose is not stored counts twice in ||A - A^T||_F^2
        lonely = float(np.sum(data[self._transpose < 0] ** 2))
        return float(np.sqrt(np.sum((data - mirror)[self._transpose >= 0] ** 2)
                             + 2.0 * lonely)) / norm

    def _check_out(self, out) -> None:
        if not (isinstance(out, sparse.csr_array) and out.shape == self.shape
                and np.shares_memory(out.indices, self._indices)
                and np.shares_memory(out.indptr, self._indptr)):
            raise ValueError("the matrix must be one from this plan's matrix() or fold()")

    def matrix(self) -> sparse.csr_array:
        """A new ``(M, M)`` matrix of zeros on the folded pattern, for :meth:`fold` to refill.

        Returns
        -------
        (M, M) csr_array
            Canonical (sorted indices, no duplicates); explicit zeros where a fold cancels.
        """
        out = sparse.csr_array((np.zeros(self.nnz), self._indices, self._indptr),
                               shape=self.shape, copy=False)
        out.has_canonical_format = True
        return out

    def fold(self, data, *, plus=None, scale: float = 1.0, diagonal=None,
             out=None) -> sparse.csr_array:
        """``scale * K @ P + diag(diagonal)`` for the entries ``data`` (+ ``plus``) of ``K``.

        Parameters
        ----------
        data : (nnz_K,) float array
            Entries of ``K`` in the order of the plan's pattern.
        plus : (nnz_K,) float array, optional
            Entries of a second matrix on the pattern, added to ``data`` on the fly
            (e.g. the dissipation and its Newton term).
        scale : float, optional
        diagonal : float or (M,) float array, optional
            Added to the diagonal.
        out : csr_array, optional
            A matrix from :meth:`matrix` (or an earlier :meth:`fold`): refilled in place.

        Returns
        -------
        (M, M) csr_array
            ``out`` (or a new matrix).
        """
        scale = finite_scalar("scale", scale)
        for name, value in (("data", data), ("plus", plus)):
            if value is not None and not (isinstance(value, np.ndarray)
                                          and value.shape == (self._source_nnz,)):
                raise ValueError(f"{name} must be the ({self._source_nnz},) entries of a matrix "
                                 f"on the plan's pattern, got {getattr(value, 'shape', value)!r}")
        if out is None:
            out = self.matrix()
        else:
            self._check_out(out)
        segment_sums(data, self._src, self._weight, self._starts, out.data, self._buffer, plus)
        if scale != 1.0:
            out.data *= scale
        if diagonal is not None:
            if np.ndim(diagonal) == 0:
                out.data[self._diagonal] += finite_scalar("diagonal", diagonal)
            else:
                out.data[self._diagonal] += as_float_array("diagonal", diagonal, ndim=1,
                                                           shape=(self.shape[0],))
        return out
