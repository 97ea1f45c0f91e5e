"""Transient heat on distributed operators with a time-dependent flux (issue 23).

The annulus of the boundary studies (a fill, h = 1/12, correction 3): ``u = exp(-t) u_0``,
Dirichlet values outside and the flux ``exp(-t) du_0/dn`` on the hole, both changing in
time, the source from ``u``. :func:`integrate_heat` on 1-3 ranks against the serial
``HeatSystem`` / ``integrate`` on the same particles: the same steps, one preconditioner.
"""

from __future__ import annotations

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.distributed import missing

if missing():
    pytest.skip(missing(), allow_module_level=True)

from _annulus_rules import flux as _flux0
from _annulus_rules import on_circle as _on_circle
from _annulus_rules import on_hole as _on_hole
from _annulus_rules import split
from _mpi_helpers import verdict

from sparse_meshfree.bench._annulus import annulus
from sparse_meshfree.bench.boundaries import exact, source
from sparse_meshfree.distributed import integrate_heat
from sparse_meshfree.solvers import HeatSystem, integrate

END = 0.5


def rules(bc, t):
    return bc.flux(lambda x: np.exp(-t) * _flux0(x), where=_on_hole).dirichlet(
        lambda x: np.exp(-t) * exact(x), where=_on_circle)


def q(x, t):  # u_t - Lap u for u = exp(-t) u_0, -Lap u_0 = source
    return (source(x) - exact(x)) * np.exp(-t)


@pytest.mark.parametrize("scheme", ["backward_euler", "bdf2"])
def test_distributed_heat_steps_as_the_serial_integrate(comm, scheme):
    p = annulus(1 / 12).particles
    targets = p.interior | _on_hole(p.points)
    ops, order = split(p, targets, comm, seed=11)
    steps = (10, 20)
    runs = [integrate_heat(ops, rules, exact, end=END, steps=n, heat_source=q, scheme=scheme,
                           tol=1e-12) for n in steps]
    got = [ops.gather_vector(ops.vector(r.u, kind="targets"), kind="targets") for r in runs]

    def check():
        s = sm.Particles(p.points[order], p.volumes[order], h=p.h[order],
                         interior=targets[order], boundary=p.boundary[order],
                         normals=p.normals[order])
        serial = sm.Operators.from_particles(s, delta=1.75, correction=3)
        first = rules(sm.BoundaryConditions(s), 0.0).column_map(operators=serial)

        def boundary(t):
            return rules(sm.BoundaryConditions(s), t).column_map(rows_from=first)

        system = HeatSystem(serial, boundary, 1.0, heat_source=lambda u, x, t: q(x, t))
        for n, r, g in zip(steps, runs, got, strict=True):
            want = integrate(system, exact, end=END, steps=n, scheme=scheme, tol=1e-12).u
            diff = np.abs(g - want).max() / np.abs(want).max()
            if diff > 1e-8:
                return f"{scheme}, {n} steps: distributed and serial differ by {diff:.2e}"
            if r.setups != 1 or max(r.iterations) > 100:
                return f"{scheme}: {r.setups} set-ups, iterations {r.iterations}"
        x = s.points[s.interior]
        errors = [np.abs(g - exact(x) * np.exp(-END)).max() for g in got]
        print(f"\n{scheme} {comm.size} ranks: errors {errors}, iterations "
              f"{[max(r.iterations) for r in runs]}")
        return None

    verdict(comm, check)
