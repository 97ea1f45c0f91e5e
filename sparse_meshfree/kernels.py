"""Smoothing kernels ``W(r, l) = sigma_d / l^d * w(r / l)``.

Every kernel declares, once, its support radius (in units of the smoothing
length ``l = delta * h``), its normalisation ``sigma_d`` per dimension, and its
shape as one scalar function ``pair(q) -> (w(q), w'(q) / q)``. The second value
is what the gradient needs, ``grad_i W_ij = sigma_d / l^(d+2) * (w'(q) / q) * r_ij``;
it is finite at ``q = 0`` for every smooth even kernel, so coincident particles
need no special case. ``pair`` is compiled for the assembly passes
(:func:`~sparse_meshfree._compiled.kernels.row_callback`) and serves the numpy
methods :meth:`Kernel.shape` and :meth:`Kernel.shape_derivative_over_q` too, so
the formula exists once. A new kernel is one new class registered in :data:`KERNELS`.
"""

from __future__ import annotations

import ctypes
import math
from typing import ClassVar

import numpy as np

from ._compiled.kernels import row_callback

__all__ = ["KERNELS", "CubicSpline", "Kernel", "QuinticSpline", "WendlandC2", "get_kernel"]


class Kernel:
    """Interface of a radial smoothing kernel.

    Subclasses set ``name``, ``radius`` and ``_sigma`` and write :meth:`pair` (scalar
    Python that numba compiles: ``math`` functions, ``max``/``min``, conditional
    expressions).

    Attributes
    ----------
    name : str
        Registry name.
    radius : float
        Support radius in units of the smoothing length: ``w(q) = 0`` for ``q >= radius``.
    """

    name: str = ""
    radius: float = 0.0
    _sigma: ClassVar[dict[int, float]] = {}

    def sigma(self, dim: int) -> float:
        """Normalisation ``sigma_d`` such that ``int W dV = 1`` in ``dim`` Cartesian dimensions."""
        try:
            return self._sigma[dim]
        except KeyError:
            raise ValueError(f"kernel {self.name!r} has no normalisation for dim={dim}") from None

    @staticmethod
    def pair(q: float) -> tuple[float, float]:
        """``(w(q), w'(q) / q)`` at one ``q = r / l >= 0``: the kernel's one formula.

        Parameters
        ----------
        q : float

        Returns
        -------
        (float, float)
        """
        raise NotImplementedError

    @property
    def row_function(self):
        """The compiled row callback of this kernel's :meth:`pair` (compiled once per class
        and process, cached on disk)."""
        cls = type(self)
        fn = cls.__dict__.get("_row_function")
        if fn is None:
            fn = row_callback(cls)
            cls._row_function = fn
        return fn

    def _evaluate(self, q) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q, dtype=np.float64)
        r2 = np.ascontiguousarray(q * q).ravel()
        w, f = np.empty_like(r2), np.empty_like(r2)
        ptr = ctypes.POINTER(ctypes.c_double)
        self.row_function.ctypes(r2.ctypes.data_as(ptr), len(r2), 1.0, 1.0, 1.0,
                                 w.ctypes.data_as(ptr), f.ctypes.data_as(ptr))
        return w.reshape(q.shape), f.reshape(q.shape)

    def shape(self, q: np.ndarray) -> np.ndarray:
        """Dimensionless shape ``w(q)`` (from :meth:`pair`).

        Parameters
        ----------
        q : (P,) float array
            ``r / l >= 0``.

        Returns
        -------
        (P,) float array
        """
        return self._evaluate(q)[0]

    def shape_derivative_over_q(self, q: np.ndarray) -> np.ndarray:
        """``w'(q) / q``, finite at ``q = 0`` (from :meth:`pair`).

        Parameters
        ----------
        q : (P,) float array
            ``r / l >= 0``.

        Returns
        -------
        (P,) float array
        """
        return self._evaluate(q)[1]

    def __call__(self, r: np.ndarray, l: float, dim: int) -> np.ndarray:
        """Kernel value ``W(r, l)``.

        Parameters
        ----------
        r : (P,) float array
            Distances.
        l : float
            Smoothing length.
        dim : int
            Number of dimensions (sets ``sigma_d``).

        Returns
        -------
        (P,) float array
        """
        return self.sigma(dim) / l**dim * self.shape(np.asarray(r, dtype=float) / l)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class CubicSpline(Kernel):
    """Cubic B-spline M4, the paper's kernel (support ``2 l``).

    ``w(q) = [(2 - q)_+^3 - 4 (1 - q)_+^3] / 4``, i.e. ``1 - 1.5 q^2 + 0.75 q^3``
    for ``q < 1`` and ``(2 - q)^3 / 4`` for ``1 <= q < 2``.

    Examples
    --------
    >>> k = CubicSpline()
    >>> float(k.shape(np.array([0.0]))[0]), k.radius
    (1.0, 2.0)
    """

    name = "cubic_spline"
    radius = 2.0
    _sigma: ClassVar[dict[int, float]] = {
        1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}

    @staticmethod
    def pair(q):
        t = max(2.0 - q, 0.0)
        s = max(1.0 - q, 0.0)
        inner = 2.25 * q - 3.0
        outer = -0.75 * t * t / max(q, 1.0)
        return 0.25 * (t * t * t) - (s * s * s), inner if q < 1.0 else outer


class QuinticSpline(Kernel):
    """Quintic B-spline M6 (support ``3 l``; Morris 1996).

    ``w(q) = (3 - q)_+^5 - 6 (2 - q)_+^5 + 15 (1 - q)_+^5``.
    """

    name = "quintic_spline"
    radius = 3.0
    _sigma: ClassVar[dict[int, float]] = {
        1: 1.0 / 120.0, 2: 7.0 / (478.0 * math.pi), 3: 1.0 / (120.0 * math.pi)}

    @staticmethod
    def pair(q):
        a = max(3.0 - q, 0.0)
        b = max(2.0 - q, 0.0)
        c = max(1.0 - q, 0.0)
        a2, b2, c2 = a * a, b * b, c * c
        q2 = q * q
        inner = -5.0 * (24.0 - 24.0 * q2 + 10.0 * q2 * q)  # w'/q for q < 1, expanded
        outer = -5.0 * (a2 * a2 - 6.0 * (b2 * b2)) / max(q, 1.0)
        w = a2 * a2 * a - 6.0 * (b2 * b2 * b) + 15.0 * (c2 * c2 * c)
        return w, inner if q < 1.0 else outer


class WendlandC2(Kernel):
    """Wendland C2 kernel (support ``2 l``; Dehnen & Aly 2012 scaling).

    ``w(q) = (1 - q/2)_+^4 (2 q + 1)``, positive definite in up to three dimensions.
    """

    name = "wendland_c2"
    radius = 2.0
    _sigma: ClassVar[dict[int, float]] = {
        1: 3.0 / 4.0, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}

    @staticmethod
    def pair(q):
        t = max(1.0 - 0.5 * q, 0.0)
        t2 = t * t
        return t2 * t2 * (2.0 * q + 1.0), -5.0 * t * t2


KERNELS: dict[str, type[Kernel]] = {k.name: k for k in (CubicSpline, QuinticSpline, WendlandC2)}


def get_kernel(kernel: str | Kernel) -> Kernel:
    """Return a kernel instance from a name or an instance.

    Parameters
    ----------
    kernel : str or Kernel
        One of ``"cubic_spline"``, ``"quintic_spline"``, ``"wendland_c2"``, or an instance.

    Returns
    -------
    Kernel

    Examples
    --------
    >>> get_kernel("wendland_c2").radius
    2.0
    """
    if isinstance(kernel, Kernel):
        return kernel
    if not isinstance(kernel, str):
        raise TypeError(f"kernel must be a name or a Kernel, got {type(kernel).__name__}")
    try:
        return KERNELS[kernel.lower()]()
    except KeyError:
        raise ValueError(
            f"kernel={kernel!r} is not known; choose one of {sorted(KERNELS)}"
        ) from None
