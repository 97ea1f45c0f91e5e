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

from ..jit import compiled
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
    sorted_rows : bool, optional
        Whether the local columns increase within each row (a canonical CSR,
        ``csr_array.has_sorted_indices``); checked when not given.
    """

    def __init__(self, indptr, indices, layout: Layout, column_numbers, row_range, column_range,
                 shape, comm, *, sorted_rows: bool | None = None):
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
        self.sizes = ((c * m, c * shape[0]), (e * (p1 - p0), e * shape[1]))
        self._ranks = comm.getSize()
        numbers = np.asarray(column_numbers, dtype=np.int64)
        cols = np.asarray(indices)
        if (numbers < 0).any() and (numbers < 0)[cols % n_local].any():
            raise ValueError("a column of the local block has no global number (a halo "
                             "particle that is not a target in a targets-column layout)")
        if c == 1 and e == 1:
            in_diag, diag, off = self._split_scalar(cols, numbers, p0, p1, counts,
                                                    sorted_rows)
        else:
            in_diag, diag, off = self._split_general(cols, numbers, n_local, c, e, p0, p1,
                                                     counts)
        self.d_nnz = np.zeros(c * m, dtype=PETSc.IntType)
        full = counts > 0
        if in_diag is None:  # every entry in the diagonal block
            self.d_nnz[:] = counts
        elif in_diag.dtype != bool:  # the per-row counts of the compiled walk
            self.d_nnz[:] = in_diag
        elif full.any():
            self.d_nnz[full] = np.add.reduceat(in_diag, self.indptr[:-1][full],
                                               dtype=PETSc.IntType)
        self.o_nnz = (counts - self.d_nnz).astype(PETSc.IntType)
        self._diag_indptr = np.zeros(c * m + 1, dtype=PETSc.IntType)
        np.cumsum(self.d_nnz, out=self._diag_indptr[1:])
        self._off_indptr = np.zeros(c * m + 1, dtype=PETSc.IntType)
        np.cumsum(self.o_nnz, out=self._off_indptr[1:])
        # each block's entries: None (all, in order), a bool mask or positions of the data
        (self._diag, self._diag_cols), (self._off, self._off_cols) = diag, off

    @staticmethod
    def _split_scalar(cols, numbers, p0, p1, counts, rows_sorted):
        """The split of a block with one component a row and a column (per-column work).

        Each block's entries are picked by a mask (or nothing on one rank) when their
        columns stay sorted in each row: the local columns are sorted, and the global
        numbers increase with the local ones on the owned (and on the halo) columns.
        """
        PETSc = petsc()
        n_local = len(numbers)
        if n_local and numbers[0] == p0 and numbers[-1] == p1 - 1 and n_local == p1 - p0:
            # every local column is owned, numbered in order (one rank): the local block is
            # the diagonal block as it is
            cols_petsc = cols if cols.dtype == PETSc.IntType else cols.astype(PETSc.IntType)
            return None, (None, cols_petsc), (np.zeros(0, np.int64),
                                              np.zeros(0, PETSc.IntType))
        own = (numbers >= p0) & (numbers < p1)  # per local column
        if rows_sorted is None:
            rows_sorted = _rows_sorted(cols, counts)
        if rows_sorted and (np.diff(numbers[own]) > 0).all():
            # one compiled walk: the diagonal entries keep their order (sorted), the
            # off-diagonal ones of each row are sorted by their global column
            indptr = np.zeros(len(counts) + 1, dtype=np.int64)
            np.cumsum(counts, out=indptr[1:])
            renumber = np.where(own, numbers - p0, numbers).astype(PETSc.IntType)
            # one walk: the off-diagonal buffers are sized for every entry but only the few
            # halo entries are written (np.empty pages that are never touched cost nothing)
            d_indptr = np.zeros(len(counts) + 1, dtype=np.int64)
            dj = np.empty(len(cols), dtype=PETSc.IntType)
            oj = np.empty(len(cols), dtype=PETSc.IntType)
            opos = np.empty(len(cols), dtype=np.int64)
            n_off = _split_columns(indptr, cols, own, renumber, d_indptr, dj, oj, opos)
            n_diag = int(d_indptr[-1])
            d_nnz = np.diff(d_indptr)
            picks = [(_OwnWalk(indptr, cols, own, n_diag), dj[:n_diag]),
                     (opos[:n_off].copy(), oj[:n_off].copy())]
            return d_nnz, picks[0], picks[1]
        in_diag = own[cols]
        picks = []
        for subset, mask, shift in ((own, in_diag, p0), (~own, None, 0)):
            mask = ~in_diag if mask is None else mask
            renumber = (numbers - shift).astype(PETSc.IntType)
            if rows_sorted and (np.diff(numbers[subset]) > 0).all():
                if mask.all():  # every entry, in order: nothing to pick
                    picks.append((None, renumber[cols]))
                else:
                    picks.append((mask, renumber[cols[mask]]))
                continue
            entries = np.flatnonzero(mask)
            block_cols = renumber[cols[entries]]
            order = _row_order(entries, block_cols, counts)
            picks.append((entries[order], block_cols[order]))
        return in_diag, picks[0], picks[1]

    def _split_general(self, cols, numbers, n_local, c, e, p0, p1, counts):
        """The split of a block with several components (entries renumbered one by one)."""
        PETSc = petsc()
        cols = cols.astype(np.int64) if self.source is None else \
            cols.astype(np.int64)[self.source]
        block, j = np.divmod(cols, n_local) if e > 1 else (0, cols)
        global_cols = e * numbers[j] + block
        in_diag = (global_cols >= e * p0) & (global_cols < e * p1)
        row = np.repeat(np.arange(c * (len(counts) // c), dtype=np.int64), counts)
        diag = _sorted_entries(np.flatnonzero(in_diag), row, global_cols)
        off = _sorted_entries(np.flatnonzero(~in_diag), row, global_cols)
        diag_cols = (global_cols[diag] - e * p0).astype(PETSc.IntType)
        off_cols = global_cols[off].astype(PETSc.IntType)
        if self.source is not None:  # PETSc entry -> local data position, composed once
            diag, off = self.source[diag], self.source[off]
        return in_diag, (diag, diag_cols), (off, off_cols)

    @property
    def nnz(self) -> int:
        """Entries of this rank's rows."""
        return int(self.indptr[-1])

    def create(self, data: np.ndarray, *, copy: bool = True):
        """A new assembled MPIAIJ matrix with the local entries ``data`` (collective).

        Parameters
        ----------
        data : (nnz,) float array
            Entries in the local CSR order.
        copy : bool, optional
            False: where the local block is the diagonal block as it is (one rank), PETSc
            uses ``data`` itself (no copy): for data that nothing changes afterwards (the
            cached matrices of the local operators).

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
        # the diagonal block's structure is only read by PETSc: one copy serves every matrix
        shared = not copy and self._diag is None and values.flags.c_contiguous
        diag = (self._diag_indptr, self._diag_cols,
                values if shared else _pick(values, self._diag))
        bsize = (self.layout.row_components, self.layout.col_components)
        if self._ranks == 1:
            csr = diag
        else:  # the off-diagonal column numbers are rewritten by PETSc: a copy per matrix
            csr = (diag, (self._off_indptr.copy(), self._off_cols.copy(),
                          _pick(values, self._off)))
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
        _pick(values, self._diag, out=held[0])
        if len(held) > 1:
            _pick(values, self._off, out=held[1])
        mat.assemble()  # a new state: preconditioners built on it know it changed
        return mat


def _pick(values: np.ndarray, which, out=None) -> np.ndarray:
    """The entries ``which`` (None: all, a bool mask, positions, or an :class:`_OwnWalk`) of
    ``values``, into ``out``."""
    if isinstance(which, _OwnWalk):
        return which.pick(values, out)
    if which is None:
        if out is None:
            return values.copy()
        out[:] = values
        return out
    if which.dtype == bool:  # boolean indexing: numpy's fast path (np.compress is not)
        if out is None:
            return values[which]
        out[:] = values[which]
        return out
    return np.take(values, which, out=out)


def _rows_sorted(cols: np.ndarray, counts: np.ndarray) -> bool:
    """Whether the columns increase within each row (CSR with row lengths ``counts``)."""
    if len(cols) < 2:
        return True
    up = np.diff(cols) > 0
    starts = np.cumsum(counts)[:-1]  # the first entry of each row but the first
    starts = starts[(starts > 0) & (starts < len(cols))]
    up[starts - 1] = True  # across a row boundary anything goes
    return bool(up.all())


def _row_order(entries: np.ndarray, block_cols: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The order of ``entries`` (positions in the row-major entries) by (row, column)."""
    row = np.searchsorted(np.cumsum(counts), entries, side="right")
    return np.lexsort((block_cols, row))


def _sorted_entries(entries: np.ndarray, row: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``entries`` ordered by (row, column): as given when each row's columns are sorted."""
    r, k = row[entries], cols[entries]
    same = r[1:] == r[:-1]
    if not (k[1:][same] <= k[:-1][same]).any():
        return entries
    return entries[np.lexsort((k, r))]


class _OwnWalk:
    """The entries of the owned columns, in storage order, picked by one compiled walk."""

    def __init__(self, indptr, cols, own, count):
        self.indptr, self.cols, self.own, self.count = indptr, cols, own, count

    def pick(self, values, out=None):
        if out is None:
            out = np.empty(self.count, dtype=values.dtype)
        _own_values(self.indptr, self.cols, self.own, values, out)
        return out


@compiled
def _split_columns(indptr, cols, own, renumber, d_indptr, dj, oj, opos):
    """Split each row's columns into the diagonal block's (in order, renumbered) and the
    off-diagonal block's (sorted by global column, with their data positions); ``d_indptr``
    gets the diagonal block's row starts. Returns the number of off-diagonal entries."""
    # pragma: no cover - compiled
    kd = 0
    ko = 0
    for r in range(len(indptr) - 1):
        first = ko
        for e in range(indptr[r], indptr[r + 1]):
            j = cols[e]
            if own[j]:
                dj[kd] = renumber[j]
                kd += 1
            else:
                oj[ko] = renumber[j]
                opos[ko] = e
                ko += 1
        d_indptr[r + 1] = kd
        for a in range(first + 1, ko):  # insertion sort of the row's few halo columns
            c, p, b = oj[a], opos[a], a - 1
            while b >= first and oj[b] > c:
                oj[b + 1], opos[b + 1] = oj[b], opos[b]
                b -= 1
            oj[b + 1], opos[b + 1] = c, p
    return ko


@compiled
def _own_values(indptr, cols, own, values, out):  # pragma: no cover - compiled
    k = 0
    for e in range(len(cols)):
        if own[cols[e]]:
            out[k] = values[e]
            k += 1
