"""Coefficients of a time-dependent problem: fields of the solution, the coordinates and time.

A conductivity ``lambda(u, x, t)`` or a heat source ``q(u, x, t)`` is a
:class:`Coefficient`: a function of the solution ``u`` at a set of points, the
points ``x`` and the time ``t``, with its dependences declared. The declaration
decides what a solver recomputes: a constant conductivity needs only the
Laplacian (Eq. 8), one that depends on ``x`` alone a dissipation matrix (Eq. 9)
assembled once, one that depends on ``t`` a refill per time level, and one that
depends on ``u`` a refill per nonlinear iteration (and, for Newton, its
derivative ``d lambda / d u``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..validation import as_float_array, finite_scalar
from .boundary import values_at

__all__ = ["KINDS", "Coefficient", "as_coefficient"]

#: What a coefficient depends on, from the least to the most work it causes.
KINDS = ("constant", "space", "time", "solution")

#: Relative step of the central difference for ``d f / d u`` when no derivative is given.
DIFFERENCE_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)


class Coefficient:
    """A field ``f(u, x, t)`` with its dependences declared.

    Parameters
    ----------
    function : callable or float
        ``function(u, x, t) -> (P,)`` for the solution ``u`` of shape ``(P,)``
        at the points ``x`` of shape ``(P, d)`` and the time ``t`` (a float); or
        a number (a constant).
    derivative : callable, optional
        ``d f / d u`` with the same signature (used by Newton's method); by
        default a central difference of ``function`` in ``u`` (relative step
        ``eps^(1/3)``, errors about ``1e-10`` relative).
    uses_u, uses_t : bool, optional
        Whether ``function`` depends on ``u`` and on ``t`` (default: both).
    uses_x : bool, optional
        Whether it depends on ``x`` (default True). A constant is given as a number.

    Attributes
    ----------
    kind : str
        ``"constant"``, ``"space"``, ``"time"`` or ``"solution"``: the most
        demanding dependence (:data:`KINDS`).

    Examples
    --------
    >>> import numpy as np
    >>> lam = Coefficient(lambda u, x, t: 1.0 + 0.5 * u, lambda u, x, t: np.full_like(u, 0.5),
    ...                   uses_t=False)
    >>> lam.kind, lam(np.array([2.0]), np.zeros((1, 1)), 0.0).tolist()
    ('solution', [2.0])
    >>> Coefficient(3.0).kind
    'constant'
    """

    def __init__(self, function, derivative: Callable | None = None, *, uses_u: bool = True,
                 uses_t: bool = True, uses_x: bool = True):
        if callable(function):
            self._function = function
            self.value = None
        else:
            self.value = finite_scalar("function", function)
            self._function = None
            uses_u = uses_t = uses_x = False
        if derivative is not None and not callable(derivative):
            raise TypeError(f"derivative must be a callable (u, x, t) -> values, got "
                            f"{type(derivative).__name__}: {derivative!r}")
        self._derivative = derivative
        self.uses_u, self.uses_t, self.uses_x = bool(uses_u), bool(uses_t), bool(uses_x)
        self.kind = "solution" if self.uses_u else "time" if self.uses_t else \
            "space" if self.uses_x else "constant"
        if self.kind == "constant" and self.value is None:
            raise ValueError("a coefficient that uses none of u, x and t is a constant: pass "
                             "the number as function")
        self.size: int | None = None  # points of a fixed field (Coefficient.field)

    @classmethod
    def field(cls, values) -> Coefficient:
        """A fixed field (depends on ``x`` only): ``values`` at the points it is evaluated at.

        Parameters
        ----------
        values : (P,) float array

        Returns
        -------
        Coefficient
        """
        v = as_float_array("values", values, ndim=1)
        out = cls(lambda u, x, t: v, uses_u=False, uses_t=False)
        out.size = len(v)
        return out

    def __call__(self, u, x, t) -> np.ndarray:
        """``f(u, x, t)`` at the ``P`` points of ``x``.

        Returns
        -------
        (P,) float array
        """
        if self._function is None:
            return np.full(len(x), self.value)
        return values_at("the coefficient's function", lambda _: self._function(u, x, t), x)

    def derivative(self, u, x, t) -> np.ndarray:
        """``d f / d u`` at the ``P`` points of ``x`` (zeros when ``f`` does not use ``u``).

        Returns
        -------
        (P,) float array
        """
        n = len(x)
        if not self.uses_u:
            return np.zeros(n)
        if self._derivative is not None:
            return values_at("the coefficient's derivative",
                              lambda _: self._derivative(u, x, t), x)
        e = DIFFERENCE_STEP * np.maximum(1.0, np.abs(u))
        plus, minus = self(u + e, x, t), self(u - e, x, t)
        return (plus - minus) / (2.0 * e)

    def __repr__(self) -> str:
        return f"Coefficient(kind={self.kind!r})" if self.value is None else \
            f"Coefficient({self.value!r})"


def as_coefficient(name: str, value, n: int | None = None) -> Coefficient:
    """``value`` as a :class:`Coefficient`.

    Parameters
    ----------
    name : str
        Argument name, for the messages.
    value : Coefficient, float, (n,) float array or callable
        A number is a constant, an array a fixed field (``n`` entries), a
        callable ``f(u, x, t)`` a coefficient that may use all three.
    n : int, optional
        Points an array must have.

    Returns
    -------
    Coefficient
    """
    if isinstance(value, Coefficient):
        if n is not None and value.size is not None and value.size != n:
            raise ValueError(f"{name} is a field of {value.size} values; it must have {n}")
        return value
    if callable(value):
        return Coefficient(value)
    if np.ndim(value) == 0 and not isinstance(value, (str, bytes)) and value is not None:
        return Coefficient(finite_scalar(name, value))
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{name} must be a number, an array, a callable (u, x, t) or a "
                        f"Coefficient, got {type(value).__name__}: {value!r}")
    return Coefficient.field(as_float_array(name, value, ndim=1, shape=(n,)))
