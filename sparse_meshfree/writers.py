"""One writer per operator: the entries of its matrix for one block of pairs.

A writer is given the operator's :class:`~sparse_meshfree.blocks.BlockLayout`
(from :mod:`~sparse_meshfree.registry`) and, for each
:class:`~sparse_meshfree.pairs.PairBlock`, writes the values of its entries
straight into the final CSR data array (:func:`~sparse_meshfree.assembly.assemble`
runs the pass). The kernel values come corrected from the block, so a writer
is the same for every correction of a *scheme*: ``"paper"`` (Eqs. 4-9 as
printed, with the metric factors of Eq. 11) or ``"consistent"`` (the exact
metric and the consistent Laplacian of ``correction=1``; see
:attr:`~sparse_meshfree.correction.Correction.scheme`).

Notation: ``G_a,ij = b_j d_a W^R_ij`` (the gradient blocks, Eq. 5), ``P`` the
pairs of a block, ``R`` its rows.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .second_derivatives import laplacian_weights

__all__ = ["ConsistentDivergence", "ConsistentLaplacian", "Curl", "Divergence", "Gradient",
           "Interpolation", "Laplacian", "Writer", "curl_components", "levi_civita"]


def curl_components(dim: int) -> int:
    """Number of curl components: 1 in 2D (the out-of-plane one), 3 in 3D."""
    if dim == 2:
        return 1
    if dim == 3:
        return 3
    raise ValueError(f"the curl needs 2 or 3 coordinates, got points of dimension {dim}")


def levi_civita(dim: int) -> list[tuple[int, int, int, int]]:
    """Entries ``(c, a, b, eps_cab)`` of the cross product (``c`` indexes the output).

    Examples
    --------
    >>> levi_civita(2)
    [(0, 0, 1, 1), (0, 1, 0, -1)]
    """
    if dim == 2:  # out-of-plane component: a_1 g_2 - a_2 g_1
        return [(0, 0, 1, 1), (0, 1, 0, -1)]
    out = []
    for c in range(curl_components(dim)):
        a, b = (c + 1) % 3, (c + 2) % 3
        out += [(c, a, b, 1), (c, b, a, -1)]
    return out


class Writer:
    """Writes one operator's entries block by block.

    Parameters
    ----------
    layout : BlockLayout
        Where each block's entry of each pair goes.
    dtype : numpy dtype
        Of the entries (values are computed in float64).
    coords : CoordinateSystem
    """

    def __init__(self, layout, dtype, coords):
        self.layout = layout
        self.coords = coords
        self.data = np.zeros(layout.nnz, dtype=dtype)
        # True once a block wrote a non-finite value (or any float32 matrix, whose cast
        # can overflow): check_finite then searches the matrix (see assemble)
        self.suspect = self.data.dtype != np.float64

    def write(self, blk) -> None:  # pragma: no cover - interface
        """Write the entries of the pairs of ``blk`` (a PairBlock)."""
        raise NotImplementedError

    def _put(self, br, bc, blk, values, self_values=None):
        if not self.suspect:  # the values are in cache: a sum is finite iff they all are
            with np.errstate(over="ignore", invalid="ignore"):
                total = values.sum() + (0.0 if self_values is None else self_values.sum())
            self.suspect = not np.isfinite(total)
        # values are float64; a float32 matrix overflows to inf in the cast, which
        # check_finite reports as an error naming the entry (not a RuntimeWarning)
        with np.errstate(over="ignore" if self.data.dtype != np.float64 else "warn"):
            self.layout.put(self.data, br, bc, blk.start, blk.stop, values, self_values,
                            blk.self_pairs)

    def finish(self) -> sparse.csr_array:
        """The assembled matrix (canonical CSR)."""
        indices, indptr = self.layout.index_arrays()
        out = sparse.csr_array((self.data, indices, indptr), shape=self.layout.shape, copy=False)
        out.has_canonical_format = True
        return out


class Interpolation(Writer):
    """Eq. 4: ``<f>_i = sum_j b_j W^R_ij f_j``; matrix ``(M, N)``."""

    def write(self, blk):
        self._put(0, 0, blk, blk.volume * blk.corrected_value)


class Gradient(Writer):
    """Eq. 5: ``<grad f>_i = sum_j b_j f_j grad_i W^R_ij``; matrix ``(d*M, N)``."""

    def write(self, blk):
        g = blk.volume * blk.corrected_gradient
        for a in range(blk.dim):
            self._put(a, 0, blk, g[a])


class Divergence(Writer):
    """Eq. 7: ``<div V>_i = sum_j b_j [2Omega_ij : V_j - V_i] . grad_i W^R_ij``; ``(M, d*N)``.

    The radial component of ``V_j`` carries ``rho_ij^k`` (Eq. 11; ``1 + k`` on the axis).
    """

    def write(self, blk):
        g = blk.volume * blk.corrected_gradient
        omega = omega_self = None
        if self.coords.is_radial:
            omega = self.coords.divergence_factor(blk.target_radius[blk.row],
                                                  blk.neighbour_radius, blk.smoothing_length)
            omega_self = self.coords.axis_factor(blk.target_radius, blk.smoothing_length)
        for a in range(blk.dim):
            s = -blk.row_sum(g[a])
            if a == 0 and omega is not None:
                self._put(0, a, blk, g[a] * omega, s * omega_self)
            else:
                self._put(0, a, blk, g[a], s)


class Curl(Writer):
    """Eq. 6: ``<curl V>_i = sum_j b_j (V_i - V_j) x grad_i W^R_ij``; ``(c*M, d*N)``.

    The cross product is the formal one in ``(xi_1, xi_2, xi_3)`` order; in 2D
    the single component is ``d_1 V_2 - d_2 V_1`` (in cylindrical ``(r, z)``
    this is ``-(curl V)_theta``, the paper's convention: its 2D curl rows are
    the same in both systems).
    """

    def write(self, blk):
        g = blk.volume * blk.corrected_gradient
        sums = blk.row_sum(g)
        for c, a, b, eps in levi_civita(blk.dim):
            self._put(c, a, blk, -eps * g[b], eps * sums[b])


class Laplacian(Writer):
    """Eq. 8: ``<Lap f>_i = sum_j 2 b_j (f_i - f_j) 1Omega_ij (r_ij . grad_i W^R_ij) / r_ij^2``.

    Matrix ``(M, N)``; off-diagonal ``-2 K_ij``, diagonal ``2 sum_j K_ij`` with
    ``K_ij`` the metric-weighted Brookshaw weight. Its off-diagonal entries are
    the lambda-independent piece of the dissipation, Eq. 9.
    """

    def write(self, blk):
        k = blk.brookshaw_weight
        if self.coords.is_radial:
            r2 = blk.distance_squared
            e1 = np.divide(blk.separation[0] ** 2, r2, out=np.zeros_like(r2), where=r2 > 0)
            k = k * self.coords.brookshaw_factor(blk.target_radius[blk.row],
                                                 blk.neighbour_radius, e1, blk.dim,
                                                 blk.smoothing_length)
        self._put(0, 0, blk, -2.0 * k, 2.0 * blk.row_sum(k))


class ConsistentDivergence(Divergence):
    """Divergence of ``correction=1``: ``sum_j b_j (V_j - V_i) . grad_i W^R_ij + k V_1i / xi_1i``.

    The exact metric (see :mod:`~sparse_meshfree.coordinates`): the corrected
    gradient of each component plus the hoop term ``k V_1i / xi_1i`` of the
    target itself (a diagonal entry of the radial block). On the axis the
    radial block is multiplied by ``1 + k`` instead (limit form). Exact for
    every linear field, ``V_1 = a + b xi_1 + ...`` included (at ``xi_1 > 0``).
    In Cartesian coordinates it is the Divergence writer.
    """

    def write(self, blk):
        if not self.coords.is_radial:
            super().write(blk)
            return
        g = blk.volume * blk.corrected_gradient
        l = blk.smoothing_length
        axis = self.coords.axis_factor(blk.target_radius, l)
        hoop = self.coords.hoop_coefficient(blk.target_radius, l)
        for a in range(blk.dim):
            s = -blk.row_sum(g[a])
            if a == 0:
                self._put(0, a, blk, g[a] * blk.per_row(axis), s * axis + hoop)
            else:
                self._put(0, a, blk, g[a], s)


class ConsistentLaplacian(Laplacian):
    """Laplacian of ``correction=1``, see :mod:`~sparse_meshfree.second_derivatives`.

    Matrix ``(M, N)``: off-diagonal ``L_ij``, diagonal ``-sum_j L_ij``. As for
    Eq. 8, its off-diagonal entries are the lambda-independent piece of the
    dissipation.
    """

    def write(self, blk):
        w = laplacian_weights(blk, blk.correction_state, self.coords).weights
        self._put(0, 0, blk, w, -blk.row_sum(w))
