"""Coordinate systems and the metric factors of Eq. 11.

A coordinate system enters the operators only through per-pair factors built
from the radial coordinates ``xi_1`` of the target ``i`` and its neighbour
``j``; the operators themselves are written once (see ``operators.py``).

With the radial ratio ``rho_ij = |xi_1j| / xi_1i`` and the metric exponent
``k`` of the volume element ``dV ~ xi_1^k`` (``k = 0`` Cartesian, ``1``
cylindrical, ``2`` spherical), Eq. 11 reads

* divergence (Eq. 7, ``m = 2``): the radial component of ``V_j`` is weighted by
  ``rho_ij^k``, the other components by 1;
* Laplacian and dissipation (Eqs. 8-9, ``m = 1``): the whole
  ``r_ij . grad W`` is weighted by ``rho_ij^(k/2)`` (as in the derivations,
  Eqs. 23, 25, 28, 29; a component-wise reading of ``Omega : r_ij`` does not
  converge in 2D r-z).

Ghost particles beyond the axis (``xi_1 < 0``) enter through ``|xi_1j|``.

At a target on the axis the ratio is undefined, and the operators take their
limit form for fields regular at the axis
(``df/dxi_1 = 0``, ``V_1 = 0`` there): ``div V -> (1 + k) dV_1/dxi_1 + ...`` and
``Lap f -> Lap_cart f + k d2f/dxi_1^2``, the latter estimated with the
directional Brookshaw weight ``((d + 2) e_1^2 - 1) / 2`` (Espanol & Revenga,
Phys. Rev. E 67, 026705, 2003). "On the axis" means ``xi_1i <= AXIS_TOLERANCE * l``
for every correction: next to it ``rho`` grows without bound (``rho^k ~ 1e24`` in
the spherical divergence at ``xi_1i = 1e-12 h``), and the limit form is the
continuous extension of ``xi_1i = 0``.

``correction=1`` does not use the power law of Eq. 11 (a first-order expansion
in ``(xi_1j - xi_1i) / xi_1i``, which is not small next to the axis). It uses the
exact metric: ``div V = div_cart V + k V_1 / xi_1`` with the hoop term
``k V_1i / xi_1i`` evaluated at the target itself, and
``Lap f = Lap_cart f + (k / xi_1) df/dxi_1`` reproduced by the moment conditions
of the consistent Laplacian (:mod:`sparse_meshfree.second_derivatives`). Targets
within ``AXIS_TOLERANCE * l`` of the axis take the limit forms
``div V -> (1 + k) dV_1/dxi_1 + ...`` and ``Lap f -> Lap_cart f + k d2f/dxi_1^2``
(:meth:`CoordinateSystem.hoop_coefficient`, :meth:`CoordinateSystem.axis_factor`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AXIS_TOLERANCE", "CARTESIAN", "COORDINATE_SYSTEMS", "CYLINDRICAL", "NEAR_AXIS",
           "SPHERICAL", "CoordinateSystem", "get_coordinate_system"]

#: Targets with ``xi_1 <= AXIS_TOLERANCE * l`` take the axis limit forms, for every
#: correction (``rho^k`` of Eq. 11 and ``k / xi_1`` would amplify rounding without
#: bound there).
AXIS_TOLERANCE = 1e-6

#: Targets with ``AXIS_TOLERANCE * l < xi_1 < NEAR_AXIS * l`` are *next to* the axis:
#: the power law of Eq. 11 (``correction=0`` and ``None``) amplifies the
#: discretisation error there like ``(l / xi_1)^k`` (a divergence error of 3e4 at
#: ``xi_1 = 1e-4 h`` against 0.2 elsewhere), and :class:`~sparse_meshfree.Operators`
#: logs a warning. The paper's cell-centred lattices start at ``xi_1 = h / 2``,
#: outside this band for ``delta < 10``.
NEAR_AXIS = 0.05


@dataclass(frozen=True)
class CoordinateSystem:
    """An orthogonal coordinate system of the paper.

    Parameters
    ----------
    name : str
        ``"cartesian"``, ``"cylindrical"`` or ``"spherical"``.
    dims : tuple of int
        Supported numbers of coordinates (1D r, 2D r-z, ...).
    metric_exponent : int
        ``k`` in ``dV ~ xi_1^k``: 0 Cartesian, 1 cylindrical, 2 spherical.
    axes : tuple of str
        Names of the coordinates ``xi_1, xi_2, xi_3``.
    """

    name: str
    dims: tuple[int, ...]
    metric_exponent: int
    axes: tuple[str, ...]

    @property
    def is_radial(self) -> bool:
        """True when ``xi_1`` is a radius (``xi_1 >= 0`` at every target)."""
        return self.metric_exponent > 0

    def check_dim(self, dim: int) -> None:
        """Raise ``ValueError`` unless ``dim`` coordinates are supported."""
        if dim not in self.dims:
            raise ValueError(
                f"coords={self.name!r} with points of dimension {dim} is not supported; "
                f"supported: {supported_pairs()}"
            )

    def divergence_factor(self, ri: np.ndarray, rj: np.ndarray,
                          length: float | None = None) -> np.ndarray | None:
        """Weight of the radial component of ``V_j`` in Eq. 7: ``2Omega_ij,1``.

        Parameters
        ----------
        ri, rj : (P,) float arrays
            Radial coordinate of the target and of the neighbour of each pair.
        length : float, optional
            Smoothing length ``l``: targets at ``xi_1 <= AXIS_TOLERANCE * l`` are
            on the axis (as for ``correction=1``; the ratio ``rho`` would grow
            without bound next to it). Default: only ``xi_1 = 0``.

        Returns
        -------
        (P,) float array or None
            ``rho^k`` (``1 + k`` on the axis); ``None`` for Cartesian (all ones).
        """
        if not self.is_radial:
            return None
        on_axis = self.on_axis(ri, length)
        rho = np.abs(rj) / np.where(on_axis, 1.0, ri)
        out = rho if self.metric_exponent == 1 else rho * rho
        out[on_axis] = 1.0 + self.metric_exponent
        return out

    def brookshaw_factor(
        self, ri: np.ndarray, rj: np.ndarray, e1_squared: np.ndarray, dim: int,
        length: float | None = None,
    ) -> np.ndarray | None:
        """Weight of ``r_ij . grad W`` in Eqs. 8-9: ``1Omega_ij,1`` applied to the whole product.

        Parameters
        ----------
        ri, rj : (P,) float arrays
            Radial coordinate of the target and of the neighbour of each pair.
        e1_squared : (P,) float array
            ``(xi_1i - xi_1j)^2 / |r_ij|^2``, the squared radial direction cosine
            (used only on the axis).
        dim : int
            Number of coordinates.
        length : float, optional
            Smoothing length (sets the axis tolerance, see :meth:`on_axis`).

        Returns
        -------
        (P,) float array or None
            ``rho^(k/2)``; on the axis ``1 + k ((d + 2) e_1^2 - 1) / 2``;
            ``None`` for Cartesian (all ones).
        """
        if not self.is_radial:
            return None
        on_axis = self.on_axis(ri, length)
        rho = np.abs(rj) / np.where(on_axis, 1.0, ri)
        out = np.sqrt(rho) if self.metric_exponent == 1 else rho
        if on_axis.any():
            k = self.metric_exponent
            out[on_axis] = 1.0 + 0.5 * k * ((dim + 2) * e1_squared[on_axis] - 1.0)
        return out

    def next_to_axis(self, ri: np.ndarray, length: float) -> np.ndarray:
        """Targets next to, not on, the axis: ``AXIS_TOLERANCE l < xi_1 < NEAR_AXIS l``.

        Parameters
        ----------
        ri : (R,) float array
            Radial coordinate of each target.
        length : float
            Smoothing length ``l``.

        Returns
        -------
        (R,) bool array
            Always False in Cartesian coordinates.
        """
        ri = np.asarray(ri)
        if not self.is_radial:
            return np.zeros(ri.shape, dtype=bool)
        return (ri > AXIS_TOLERANCE * length) & (ri < NEAR_AXIS * length)

    def on_axis(self, ri: np.ndarray, length: float | None = None) -> np.ndarray:
        """Targets on the axis: ``xi_1 <= AXIS_TOLERANCE * length`` (only ``xi_1 = 0`` if None).

        Every operator and correction uses the limit forms there (the ratio
        ``rho = xi_1j / xi_1i`` and ``k / xi_1i`` would grow without bound).

        Parameters
        ----------
        ri : (R,) float array
            Radial coordinate of each target.
        length : float, optional
            Smoothing length ``l``.

        Returns
        -------
        (R,) bool array
            Always False in Cartesian coordinates.
        """
        if not self.is_radial:
            return np.zeros(np.shape(ri), dtype=bool)
        ri = np.asarray(ri)
        return ri == 0.0 if length is None else ri <= AXIS_TOLERANCE * length

    def hoop_coefficient(self, ri: np.ndarray, length: float) -> np.ndarray | None:
        """Coefficient ``k / xi_1i`` of the metric terms (``correction=1``).

        It multiplies ``V_1`` in ``div V`` and ``df/dxi_1`` in ``Lap f``; on the axis
        the limit form replaces it (0 here, see :meth:`axis_factor`).

        Parameters
        ----------
        ri : (R,) float array
            Radial coordinate of each target.
        length : float
            Smoothing length ``l`` (sets the axis tolerance).

        Returns
        -------
        (R,) float array or None
            ``None`` for Cartesian.
        """
        if not self.is_radial:
            return None
        axis = self.on_axis(ri, length)
        return np.where(axis, 0.0, self.metric_exponent / np.where(axis, 1.0, ri))

    def axis_factor(self, ri: np.ndarray, length: float | None = None) -> np.ndarray | None:
        """Factor of the radial derivative terms on the axis: ``1 + k`` there, 1 elsewhere.

        On the axis ``V_1 / xi_1 -> dV_1/dxi_1`` and ``(1 / xi_1) df/dxi_1 ->
        d2f/dxi_1^2`` for fields regular there, so the radial derivative terms
        are multiplied by ``1 + k``: the weight of ``V_1i`` in Eq. 7 and the
        radial second moment of ``correction=1``.

        Parameters
        ----------
        ri : (R,) float array
            Radial coordinate of each target.
        length : float, optional
            Smoothing length ``l`` (sets the axis tolerance, see :meth:`on_axis`).

        Returns
        -------
        (R,) float array or None
            ``None`` for Cartesian (all ones).
        """
        if not self.is_radial:
            return None
        return np.where(self.on_axis(ri, length), 1.0 + self.metric_exponent, 1.0)


CARTESIAN = CoordinateSystem("cartesian", (1, 2, 3), 0, ("x", "y", "z"))
CYLINDRICAL = CoordinateSystem("cylindrical", (1, 2), 1, ("r", "z"))
SPHERICAL = CoordinateSystem("spherical", (1,), 2, ("r",))

COORDINATE_SYSTEMS = {c.name: c for c in (CARTESIAN, CYLINDRICAL, SPHERICAL)}


def supported_pairs() -> str:
    """The supported (coords, dimension) pairs, as text for error messages."""
    return ", ".join(f"{c.name} (d = {', '.join(map(str, c.dims))})"
                     for c in COORDINATE_SYSTEMS.values())


def get_coordinate_system(coords: str | CoordinateSystem) -> CoordinateSystem:
    """Look up a coordinate system by name.

    Parameters
    ----------
    coords : str or CoordinateSystem
        ``"cartesian"``, ``"cylindrical"`` or ``"spherical"``.

    Returns
    -------
    CoordinateSystem

    Examples
    --------
    >>> get_coordinate_system("cylindrical").metric_exponent
    1
    """
    if isinstance(coords, CoordinateSystem):
        return coords
    if not isinstance(coords, str):
        raise TypeError(f"coords must be a string, got {type(coords).__name__}: {coords!r}")
    try:
        return COORDINATE_SYSTEMS[coords.lower()]
    except KeyError:
        raise ValueError(
            f"coords={coords!r} is not a known coordinate system; supported: {supported_pairs()}"
        ) from None
