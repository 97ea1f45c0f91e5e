"""Compiled metric factors of Eq. 11 and of the exact metric, for metric exponent ``k``.

One set of helpers for every coordinate system (``k = 0`` Cartesian, 1
cylindrical, 2 spherical), the compiled counterparts of
:class:`~sparse_meshfree.coordinates.CoordinateSystem`'s methods: ``rho = |xi_1j| /
xi_1i``, a target is on the axis when ``xi_1i <= AXIS_TOLERANCE * l``.
"""

from __future__ import annotations

import math

from .cache import compiled

__all__ = ["axis_factor", "brookshaw_factor", "divergence_factor", "hoop", "on_axis", "ratio"]


@compiled(inline="always")
def on_axis(k, ri, axis_cut):
    """True for a radial system's target at ``xi_1i <= axis_cut`` (``AXIS_TOLERANCE * l``)."""
    return k > 0 and ri <= axis_cut


@compiled(inline="always")
def ratio(ri, rj, axis):
    """``rho_ij = |xi_1j| / xi_1i`` (``|xi_1j|`` on the axis, where it is not used)."""
    return abs(rj) / (1.0 if axis else ri)


@compiled(inline="always")
def divergence_factor(k, rho, axis):
    """Weight of the radial component of ``V_j`` in Eq. 7: ``rho^k``, ``1 + k`` on the axis."""
    if axis:
        return 1.0 + k
    if k == 1:
        return rho
    if k == 2:
        return rho * rho
    return 1.0


@compiled(inline="always")
def brookshaw_factor(k, rho, e1_squared, dim, axis):
    """Weight of ``r_ij . grad W`` in Eqs. 8-9: ``rho^(k/2)``; on the axis
    ``1 + k ((d + 2) e_1^2 - 1) / 2``."""
    if axis:
        return 1.0 + 0.5 * k * ((dim + 2) * e1_squared - 1.0)
    if k == 1:
        return math.sqrt(rho)
    if k == 2:
        return rho
    return 1.0


@compiled(inline="always")
def hoop(k, ri, axis):
    """``k / xi_1i`` of the exact metric (0 on the axis and in Cartesian coordinates)."""
    if k == 0 or axis:
        return 0.0
    return k / ri


@compiled(inline="always")
def axis_factor(k, axis):
    """``1 + k`` on the axis, 1 elsewhere (the radial derivative terms' limit factor)."""
    return 1.0 + k if axis else 1.0
