"""Slow, pair-by-pair evaluation of Eqs. 4-9, written independently of the library.

Everything here is a direct transcription of the paper's formulas (with the
reconstructed Eq. 11 of the reproduction notes): explicit loops over targets
and neighbours, piecewise kernels written out from their textbook forms, no
vectorisation tricks. It is the yardstick the assembled matrices are checked
against.
"""

from __future__ import annotations

import math

import numpy as np


# -- kernels: (sigma_d per dim, support in units of l, w(q), dw/dq(q)) ---------
def _cubic(q):
    if q < 1.0:
        return 1.0 - 1.5 * q**2 + 0.75 * q**3, -3.0 * q + 2.25 * q**2
    if q < 2.0:
        return 0.25 * (2.0 - q) ** 3, -0.75 * (2.0 - q) ** 2
    return 0.0, 0.0


def _quintic(q):
    w = dw = 0.0
    for c, s in ((1.0, 3.0), (-6.0, 2.0), (15.0, 1.0)):
        if q < s:
            w += c * (s - q) ** 5
            dw += -5.0 * c * (s - q) ** 4
    return w, dw


def _wendland(q):
    if q >= 2.0:
        return 0.0, 0.0
    t = 1.0 - q / 2.0
    return t**4 * (2.0 * q + 1.0), -5.0 * q * t**3


KERNELS = {
    "cubic_spline": ({1: 2 / 3, 2: 10 / (7 * math.pi), 3: 1 / math.pi}, 2.0, _cubic),
    "quintic_spline": ({1: 1 / 120, 2: 7 / (478 * math.pi), 3: 1 / (120 * math.pi)}, 3.0,
                       _quintic),
    "wendland_c2": ({1: 0.75, 2: 7 / (4 * math.pi), 3: 21 / (16 * math.pi)}, 2.0, _wendland),
}

METRIC_EXPONENT = {"cartesian": 0, "cylindrical": 1, "spherical": 2}


def _cross3(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def evaluate(points, volumes, h, delta, coords, kernel, correction, targets, f, V, lam, phi):
    """All six estimates at every target, pair by pair.

    Returns a dict with keys interpolation (M,), gradient (M, d), curl (M, c),
    divergence (M,), laplacian (M,), dissipation (M,).
    """
    sigma, radius, shape = KERNELS[kernel]
    n, d = points.shape
    l = delta * h
    R = radius * l
    k = METRIC_EXPONENT[coords]
    out = {key: [] for key in ("interpolation", "gradient", "curl", "divergence", "laplacian",
                               "dissipation")}
    for i in targets:
        xi = points[i]
        nb = []  # (j, r_vec, r, W, gradW)
        for j in range(n):
            rv = xi - points[j]
            r = math.sqrt(float(rv @ rv))
            if r >= R:
                continue
            w, dw = shape(r / l)
            W = sigma[d] / l**d * w
            dWdr = sigma[d] / l ** (d + 1) * dw
            gW = dWdr * rv / r if r > 0 else np.zeros(d)
            nb.append((j, rv, r, W, gW))
        if correction == 0:
            S = sum(volumes[j] * W for j, _, _, W, _ in nb)
            gS = sum(volumes[j] * gW for j, _, _, _, gW in nb)
            corr = [(j, rv, r, W / S, gW / S - W * gS / S**2) for j, rv, r, W, gW in nb]
        else:
            corr = nb
        interp = sum(volumes[j] * f[j] * WR for j, _, _, WR, _ in corr)
        grad = sum(volumes[j] * f[j] * gWR for j, _, _, _, gWR in corr)
        # curl: pad to 3-vectors, formal cross product in (xi_1, xi_2, xi_3) order
        curl = np.zeros(3)
        div = lap = diss = 0.0
        ri = xi[0]
        for j, rv, r, _, gWR in corr:
            a3 = np.zeros(3)
            a3[:d] = V[i] - V[j]
            g3 = np.zeros(3)
            g3[:d] = gWR
            curl += volumes[j] * _cross3(a3, g3)
            # Eq. 11 Omega vectors (m = 2 divergence, m = 1 Laplacian/dissipation)
            omega2 = np.ones(d)
            omega2_self = np.ones(d)
            omega1 = 1.0
            if k > 0:
                if ri == 0.0:  # limit form on the axis
                    omega2[0] = omega2_self[0] = 1.0 + k
                    e1 = rv[0] ** 2 / r**2 if r > 0 else 0.0
                    omega1 = 1.0 + 0.5 * k * ((d + 2) * e1 - 1.0)
                else:
                    rho = abs(points[j][0]) / ri
                    omega2[0] = rho ** (0.5 * k * 2)
                    omega1 = rho ** (0.5 * k * 1)
            div += volumes[j] * float((omega2 * V[j] - omega2_self * V[i]) @ gWR)
            if r > 0:
                brook = omega1 * float(rv @ gWR) / r**2
                lap += 2.0 * volumes[j] * (f[i] - f[j]) * brook
                diss += volumes[j] * (lam[i] + lam[j]) * (phi[i] - phi[j]) * brook
        out["interpolation"].append(interp)
        out["gradient"].append(grad)
        out["curl"].append(curl[2:] if d == 2 else curl)
        out["divergence"].append(div)
        out["laplacian"].append(lap)
        out["dissipation"].append(diss)
    return {key: np.array(v) for key, v in out.items()}


# -- correction=1, pair by pair (an independent transcription of docs/corrections.md) ----------
def _neighbourhood(points, volumes, i, l, radius, shape, sigma):
    """(j, d_ij = x_j - x_i, W_ij, grad_i W_ij) of every particle in the support of i."""
    n, d = points.shape
    out = []
    for j in range(n):
        dv = points[j] - points[i]
        r = math.sqrt(float(dv @ dv))
        if r >= radius * l * (1.0 - 1e-12):
            continue
        w, dw = shape(r / l)
        W = sigma[d] / l**d * w
        gW = -(sigma[d] / l ** (d + 1) * dw) * dv / r if r > 0 else np.zeros(d)
        out.append((j, dv, W, gW))
    return out


def consistent_div_curl(grads, v1, k, axis, ri):
    """Divergence (the exact metric: ``+ k V_1i / xi_1i``, ``(1 + k) dV_1/dxi_1`` on the
    axis) and curl from the component gradients ``grads[a][b] = d V_a / d x_b``."""
    d = len(grads)
    div = sum(grads[a][a] for a in range(d))
    if k > 0:
        div += k * grads[0][0] if axis else k * v1 / ri
    curl = (np.array([grads[1][0] - grads[0][1]]) if d == 2 else
            np.array([grads[2][1] - grads[1][2], grads[0][2] - grads[2][0],
                      grads[1][0] - grads[0][1]]) if d == 3 else None)
    return div, curl


def evaluate_first_order(points, volumes, h, delta, coords, kernel, targets, f, V, lam, phi,
                         max_condition=1e8, laplacian="least_squares"):
    """All six correction=1 estimates at every target, with explicit loops.

    Interpolation: linear RKPM from its moment conditions. Gradient: Bonet-Lok,
    sum_j b_j (f_j - f_i) B_i^-1 grad W_ij. Divergence: the corrected gradient of
    each component plus k V_1i / xi_1i ((1 + k) on the axis). Laplacian
    "least_squares": the Laplacian (plus k/r times the radial slope) of the
    kappa-weighted least-squares quadratic fit of f_j - f_i, solved with lstsq;
    "renormalised": the Fatehi-Manzari form evaluated literally, with B^_i found by
    applying the scheme to each quadratic monomial. Dissipation:
    [lam L phi + L(lam phi) - phi L lam] / 2. Where the Laplacian's system is
    degenerate (max(s_max, 1) / s_min > max_condition) the Laplacian and
    dissipation are the correction=0 ones.
    """
    sigma, radius, shape = KERNELS[kernel]
    d = points.shape[1]
    l = delta * h
    k = METRIC_EXPONENT[coords]
    mono = [(a, b) for a in range(d) for b in range(a, d)]
    out = {key: [] for key in ("interpolation", "gradient", "curl", "divergence", "laplacian",
                               "dissipation")}
    for i in targets:
        nb = _neighbourhood(points, volumes, i, l, radius, shape, sigma)
        B = np.zeros((d, d))
        M = np.zeros((d + 1, d + 1))
        for j, dv, W, gW in nb:
            B += volumes[j] * np.outer(gW, dv)
            p = np.concatenate([[1.0], dv / l])
            M += volumes[j] * W * np.outer(p, p)
        Binv = np.linalg.inv(B)
        coef = np.linalg.solve(M, np.eye(d + 1)[0])

        def grad_of(values, nb=nb, Binv=Binv, i=i):
            return sum(volumes[j] * (values[j] - values[i]) * (Binv @ gW) for j, _, _, gW in nb)

        interp = sum(volumes[j] * f[j] * W * (np.concatenate([[1.0], dv / l]) @ coef)
                     for j, dv, W, _ in nb)
        grads = [grad_of(V[:, a]) for a in range(d)]  # grads[a][b] = d V_a / d x_b
        ri = points[i, 0]
        axis = k > 0 and ri <= 1e-6 * l
        div, curl = consistent_div_curl(grads, V[i, 0], k, axis, ri)
        m_vec = np.zeros(d)
        if k > 0 and not axis:
            m_vec[0] = k / ri
        # Phi_ij = 2 b_j d_ij (x) grad~W_ij / |d_ij|^2 for the pairs j != i
        phis = [(j, dv, 2.0 * volumes[j] * np.outer(dv, Binv @ gW) / float(dv @ dv))
                for j, dv, _, gW in nb if float(dv @ dv) > 0]

        def bracket(values, phis=phis, i=i, m_vec=m_vec):
            """sum_j Phi_ij [v_j - v_i - d_ij . G v_i] and m . G v_i for one field."""
            g = grad_of(values)
            return sum(P * (values[j] - values[i] - dv @ g) for j, dv, P in phis), m_vec @ g

        # B^ (symmetric) from exactness on the quadratic monomials centred at x_i
        rows, rhs = [], []
        for c, e in mono:
            q = (points[:, c] - points[i, c]) * (points[:, e] - points[i, e])
            T, mg = bracket(q)
            rows.append([T[a, b] if a == b else T[a, b] + T[b, a] for a, b in mono])
            target = 0.0 if c != e else (2.0 + 2.0 * k if (axis and c == 0) else 2.0)
            rhs.append(target - mg)
        # least squares: rows sqrt(kappa_j) [d_j, d_j,c d_j,e] for the pairs j != i
        kappa = np.array([2.0 * volumes[j] * l * l * float(dv @ gW) / float(dv @ dv)
                          for j, dv, _, gW in nb if float(dv @ dv) > 0])
        design = np.array([np.concatenate([dv, [dv[c] * dv[e] for c, e in mono]])
                           for j, dv, _, _ in nb if float(dv @ dv) > 0])
        others = [j for j, dv, _, _ in nb if float(dv @ dv) > 0]
        scaled = design / np.concatenate([np.full(d, l), np.full(len(mono), l * l)])
        normal = (scaled * kappa[:, None]).T @ scaled
        second_target = np.array([0.0 if c != e else (2.0 + 2.0 * k if (axis and c == 0) else 2.0)
                                  for c, e in mono])

        def lsq_lap(values, kappa=kappa, design=design, others=others, i=i,
                    second_target=second_target, m_vec=m_vec):
            w = np.sqrt(kappa)
            coef = np.linalg.lstsq(design * w[:, None], (values[others] - values[i]) * w,
                                   rcond=None)[0]
            return float(m_vec @ coef[:d] + second_target @ coef[d:])

        if laplacian == "least_squares":
            ev = np.linalg.eigvalsh(normal)
            degenerate = ev[0] <= 0 or max(ev[-1], 1.0) / ev[0] > max_condition
        else:
            sv = np.linalg.svd(np.array(rows), compute_uv=False)
            degenerate = sv[-1] <= 0 or max(sv[0], 1.0) / sv[-1] > max_condition
        if degenerate:
            # documented fallback: the paper's Eq. 8 row and so Eq. 9 (Shepard kernel)
            zero = evaluate(points, volumes, h, delta, coords, kernel, 0, [i], f, V, lam, phi)
            lap, diss = float(zero["laplacian"][0]), float(zero["dissipation"][0])
        else:
            if laplacian == "least_squares":
                lap_of = lsq_lap
            else:
                bhat_u = np.linalg.solve(np.array(rows), np.array(rhs))
                bhat = np.zeros((d, d))
                for (a, b), v in zip(mono, bhat_u, strict=True):
                    bhat[a, b] = bhat[b, a] = v

                def lap_of(values, bhat=bhat):
                    T, mg = bracket(values)
                    return float(np.sum(bhat * T)) + mg

            lap = lap_of(f)
            diss = 0.5 * (lam[i] * lap_of(phi) + lap_of(lam * phi) - phi[i] * lap_of(lam))
        out["interpolation"].append(interp)
        out["gradient"].append(grad_of(f))
        out["curl"].append(curl)
        out["divergence"].append(div)
        out["laplacian"].append(lap)
        out["dissipation"].append(diss)
    return {key: np.array(v) for key, v in out.items()}
