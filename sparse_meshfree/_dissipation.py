"""The dissipation matrix of a new lambda from the Laplacian's entries (Eq. 9).

``D(lam) = (diag(lam_t) L_off + L_off diag(lam)) / 2 - diag(row sums)``: entry
``(i, j != i)`` is ``L_ij (lam_i + lam_j) / 2`` and the diagonal makes every
row sum to zero. One compiled pass over the nonzeros on every core
(:func:`sparse_meshfree._compiled.products.dissipation_rows`), writing
straight into the output (no temporaries of the matrix's size).
"""

from __future__ import annotations

import numpy as np

from ._compiled._threads import run_rows, threads
from ._compiled.layout import row_chunks
from ._compiled.products import dissipation_rows

__all__ = ["CHUNK_PAIRS", "dissipation_values", "threads"]

#: Pairs per chunk of rows (one thread's unit of work).
CHUNK_PAIRS = 1 << 16


def dissipation_values(pattern, lap_data: np.ndarray, lam: np.ndarray, out: np.ndarray
                       ) -> np.ndarray:
    """Write the entries of ``D(lam)`` into ``out``.

    Parameters
    ----------
    pattern : NeighbourPattern
        Pattern of the Laplacian, ``(M, N)``.
    lap_data : (nnz,) float array
        Entries of the Laplacian (Eq. 8) in pattern order.
    lam : (N,) float64 array
        Conductivity at every particle.
    out : (nnz,) float array
        Output entries (may not be ``lap_data``).

    Returns
    -------
    (nnz,) float array
        ``out``.
    """
    run_rows(dissipation_rows, row_chunks(pattern.indptr, CHUNK_PAIRS), pattern.indptr,
             pattern.indices, pattern.self_positions, pattern.targets, lap_data, lam, out)
    return out
