"""Analytic test fields with their exact derivatives (``compare``, the tests, ``tools/``).

Every function takes the particle coordinates and the metric exponent ``k`` of
the coordinate system (0 Cartesian, 1 cylindrical, 2 spherical; ``xi_1`` is
the radius when ``k > 0``) and returns the fields at the particles together
with the exact value of each operator there. Terms ``g(xi_1) / xi_1`` are
written with ``numpy.sinc`` so that they take their limit on the axis.
"""

from __future__ import annotations

import numpy as np

from ..coordinates import AXIS_TOLERANCE

__all__ = ["axis_1d", "axis_2d", "axis_lattice", "paper_2d", "regular_axis_fields"]

PI = np.pi


def _pack(f, grad, V, div, curl, lap, lam, phi, diss):
    return {"f": f, "V": V, "lam": lam, "phi": phi,
            "exact": {"interpolation": f, "gradient": grad, "divergence": div, "curl": curl,
                      "laplacian": lap, "dissipation": diss}}


def paper_2d(points: np.ndarray, k: int = 0) -> dict:
    """The paper's 2D fields, Eqs. 43-47, in ``(xi_1, xi_2)`` = ``(x, y)`` or ``(r, z)``.

    ``f = cos(2 pi x) sin(6 pi y)``, ``lam = sin(4 pi (x + y))``,
    ``phi = cos(2 pi x y)``, ``V = (sin(2 pi x) cos(2 pi y), cos(2 pi x) sin(6 pi y))``.
    In cylindrical coordinates ``f`` has ``d2f/dr2 = -4 pi^2 f / cos(...)`` at the
    axis, nonzero: the metric terms there are not hidden.

    Parameters
    ----------
    points : (N, 2) float array
    k : int, optional
        Metric exponent.

    Returns
    -------
    dict
        ``f, lam, phi`` (N,), ``V`` (N, 2) and ``exact``: the exact interpolation
        (N,), gradient (N, 2), divergence (N,), curl (N, 1) (``d_1 V_2 - d_2 V_1``),
        Laplacian (N,) and dissipation ``div(lam grad phi)`` (N,).
    """
    x, y = points[:, 0], points[:, 1]
    cx, sx = np.cos(2 * PI * x), np.sin(2 * PI * x)
    s6, c6 = np.sin(6 * PI * y), np.cos(6 * PI * y)
    f = cx * s6
    fx, fy = -2 * PI * sx * s6, 6 * PI * cx * c6
    fx_over_x = -4 * PI**2 * np.sinc(2 * x) * s6
    lap = -40 * PI**2 * f + k * fx_over_x
    v1 = sx * np.cos(2 * PI * y)
    v2 = f
    div = (2 * PI * cx * np.cos(2 * PI * y) + 6 * PI * cx * c6
           + k * 2 * PI * np.sinc(2 * x) * np.cos(2 * PI * y))
    curl = -2 * PI * sx * s6 + 2 * PI * sx * np.sin(2 * PI * y)
    lam = np.sin(4 * PI * (x + y))
    lam_x = lam_y = 4 * PI * np.cos(4 * PI * (x + y))
    s, c = np.sin(2 * PI * x * y), np.cos(2 * PI * x * y)
    phi = c
    phi_x, phi_y = -2 * PI * y * s, -2 * PI * x * s
    lap_phi = -4 * PI**2 * (x * x + y * y) * c + k * (-4 * PI**2 * y * y * np.sinc(2 * x * y))
    diss = lam * lap_phi + lam_x * phi_x + lam_y * phi_y
    return _pack(f, np.stack([fx, fy], axis=1), np.stack([v1, v2], axis=1), div, curl[:, None],
                 lap, lam, phi, diss)


def axis_1d(points: np.ndarray, k: int = 0) -> dict:
    """1D fields regular at the axis with a nonzero second derivative there.

    ``f = cos(2 pi r)`` (``f'' (0) = -4 pi^2``), ``V = sin(2 pi r)``,
    ``lam = 2 + cos(pi r)``, ``phi = cos(2 pi r)``.

    Parameters
    ----------
    points : (N, 1) float array
    k : int, optional
        Metric exponent.

    Returns
    -------
    dict
        As :func:`paper_2d` (without a curl).
    """
    r = points[:, 0]
    f = np.cos(2 * PI * r)
    fr = -2 * PI * np.sin(2 * PI * r)
    lap = -4 * PI**2 * f - k * 4 * PI**2 * np.sinc(2 * r)
    V = np.sin(2 * PI * r)
    div = 2 * PI * np.cos(2 * PI * r) + k * 2 * PI * np.sinc(2 * r)
    lam = 2 + np.cos(PI * r)
    lam_r = -PI * np.sin(PI * r)
    diss = lam * lap + lam_r * fr
    return _pack(f, fr[:, None], V[:, None], div, None, lap, lam, f.copy(), diss)


def axis_2d(points: np.ndarray, k: int = 1) -> dict:
    """:func:`paper_2d` with a conductivity regular at the axis.

    ``lam = 2 + cos(2 pi r) cos(4 pi z)``.

    The paper's ``lam = sin(4 pi (r + z))`` (Eq. 44) has ``dlam/dr != 0`` at
    ``r = 0``: it is not the trace of a smooth axisymmetric field, and its
    dissipation is kept as ``exact["dissipation_eq44"]`` (with ``lam_eq44``).
    """
    out = paper_2d(points, k)
    r, z = points[:, 0], points[:, 1]
    lam = 2 + np.cos(2 * PI * r) * np.cos(4 * PI * z)
    lam_r = -2 * PI * np.sin(2 * PI * r) * np.cos(4 * PI * z)
    lam_z = -4 * PI * np.cos(2 * PI * r) * np.sin(4 * PI * z)
    s = np.sin(2 * PI * r * z)
    c = np.cos(2 * PI * r * z)
    lap_phi = -4 * PI**2 * (r * r + z * z) * c + k * (-4 * PI**2 * z * z * np.sinc(2 * r * z))
    diss = lam * lap_phi + lam_r * (-2 * PI * z * s) + lam_z * (-2 * PI * r * s)
    out["lam_eq44"] = out["lam"]
    out["exact"]["dissipation_eq44"] = out["exact"]["dissipation"]
    out["lam"] = lam
    out["exact"]["dissipation"] = diss
    return out


def axis_lattice(dim: int, h: float, shift: float, mirrors: bool, delta: float):
    """Radial lattice starting at ``r = shift`` (vertex-centred), ``z`` cell-centred.

    Mirrors are the images of the particles with ``r > AXIS_TOLERANCE * l`` (a
    particle on the axis is its own image); targets are the particles at
    ``0 <= r < 0.3`` (and ``0 < z < 0.5`` in 2D).

    Parameters
    ----------
    dim : {1, 2}
        ``r`` or ``(r, z)``.
    h : float
        Spacing.
    shift : float
        Radius of the first particle (0: on the axis).
    mirrors : bool
        Add the mirror images beyond the axis (at most 6 layers).
    delta : float
        Support factor (``l = delta h``, for the axis tolerance).

    Returns
    -------
    points : (N, dim) float array
    inside : (N,) bool array
        The targets.
    """
    r = shift + h * np.arange(round(0.6 / h))
    if mirrors:
        r = np.r_[-r[r > AXIS_TOLERANCE * delta * h][:6][::-1], r]
    if dim == 1:
        pts = r[:, None]
        inside = (r >= 0) & (r < 0.3)
    else:
        z = h * (np.arange(-5, round(0.5 / h) + 5) + 0.5)
        rr, zz = np.meshgrid(r, z, indexing="ij")
        pts = np.c_[rr.ravel(), zz.ravel()]
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < 0.3) & (pts[:, 1] > 0) & (pts[:, 1] < 0.5)
    return pts, inside


def regular_axis_fields(points: np.ndarray, k: int):
    """``f = cos 3r cos 2z`` and ``V = (sin 3r, 0)``, regular at the axis, with exact operators.

    Parameters
    ----------
    points : (N, d) float array
        ``r`` or ``(r, z)``.
    k : int
        Metric exponent.

    Returns
    -------
    f : (N,) float array
    laplacian : (N,) float array
        ``Lap f``.
    V : (N, d) float array
    divergence : (N,) float array
        ``div V``.
    """
    r = points[:, 0]
    z = points[:, 1] if points.shape[1] > 1 else 0.0 * r
    sinc = np.sinc(3 * r / PI) * 3  # sin(3r) / r, 3 at r = 0
    f = np.cos(3 * r) * np.cos(2 * z)
    lap = (-9 * np.cos(3 * r) - 3 * k * sinc) * np.cos(2 * z) - \
        (4 * f if points.shape[1] > 1 else 0)
    v = np.zeros_like(points)
    v[:, 0] = np.sin(3 * r)
    return f, lap, v, 3 * np.cos(3 * r) + k * sinc
