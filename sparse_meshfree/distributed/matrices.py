"""Rank-local CSR blocks to PETSc MPIAIJ matrices, and back to the serial numbering.

A rank's block of an operator is the ``csr_array`` its local
:class:`~sparse_meshfree.operators.Operators` returns: rows its own targets,
component-major (row ``a m + i``), columns its local particles (own and halo),
component-major (column ``b n + j``). PETSc wants the rank's rows in global
numbering, here interleaved by component: global row ``c t + a`` for target
number ``t`` and component ``a`` of ``c``, global column ``e p + b`` for column
number ``p`` and component ``b`` of ``e``. :class:`BlockPattern` holds that
renumbering for one local pattern and fills any number of matrices of it.

PETSc is handed the arrays in one call: the rank's rows split into the
diagonal block (columns this rank owns, local numbering) and the off-diagonal
block (global numbering), each row's columns sorted, passed to
``MatCreateMPIAIJWithSplitArrays`` (``MatCreateSeqAIJWithArrays`` on one rank),
which uses them without a copy and without a ``MatSetValues`` per row. A refill
(:meth:`BlockPattern.fill`) writes the new entries into those same value arrays
and re-assembles: no allocation, no search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..solvers.petsc import petsc_module as petsc

__all__ = ["BlockPattern", "Layout"]


@dataclass(frozen=True)
class Layout:
    """How an operator's rows and columns are numbered.

    Attributes
    ----------
    row_components : int
        ``c``: values per target in the rows (1, or d for the gradient, 1/3 for the curl).
    col_components : int
        ``e``: values per column entity (1, or d for divergence and curl).
    columns : str
        ``"particles"`` (every particle, ghosts included) or ``"targets"``
        (the unknowns of a reduced system).
    """

    row_components: int = 1
    col_components: int = 1
    columns: str = "particles"


class BlockPattern:
    """One rank's rows of an operator, renumbered for PETSc, for a fixed local pattern.

    Parameters
    ----------
    indptr : (c*m + 1,) int array
    indices : (nnz,) int array
        The local CSR structure (rows ``a m + i``, columns ``b n_local + j``).
    layout : Layout
    column_numbers : (n_local,) int array
        Global number of each local column entity (particle or target number).
    row_range : (int, int)
        This rank's targets ``[t0, t1)`` in the global row numbering.
    column_range : (int, int)
        This rank's own column entities ``[p0, p1)``.
    shape : (int, int)
        Global ``(M, n_columns)`` before components.
    comm : petsc4py.PETSc.Comm
    """

    def __init__(self, indptr, indices, layout: Layout, column_numbers, row_range, column_range,
                 shape, comm):
        PETSc = petsc()
        self.layout, self.comm = layout, comm
        c, e = layout.row_components, layout.col_components
        t0, t1 = row_range
        p0, p1 = column_range
        m = t1 - t0
        n_local = len(column_numbers)
        indptr = np.asarray(indptr, dtype=np.int64)
        if len(indptr) != c * m + 1:
            raise ValueError(f"local block has {len(indptr) - 1} rows, expected {c * m}")
        # interleave the row components: new row i c + a is old row a m + i
        old = (np.arange(c)[None, :] * m + np.arange(m)[:, None]).ravel()
        counts = np.diff(indptr)[old]
        self.indptr = np.zeros(c * m + 1, dtype=PETSc.IntType)
        np.cumsum(counts, out=self.indptr[1:])
        nnz = int(self.indptr[-1])
        # position in the local data of each PETSc entry (row ranges moved as blocks;
        # None: the local order, one component per row)
        self.source = None if c == 1 else np.arange(nnz, dtype=np.int64) + np.repeat(
            indptr[old] - self.indptr[:-1], counts)
        cols = np.asarray(indices, dtype=np.int64)
        cols = cols if self.source is None else cols[self.source]
        block, j = np.divmod(cols, n_local) if e > 1 else (0, cols)
        numbers = np.asarray(column_numbers, dtype=np.int64)[j]
        if nnz and numbers.min() < 0:
            raise ValueError("a column of the local block has no global number (a halo "
                             "particle that is not a target in a targets-column layout)")
        global_cols = e * numbers + block
        self.indices = global_cols.astype(PETSc.IntType)
        in_diag = (global_cols >= e * p0) & (global_cols < e * p1)
        self.d_nnz = np.zeros(c * m, dtype=PETSc.IntType)
        full = counts > 0
        if full.any():
            self.d_nnz[full] = np.add.reduceat(in_diag, self.indptr[:-1][full],
                                               dtype=PETSc.IntType)
        self.o_nnz = (counts - self.d_nnz).astype(PETSc.IntType)
        self.sizes = ((c * m, c * shape[0]), (e * (p1 - p0), e * shape[1]))
        # the split arrays: entries of each block in row order, columns sorted in each row
        row = np.repeat(np.arange(c * m, dtype=np.int64), counts)
        self._diag = _sorted_entries(np.flatnonzero(in_diag), row, global_cols)
        self._off = _sorted_entries(np.flatnonzero(~in_diag), row, global_cols)
        self._diag_indptr = np.zeros(c * m + 1, dtype=PETSc.IntType)
        np.cumsum(self.d_nnz, out=self._diag_indptr[1:])
        self._off_indptr = np.zeros(c * m + 1, dtype=PETSc.IntType)
        np.cumsum(self.o_nnz, out=self._off_indptr[1:])
        self._diag_cols = (global_cols[self._diag] - e * p0).astype(PETSc.IntType)
        self._off_cols = global_cols[self._off].astype(PETSc.IntType)
        if self.source is not None:  # PETSc entry -> local data position, composed once
            self._diag, self._off = self.source[self._diag], self.source[self._off]
        self._ranks = comm.getSize()

    @property
    def nnz(self) -> int:
        """Entries of this rank's rows."""
        return int(self.indptr[-1])

    def create(self, data: np.ndarray):
        """A new assembled MPIAIJ matrix with the local entries ``data`` (collective).

        Parameters
        ----------
        data : (nnz,) float array
            Entries in the local CSR order.

        Returns
        -------
        petsc4py.PETSc.Mat
            Built from the split arrays in one call (``getInfo()["mallocs"] == 0``).
        """
        PETSc = petsc()
        values = np.asarray(data, dtype=PETSc.ScalarType)
        if values.shape != (self.nnz,):
            raise ValueError(f"data must hold the {self.nnz} entries of the local block, got "
                             f"shape {values.shape}")
        diag = (self._diag_indptr.copy(), self._diag_cols.copy(), values[self._diag])
        bsize = (self.layout.row_components, self.layout.col_components)
        if self._ranks == 1:
            csr = diag
        else:  # the off-diagonal column numbers are rewritten by PETSc: a copy per matrix
            csr = (diag, (self._off_indptr.copy(), self._off_cols.copy(), values[self._off]))
        mat = PETSc.Mat().createAIJWithArrays(self.sizes, csr, bsize=bsize, comm=self.comm)
        mat.setBlockSizes(*bsize)  # petsc4py 3.18 does not pass bsize on to the matrix
        held = mat.getAttr("__csr__")  # the arrays PETSc uses (petsc4py keeps them alive)
        held = (held,) if self._ranks == 1 else held
        mat.setAttr("sparse_meshfree.values", tuple(part[2] for part in held))
        mat.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
        mat.setAttr("sparse_meshfree.layout", self.layout)
        return mat

    def fill(self, mat, data: np.ndarray):
        """Overwrite the entries of a matrix made by :meth:`create` (same pattern; collective).

        The new entries go into the value arrays PETSc holds, in place.

        Parameters
        ----------
        mat : petsc4py.PETSc.Mat
        data : (nnz,) float array
            Entries in the local CSR order.

        Returns
        -------
        petsc4py.PETSc.Mat
            ``mat``.
        """
        PETSc = petsc()
        held = mat.getAttr("sparse_meshfree.values")
        if held is None:
            raise ValueError("mat must be a matrix made by this pattern's create()")
        values = np.asarray(data, dtype=PETSc.ScalarType)
        if values.shape != (self.nnz,):
            raise ValueError(f"data must hold the {self.nnz} entries of the local block, got "
                             f"shape {values.shape}")
        np.take(values, self._diag, out=held[0])
        if len(held) > 1:
            np.take(values, self._off, out=held[1])
        mat.assemble()  # a new state: preconditioners built on it know it changed
        return mat


def _sorted_entries(entries: np.ndarray, row: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``entries`` ordered by (row, column): as given when each row's columns are sorted."""
    r, k = row[entries], cols[entries]
    same = r[1:] == r[:-1]
    if not (k[1:][same] <= k[:-1][same]).any():
        return entries
    return entries[np.lexsort((k, r))]
