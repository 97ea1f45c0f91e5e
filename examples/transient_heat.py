"""Transient heat with a temperature-dependent conductivity, ``lambda = lambda0 (1 + beta T)``.

``rho_c dT/dt = div(lambda(T) grad T) + q`` in cylindrical r-z coordinates on
``[0, 1] x [0, 0.5]``, integrated by :func:`sparse_meshfree.integrate`: implicit
steps whose Newton iterations refill the dissipation matrix of Eq. 9 in place
(``dissipation(lam, out=D)``) and add the Jacobian term
``d(D(lam) T)/d lam diag(lambda'(T))`` (``Operators.dissipation_jacobian``),
one AMG hierarchy kept across iterations and steps. Two cases:

* **the axis case** (a manufactured solution): ``T = exp(-t) cos(a r) exp(z)``,
  ``a = 1.5 pi``, the source computed exactly, zero flux at the axis and the exact
  values on the other ghosts (they depend on t). Backward Euler, Crank-Nicolson
  and BDF2 with halved steps: their temporal error (against a run with the same
  particles and 8x smaller BDF2 steps, so that the spatial error, common to
  every run, drops out) falls at orders 1, 2 and 2; the error against the exact
  solution at the end is also printed.
* **a heated cylinder**: initially ``T = 0``, the surface ``r = 1`` held at
  ``T = 1`` from ``t = 0`` on (an odd mirror across the wall), insulated end faces
  (even mirrors at ``z = 0`` and ``z = 0.5``), a uniform source ``q0``, ``beta = 2``
  (the conductivity triples between the cold and the hot end). The solution does
  not depend on ``z``; it is checked against a fine 1D radial reference computed
  independently (finite volumes, 800 cells, ``scipy.integrate.solve_ivp`` BDF,
  tolerances 1e-10), and at ``t = 1`` against the Kirchhoff-transformed steady
  solution: with ``theta = T + beta T^2 / 2``, ``lambda0 Lap theta = -q0`` gives
  ``theta = theta(1) + q0 (1 - r^2) / (4 lambda0)``,
  ``T = (sqrt(1 + 2 beta theta) - 1) / beta``. Steps: adaptive BDF2 (rtol 1e-4).

``delta`` is where the 2D lattice moment of the Brookshaw sum is 1 (about 1.5217;
docs/solvers.md).

Run: ``python examples/transient_heat.py [cells per unit length, default 64]``
(writes ``sparse-meshfree-output/examples/transient_heat.png``).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from _common import exact_moment_delta, output_path
from scipy import sparse
from scipy.integrate import solve_ivp

import sparse_meshfree as sm
from sparse_meshfree.solvers import BoundaryConditions, Coefficient, HeatSystem

UPPER = (1.0, 0.5)
A = 1.5 * np.pi

#: lambda = LAMBDA0 (1 + BETA T): the axis case, and the heated cylinder
AXIS = {"lambda0": 1.0, "beta": 0.5}
CYLINDER = {"lambda0": 1.0, "beta": 2.0, "q0": 4.0, "surface": 1.0, "end": 1.0}
#: times at which the heated cylinder is compared with the radial reference
TIMES = (0.01, 0.03, 0.1, 0.2, 1.0)
SCHEMES = ("backward_euler", "crank_nicolson", "bdf2")


def conductivity(lambda0: float, beta: float) -> Coefficient:
    """``lambda0 (1 + beta T)`` with its derivative ``lambda0 beta`` (used by Newton)."""
    return Coefficient(lambda u, x, t: lambda0 * (1.0 + beta * u),
                       lambda u, x, t: np.full_like(u, lambda0 * beta), uses_t=False,
                       uses_x=False)


# -- the axis case ----------------------------------------------------------------------
def axis_exact(x, t):
    """``T = exp(-t) cos(a r) exp(z)`` at the ``(P, 2)`` points ``x``."""
    return np.exp(-t) * np.cos(A * x[:, 0]) * np.exp(x[:, 1])


def axis_source(x, t):
    """``q = T_t - lambda Lap T - lambda' |grad T|^2`` for ``lambda = lambda0 (1 + beta T)``."""
    r, z = x[:, 0], x[:, 1]
    temp = axis_exact(x, t)
    t_r = -A * np.exp(-t) * np.sin(A * r) * np.exp(z)
    t_r_over_r = -A**2 * np.exp(-t) * np.sinc(A * r / np.pi) * np.exp(z)  # regular at r = 0
    lap = -A**2 * temp + t_r_over_r + temp
    lam0, beta = AXIS["lambda0"], AXIS["beta"]
    return -temp - lam0 * (1 + beta * temp) * lap - lam0 * beta * (t_r**2 + temp**2)


def axis_system(n: int) -> HeatSystem:
    """The axis case on the lattice with ``n`` cells per unit length."""
    p = sm.lattice([0.0, 0.0], UPPER, 1.0 / n, ghost_layers=4, coords="cylindrical")
    ops = sm.Operators.from_particles(p, delta=exact_moment_delta(2, (1.5, 1.6)))

    def boundary(t):
        return BoundaryConditions(p).symmetry_axis().dirichlet(lambda x: axis_exact(x, t))

    source = Coefficient(lambda u, x, t: axis_source(x, t), uses_u=False)
    return HeatSystem(ops, boundary, conductivity(**AXIS), heat_source=source)


def temporal_study(n: int, steps=(16, 32, 64), end: float = 0.5) -> dict:
    """Each scheme at the step counts ``steps``: temporal and total error at ``end``."""
    system = axis_system(n)
    x = system.points
    reference = sm.integrate(system, lambda p: axis_exact(p, 0.0), end=end,
                             steps=8 * steps[-1], scheme="bdf2").u
    exact = axis_exact(x, end)
    out = {"h": 1.0 / n, "unknowns": len(x), "steps": list(steps), "end": end,
           "spatial_error": float(np.abs(reference - exact).mean())}
    for scheme in SCHEMES:
        rows = []
        for k in steps:
            system = axis_system(n)
            t0 = time.perf_counter()
            res = sm.integrate(system, lambda p: axis_exact(p, 0.0), end=end, steps=k,
                               scheme=scheme)
            rep = res.report
            rows.append({"dt": end / k, "temporal_error": float(np.abs(res.u - reference).mean()),
                         "error": float(np.abs(res.u - exact).mean()),
                         "newton": int(rep.nonlinear_iterations),
                         "setups": rep.solver["setups"], "reuses": rep.solver["reuses"],
                         "seconds": time.perf_counter() - t0})
        dts = [r["dt"] for r in rows]
        errs = [r["temporal_error"] for r in rows]
        out[scheme] = {"rows": rows, "order": float(np.polyfit(np.log(dts), np.log(errs), 1)[0]),
                       "pairwise": (np.diff(np.log(errs)) / np.diff(np.log(dts))).tolist()}
    return out


# -- the heated cylinder ------------------------------------------------------------------
def kirchhoff_steady(r) -> np.ndarray:
    """The steady solution by the Kirchhoff transform (see the module docstring)."""
    c = CYLINDER
    ts, beta, lam0 = c["surface"], c["beta"], c["lambda0"]
    theta = ts + 0.5 * beta * ts**2 + c["q0"] * (1.0 - np.asarray(r) ** 2) / (4.0 * lam0)
    return (np.sqrt(1.0 + 2.0 * beta * theta) - 1.0) / beta


def radial_reference(times, cells: int = 800) -> tuple[np.ndarray, np.ndarray]:
    """``T(r, t)`` of the 1D problem by finite volumes (independent of the library).

    Returns
    -------
    r : (cells,) float array
        Cell centres.
    values : (len(times), cells) float array
    """
    c = CYLINDER
    lam0, beta, q0, ts = c["lambda0"], c["beta"], c["q0"], c["surface"]
    dr = 1.0 / cells
    r = (np.arange(cells) + 0.5) * dr
    faces = np.arange(1, cells + 1) * dr  # outer face of each cell

    def lam(v):
        return lam0 * (1.0 + beta * v)

    def rhs(_t, v):
        flux = np.empty(cells + 1)  # r lambda dT/dr at faces 0 (axis) ... cells (surface)
        flux[0] = 0.0
        flux[1:-1] = faces[:-1] * lam(0.5 * (v[1:] + v[:-1])) * (v[1:] - v[:-1]) / dr
        flux[-1] = faces[-1] * lam(0.5 * (v[-1] + ts)) * (ts - v[-1]) / (0.5 * dr)
        return (flux[1:] - flux[:-1]) / (r * dr) + q0

    pattern = sparse.diags_array([1.0, 1.0, 1.0], offsets=[-1, 0, 1], shape=(cells, cells))
    sol = solve_ivp(rhs, (0.0, max(times)), np.zeros(cells), method="BDF", t_eval=times,
                    rtol=1e-10, atol=1e-12, jac_sparsity=pattern)
    return r, sol.y.T


def cylinder(n: int, rtol: float = 1e-4) -> dict:
    """The heated cylinder on the r-z lattice with ``n`` cells per unit length."""
    c = CYLINDER
    p = sm.lattice([0.0, 0.0], UPPER, 1.0 / n, ghost_layers=4, coords="cylindrical")
    ops = sm.Operators.from_particles(p, delta=exact_moment_delta(2, (1.5, 1.6)))
    bc = (BoundaryConditions(p).symmetry_axis().neumann(1, 0.0).neumann(1, UPPER[1])
          .dirichlet_wall(0, 1.0, c["surface"]))
    system = HeatSystem(ops, bc, conductivity(c["lambda0"], c["beta"]), heat_source=c["q0"])
    x = system.points
    kept = {}

    def keep(t, u):
        for s in TIMES:
            if s not in kept and t >= s - 1e-12:
                kept[s] = (t, u.copy())

    t0 = time.perf_counter()
    res = sm.integrate(system, 0.0, end=c["end"], scheme="bdf2", adaptive=True, rtol=rtol,
                       atol=1e-6, dt0=1e-4, callback=keep)
    seconds = time.perf_counter() - t0
    # the adaptive steps do not land on TIMES: interpolate the reference at the step times
    step_times = [kept[s][0] for s in TIMES]
    r_ref, ref = radial_reference(step_times)
    rows = []
    for s, values in zip(TIMES, ref, strict=True):
        u = kept[s][1]
        want = np.interp(x[:, 0], r_ref, values)
        rows.append({"t": kept[s][0], "max_difference": float(np.abs(u - want).max()),
                     "mean_difference": float(np.abs(u - want).mean()),
                     "z_spread": float(_z_spread(x, u))})
    steady = float(np.abs(res.u - kirchhoff_steady(x[:, 0])).max())
    rep = res.report
    return {"h": 1.0 / n, "unknowns": len(x), "rows": rows, "steady_error": steady,
            "steps": rep.steps, "rejected": rep.rejected,
            "step_sizes": (float(rep.step_sizes.min()), float(rep.step_sizes.max())),
            "newton": rep.nonlinear_iterations, "solver": rep.solver, "refills": rep.refills,
            "seconds": seconds, "profiles": {s: kept[s][1] for s in TIMES},
            "points": x, "reference": (r_ref, ref)}


def _z_spread(x, u) -> float:
    """Largest spread of ``u`` over ``z`` at one radius (0 for a z-independent field)."""
    r = np.round(x[:, 0], 12)
    spread = 0.0
    for value in np.unique(r):
        v = u[r == value]
        spread = max(spread, float(v.max() - v.min()))
    return spread


def main(size: int = 64, verbose: bool = True) -> dict:
    """Both cases with ``size`` cells per unit length (the axis case at ``size / 2``).

    Returns
    -------
    dict
        ``{"axis": temporal_study(...), "cylinder": cylinder(...)}``.
    """
    out = {"axis": temporal_study(max(size // 2, 8)), "cylinder": cylinder(size)}
    if verbose:
        _print(out)
    return out


def _print(out) -> None:
    ax = out["axis"]
    print(f"axis case (r-z, lambda = 1 + T/2), h = {ax['h']:.4g}, {ax['unknowns']} unknowns, "
          f"t = {ax['end']}; spatial error (fine-dt run vs exact) {ax['spatial_error']:.3e}")
    print(f"{'scheme':>15} {'dt':>9} {'temporal err':>13} {'error':>10} {'Newton':>7} "
          f"{'set-ups':>7} {'reuses':>6} {'seconds':>8}")
    for scheme in SCHEMES:
        for row in ax[scheme]["rows"]:
            print(f"{scheme:>15} {row['dt']:9.5f} {row['temporal_error']:13.3e} "
                  f"{row['error']:10.3e} {row['newton']:7d} {row['setups']:7d} "
                  f"{row['reuses']:6d} {row['seconds']:8.2f}")
        print(f"{'':>15} temporal order {ax[scheme]['order']:.3f} (pairwise "
              f"{', '.join(f'{v:.3f}' for v in ax[scheme]['pairwise'])})")
    cy = out["cylinder"]
    print(f"\nheated cylinder (lambda = 1 + 2T, q0 = 4), h = {cy['h']:.4g}, {cy['unknowns']} "
          f"unknowns; adaptive BDF2: {cy['steps']} steps ({cy['rejected']} rejected), dt "
          f"{cy['step_sizes'][0]:.2e} .. {cy['step_sizes'][1]:.2e}, {cy['newton']} Newton "
          f"iterations, {cy['solver']['setups']} AMG set-ups / {cy['solver']['reuses']} "
          f"reuses, {cy['seconds']:.1f} s")
    print(f"{'t':>8} {'max |T - T_ref|':>16} {'mean':>10} {'spread over z':>14}")
    for row in cy["rows"]:
        print(f"{row['t']:8.4f} {row['max_difference']:16.3e} {row['mean_difference']:10.3e} "
              f"{row['z_spread']:14.2e}")
    print(f"t = 1 against the Kirchhoff steady solution: max error {cy['steady_error']:.3e}")


def plot(out, path: str) -> None:
    """Profiles over time against the reference, and the error against the step size."""
    from sparse_meshfree.plotting import figure, save

    path = output_path(path)
    fig = figure(12.5, 4.3)
    ax1, ax2 = fig.subplots(1, 2)
    cy = out["cylinder"]
    x = cy["points"]
    mid = np.isclose(x[:, 1], x[np.argmin(np.abs(x[:, 1] - 0.25)), 1])
    order = np.argsort(x[mid, 0])
    r_ref, ref = cy["reference"]
    from matplotlib import colormaps

    colours = colormaps["viridis"](np.linspace(0.85, 0.0, len(TIMES)))
    for s, values, colour in zip(TIMES, ref, colours, strict=True):
        ax1.plot(r_ref, values, "-", color=colour, lw=1.0)
        ax1.plot(x[mid, 0][order], cy["profiles"][s][mid][order], "o", ms=3, color=colour,
                 label=f"r-z particles, t = {s:g}")
    ax1.plot([], [], "-", color="0.4", lw=1.0, label="1D radial reference")
    ax1.plot(r_ref, kirchhoff_steady(r_ref), "k--", lw=1.0, label="steady (Kirchhoff)")
    ax1.set(xlabel="r", ylabel="T (at z = 0.25)", ylim=(0, None),
            title="heated cylinder: r-z particles (dots), 1D reference (lines)")
    ax1.legend(fontsize=8, loc="lower right")
    ax = out["axis"]
    for scheme, marker in zip(SCHEMES, "os^", strict=True):
        dts = [r["dt"] for r in ax[scheme]["rows"]]
        errs = [r["temporal_error"] for r in ax[scheme]["rows"]]
        ax2.loglog(dts, errs, marker + "-", label=f"{scheme} (order {ax[scheme]['order']:.2f})")
    dts = np.array([r["dt"] for r in ax["bdf2"]["rows"]])
    for scheme, power, style in (("backward_euler", 1, ":"), ("bdf2", 2, "--")):
        first = ax[scheme]["rows"][0]["temporal_error"]
        ax2.loglog(dts, 0.4 * first * (dts / dts[0]) ** power, style, color="0.4", lw=1,
                   label=f"slope {power}")
    ax2.axhline(ax["spatial_error"], color="k", lw=0.6)
    ax2.annotate("spatial error at this h", (dts[-1], ax["spatial_error"]), fontsize=8,
                 xytext=(0, 4), textcoords="offset points")
    ax2.set(xlabel="time step dt", ylabel=f"mean |T_dt - T_ref| at t = {ax['end']:g}",
            title="axis case: temporal error (same particles)")
    ax2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax2.grid(True, which="both", alpha=0.3)
    fig.suptitle("Transient heat, lambda = lambda0 (1 + beta T), cylindrical r-z (Newton, "
                 "refills in place)")
    save(fig, path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    results = main(int(sys.argv[1]) if len(sys.argv) > 1 else 64)
    plot(results, "transient_heat.png")
