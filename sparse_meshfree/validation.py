"""Argument checks at the boundary of the public API.

Every check raises ``ValueError`` (or ``TypeError`` for the wrong kind of
object) with a message that names the argument and the offending value.
"""

from __future__ import annotations

import numbers

import numpy as np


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
