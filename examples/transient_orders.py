"""Orders of accuracy of the transient heat solver, and Newton against Picard.

Manufactured solutions of ``u_t = div(lambda(u, x, t) grad u) + q(u, x, t)`` in 2D
Cartesian and cylindrical r-z coordinates on ``[0, 1] x [0, 0.5]``, with
``lambda = 2 + u/2 + 3 x1/10 + x2/5 + 3 t/10`` (or smooth variants) and
``q = -u/2 + g(x, t)``, ``g`` derived with sympy from the exact ``u``; the
boundary values depend on time (Dirichlet values on the ghosts and, in Cartesian
coordinates, the Neumann flux ``du/dn(t)`` at ``x1 = 0``; the axis in r-z).

* **Temporal order, 2D Cartesian, against the exact solution**:
  ``u = 1 + exp(-t)/2 + (1 + t) x1/2 + 2 exp(-t) x2/5`` is linear in space, so the
  discrete operators are exact on it (full supports, lattice moment 1) and the error
  is the time-stepping error alone; 16 ... 128 steps to ``t = 1``.
* **Temporal order, r-z**: the same plus ``x1^2 / 2`` (regular at the axis); the
  spatial error is not zero there, but is the same for every step size, so the
  differences of solutions with halved steps give the temporal order (Richardson);
  32 ... 256 steps (with fewer, Crank-Nicolson's slowly damped stiff components
  still show).
* **Spatial order**: ``u = cos(3 pi x1 / 2) exp(x2) (1 + t)``, ``lambda = 1 + 3u/10
  + x1^2/5 + t/10``, BDF2 with 4 steps to ``t = 0.5`` (8 steps change the errors by
  less than 0.2 %), ``h = 1/16 ... 1/size``.
* **Newton and Picard** on one strongly nonlinear stage: ``lambda = exp(3u)``
  (1 to 20 over the domain), ``q = 20``, ``dt = 0.01``, 2D Cartesian, h = 1/32.

Run: ``python examples/transient_orders.py [finest cells per unit length, default 64]``
(needs sympy, a test dependency). ``tests/test_transient.py`` asserts these numbers.
"""

from __future__ import annotations

import functools
import itertools
import sys

import numpy as np
import sympy as sp
from _common import exact_moment_delta

import sparse_meshfree as sm
from sparse_meshfree.solvers import (
    BoundaryConditions,
    Coefficient,
    HeatSystem,
    ReusingSolver,
    integrate,
    solve_stage,
)

X1, X2, T, U = sp.symbols("x1 x2 t U")

#: lambda depends on u, x and t
LAM = 2 + U / 2 + 3 * X1 / 10 + X2 / 5 + 3 * T / 10
#: linear in space: the discrete operators are exact on it
LINEAR_IN_SPACE = 1 + sp.exp(-T) / 2 + (1 + T) * X1 / 2 + 2 * sp.exp(-T) * X2 / 5
SMOOTH = sp.cos(3 * sp.pi * X1 / 2) * sp.exp(X2) * (1 + T)
SMOOTH_LAM = 1 + 3 * U / 10 + X1**2 / 5 + T / 10
SCHEMES = {"backward_euler": 1, "crank_nicolson": 2, "bdf2": 2}


def delta2d() -> float:
    """Where the 2D lattice moment is 1 (docs/solvers.md)."""
    return exact_moment_delta(2, (1.5, 1.6))


def _vector(f, n):
    return np.broadcast_to(np.asarray(f, dtype=float), (n,)).copy()


class Manufactured:
    """``u(x1, x2, t)`` exact, ``lambda(U, x1, x2, t)``, source ``s u + g``, in 2D.

    Parameters
    ----------
    coords : {"cartesian", "cylindrical"}
    u, lam : sympy expressions
        In ``x1, x2, t`` (and ``U``, the solution, for ``lam``).
    s : float, optional
        The source's coefficient of ``u`` (so that ``dq/du`` enters Newton's matrix).
    """

    def __init__(self, coords, u, lam, s=-0.5):
        lam_x = lam.subs(U, u)
        flux = [lam_x * sp.diff(u, X1), lam_x * sp.diff(u, X2)]
        metric = X1 if coords == "cylindrical" else 1
        div = sp.diff(metric * flux[0], X1) / metric + sp.diff(flux[1], X2)
        g = sp.diff(u, T) - div - s * u
        fn = functools.partial(sp.lambdify, (X1, X2, T), modules="numpy")
        self.coords, self.s = coords, s
        self._u, self._g, self._du = fn(u), fn(g), fn(sp.diff(u, X1))
        self._lam = sp.lambdify((U, X1, X2, T), lam, "numpy")
        self._dlam = sp.lambdify((U, X1, X2, T), sp.diff(lam, U), "numpy")

    def exact(self, x, t):
        """``u`` at the ``(P, 2)`` points ``x`` and time ``t``."""
        return _vector(self._u(x[:, 0], x[:, 1], t), len(x))

    def conductivity(self) -> Coefficient:
        """``lambda(u, x, t)`` and its exact ``d lambda / du``."""
        return Coefficient(lambda u, x, t: _vector(self._lam(u, x[:, 0], x[:, 1], t), len(x)),
                           lambda u, x, t: _vector(self._dlam(u, x[:, 0], x[:, 1], t), len(x)))

    def source(self) -> Coefficient:
        """``q = s u + g(x, t)``."""
        return Coefficient(
            lambda u, x, t: self.s * u + _vector(self._g(x[:, 0], x[:, 1], t), len(x)),
            lambda u, x, t: np.full(len(x), self.s))

    def system(self, h) -> HeatSystem:
        """Cartesian: Neumann flux(t) at x = 0; r-z: the axis. Dirichlet(t) ghosts elsewhere."""
        p = sm.lattice([0.0, 0.0], [1.0, 0.5], h, ghost_layers=4, coords=self.coords)

        def boundary(t):
            bc = BoundaryConditions(p)
            if self.coords == "cylindrical":
                bc.symmetry_axis()
            else:  # outward normal derivative at x = 0 is -du/dx
                bc.neumann(0, 0.0, flux=lambda x: -_vector(self._du(x[:, 0], x[:, 1], t),
                                                             len(x)))
            return bc.dirichlet(lambda x: self.exact(x, t))

        ops = sm.Operators.from_particles(p, delta=delta2d())
        return HeatSystem(ops, boundary, self.conductivity(), heat_source=self.source())

    def run(self, h, steps, scheme, end, **options):
        """``(mean |u - u_exact| at end, TransientResult)``."""
        system = self.system(h)
        res = integrate(system, lambda x: self.exact(x, 0.0), end=end, steps=steps,
                        scheme=scheme, **options)
        return float(np.abs(res.u - self.exact(system.points, end)).mean()), res


def slope(x, y) -> float:
    """Least-squares slope of ``log y`` against ``log x``."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def temporal_cartesian(scheme, steps=(16, 32, 64, 128)) -> dict:
    """Errors against the exact solution (spatially exact case) and the observed order."""
    mms = Manufactured("cartesian", LINEAR_IN_SPACE, LAM)
    errors = [mms.run(1 / 8, n, scheme, 1.0)[0] for n in steps]
    return {"steps": list(steps), "errors": errors, "order": -slope(steps, errors)}


def temporal_rz(scheme, steps=(32, 64, 128, 256)) -> dict:
    """Differences of solutions with halved steps (r-z) and the observed order.

    SuperLU solves the 32 unknowns (cheaper than AMG at this size; the order is the
    time-stepping's).
    """
    mms = Manufactured("cylindrical", LINEAR_IN_SPACE + X1**2 / 2, LAM)
    runs = [mms.run(1 / 8, n, scheme, 1.0, method="direct") for n in steps]
    diffs = [float(np.abs(a[1].u - b[1].u).mean()) for a, b in itertools.pairwise(runs)]
    return {"steps": list(steps), "differences": diffs, "error": runs[-1][0],
            "order": -slope(steps[:-1], diffs)}


def spatial(coords, size: int = 64) -> dict:
    """Errors at ``h = 1/16 ... 1/size`` with BDF2, 4 steps to 0.5, and the order."""
    mms = Manufactured(coords, SMOOTH, SMOOTH_LAM)
    hs = [1 / n for n in (16, 32, 64, 128, 256) if n <= size]
    errors = [mms.run(h, 4, "bdf2", 0.5)[0] for h in hs]
    return {"h": hs, "errors": errors, "order": slope(hs, errors),
            "pairwise": (np.diff(np.log(errors)) / np.diff(np.log(hs))).tolist()}


def strongly_nonlinear(method: str, solver: str = "auto"):
    """One implicit stage with ``lambda = exp(3u)``: ``(state, NonlinearReport)``."""
    p = sm.lattice([0.0, 0.0], [1.0, 0.5], 1 / 32, ghost_layers=4)
    ops = sm.Operators.from_particles(p, delta=delta2d())
    bc = BoundaryConditions(p).neumann(0, 0.0).dirichlet(lambda x: x[:, 0] ** 2)
    lam = Coefficient(lambda u, x, t: np.exp(3 * u), lambda u, x, t: 3 * np.exp(3 * u),
                      uses_t=False)
    system = HeatSystem(ops, bc, lam, heat_source=20.0)
    u0 = system.points[:, 0] ** 2
    dt = 0.01
    return solve_stage(system, dt, 1 / dt, 1.0, u0 / dt, u0, method=method, tol=1e-10,
                       max_iterations=40, solver=ReusingSolver(solver))


def log_ratios(residuals, floor: float = 1e-9) -> np.ndarray:
    """``log r_{k+1} / log r_k`` where ``r_k < 0.5`` and ``r_{k+1}`` is above ``floor``."""
    r = np.asarray(residuals)
    k = np.flatnonzero((r[:-1] < 0.5) & (r[1:] > floor))
    return np.log(r[k + 1]) / np.log(r[k])


def main(size: int = 64, verbose: bool = True) -> dict:
    """Every study; the spatial ones down to ``h = 1/size``."""
    out = {"cartesian": {s: temporal_cartesian(s) for s in SCHEMES},
           "rz": {s: temporal_rz(s) for s in SCHEMES},
           "spatial": {c: spatial(c, size) for c in ("cartesian", "cylindrical")},
           "newton": {}}
    for solver in ("auto", "direct"):
        for method in ("newton", "picard"):
            state, rep = strongly_nonlinear(method, solver)
            out["newton"][method, solver] = {"residuals": rep.residuals.tolist(),
                                             "iterations": rep.iterations, "u": state.u,
                                             "ratios": log_ratios(rep.residuals).tolist()}
    if verbose:
        _print(out)
    return out


def _print(out) -> None:
    for key, title, col in (("cartesian", "2D Cartesian, error against the exact solution",
                             "errors"),
                            ("rz", "r-z, differences of solutions with halved steps",
                             "differences")):
        print(f"\ntemporal order, {title}:")
        for scheme, res in out[key].items():
            print(f"  {scheme:>15}: steps {res['steps']}, {col} "
                  f"{', '.join(f'{e:.3e}' for e in res[col])}: order {res['order']:.3f}")
    print("\nspatial order (BDF2, 4 steps to t = 0.5):")
    for coords, res in out["spatial"].items():
        print(f"  {coords:>12}: h {', '.join(f'1/{round(1 / h)}' for h in res['h'])}, errors "
              f"{', '.join(f'{e:.3e}' for e in res['errors'])}: order {res['order']:.3f} "
              f"(pairwise {', '.join(f'{v:.3f}' for v in res['pairwise'])})")
    print("\none stage with lambda = exp(3u), residual ||G|| / scale per iteration:")
    newton = out["newton"]
    for (method, solver), res in newton.items():
        print(f"  {method:>7} ({solver:>6}): {res['iterations']:2d} iterations: "
              f"{', '.join(f'{r:.1e}' for r in res['residuals'])}")
        if method == "newton":
            print(f"  {'':>16} log r_k+1 / log r_k: {', '.join(f'{v:.2f}' for v in res['ratios'])}")
    diff = max(np.abs(newton["newton", s]["u"] - newton["picard", s]["u"]).max()
               for s in ("auto", "direct"))
    print(f"  Newton and Picard solutions differ by at most {diff:.1e}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 64)
