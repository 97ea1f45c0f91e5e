"""Discrete moments of the Shepard-corrected kernel on an infinite lattice.

On a lattice of spacing ``h`` the gradient (Eq. 5) and Brookshaw (Eq. 8)
operators of the zero-order (Shepard) scheme reproduce ``d x / d x = 1`` and
``Lap x^2 = 2`` only up to a factor ``m``, a discrete moment of the kernel
that depends on ``delta`` (and the dimension) but not on ``h``. Where
``m != 1`` their errors tend to the plateau ``(m - 1) |exact|`` instead of
zero as ``h`` falls at fixed ``delta`` (the paper's "convergence block"):

* :func:`lattice_moments`: ``m`` and the kernel sums of one ``delta``;
* :func:`moment_crossing`: the ``delta`` at which ``m = 1`` exactly (no plateau).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .kernels import get_kernel

__all__ = ["lattice_moments", "moment_crossing"]

def lattice_moments(dim: int, delta: float, kernel="cubic_spline") -> dict[str, float]:
    """Discrete moments of the Shepard-corrected kernel on the unit lattice ``Z^d``.

    Parameters
    ----------
    dim : int
    delta : float
        ``l = delta h`` (the lattice is scale-free: ``h = 1``).
    kernel : str or Kernel, optional

    Returns
    -------
    dict
        ``"neighbours"``: pairs per row; ``"shepard"``: ``S = sum_j W_ij`` (the
        raw kernel's zeroth moment, 1 for the continuous kernel); ``"gradient"``:
        ``m = -sum_j x_j d_x W^R_ij``, the factor by which Eq. 5 differentiates
        ``x`` (1 if exact); Eq. 8 applied to ``x^2`` gives ``2 m`` with the same
        ``m`` on a lattice.

    Examples
    --------
    >>> round(lattice_moments(1, 1.0)["gradient"], 12)
    1.0
    """
    k = get_kernel(kernel)
    reach = math.ceil(k.radius * delta) + 1
    offs = np.array(list(itertools.product(range(-reach, reach + 1), repeat=dim)), float)
    q = np.linalg.norm(offs, axis=1) / delta
    keep = q < k.radius * (1.0 - 1e-12)
    offs, q = offs[keep], q[keep]
    w = k.sigma(dim) / delta**dim * k.shape(q)
    dw_over_r = k.sigma(dim) / delta ** (dim + 2) * k.shape_derivative_over_q(q)
    s = float(w.sum())
    # target x_i = 0, neighbours x_j = offs: d_x W^R_ij = dw_over_r (x_i - x_j)_x / S
    m = float(np.sum(offs[:, 0] * dw_over_r * -offs[:, 0])) / s
    return {"neighbours": int(keep.sum()), "shepard": s, "gradient": m}


def moment_crossing(dim: int, lower: float, upper: float, kernel="cubic_spline") -> float:
    """The delta in ``[lower, upper]`` where the lattice moment ``m`` of
    :func:`lattice_moments` is exactly 1 (no plateau), by bisection.

    Parameters
    ----------
    dim : int
    lower, upper : float
        A bracket: ``m - 1`` must change sign between them.
    kernel : str or Kernel, optional

    Returns
    -------
    float

    Examples
    --------
    >>> round(moment_crossing(2, 1.5, 1.55), 3)
    1.522
    """
    def g(d):
        return lattice_moments(dim, d, kernel)["gradient"] - 1.0
    a, b = float(lower), float(upper)
    ga, gb = g(a), g(b)
    if ga * gb > 0:
        raise ValueError(f"m - 1 does not change sign on [{lower!r}, {upper!r}] "
                         f"({ga:.3e}, {gb:.3e})")
    for _ in range(60):
        c = 0.5 * (a + b)
        gc = g(c)
        if ga * gc <= 0:
            b = c
        else:
            a, ga = c, gc
    return 0.5 * (a + b)
