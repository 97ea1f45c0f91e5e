"""CSR layout of block operators whose blocks all share the neighbour pattern.

Vector fields are stacked component-major: ``v = V.T.ravel()`` for ``V`` of
shape ``(N, d)``. A block operator such as the divergence ``(M, d*N)`` is an
``R x C`` grid of ``(M, N)`` blocks, each with the neighbour pattern's
sparsity (or absent). :class:`BlockLayout` computes where block ``(br, bc)``'s
entry for pair ``p`` goes in the CSR data array, so that operators write their
values straight into the final arrays, block of rows by block of rows, in
canonical order (rows sorted by block column, then column).
"""

from __future__ import annotations

import numpy as np

from .neighbours import NeighbourPattern, index_dtype

__all__ = ["BlockLayout"]


class BlockLayout:
    """Positions of an ``R x C`` block operator built on one neighbour pattern.

    Parameters
    ----------
    pattern : NeighbourPattern
        Pattern of every block, ``(M, N)``.
    present : (R, C) bool array
        Which blocks are nonzero.

    Attributes
    ----------
    shape : tuple of int
        ``(R*M, C*N)``.
    nnz : int
        ``present.sum() * pattern.nnz``.
    """

    def __init__(self, pattern: NeighbourPattern, present):
        present = np.asarray(present, dtype=bool)
        if present.ndim != 2 or not present.any(axis=1).all():
            raise ValueError("every block row needs at least one block")
        self.pattern = pattern
        self.present = present
        m, n = pattern.shape
        self.shape = (present.shape[0] * m, present.shape[1] * n)
        self.per_row = present.sum(axis=1)  # blocks in each block row
        self.rank = np.cumsum(present, axis=1) - 1  # rank of a block within its block row
        self.base = np.concatenate([[0], np.cumsum(self.per_row)[:-1]]) * pattern.nnz
        self.nnz = int(self.per_row.sum()) * pattern.nnz
        self.itype = index_dtype(self.nnz, self.shape[1])

    @property
    def is_pattern(self) -> bool:
        """True for the single-block layout, whose index arrays are the pattern's."""
        return self.present.shape == (1, 1)

    def put(self, out: np.ndarray, br: int, bc: int, start: int, stop: int, values,
            self_values=None, self_pairs=None) -> None:
        """Write block ``(br, bc)``'s entries for rows ``[start, stop)`` into ``out``.

        Parameters
        ----------
        out : (nnz,) array
            The layout's data (or index) array.
        br, bc : int
            Block row and column.
        start, stop : int
            Row range.
        values : (P,) array
            One value per pair of the rows, in pattern order.
        self_values : (R,) array, optional
            Added to each row's self pair (the diagonal of the block).
        self_pairs : (R,) int array, optional
            Position of each row's self pair relative to the block's first pair
            (required with ``self_values``).

        Notes
        -----
        A block row with several blocks interleaves them row by row, so its pairs
        are not contiguous; when every row of the range has the same number of
        pairs (a lattice's interior) they are written through a strided view,
        otherwise through a position array of the range's size.
        """
        if not self.present[br, bc]:
            raise ValueError(f"block ({br}, {bc}) is not present")
        ptr = self.pattern.indptr
        p0, p1 = int(ptr[start]), int(ptr[stop])
        nb, rank, base = int(self.per_row[br]), int(self.rank[br, bc]), int(self.base[br])
        if nb == 1:
            out[base + p0:base + p1] = values
            if self_values is not None:
                out[base + p0 + self_pairs] += self_values
            return
        chunk = out[base + nb * p0:base + nb * p1]
        counts = np.diff(ptr[start:stop + 1])
        # shift of each row's entries of this block within the chunk
        row_shift = (nb - 1) * (ptr[start:stop].astype(np.int64) - p0) + rank * counts
        rows = stop - start
        if rows and counts.min() == counts.max():
            c = int(counts[0])
            chunk.reshape(rows, nb, c)[:, rank, :] = np.reshape(values, (rows, c))
        else:
            chunk[np.arange(p1 - p0) + np.repeat(row_shift, counts)] = values
        if self_values is not None:
            chunk[self_pairs + row_shift] += self_values

    def index_arrays(self, max_block_pairs: int = 1 << 18) -> tuple[np.ndarray, np.ndarray]:
        """Column indices ``(nnz,)`` and row pointers ``(R*M + 1,)`` of the layout (read-only).

        Written block of rows by block of rows (no temporaries of the matrix's size).
        """
        pat = self.pattern
        if self.is_pattern:
            return pat.indices, pat.indptr
        n = pat.shape[1]
        indices = np.empty(self.nnz, dtype=self.itype)
        cells = list(zip(*np.nonzero(self.present), strict=True))
        for start, stop in pat.row_blocks(max_block_pairs):
            cols = pat.indices[int(pat.indptr[start]):int(pat.indptr[stop])].astype(self.itype)
            for br, bc in cells:
                self.put(indices, br, bc, start, stop, cols + self.itype(bc * n))
        starts = [self.base[br] + self.per_row[br] * pat.indptr[:-1].astype(np.int64)
                  for br in range(self.present.shape[0])]
        indptr = np.concatenate([*starts, [self.nnz]]).astype(self.itype)
        indices.flags.writeable = False
        indptr.flags.writeable = False
        return indices, indptr
