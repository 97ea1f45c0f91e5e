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

Every order the library shows (``verify``, ``reproduce``, ``run``, ``compare`` and
the figures) is an :class:`Order` made by :func:`finest_order` or :func:`fitted_order`
and says which it is through :attr:`Order.label`, the one definition of each label:

* ``p-hat (Eq. 38, h = 0.01 -> 0.005)``: Eq. 38 between the two finest levels
  (the paper's p-hat column);
* ``least-squares slope (h = 0.02 ... 0.005, 3 levels)``: the fitted slope over the
  levels named.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validation import as_float_array

__all__ = ["Order", "convergence_slope", "eq38_label", "error_norm", "finest_order",
           "fitted_order", "max_magnitude", "observed_orders", "relative_error", "slope_label"]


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


def _h_text(h) -> str:
    return h if isinstance(h, str) else f"{float(h):.4g}"


def eq38_label(h_coarse, h_fine) -> str:
    """The label of Eq. 38 between two levels: ``"p-hat (Eq. 38, h = 0.01 -> 0.005)"``.

    Parameters
    ----------
    h_coarse, h_fine : float or str
        The two levels (a string is shown as it is, e.g. a printed ``"0.0067"``).

    Returns
    -------
    str

    Examples
    --------
    >>> eq38_label(1 / 150, 0.005)
    'p-hat (Eq. 38, h = 0.006667 -> 0.005)'
    """
    return f"p-hat (Eq. 38, h = {_h_text(h_coarse)} -> {_h_text(h_fine)})"


def slope_label(h) -> str:
    """The label of a least-squares slope over levels ``h``.

    Parameters
    ----------
    h : sequence of float
        The levels fitted (any order).

    Returns
    -------
    str

    Examples
    --------
    >>> slope_label([0.02, 0.01, 0.005])
    'least-squares slope (h = 0.02 ... 0.005, 3 levels)'
    """
    hs = sorted((float(x) for x in h), reverse=True)
    return f"least-squares slope (h = {_h_text(hs[0])} ... {_h_text(hs[-1])}, {len(hs)} levels)"


@dataclass(frozen=True)
class Order:
    """An observed order of accuracy and what it is.

    Attributes
    ----------
    value : float
    kind : {"eq38", "slope"}
        Eq. 38 between two levels, or a least-squares slope over several.
    h : tuple of float
        The levels it was computed from (coarse to fine).
    """

    value: float
    kind: str
    h: tuple

    @property
    def label(self) -> str:
        """``p-hat (Eq. 38, h = a -> b)`` or ``least-squares slope (h = a ... b, n levels)``."""
        return eq38_label(*self.h) if self.kind == "eq38" else slope_label(self.h)

    def __str__(self) -> str:
        return f"{self.label} = {self.value:.2f}"

    def to_json(self) -> dict:
        """``{"value", "kind", "label", "h"}``."""
        return {"value": self.value, "kind": self.kind, "label": self.label,
                "h": list(self.h)}


def _usable(h, errors):
    """Levels with a positive error, coarse to fine (an exact result has no rate)."""
    pairs = sorted(((float(a), float(b)) for a, b in zip(h, errors, strict=True)
                    if b is not None and b > 0 and np.isfinite(b)), reverse=True)
    return [a for a, _ in pairs], [b for _, b in pairs]


def finest_order(h, errors) -> Order | None:
    """Eq. 38 between the two finest levels (the paper's p-hat).

    Parameters
    ----------
    h : (L,) float array
        Spacings, in any order.
    errors : (L,) float array
        Error norms.

    Returns
    -------
    Order or None
        None with fewer than two levels, or when either of the two finest errors is 0
        (an exact result has no rate).

    Examples
    --------
    >>> str(finest_order([0.02, 0.01, 0.005], [0.59, 0.026, 0.24]))
    'p-hat (Eq. 38, h = 0.01 -> 0.005) = -3.21'
    """
    hs = sorted(float(x) for x in h)
    if len(hs) < 2:
        return None
    by_h = dict(zip((float(x) for x in h), errors, strict=True))
    fine, coarse = hs[0], hs[1]
    e = (by_h[coarse], by_h[fine])
    if any(x is None or not x > 0 for x in e):
        return None
    return Order(float(observed_orders([coarse, fine], e)[0]), "eq38", (coarse, fine))


def fitted_order(h, errors) -> Order | None:
    """Least-squares slope over every level (Eq. 37).

    Parameters
    ----------
    h : (L,) float array
    errors : (L,) float array

    Returns
    -------
    Order or None
        None with fewer than two levels or a zero error.

    Examples
    --------
    >>> str(fitted_order([0.02, 0.01, 0.005], [4e-4, 1e-4, 2.5e-5]))
    'least-squares slope (h = 0.02 ... 0.005, 3 levels) = 2.00'
    """
    hs, es = _usable(h, errors)
    if len(hs) < 2 or len(hs) != len(list(h)):
        return None
    return Order(convergence_slope(hs, es), "slope", tuple(hs))
