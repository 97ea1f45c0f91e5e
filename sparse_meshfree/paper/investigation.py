"""Evidence for the places where our figures and the paper's differ.

Each function computes one piece of evidence used by ``docs/verification.md``
(the lattice moments behind the paper's "convergence block" are general
numerics: :mod:`sparse_meshfree.moments`, re-exported here):

* :func:`delta_scan`: our 2D errors as a function of delta at each level.
* :func:`plane_wave_ratio`: for the 3D test field ``V`` (plane waves) on a
  ghosted lattice, the divergence and curl errors are the same lattice symbol
  times two different lattice means, so their ratio is a constant of the
  lattice whatever the kernel, delta or correction; the printed rows must obey it.
* :func:`implied_orders`: the orders implied by adjacent printed columns, to
  check the printed ``p-hat`` (and which ``h`` it was computed with).
* :func:`axis_ghost_excess`: the 1D Laplacian error added by mirror ghost
  values at ``xi_1 = 0``, against its closed form.
* :func:`stencil_sensitivity`: a wider 1D Brookshaw stencil moves the Laplacian
  and dissipation errors alike (so it cannot explain a Laplacian-only gap).
"""

from __future__ import annotations

import numpy as np

from ..moments import lattice_moments, moment_crossing
from .problems import paper_problem
from .tables import PaperTable
from .verification import run_level

__all__ = ["axis_ghost_excess", "delta_scan", "implied_orders", "lattice_moments",
           "moment_crossing", "plane_wave_ratio", "stencil_sensitivity"]


def delta_scan(deltas, hs, *, coords="cartesian", mirror_axis=False,
               operators=None, progress=None) -> dict[str, np.ndarray]:
    """Our 2D errors (Table 4 problem) for several deltas at several levels.

    Parameters
    ----------
    deltas : (D,) float array
    hs : (L,) float array
    coords : str, optional
    mirror_axis : bool, optional
    operators : sequence of str, optional
    progress : callable, optional
        ``progress(done, total)`` after each (delta, h) pair.

    Returns
    -------
    dict of str to (D, L) float array
    """
    problem = paper_problem(2)
    out = {}
    for i, delta in enumerate(deltas):
        for j, h in enumerate(hs):
            lv = run_level(problem, h, float(delta), coords=coords, mirror_axis=mirror_axis,
                           operators=operators)
            for op, e in lv.errors.items():
                out.setdefault(op, np.zeros((len(deltas), len(hs))))[i, j] = e
            if progress is not None:
                progress(i * len(hs) + j + 1, len(deltas) * len(hs))
    return out


def plane_wave_ratio(h: float) -> float:
    """Divergence error over curl error for the 3D test field, a constant of the lattice.

    With ``V = (sin 2pi(x+y), sin 2pi(y+z), sin 2pi(x+z))`` (Eqs. 51-53) every
    derivative the divergence and the curl need is of a plane wave along a face
    diagonal, which the operators of Eqs. 6-7 map to ``gamma`` times the exact
    derivative, with one lattice symbol ``gamma`` (the same for every such pair
    by the lattice's symmetry; exact ghost values make every row see the full
    lattice). Hence ``||e_div|| = |gamma - 1| 2pi mean|cos a + cos b + cos c|`` and
    ``||e_curl|| = |gamma - 1| 2pi mean|cos a|``: their ratio does not depend on
    the kernel, delta or correction.

    Parameters
    ----------
    h : float
        Spacing of the cell-centred lattice on ``[0, 1]^3``.

    Returns
    -------
    float

    Examples
    --------
    >>> round(plane_wave_ratio(0.02), 4)
    1.5736
    """
    n = round(1.0 / h)
    x = (np.arange(n) + 0.5) / n
    y, z = x[:, None], x[None, :]
    a = np.cos(2 * np.pi * (y + z))  # depends on two coordinates: average over them
    total = 0.0
    for xv in x:  # sum |cos a + cos b + cos c| plane by plane (bounded memory)
        b = np.cos(2 * np.pi * (xv + z))
        c = np.cos(2 * np.pi * (xv + y))
        total += np.abs(a + b + c).sum()
    return float(total / n**3 / np.abs(a).mean())


def implied_orders(table: PaperTable, *, printed_h: bool = False) -> dict:
    """Eq. 38 between adjacent printed columns of every row.

    Parameters
    ----------
    table : PaperTable
    printed_h : bool, optional
        Use the printed level labels (e.g. 0.0067) instead of the spacings used
        (1/150).

    Returns
    -------
    dict
        ``(operator, coords, delta) -> (L-1,) float array``.
    """
    h = np.array([float(s) for s in table.h_printed] if printed_h else table.h)
    out = {}
    for key, row in table.rows.items():
        e = np.array(row.errors)
        out[key] = np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])
    return out


def axis_ghost_excess(h: float) -> float:
    """Extra mean 1D Laplacian error from mirror ghosts at ``xi_1 = 0``, in units of h^2.

    At delta = 1 the 1D Brookshaw sum is the three-point difference
    ``(f_{i-1} - 2 f_i + f_{i+1}) / h^2`` (``lattice_moments(1, 1.0)``). For the odd
    ``f = x^2 sin(a x)`` (Eq. 39, ``a = 2.5 pi``) the mirror ghost at ``-h/2``
    carries ``f(h/2)`` instead of ``f(-h/2) = -f(h/2)``, which changes the first
    row by ``d = 2 f(h/2) / h^2 ~ a h / 4``; with ``e_0`` that row's error with
    exact ghosts, the mean over the ``M = 1/h`` rows (Eq. 36) grows by
    ``(|e_0 + d| - |e_0|) / M``, which tends to ``(a / 4) h^2``: the same order
    as the scheme's own error.

    Parameters
    ----------
    h : float
        Spacing of the cell-centred lattice on ``[0, 1]``.

    Returns
    -------
    float
        ``(|e_0 + d| - |e_0|) h / h^2`` (tends to ``a/4 = 1.9635`` as h -> 0).

    Examples
    --------
    >>> round(axis_ghost_excess(1e-4), 4)
    1.9635
    """
    problem = paper_problem(1)
    x = np.array([[-h / 2.0], [h / 2.0], [1.5 * h]])
    f = problem.f(x)
    e0 = (f[0] - 2.0 * f[1] + f[2]) / h**2 - problem.exact("laplacian", x[1:2])[0]
    d = 2.0 * f[1] / h**2
    return float((abs(e0 + d) - abs(e0)) * h / h**2)




def stencil_sensitivity(b: float, h: float) -> dict[str, float]:
    """How a 1D five-point Brookshaw stencil moves the Laplacian and dissipation errors.

    Replaces the delta = 1 three-point weights by ``(1 - b)`` times them plus
    ``b`` times the spacing-``2h`` ones (consistent for any ``b``: the second
    moment stays 1, as for a kernel reaching ``i +- 2``) in both Eq. 8 and Eq. 9,
    with exact ghost values, and returns the relative change of each mean error.

    Parameters
    ----------
    b : float
        Weight of the ``i +- 2`` neighbours.
    h : float

    Returns
    -------
    dict
        ``"laplacian"``, ``"dissipation"``: ``||e(b)|| / ||e(0)|| - 1``.

    Examples
    --------
    >>> s = stencil_sensitivity(0.006, 0.0025)
    >>> bool(abs(s["laplacian"] - s["dissipation"]) < 0.005)
    True
    """
    problem = paper_problem(1)
    n = round(1.0 / h)
    x = ((np.arange(n) + 0.5) * h)[:, None]
    f, lam, phi = problem.f, problem.lam, problem.phi

    def errors(weight):
        lap = np.zeros(n)
        dis = np.zeros(n)
        for step, w in ((1, (1.0 - weight) / h**2), (2, weight / (4.0 * h**2))):
            for sign in (-1.0, 1.0):
                xj = x + sign * step * h
                lap += w * (f(xj) - f(x))
                dis += w * 0.5 * (lam(x) + lam(xj)) * (phi(xj) - phi(x))
        return (np.abs(lap - problem.exact("laplacian", x)).mean(),
                np.abs(dis - problem.exact("dissipation", x)).mean())

    base, moved = errors(0.0), errors(float(b))
    return {"laplacian": moved[0] / base[0] - 1.0, "dissipation": moved[1] / base[1] - 1.0}
