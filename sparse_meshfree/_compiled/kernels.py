"""Compiled kernel shapes: ``w(q)`` and ``w'(q) / q`` of every kernel, by integer id.

The formulas are those of :mod:`sparse_meshfree.kernels` (one class per
kernel there), written without branches so that a row's values vectorise; the
compiled loops take a kernel as its id (:data:`KERNEL_IDS`) and the two scale
factors ``sigma_d / l^d`` and ``sigma_d / l^(d+2)`` (:func:`kernel_scales`),
because numba cannot cache a function that takes another compiled function as
an argument.
"""

from __future__ import annotations

import math

import numba

__all__ = ["KERNEL_IDS", "kernel_id", "kernel_scales", "kernel_values", "shape"]

#: Id of each kernel in the compiled loops (the names of ``sparse_meshfree.kernels.KERNELS``).
KERNEL_IDS = {"cubic_spline": 0, "quintic_spline": 1, "wendland_c2": 2}


def kernel_id(kernel) -> int:
    """The compiled id of a :class:`~sparse_meshfree.kernels.Kernel` instance."""
    try:
        return KERNEL_IDS[kernel.name]
    except KeyError:
        raise ValueError(f"kernel {kernel.name!r} has no compiled shape function; add it "
                         f"to sparse_meshfree._compiled.kernels") from None


def kernel_scales(kernel, dim: int, smoothing_length: float) -> tuple[float, float]:
    """``(sigma_d / l^d, sigma_d / l^(d+2))``: ``W = s0 w(q)``, ``grad_i W_ij = s1 (w'/q) r_ij``."""
    l = smoothing_length
    sigma = kernel.sigma(dim)
    return sigma / l**dim, sigma / l ** (dim + 2)


@numba.njit(cache=True, nogil=True, inline="always")
def shape(kid, q):
    """``(w(q), w'(q) / q)`` of kernel ``kid`` at ``q = r / l >= 0``."""
    if kid == 0:  # cubic spline M4
        t = max(2.0 - q, 0.0)
        s = max(1.0 - q, 0.0)
        inner = 2.25 * q - 3.0
        outer = -0.75 * t * t / max(q, 1.0)
        return 0.25 * (t * t * t) - (s * s * s), inner if q < 1.0 else outer
    if kid == 1:  # quintic spline M6
        a = max(3.0 - q, 0.0)
        b = max(2.0 - q, 0.0)
        c = max(1.0 - q, 0.0)
        a2, b2, c2 = a * a, b * b, c * c
        q2 = q * q
        inner = -5.0 * (24.0 - 24.0 * q2 + 10.0 * q2 * q)
        outer = -5.0 * (a2 * a2 - 6.0 * (b2 * b2)) / max(q, 1.0)
        w = a2 * a2 * a - 6.0 * (b2 * b2 * b) + 15.0 * (c2 * c2 * c)
        return w, inner if q < 1.0 else outer
    # Wendland C2
    t = max(1.0 - 0.5 * q, 0.0)
    t2 = t * t
    return t2 * t2 * (2.0 * q + 1.0), -5.0 * t * t2


@numba.njit(cache=True, nogil=True)
def kernel_values(kid, cnt, r2, l, s0, s1, w, f):
    """``W_ij = s0 w(q)`` and ``F_ij = s1 w'(q) / q`` at ``q = |r_ij| / l`` for ``p < cnt``."""
    inv_l = 1.0 / l
    for p in range(cnt):
        wq, fq = shape(kid, math.sqrt(r2[p]) * inv_l)
        w[p] = s0 * wq
        f[p] = s1 * fq
