"""Argument checks at the boundary of the public API.

Every check raises ``ValueError`` (or ``TypeError`` for the wrong kind of
object) with a message that names the argument and the offending value.
"""

from __future__ import annotations

import logging
import numbers

import numpy as np

log = logging.getLogger(__name__)

#: ``eps * max|x|`` (the rounding of the coordinates) above this fraction of the spacing is
#: refused: the points no longer carry their own separations (``check_spacing``).
SPACING_TOLERANCE = 1e-2

#: ... and above this fraction a warning is logged.
SPACING_WARNING = 1e-6


def _describe_bad(a: np.ndarray) -> str:
    bad = np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).all(axis=1)) if a.ndim else []
    if len(bad) == 0:
        return ""
    first = bad[0]
    return f" (entry {first} is {a[first].tolist()!r}; {len(bad)} non-finite entries in all)"


def as_float_array(name: str, value, *, ndim: int, shape: tuple | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float64 array with ``ndim`` dimensions.

    ``shape`` entries that are ``None`` are free.
    """
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{name} must be an array of numbers, got {type(value).__name__}: "
                        f"{value!r}")
    try:
        a = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"{name} could not be read as an array: {exc}") from None
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
        raise TypeError(f"{name} must hold real numbers, got dtype {a.dtype}")
    if np.iscomplexobj(a):
        raise TypeError(f"{name} must be real, got dtype {a.dtype}")
    if a.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {a.shape}")
    if shape is not None:
        for axis, (got, want) in enumerate(zip(a.shape, shape, strict=False)):
            if want is not None and got != want:
                raise ValueError(
                    f"{name} must have shape {tuple('*' if s is None else s for s in shape)}, "
                    f"got {a.shape} (axis {axis} is {got}, expected {want})"
                )
    a = np.ascontiguousarray(a, dtype=np.float64)
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite{_describe_bad(a)}")
    return a


def _real(name: str, value, kind: str) -> float:
    """``value`` as a finite float, or the error naming ``name`` and what it must be."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a {kind}, got {type(value).__name__}: {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite{' and > 0' if 'positive' in kind else ''}, "
                         f"got {value!r}")
    return v


def positive_scalar(name: str, value) -> float:
    """A finite, strictly positive real number."""
    v = _real(name, value, "positive number")
    if v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def finite_scalar(name: str, value) -> float:
    """A finite real number."""
    return _real(name, value, "number")


def nonnegative_int(name: str, value) -> int:
    """A non-negative integer."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be a non-negative integer, got {type(value).__name__}: "
                        f"{value!r}")
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return int(value)


def index_array(name: str, value, n: int) -> np.ndarray:
    """Indices into ``range(n)`` from an integer array or a boolean mask of length ``n``."""
    try:
        a = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"{name} could not be read as an array: {exc}") from None
    if a.size == 0:
        raise ValueError(f"{name} selects no particle (got {value!r})")
    if a.dtype == bool:
        if a.shape != (n,):
            raise ValueError(f"{name} as a boolean mask must have shape ({n},), got {a.shape}")
        idx = np.flatnonzero(a)
    elif np.issubdtype(a.dtype, np.integer):
        if a.ndim != 1:
            raise ValueError(f"{name} must be a 1-D array of indices, got shape {a.shape}")
        idx = a.astype(np.int64)
        if idx.size and (idx.min() < -n or idx.max() >= n):
            bad = idx[(idx < -n) | (idx >= n)][0]
            raise ValueError(f"{name} holds index {bad}, outside [0, {n}) for {n} particles")
        idx = np.where(idx < 0, idx + n, idx)
    else:
        raise TypeError(f"{name} must be integer indices or a boolean mask, got dtype {a.dtype}")
    if idx.size == 0:
        raise ValueError(f"{name} selects no particle")
    return idx


def check_spacing(points: np.ndarray, h, name: str = "points") -> None:
    """Refuse coordinates whose float64 rounding is not small against the spacing ``h``.

    A coordinate ``x`` is held to ``eps |x|`` (``eps = 2.2e-16``): far from the origin
    the points move by a visible part of their spacing, or merge (a cloud offset by
    ``1e15`` at ``h = 0.03``: every pair collapses and the Laplacian of ``x^2 + y^2``
    came out 0). The operators themselves do not depend on a translation, but the
    points passed in are already rounded, so no later step can recover them.

    Parameters
    ----------
    points : (N, d) float array
    h : float or (N,) float array
        The spacing (its smallest value is checked).
    name : str, optional
        The argument named in the message.

    Raises
    ------
    ValueError
        When ``eps max|x| > SPACING_TOLERANCE * min(h)``, naming both figures; a
        warning is logged above ``SPACING_WARNING * min(h)``.

    Examples
    --------
    >>> import numpy as np
    >>> check_spacing(np.array([[0.0], [0.5]]) + 1e6, 0.5)
    >>> check_spacing(np.array([[0.0], [0.03]]) + 1e15, 0.03)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: points: coordinates up to 1e+15 are rounded to 0.222 in float64 ...
    """
    if points.size == 0:
        return
    extent = float(np.abs(points).max())
    spacing = float(np.min(h))
    rounding = extent * float(np.finfo(np.float64).eps)
    if rounding > SPACING_TOLERANCE * spacing:
        raise ValueError(
            f"{name}: coordinates up to {extent:.3g} are rounded to {rounding:.3g} in float64 "
            f"(eps max|x|), {rounding / spacing:.2g} times the spacing h = {spacing:.3g} (at "
            f"most {SPACING_TOLERANCE:g} of it): the points cannot hold their separations; "
            f"translate them towards the origin (e.g. subtract their mean) before building the "
            f"operators")
    if rounding > SPACING_WARNING * spacing:
        log.warning("%s: coordinates up to %.3g are %.3g times h=%g, so their separations "
                    "carry relative rounding errors of %.1e; translate the points towards the "
                    "origin", name, extent, extent / spacing, spacing, rounding / spacing)


def spacing(name: str, value, n: int):
    """A particle spacing: a positive number, or one per particle.

    Parameters
    ----------
    name : str
        The argument's name, for the errors.
    value : float or (N,) float array
    n : int
        ``N``.

    Returns
    -------
    float or (N,) float array
        The number; a constant array becomes its float; else a read-only copy.
    """
    try:
        scalar = np.ndim(value) == 0
    except ValueError:  # ragged lists: as_float_array names the argument
        scalar = False
    if scalar:
        return positive_scalar(name, value)
    arr = as_float_array(name, value, ndim=1, shape=(n,))
    bad = ~(arr > 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be positive, got {name}[{k}] = {float(arr[k])!r}")
    if (arr == arr[0]).all():
        return float(arr[0])
    arr = arr.copy()
    arr.flags.writeable = False
    return arr
