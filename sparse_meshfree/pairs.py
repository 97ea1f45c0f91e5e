"""Per-pair geometry and kernel values for one block of target rows.

A :class:`PairBlock` holds, for the pairs of rows ``[start, stop)`` of a
:class:`~sparse_meshfree.neighbours.NeighbourPattern`, the separations
``r_ij = x_i - x_j``, the neighbour volumes ``b_j`` and the raw kernel values;
the corrected ones it asks of its correction
(:mod:`~sparse_meshfree.correction`), which knows nothing of this module but
the block's attributes. Quantities are computed on first use, so a pass that
needs only ``W^R`` never evaluates a gradient.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

__all__ = ["COINCIDENCE_TOLERANCE", "PairBlock"]

#: Pairs closer than ``COINCIDENCE_TOLERANCE * l`` are *near-coincident*: the
#: ``1 / |r_ij|^2`` of every Brookshaw-type weight (Eqs. 8-9 and the consistent
#: Laplacians) becomes ``1 / max(|r_ij|^2, (COINCIDENCE_TOLERANCE l)^2)``, so their
#: weight fades to the coincident value 0 as ``r_ij -> 0`` instead of growing like
#: ``1 / r_ij`` (the Shepard term ``W^R r . grad S / (S r^2)``). Below the smallest
#: separation of any lattice or of any lattice jittered by up to 45 % of ``h``
#: (``0.1 h >= 0.033 l`` for ``delta <= 3``), so those are unchanged.
COINCIDENCE_TOLERANCE = 1e-3


class PairBlock:
    """Pairs of a contiguous block of target rows.

    Parameters
    ----------
    pattern : NeighbourPattern
        Sparsity pattern of all rows.
    components : (d, N) float array
        Particle coordinates, one row per coordinate.
    volumes : (N,) float array or float
        Particle volumes ``b_j`` (a scalar when they are all equal: no gather).
    kernel : Kernel
        Smoothing kernel.
    smoothing_length : float
        ``l = delta * h``.
    correction : Correction
        Kernel correction.
    start, stop : int
        Row range of the block.

    Attributes
    ----------
    p0, p1 : int
        Range of the block's pairs in the pattern (``P = p1 - p0``).
    col : (P,) int array
        Neighbour (particle) index of each pair.
    row : (P,) int array
        Row of each pair, relative to ``start``.
    separation : (d, P) float array
        ``r_ij = x_i - x_j``.
    distance_squared : (P,) float array
        ``|r_ij|^2``.
    volume : (P,) float array
        ``b_j``.
    """

    def __init__(self, pattern, components, volumes, kernel, smoothing_length, correction,
                 start, stop):
        self.pattern = pattern
        self.kernel = kernel
        self.correction = correction
        self.smoothing_length = smoothing_length
        self.start, self.stop = start, stop
        ptr = pattern.indptr
        self.p0, self.p1 = int(ptr[start]), int(ptr[stop])
        self.col = pattern.indices[self.p0:self.p1]
        # one conversion to the platform index type, reused by every gather
        # (numpy gathers with int32 indices convert them each time)
        self._gather = self.col.astype(np.intp)
        self.counts = np.diff(ptr[start:stop + 1])
        self.segments = ptr[start:stop] - self.p0
        self.self_pairs = pattern.self_positions[start:stop] - self.p0
        targets = pattern.targets[start:stop]
        self.dim = components.shape[0]
        self.target_coordinates = components[:, targets]
        n_pairs = self.p1 - self.p0
        sep = np.empty((self.dim, n_pairs))
        for a in range(self.dim):
            np.subtract(self.per_row(self.target_coordinates[a]), components[a][self._gather],
                        out=sep[a])
        self.separation = sep
        self.distance_squared = np.einsum("ap,ap->p", sep, sep)
        if np.ndim(volumes) == 0:  # one volume for every particle: no gather
            self.volume = np.broadcast_to(np.float64(volumes), (n_pairs,))
        else:
            self.volume = volumes[self._gather]
        self._components = components

    @cached_property
    def row(self) -> np.ndarray:
        """(P,) int array: row of each pair, relative to ``start``."""
        return np.repeat(np.arange(self.stop - self.start, dtype=np.intp), self.counts)

    # -- helpers -----------------------------------------------------------
    def per_row(self, values: np.ndarray) -> np.ndarray:
        """Spread per-row values ``(..., R)`` to the pairs ``(..., P)``."""
        return np.repeat(values, self.counts, axis=-1)

    def row_sum(self, values: np.ndarray) -> np.ndarray:
        """Sum per-pair values ``(..., P)`` over each row: ``(..., R)``."""
        return np.add.reduceat(values, self.segments, axis=-1)

    @property
    def neighbour_radius(self) -> np.ndarray:
        """(P,) float array: ``xi_1`` of the neighbour ``j``."""
        return self._components[0][self._gather]

    @property
    def target_radius(self) -> np.ndarray:
        """(R,) float array: ``xi_1`` of each target row."""
        return self.target_coordinates[0]

    # -- raw kernel --------------------------------------------------------
    @cached_property
    def q(self) -> np.ndarray:
        """(P,) float array: ``|r_ij| / l``."""
        return np.sqrt(self.distance_squared) / self.smoothing_length

    @cached_property
    def _cut_squared(self) -> float:
        cut = COINCIDENCE_TOLERANCE * self.smoothing_length
        return cut * cut

    @cached_property
    def has_near_coincident(self) -> bool:
        """True if any pair of the block is near-coincident (a reduction, no mask)."""
        r2 = self.distance_squared
        return bool(r2.size and r2.min() < self._cut_squared)

    @cached_property
    def near_coincident(self) -> np.ndarray:
        """(P,) bool array: pairs closer than ``COINCIDENCE_TOLERANCE * l`` (``r_ij = 0`` too)."""
        if not self.has_near_coincident:
            return np.zeros(self.distance_squared.shape, dtype=bool)
        return self.distance_squared < self._cut_squared

    @cached_property
    def brookshaw_denominator(self) -> np.ndarray:
        """(P,) float array: ``max(|r_ij|^2, (COINCIDENCE_TOLERANCE l)^2)``, never 0.

        The ``r_ij^2`` of the Brookshaw sums (Eqs. 8-9, 13-14); equal to
        ``|r_ij|^2`` except at near-coincident pairs (see :data:`COINCIDENCE_TOLERANCE`).
        """
        if not self.has_near_coincident:  # the usual case: no copy
            return self.distance_squared
        return np.maximum(self.distance_squared, self._cut_squared)

    def fade_near_coincident(self, values: np.ndarray, subset=None) -> np.ndarray:
        """``values * |r_ij|^2 / brookshaw_denominator`` at near-coincident pairs, in place.

        For a weight ``x r_ij^2 / r_ij^2`` that was simplified to ``x`` (e.g. the
        raw kernel's ``r . grad W / r^2 = w'(q) / q`` factor): gives it the
        denominator :attr:`brookshaw_denominator`. Other pairs are unchanged.

        Parameters
        ----------
        values : (P,) float array, or (K,) float array with ``subset``
            Per-pair values, changed in place.
        subset : (P,) bool array, optional
            ``values`` holds only these pairs (which must all be near-coincident).

        Returns
        -------
        float array
            ``values``.
        """
        if subset is not None:
            values *= self.distance_squared[subset] / self.brookshaw_denominator[subset]
            return values
        if self.has_near_coincident:
            near = self.near_coincident
            values[near] *= self.distance_squared[near] / self.brookshaw_denominator[near]
        return values

    @cached_property
    def kernel_value(self) -> np.ndarray:
        """(P,) float array: ``W_ij``."""
        l = self.smoothing_length
        return self.kernel.sigma(self.dim) / l**self.dim * self.kernel.shape(self.q)

    @cached_property
    def kernel_gradient_factor(self) -> np.ndarray:
        """(P,) float array: ``sigma / l^(d+2) w'(q)/q``; ``grad_i W_ij = factor * r_ij``."""
        l = self.smoothing_length
        scale = self.kernel.sigma(self.dim) / l ** (self.dim + 2)
        return scale * self.kernel.shape_derivative_over_q(self.q)

    @cached_property
    def kernel_gradient(self) -> np.ndarray:
        """(d, P) float array: ``grad_i W_ij = sigma / l^(d+2) (w'(q)/q) r_ij``."""
        return self.kernel_gradient_factor * self.separation

    @cached_property
    def shepard_sum(self) -> np.ndarray:
        """(R,) float array: ``S_i = sum_k b_k W_ik``."""
        return self.row_sum(self.volume * self.kernel_value)

    # -- corrected kernel --------------------------------------------------
    @cached_property
    def correction_state(self):
        """Per-row data of the correction for this block (``correction.prepare(self)``).

        Computed once and shared by every operator written from the block
        (e.g. the inverted moment matrices of ``correction=1``); ``None`` for
        corrections that need none.
        """
        return self.correction.prepare(self)

    @cached_property
    def corrected_value(self) -> np.ndarray:
        """(P,) float array: ``W^R_ij``."""
        return self.correction.value(self)

    @cached_property
    def corrected_gradient(self) -> np.ndarray:
        """(d, P) float array: ``grad_i W^R_ij``."""
        return self.correction.gradient(self)

    @cached_property
    def brookshaw_weight(self) -> np.ndarray:
        """(P,) float array: ``b_j (r_ij . grad_i W^R_ij) / |r_ij|^2`` (0 where ``r_ij = 0``).

        The pair weight of the Brookshaw sums, Eqs. 13-14, before the metric
        factor of Eq. 11, with the denominator :attr:`brookshaw_denominator`:
        coincident pairs carry no difference information and get weight 0, and
        near-coincident ones (closer than ``COINCIDENCE_TOLERANCE * l``) fade to
        it continuously instead of growing like ``1 / |r_ij|`` (the Shepard
        term). Computed by the correction
        (:meth:`~sparse_meshfree.correction.Correction.brookshaw_weight`).
        """
        return self.correction.brookshaw_weight(self)
