"""Error norms and observed orders of accuracy (the paper's Section 3, Eqs. 35-38).

* :func:`error_norm`: the mean absolute error over the in-domain particles, Eq. 36,
  ``||e_h|| = (1/M) sum_i |u_h^i - u_*^i|``. For vector fields (gradient, curl)
  the mean runs over every component of every particle, i.e. it is the average
  of the per-component norms (see :func:`error_norm`).
* :func:`max_magnitude`: the paper's ``Lambda``, the largest magnitude of the
  exact field over the in-domain particles; :func:`relative_error` is
  ``||e_h|| / Lambda``.
* :func:`observed_orders`: Eq. 38 between successive levels,
  ``p = ln(||e_{eta h}|| / ||e_h||) / ln(eta)``, ``eta = h_coarse / h_fine``.
* :func:`convergence_slope`: least-squares slope of ``ln ||e_h||`` against
  ``ln h`` over all levels, Eq. 37.
"""

from __future__ import annotations

import numpy as np

from .validation import as_float_array

__all__ = ["convergence_slope", "error_norm", "max_magnitude", "observed_orders",
           "relative_error"]


def _pair(numerical, exact) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(numerical)
    ndim = max(u.ndim, 1)
    u = as_float_array("numerical", numerical, ndim=ndim)
    v = as_float_array("exact", exact, ndim=ndim)
    if u.shape != v.shape:
        raise ValueError(f"numerical and exact must have the same shape, got {u.shape} "
                         f"and {v.shape}")
    if u.size == 0:
        raise ValueError("numerical and exact must hold at least one value, got size 0")
    return u, v


def error_norm(numerical, exact) -> float:
    """Mean absolute error, the paper's Eq. 36.

    Parameters
    ----------
    numerical, exact : (M,) or (M, c) float arrays
        Values at the ``M`` in-domain particles; for a vector field, ``c``
        components per particle.

    Returns
    -------
    float
        ``(1/(M c)) sum_i sum_a |u_h^{i,a} - u_*^{i,a}|``: for ``c > 1`` the mean
        of the component norms (the paper's ``[grad f]_i`` and ``[curl V]_i``
        rows, which are the same for every component of its symmetric 3D test).

    Examples
    --------
    >>> error_norm([1.0, 2.0, 3.0], [1.5, 2.0, 2.0])
    0.5
    """
    u, v = _pair(numerical, exact)
    return float(np.mean(np.abs(u - v)))


def max_magnitude(exact) -> float:
    """The paper's ``Lambda``: the largest magnitude of the exact field.

    Parameters
    ----------
    exact : (M,) or (M, c) float array
        Exact values at the in-domain particles (all components of a vector field).

    Returns
    -------
    float

    Examples
    --------
    >>> max_magnitude([[0.5, -2.0], [1.0, 1.0]])
    2.0
    """
    v = np.asarray(exact)
    v = as_float_array("exact", exact, ndim=max(v.ndim, 1))
    if v.size == 0:
        raise ValueError("exact must hold at least one value, got size 0")
    return float(np.abs(v).max())


def relative_error(numerical, exact) -> float:
    """``||e_h|| / Lambda``: Eq. 36 over the largest magnitude of the exact field.

    Parameters
    ----------
    numerical, exact : (M,) or (M, c) float arrays

    Returns
    -------
    float

    Examples
    --------
    >>> relative_error([1.0, 2.0, 3.0], [1.5, 2.0, 2.0])
    0.25
    """
    lam = max_magnitude(exact)
    if lam == 0.0:
        raise ValueError("exact is zero everywhere: the relative error (Lambda = 0) is undefined")
    return error_norm(numerical, exact) / lam


def _levels(h, errors) -> tuple[np.ndarray, np.ndarray]:
    h = as_float_array("h", h, ndim=1)
    e = as_float_array("errors", errors, ndim=1)
    if h.shape != e.shape:
        raise ValueError(f"h and errors must have the same length, got {h.size} and {e.size}")
    if h.size < 2:
        raise ValueError(f"need at least two levels, got {h.size}")
    if (h <= 0).any():
        raise ValueError(f"h must be > 0, got {h.tolist()!r}")
    if (e <= 0).any():
        raise ValueError(f"errors must be > 0 for a logarithmic rate, got {e.tolist()!r}")
    if len(np.unique(h)) != h.size:
        raise ValueError(f"h must hold distinct levels, got {h.tolist()!r}")
    return h, e


def observed_orders(h, errors) -> np.ndarray:
    """Observed order between successive levels, Eq. 38.

    Parameters
    ----------
    h : (L,) float array
        Spacings of the levels, in any order (coarse to fine is usual).
    errors : (L,) float array
        Error norms at those levels (> 0).

    Returns
    -------
    (L-1,) float array
        ``ln(e_k / e_{k+1}) / ln(h_k / h_{k+1})`` for each successive pair.

    Examples
    --------
    >>> observed_orders([0.02, 0.01, 0.005], [4e-4, 1e-4, 2.5e-5]).round(12).tolist()
    [2.0, 2.0]
    """
    h, e = _levels(h, errors)
    return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])


def convergence_slope(h, errors) -> float:
    """Least-squares slope of ``ln ||e_h||`` against ``ln h`` over all levels (Eq. 37).

    Parameters
    ----------
    h : (L,) float array
        Spacings (``L >= 2``).
    errors : (L,) float array
        Error norms (> 0).

    Returns
    -------
    float
        The fitted order ``p`` of ``||e_h|| ~ g h^p``.

    Examples
    --------
    >>> round(convergence_slope([0.1, 0.05, 0.025], [3e-2, 7.5e-3, 1.875e-3]), 12)
    2.0
    """
    h, e = _levels(h, errors)
    slope, _ = np.polyfit(np.log(h), np.log(e), 1)
    return float(slope)
