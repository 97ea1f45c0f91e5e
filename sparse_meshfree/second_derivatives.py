"""Consistent Laplacians of ``correction=1``: least squares (default) or renormalised, exact metric.

The Brookshaw form of Eq. 8 is consistent only when the discrete second moment
of the kernel equals that of the continuum: at fixed ``delta`` on a lattice it
does not (about 1.0033 in 2D at ``delta = 1.5``, the paper's "convergence
block"), and on irregular clouds or truncated supports it is not even close.
Both schemes here give pair weights ``L_ij`` with the moment conditions of the
exact operator, so that ``<Lap f>_i = sum_j L_ij (f_j - f_i)`` is exact for
every quadratic field (``d_ij = x_j - x_i``)::

    sum_j L_ij d_ij = m_i,    sum_j L_ij d_ij d_ij^T = 2 I_k,

with the metric vector ``m_i = (k / xi_1i) e_1`` (``k = 1`` cylindrical, ``2``
spherical, 0 Cartesian and on the axis) and ``I_k = I``, or ``I + k e_1 e_1^T``
on the axis (the limit form ``Lap f -> Lap_cart f + k d2f/dxi_1^2``). The
metric is thus reproduced exactly at ``xi_1 > 0``, not to first order in
``(xi_1j - xi_1i) / xi_1i`` as Eq. 11.

``"least_squares"`` (default): generalised finite differences (Liszka &
Orkisz, Comput. Struct. 11, 83-95, 1980; Benito, Urena & Gavete, Appl. Math.
Model. 25, 1039-1053, 2001) with Brookshaw's pair weight as the weight
function. With ``kappa_ij = 2 b_j l^2 (d_ij . grad_i W_ij) / |d_ij|^2 >= 0`` and the
monomials ``p(d) = [d / l, d_c d_e / l^2 (c <= e)]``::

    L_ij = kappa_ij p(d_ij) . A_i^-1 t_i / l^2,    A_i = sum_j kappa_ij p(d_ij) p(d_ij)^T,

``t_i = [l m_i, 2 (I_k)_ce]``: the Laplacian of the ``kappa``-weighted
least-squares quadratic fit of ``f_j - f_i`` (the smallest weights, in
``sum_j L_ij^2 / kappa_ij``, meeting the moment conditions). ``A_i`` is
symmetric positive semi-definite, ``d + d (d + 1) / 2`` square.

``"renormalised"``: Fatehi & Manzari (Comput. Math. Appl. 61, 482-498, 2011),
the Brookshaw form with a first-derivative correction term, renormalised by a
symmetric tensor ``B^_i``. With the corrected kernel gradient
``grad~W_ij = B_i^-1 grad_i W_ij`` and the corrected gradient
``G f_i = sum_j b_j (f_j - f_i) grad~W_ij`` of :class:`~sparse_meshfree.correction.FirstOrder`::

    <Lap f>_i = sum_j (B^_i : Phi_ij) [f_j - f_i - d_ij . G f_i] + m_i . G f_i,
    Phi_ij = 2 b_j d_ij (x) grad~W_ij / |d_ij|^2,

where ``B^_i`` solves, for the ``d (d + 1) / 2`` quadratic monomials
``p_ce = (x - x_i)_c (x - x_i)_d``, the exactness conditions
``B^_i : sum_j Phi_ij [p_ce(d_ij) - d_ij . G p_ce] = Lap p_ce - m_i . G p_ce``
(the metric term is part of the system). On a symmetric lattice support it is
the Brookshaw sum renormalised by ``B^_i`` and has the smaller error constant
(about 25 % below the least-squares one at the paper's 2D set-up), but at
truncated supports of irregular clouds its system can be nearly singular and a
few boundary rows get large errors; ``docs/corrections.md`` measures both.

In matrix form either is one matrix on the neighbour pattern: ``L_ij`` off the
diagonal, ``L_ii = -sum_{j != i} L_ij``. The dissipation ``div(lam grad phi)`` of
``correction=1`` is the same parameterised product of ``L`` as for the paper's
scheme, ``D(lam) = (diag(lam_t) L_off + L_off diag(lam)) / 2 - diag(row sums)``:
for any ``L`` that annihilates constants this is
``[lam Lap phi + Lap(lam phi) - phi Lap lam] / 2 = div(lam grad phi)``, exact for
linear ``lam`` with linear ``phi`` and for constant ``lam`` with quadratic ``phi``.

Rows whose system is ill-conditioned (too few or degenerate neighbours) fall
back to the paper's Eq. 8 row (Shepard kernel, metric factor of Eq. 11).

The weights are computed row by row in the compiled pass
(:mod:`sparse_meshfree._compiled.laplacians`); this module declares the schemes.
"""

from __future__ import annotations

__all__ = ["LAPLACIAN_SCHEMES", "quadratic_monomials"]

#: Consistent Laplacians of ``FirstOrder(laplacian=...)``.
LAPLACIAN_SCHEMES = ("least_squares", "renormalised")


def quadratic_monomials(dim: int) -> list[tuple[int, int]]:
    """Index pairs ``(c, e)``, ``c <= e``, of the quadratic monomials ``x_c x_e``.

    Examples
    --------
    >>> quadratic_monomials(2)
    [(0, 0), (0, 1), (1, 1)]
    """
    return [(c, e) for c in range(dim) for e in range(c, dim)]
