"""Slow reference of ``correction=p >= 2``, written from the documented formulas, not the code.

Per target, explicit loops: the neighbourhood and kernel of ``_reference``, the monomials
``((x_j - x_i) / l)^alpha`` enumerated with itertools, and every estimate as a weighted
least-squares fit solved by ``numpy.linalg.lstsq`` on the square-root-weighted design
matrix (the library solves the normal equations by Cholesky):

* interpolation: the constant coefficient of the ``b_j W_ij``-weighted fit of ``f_j`` by
  the monomials of degree ``<= p`` (RKPM of degree p);
* gradient: the linear coefficients (over ``l``) of the fit of ``f_j - f_i`` (``j != i``)
  by the monomials of degree ``1..p``; curl from it; divergence the sum of the component
  gradients plus ``k V_1i / xi_1i`` (``(1 + k) dV_1/dxi_1`` on the axis);
* Laplacian: from the fit of degree ``q_L``, ``2 sum_c a_cc / l^2`` plus
  ``(k / xi_1i) a_1 / l`` (``2 (1 + k) a_11 / l^2`` for the radial square on the axis,
  where the fit takes the monomials even in ``xi_1`` only);
* dissipation: ``[lam L phi + L(lam phi) - phi L lam] / 2``.

The degree fallback follows the documented rule: the normal matrix of a fit (scaled
monomials, weights ``b_j W_ij``) whose ``max(ev_max, 1) / ev_min`` exceeds
``max_condition`` is retried one degree lower; below 1 (values, gradients) or 2
(Laplacian) the row is the paper's Shepard row (``_reference.evaluate``).
"""

from __future__ import annotations

import itertools

import numpy as np
from _reference import KERNELS, METRIC_EXPONENT, _neighbourhood, consistent_div_curl, evaluate


def _exponents(d, q, lowest, even_first=False):
    """Monomial exponents of degrees ``lowest .. q``; ``even_first``: only those even in the
    first coordinate (the Laplacian on the axis of a radial system)."""
    out = [e for e in itertools.product(range(q + 1), repeat=d) if lowest <= sum(e) <= q
           and not (even_first and e[0] % 2)]
    return sorted(out, key=lambda e: (sum(e), [-x for x in e]))


def _usable(design, w, max_condition):
    normal = (design * w[:, None]).T @ design
    ev = np.linalg.eigvalsh(normal)
    return ev[0] > 0 and max(ev[-1], 1.0) / ev[0] <= max_condition


def evaluate_high_order(points, volumes, h, delta, coords, kernel, targets, f, V, lam, phi,
                        order, laplacian_degree, max_condition=1e6):
    """All six ``correction=order`` estimates at every target, with explicit loops.

    Returns a dict like ``_reference.evaluate``, and ``degrees``: ``(M, 3)`` the degree
    each row's interpolation, gradient and Laplacian reached.
    """
    keys = ("interpolation", "gradient", "curl", "divergence", "laplacian", "dissipation",
            "degrees")
    out = {key: [] for key in keys}
    for i in targets:
        row = _target(points, volumes, h, delta, coords, kernel, i, f, V, lam, phi, order,
                      laplacian_degree, max_condition)
        for key, value in zip(keys, row, strict=True):
            out[key].append(value)
    return {key: np.array(v) for key, v in out.items()}


def _target(points, volumes, h, delta, coords, kernel, i, f, V, lam, phi, order,
            laplacian_degree, max_condition):
    """The six estimates at target ``i`` and the three degrees reached."""
    sigma, radius, shape = KERNELS[kernel]
    d = points.shape[1]
    l = delta * h
    k = METRIC_EXPONENT[coords]
    nb = _neighbourhood(points, volumes, i, l, radius, shape, sigma)
    js = np.array([j for j, _, _, _ in nb])
    dvs = np.array([dv for _, dv, _, _ in nb]) / l
    w = np.array([volumes[j] * W for j, _, W, _ in nb])
    others = np.array([float(dv @ dv) > 0 for _, dv, _, _ in nb])

    def design(exps, rows):
        return np.array([[np.prod(dv ** np.array(e)) for e in exps] for dv in dvs[rows]])

    ri = points[i, 0]
    axis = k > 0 and ri <= 1e-6 * l

    def fit(values, q, lowest, rows, centred, even=False):
        exps = _exponents(d, q, lowest, even)
        a = design(exps, rows)
        y = values[js[rows]] - (values[i] if centred else 0.0)
        sw = np.sqrt(w[rows])
        return dict(zip(exps, np.linalg.lstsq(a * sw[:, None], y * sw, rcond=None)[0],
                        strict=True))

    def reached(q, lowest, stop, rows, even=False):
        while q >= stop and not _usable(design(_exponents(d, q, lowest, even), rows),
                                        w[rows], max_condition):
            q -= 1
        return q if q >= stop else 0

    everyone = np.ones(len(nb), dtype=bool)
    qv = reached(order, 0, 1, everyone)
    qg = reached(order, 1, 1, others)
    # on the axis the Laplacian of a field regular there (even in r) is fitted in the
    # monomials even in r
    ql = reached(laplacian_degree, 1, 2, others, axis)
    shepard = evaluate(points, volumes, h, delta, coords, kernel, 0, [i], f, V, lam, phi) \
        if min(qv, qg, ql) == 0 else None
    unit = [tuple(int(a == b) for b in range(d)) for a in range(d)]

    def grad_of(values):
        c = fit(values, qg, 1, others, True)
        return np.array([c[unit[a]] / l for a in range(d)])

    def lap_of(values):
        c = fit(values, ql, 1, others, True, axis)
        total = 0.0
        for a in range(d):
            square = tuple(2 * int(a == b) for b in range(d))
            total += (2.0 + 2.0 * k if (axis and a == 0) else 2.0) * c[square] / l**2
        if k > 0 and not axis:
            total += k / ri * c[unit[0]] / l
        return total

    if qv:
        interp = fit(f, qv, 0, everyone, False)[(0,) * d]
    else:
        interp = float(shepard["interpolation"][0])
    if qg:
        g = grad_of(f)
        grads = [grad_of(V[:, a]) for a in range(d)]  # grads[a][b] = d V_a / d x_b
        div, curl = consistent_div_curl(grads, V[i, 0], k, axis, ri)
    else:
        g, div = shepard["gradient"][0], float(shepard["divergence"][0])
        curl = shepard["curl"][0] if d > 1 else None
    if ql:
        lap = lap_of(f)
        diss = 0.5 * (lam[i] * lap_of(phi) + lap_of(lam * phi) - phi[i] * lap_of(lam))
    else:
        lap, diss = float(shepard["laplacian"][0]), float(shepard["dissipation"][0])
    return interp, g, curl, div, lap, diss, (qv, qg, ql)
