"""The Newton term of a conductivity that depends on the solution, on the Laplacian's pattern.

With ``D(lam)`` the dissipation of Eq. 9 (entry ``(i, j != i)``:
``L_ij (lam_i + lam_j) / 2``, rows summing to zero), the derivative of
``D(lam(u)) u`` with respect to ``u`` is ``D(lam) + J`` with

``J = d(D(lam) u)/d lam * diag(lam'(u))``:

* off-diagonal ``(i, j)``: ``L_ij (u_j - u_i) lam'_j / 2``,
* diagonal ``(i, i)``: ``lam'_i sum_j L_ij (u_j - u_i) / 2``,

where ``u_i``, ``lam'_i`` are the values at row ``i``'s own particle and ``L_off``
is read as for ``D``. ``J`` has the Laplacian's pattern and is written by one
compiled pass over its nonzeros on every core
(:func:`sparse_meshfree._compiled.products.jacobian_rows`): the same kind of product as
:mod:`~sparse_meshfree._dissipation`, and like it no neighbour search, no kernel
evaluation, no temporaries of the matrix's size.
"""

from __future__ import annotations

import numpy as np

from . import _dissipation
from ._compiled._threads import run_rows
from ._compiled.layout import row_chunks
from ._compiled.products import jacobian_rows

__all__ = ["dissipation_jacobian_values"]


def dissipation_jacobian_values(pattern, lap_data: np.ndarray, lam_prime: np.ndarray,
                                u: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Write the entries of ``J = d(D(lam) u)/d lam * diag(lam')`` into ``out``.

    Parameters
    ----------
    pattern : NeighbourPattern
        The ``(M, N)`` pattern ``J`` shares with the Laplacian.
    lap_data : (nnz,) float array
        The Laplacian's entries (Eq. 8), in the pattern's order.
    lam_prime : (N,) float64 array
        ``d lambda / d u`` at every particle.
    u : (N,) float64 array
        The field ``D(lam)`` acts on, at every particle (ghosts included).
    out : (nnz,) float array
        Where the entries go (not the memory of ``lap_data``).

    Returns
    -------
    (nnz,) float array
        ``out``, written (the same for any number of threads).
    """
    run_rows(jacobian_rows, row_chunks(pattern.indptr, _dissipation.CHUNK_PAIRS), pattern.indptr,
             pattern.indices, pattern.self_positions, pattern.targets, lap_data, lam_prime, u,
             out)
    return out
