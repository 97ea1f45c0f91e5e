"""Compiled kernel values of one row, from a kernel's own shape function.

A kernel is one class of :mod:`sparse_meshfree.kernels` that writes its shape
once, as a scalar function ``pair(q) -> (w(q), w'(q) / q)``. :func:`row_callback`
compiles it into a C callback of one row (:data:`ROW_SIGNATURE`), which the row
passes take as a first-class function argument: one compiled pass serves every
kernel (the callback's type is the same for all), and a kernel defined anywhere,
registered in ``KERNELS``, needs nothing here. A row costs one indirect call.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import types

import numba
from numba import types as nbtypes

from .cache import compiled, compiled_callback

__all__ = ["ROW_SIGNATURE", "kernel_scales", "kernel_values", "row_callback"]

_P = nbtypes.CPointer(nbtypes.float64)

#: ``row(r2, cnt, inv_l, s0, s1, w, f)``: ``w[p] = s0 w(q_p)``, ``f[p] = s1 w'(q_p) / q_p``
#: at ``q_p = sqrt(r2[p]) inv_l`` for ``p < cnt`` (pointers to float64 arrays).
ROW_SIGNATURE = nbtypes.void(_P, nbtypes.intp, nbtypes.float64, nbtypes.float64,
                             nbtypes.float64, _P, _P)


def kernel_scales(kernel, dim: int, smoothing_length: float) -> tuple[float, float]:
    """``(sigma_d / l^d, sigma_d / l^(d+2))``: ``W = s0 w(q)``, ``grad_i W_ij = s1 (w'/q) r_ij``."""
    l = smoothing_length
    sigma = kernel.sigma(dim)
    return sigma / l**dim, sigma / l ** (dim + 2)


def _row(r2p, cnt, inv_l, s0, s1, wp, fp):
    r2 = numba.carray(r2p, (cnt,))
    w = numba.carray(wp, (cnt,))
    f = numba.carray(fp, (cnt,))
    for p in range(cnt):
        wq, fq = pair(math.sqrt(r2[p]) * inv_l)  # noqa: F821 - bound per kernel
        w[p] = s0 * wq
        f[p] = s1 * fq


def row_callback(cls):
    """The compiled row callback (:data:`ROW_SIGNATURE`) of kernel class ``cls``.

    ``cls.pair`` is compiled (inlined into the row loop); the callback is cached
    under a name that carries a hash of ``pair``'s source, so an edited kernel never
    loads stale code.

    Parameters
    ----------
    cls : type
        A :class:`~sparse_meshfree.kernels.Kernel` subclass.

    Returns
    -------
    numba CFunc
    """
    fn = cls.pair
    try:
        source = inspect.getsource(fn)
    except (OSError, TypeError):  # defined interactively: the bytecode keys the cache
        source = repr(fn.__code__.co_code) + repr(fn.__code__.co_consts)
    tag = hashlib.sha256(source.encode()).hexdigest()[:12]
    row = types.FunctionType(_row.__code__, {**_row.__globals__,
                                             "pair": compiled(inline="always")(fn)},
                             f"row_{cls.__name__}_{tag}")
    row.__qualname__ = f"{cls.__qualname__}.row_{tag}"
    return compiled_callback(row, ROW_SIGNATURE)


@compiled(python=False)
def kernel_values(kern, cnt, r2, l, s0, s1, w, f):
    """``W_ij = s0 w(q)`` and ``F_ij = s1 w'(q) / q`` at ``q = |r_ij| / l`` for ``p < cnt``
    (``kern``: the kernel's :func:`row_callback`)."""
    kern(r2.ctypes, cnt, 1.0 / l, s0, s1, w.ctypes, f.ctypes)
