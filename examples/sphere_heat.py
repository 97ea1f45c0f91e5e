"""3D transient heat in a sphere read from an STL file, cooled through a Robin condition.

The example writes an icosphere (1280 triangles) as ``sphere.stl``, reads it back with
:func:`~sparse_meshfree.geometry.from_mesh` (as any CAD export would be read), fills it
(:func:`~sparse_meshfree.fill`: boundary particles on the triangles with their normals)
and integrates ``u_t = Lap u + q`` with the convective (Robin) condition
``2 u + du/dn = g`` on the surface, no ghosts: the boundary particles are unknowns whose
rows are the Robin rows (``BoundaryConditions.robin``), algebraic in time.

``u = exp(-t) (sin(1.1 x + 0.3) cos(0.9 y) + 0.4 z^2 x)`` is manufactured (``q`` and
``g`` from it, ``g`` with the particles' normals), so the error at the end is known:
BDF2 with 10 and 20 steps shows the time order, against the exact solution and against a
run with 8x smaller steps (the spatial error drops out). ``correction=3`` at delta 1.75.

Writes ``sparse-meshfree-output/examples/sphere.stl``, ``sphere_heat.xdmf`` (the solution
and its error at every step, with the normals: ParaView opens it) and ``sphere_heat.png``.

Run: ``python examples/sphere_heat.py [1 / h, default 12]``
"""

from __future__ import annotations

import os
import sys

import numpy as np
from _common import OUTPUT

import sparse_meshfree as sm
from sparse_meshfree.bench.mesh_poisson import exact as u0
from sparse_meshfree.bench.mesh_poisson import source as f0
from sparse_meshfree.geometry import from_mesh, icosphere
from sparse_meshfree.plotting import figure, save
from sparse_meshfree.solvers import BoundaryConditions, HeatSystem

#: Robin coefficients of ``alpha u + beta du/dn = g`` (a heat-transfer coefficient 2).
ALPHA, BETA = 2.0, 1.0
END = 0.5


def grad_u0(x):
    """``grad u_0`` at ``(G, 3)`` points, ``(G, 3)``."""
    a, c = 1.1 * x[:, 0] + 0.3, 0.9 * x[:, 1]
    return np.stack([1.1 * np.cos(a) * np.cos(c) + 0.4 * x[:, 2] ** 2,
                     -0.9 * np.sin(a) * np.sin(c), 0.8 * x[:, 2] * x[:, 0]], axis=1)


def exact(x, t):
    """``u(x, t) = exp(-t) u_0(x)``."""
    return np.exp(-t) * u0(x)


def system(p):
    """The heat system on the fill ``p``: Robin rows on its boundary particles.

    Returns
    -------
    HeatSystem
    ColumnMap
        The boundary rows at ``t = 0`` (``unknowns``: which particles are unknowns).
    """
    surface = p.boundary
    flux0 = np.sum(grad_u0(p.points) * p.normals, axis=1)

    def rules(t):
        g = np.exp(-t) * (ALPHA * u0(p.points) + BETA * flux0)
        return BoundaryConditions(p).robin(ALPHA, BETA, g, where=surface)

    ops = sm.Operators.from_particles(p, delta=1.75, correction=3,
                                      targets=rules(0.0).operator_targets)
    first = rules(0.0).column_map(operators=ops)

    def source(u, x, t):  # q = u_t - Lap u
        return np.exp(-t) * (f0(x) - u0(x))

    return HeatSystem(ops, lambda t: rules(t).column_map(rows_from=first), 1.0,
                      heat_source=source), first


def main(size: int = 12, verbose: bool = True, write: bool = True) -> dict:
    """Fill the STL sphere at ``h = 1 / size`` and integrate to ``t = 0.5``.

    Returns
    -------
    dict
        ``particles``, ``steps`` (10, 20), ``error`` (max against the exact solution at
        the end, per step count), ``temporal`` (against 160 steps), ``order`` (of the
        temporal error) and ``files`` (written).
    """
    os.makedirs(OUTPUT, exist_ok=True)
    stl = icosphere(3).write(os.path.join(OUTPUT, "sphere.stl"))
    p = sm.fill(from_mesh(stl), 1.0 / size, seed=0)
    heat, cmap = system(p)
    x = heat.points
    reference = sm.integrate(heat, lambda y: exact(y, 0.0), end=END, steps=160).u
    out = {"particles": p, "steps": [10, 20], "error": [], "temporal": [], "files": []}
    runs = {}
    for n in out["steps"]:
        runs[n] = sm.integrate(heat, lambda y: exact(y, 0.0), end=END, steps=n)
        out["error"].append(float(np.abs(runs[n].u - exact(x, END)).max()))
        out["temporal"].append(float(np.abs(runs[n].u - reference).max()))
    out["order"] = float(np.log2(out["temporal"][0] / out["temporal"][1]))
    out["final_error"] = np.abs(runs[20].u - exact(x, END))  # at the unknowns (all here)
    out["unknowns"] = cmap.unknowns
    out["spatial"] = float(np.abs(reference - exact(x, END)).max())
    if write:
        r = runs[20]
        err = np.stack([np.abs(s - exact(x, t)) for t, s in zip(r.times, r.solutions,
                                                                    strict=True)])
        out["files"].append(sm.write_xdmf_series(
            os.path.join(OUTPUT, "sphere_heat.xdmf"), x, r.times,
            {"u": r.solutions, "error": err}, normals=p.normals[cmap.unknowns]))
    if verbose:
        print(f"sphere from {stl.name}: {p.n} particles, {int(p.boundary.sum())} on the "
              f"surface (Robin rows), h = 1/{size}")
        for n, e, te in zip(out["steps"], out["error"], out["temporal"], strict=True):
            print(f"  BDF2, {n} steps: max error {e:.2e} (exact), {te:.2e} (against 160 "
                  f"steps)")
        print(f"  time order {out['order']:.2f}; spatial error {out['spatial']:.2e}")
    return out


def plot(out: dict, path: str):
    """The particles of the slice |z| < h coloured by the final error, and the errors."""
    p = out["particles"]
    fig = figure(11.5, 4.4)
    left, right = fig.subplots(1, 2, gridspec_kw={"wspace": 0.45})
    h = float(np.max(p.h))
    x = p.points[out["unknowns"]]
    robin = p.boundary[out["unknowns"]]
    cut = np.abs(x[:, 2]) < h
    logs = np.log10(np.maximum(out["final_error"], 1e-300))
    sc = left.scatter(x[cut, 0], x[cut, 1], s=10, c=logs[cut], cmap="viridis", linewidths=0)
    left.scatter(x[cut & robin, 0], x[cut & robin, 1], s=22, facecolors="none",
                 edgecolors="C3", linewidths=0.6, label="Robin rows")
    fig.colorbar(sc, ax=left, label="log10 |u_h - u| at t = 0.5 (20 steps)")
    left.set_aspect("equal")
    left.legend(loc="lower right", fontsize=8)
    left.set_title("the slice |z| < h of the sphere read from STL")
    right.loglog([END / n for n in out["steps"]], out["temporal"], "o-",
                 label=f"BDF2 against 160 steps (order {out['order']:.2f})")
    right.set_xlabel("dt")
    right.set_ylabel("max error at t = 0.5")
    right.grid(True, which="both", alpha=0.3)
    right.legend()
    return save(fig, path)


if __name__ == "__main__":
    result = main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
    for f in result["files"]:
        print(f"wrote {f}")
    print(f"wrote {plot(result, os.path.join(OUTPUT, 'sphere_heat.png'))}")
