"""One pass over the neighbour pattern that writes several operators at once.

Each operator of the paper is a small writer class: it names its block
layout and, for one :class:`~sparse_meshfree.pairs.PairBlock`, the values of
its entries. :func:`assemble` evaluates the kernel once per block and feeds
every requested writer, so that operators requested together share the
neighbour search and the kernel evaluation, and peak memory is the final
arrays plus one block of pairs.

Notation: ``G_a,ij = b_j d_a W^R_ij`` (the gradient blocks, Eq. 5), ``P`` the
pairs of a block, ``R`` its rows.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from scipy import sparse

from .blocks import BlockLayout
from .pairs import PairBlock
from .second_derivatives import laplacian_weights

__all__ = ["CONSISTENT_WRITERS", "DEFAULT_BLOCK_PAIRS", "OPERATOR_NAMES", "WRITERS", "assemble",
           "check_finite", "curl_components", "writers_for"]

log = logging.getLogger(__name__)

#: Default pairs per assembly block (measured fastest on 3D lattices: the
#: per-pair temporaries of a block stay in cache).
DEFAULT_BLOCK_PAIRS = 1 << 16

#: Names of the assembled operators (``dissipation`` is assembled as its
#: lambda-independent Brookshaw pieces, see :meth:`Operators.dissipation`).
OPERATOR_NAMES = ("interpolation", "gradient", "curl", "divergence", "laplacian", "dissipation")


def curl_components(dim: int) -> int:
    """Number of curl components: 1 in 2D (the out-of-plane one), 3 in 3D."""
    if dim == 2:
        return 1
    if dim == 3:
        return 3
    raise ValueError(f"the curl needs 2 or 3 coordinates, got points of dimension {dim}")


def _levi_civita(dim: int) -> list[tuple[int, int, int, int]]:
    """Entries ``(c, a, b, eps_cab)`` of the cross product (c indexes the output)."""
    if dim == 2:  # out-of-plane component: a_1 g_2 - a_2 g_1
        return [(0, 0, 1, 1), (0, 1, 0, -1)]
    out = []
    for c in range(3):
        a, b = (c + 1) % 3, (c + 2) % 3
        out += [(c, a, b, 1), (c, b, a, -1)]
    return out


class _Writer:
    """Writes one operator's entries block by block."""

    def __init__(self, layout: BlockLayout, dtype, coords):
        self.layout = layout
        self.coords = coords
        self.data = np.zeros(layout.nnz, dtype=dtype)
        # True once a block wrote a non-finite value (or any float32 matrix, whose cast
        # can overflow): check_finite then searches the matrix (see assemble)
        self.suspect = self.data.dtype != np.float64

    def write(self, blk: PairBlock) -> None:  # pragma: no cover - interface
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
        indices, indptr = self.layout.index_arrays()
        out = sparse.csr_array((self.data, indices, indptr), shape=self.layout.shape, copy=False)
        out.has_canonical_format = True
        return out


class Interpolation(_Writer):
    """Eq. 4: ``<f>_i = sum_j b_j W^R_ij f_j``; matrix ``(M, N)``."""

    @staticmethod
    def layout(pattern, dim):
        return BlockLayout(pattern, [[True]])

    def write(self, blk):
        self._put(0, 0, blk, blk.volume * blk.corrected_value)


class Gradient(_Writer):
    """Eq. 5: ``<grad f>_i = sum_j b_j f_j grad_i W^R_ij``; matrix ``(d*M, N)``."""

    @staticmethod
    def layout(pattern, dim):
        return BlockLayout(pattern, np.ones((dim, 1), dtype=bool))

    def write(self, blk):
        g = blk.volume * blk.corrected_gradient
        for a in range(blk.dim):
            self._put(a, 0, blk, g[a])


class Divergence(_Writer):
    """Eq. 7: ``<div V>_i = sum_j b_j [2Omega_ij : V_j - V_i] . grad_i W^R_ij``; ``(M, d*N)``.

    The radial component of ``V_j`` carries ``rho_ij^k`` (Eq. 11; ``1 + k`` on the axis).
    """

    @staticmethod
    def layout(pattern, dim):
        return BlockLayout(pattern, np.ones((1, dim), dtype=bool))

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


class Curl(_Writer):
    """Eq. 6: ``<curl V>_i = sum_j b_j (V_i - V_j) x grad_i W^R_ij``; ``(c*M, d*N)``.

    The cross product is the formal one in ``(xi_1, xi_2, xi_3)`` order; in 2D
    the single component is ``d_1 V_2 - d_2 V_1`` (in cylindrical ``(r, z)``
    this is ``-(curl V)_theta``, the paper's convention: its 2D curl rows are
    the same in both systems).
    """

    @staticmethod
    def layout(pattern, dim):
        c = curl_components(dim)
        present = np.zeros((c, dim), dtype=bool)
        for ci, a, _, _ in _levi_civita(dim):
            present[ci, a] = True
        return BlockLayout(pattern, present)

    def write(self, blk):
        g = blk.volume * blk.corrected_gradient
        sums = blk.row_sum(g)
        for c, a, b, eps in _levi_civita(blk.dim):
            self._put(c, a, blk, -eps * g[b], eps * sums[b])


class Laplacian(_Writer):
    """Eq. 8: ``<Lap f>_i = sum_j 2 b_j (f_i - f_j) 1Omega_ij (r_ij . grad_i W^R_ij) / r_ij^2``.

    Matrix ``(M, N)``; off-diagonal ``-2 K_ij``, diagonal ``2 sum_j K_ij`` with
    ``K_ij`` the metric-weighted Brookshaw weight. Its off-diagonal entries are
    the lambda-independent piece of the dissipation, Eq. 9.
    """

    @staticmethod
    def layout(pattern, dim):
        return BlockLayout(pattern, [[True]])

    def write(self, blk):
        k = blk.brookshaw_weight
        if self.coords.is_radial:
            r2 = blk.distance_squared
            e1 = np.divide(blk.separation[0] ** 2, r2, out=np.zeros_like(r2), where=r2 > 0)
            k = k * self.coords.brookshaw_factor(blk.target_radius[blk.row],
                                                 blk.neighbour_radius, e1, blk.dim,
                                                 blk.smoothing_length)
        self._put(0, 0, blk, -2.0 * k, 2.0 * blk.row_sum(k))


WRITERS = {
    "interpolation": Interpolation,
    "gradient": Gradient,
    "curl": Curl,
    "divergence": Divergence,
    "laplacian": Laplacian,
}


class ConsistentDivergence(Divergence):
    """Divergence of ``correction=1``: ``sum_j b_j (V_j - V_i) . grad_i W^R_ij + k V_1i / xi_1i``.

    The exact metric (see :mod:`~sparse_meshfree.coordinates`): the corrected
    gradient of each component plus the hoop term ``k V_1 / xi_1`` of the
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


#: Writers of the consistent corrections (``correction.order >= 1``).
CONSISTENT_WRITERS = {**WRITERS, "divergence": ConsistentDivergence,
                      "laplacian": ConsistentLaplacian}


def writers_for(correction) -> dict:
    """The writer class of each operator for ``correction``.

    Parameters
    ----------
    correction : Correction

    Returns
    -------
    dict of str to type
        :data:`WRITERS` (the paper's Eqs. 4-9) for orders ``None`` and ``0``;
        :data:`CONSISTENT_WRITERS` (the divergence with the exact metric and the
        consistent Laplacian) for ``correction.order >= 1``.
    """
    order = getattr(correction, "order", None)
    return CONSISTENT_WRITERS if order is not None and order >= 1 else WRITERS


def check_finite(name: str, matrix: sparse.csr_array, pattern) -> None:
    """Raise ``ValueError`` if an assembled matrix has a non-finite entry (never return one).

    Every entry is finite for inputs of a sensible scale; an ``Inf`` or ``NaN``
    means that an intermediate quantity overflowed (e.g. volumes near 1e308, or
    entries beyond the float32 range with ``dtype=float32``).

    Parameters
    ----------
    name : str
        Operator name, for the message.
    matrix : csr_array
        Its rows are blocks of ``pattern``'s rows (component-major).
    pattern : NeighbourPattern
    """
    data = matrix.data
    # fast path: a sum is finite iff every entry is (an overflowing sum of finite entries
    # is rechecked entry by entry)
    with np.errstate(over="ignore", invalid="ignore"):
        total = data.sum(dtype=np.float64)
    if np.isfinite(total) or np.isfinite(data).all():
        return
    k = int(np.flatnonzero(~np.isfinite(data))[0])
    row = int(np.searchsorted(matrix.indptr, k, side="right")) - 1
    m = pattern.shape[0]
    particle = int(pattern.targets[row % m])
    raise ValueError(
        f"{name}: entry ({row}, {int(matrix.indices[k])}) is {float(data[k])!r} (target particle "
        f"{particle}): the inputs overflow {data.dtype} (points, volumes, h and delta "
        f"should be of sensible relative scale: b_j ~ h^d; with dtype=float32 the "
        f"entries must stay below {np.finfo(np.float32).max:.1e})")


def assemble(pattern, components, volumes, kernel, smoothing_length, correction, coords,
             names, *, dtype=np.float64, max_block_pairs: int = DEFAULT_BLOCK_PAIRS,
             progress=None) -> dict[str, sparse.csr_array]:
    """Assemble the operators ``names`` in one blocked pass over ``pattern``.

    Parameters
    ----------
    pattern : NeighbourPattern
        Target-neighbour pairs, ``(M, N)``.
    components : (d, N) float array
        Particle coordinates.
    volumes : (N,) float array
        Particle volumes.
    kernel : Kernel
    smoothing_length : float
    correction : Correction
    coords : CoordinateSystem
    names : iterable of str
        Keys of :data:`WRITERS` (the writer classes are :func:`writers_for` the correction).
    dtype : numpy dtype, optional
        Dtype of the matrix entries (values are computed in float64).
    max_block_pairs : int, optional
        Pairs per block: bounds the temporaries (about 40 per-pair arrays of
        8 bytes for the heaviest operators); the default keeps them in the
        processor's L2/L3 cache, which is faster than larger blocks.
    progress : callable, optional
        Called as ``progress(rows_done, rows_total)`` after each block.

    Returns
    -------
    dict of str to csr_array
    """
    dim = components.shape[0]
    t0 = time.perf_counter()
    classes = writers_for(correction)
    writers = {name: classes[name](classes[name].layout(pattern, dim), dtype, coords)
               for name in names}
    m = pattern.shape[0]
    vol = np.asarray(volumes)
    if vol.ndim and vol.size and (vol == vol.flat[0]).all():
        vol = vol.flat[0]  # equal volumes: PairBlock skips the per-pair gather
    for start, stop in pattern.row_blocks(max_block_pairs):
        blk = PairBlock(pattern, components, vol, kernel, smoothing_length, correction,
                        start, stop)
        for w in writers.values():
            w.write(blk)
        if progress is not None:
            progress(stop, m)
    out = {name: w.finish() for name, w in writers.items()}
    for name, mat in out.items():
        if writers[name].suspect:
            check_finite(name, mat, pattern)
    log.info("assembled %s: %d pairs in %.3f s", ", ".join(out), pattern.nnz,
             time.perf_counter() - t0)
    return out
