"""Convergence studies of the corrections on analytic fields (private: ``compare`` and tests).

A :class:`Setup` is a particle family (lattice with ghosts, jittered cloud
without ghosts, the neighbourhood of the axis, ...) with analytic fields;
:func:`run` builds it at one spacing for one correction, applies every
operator and returns the error norm of each and the assembly cost.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..clouds import jittered_lattice
from ..operators import Operators
from ..particles import lattice
from ..registry import get_operator
from ..volumes import estimate_volumes
from . import analytic as _analytic

__all__ = ["EXACTNESS_CLOUDS", "OPERATORS", "SETUPS", "Setup", "evaluate", "exactness", "particles",
           "run", "run_many"]

OPERATORS = ("interpolation", "gradient", "divergence", "curl", "laplacian", "dissipation")


@dataclass(frozen=True)
class Setup:
    """One family of particle sets and fields.

    Attributes
    ----------
    name, title : str
        Key and one-line description.
    coords : str
    lower, upper : tuple of float
        The domain.
    hs, quick_hs : tuple of float
        Spacings of the full and of the quick study.
    fields : callable
        ``fields(points, k) -> dict`` (see :mod:`sparse_meshfree.paper.analytic`).
    ghosts : {"all", "no-axis", "none"}
        Ghost layers (with exact values) beyond every face, beyond every face but
        the axis, or none.
    jitter : float
        Jitter amplitude in units of ``h`` (clouds without ghosts; Voronoi volumes).
    norm : {"mean", "max"}
        Eq. 36 (mean absolute error) or the maximum absolute error.
    layers : int or None
        Measure only targets with ``xi_1 < layers * h`` (the first layers next
        to the axis); ``None``: every target.
    extra : tuple of str
        Further operators of the fields (e.g. ``"dissipation_eq44"``).
    vertex : bool
        Shift the lattice by ``-h / 2`` along ``xi_1``: particles at
        ``xi_1 = 0, h, 2h, ...``, so targets sit exactly on the axis.
    volumes : {"voronoi", "number_density", "nominal"}
        Volumes of the jittered clouds (lattices always have ``h^d``).
    """

    name: str
    title: str
    coords: str
    lower: tuple
    upper: tuple
    hs: tuple
    quick_hs: tuple
    fields: Callable
    ghosts: str = "all"
    jitter: float = 0.0
    norm: str = "mean"
    layers: int | None = None
    delta: float = 1.5
    extra: tuple = ()
    vertex: bool = False
    volumes: str = "voronoi"

    @property
    def dim(self) -> int:
        return len(self.lower)

    @property
    def operators(self) -> tuple[str, ...]:
        ops = [n for n in OPERATORS if self.dim in get_operator(n).dims]
        return (*ops, *self.extra)


_PAPER = dict(lower=(0.0, 0.0), upper=(1.0, 0.5), hs=(1 / 50, 1 / 100, 1 / 200, 1 / 400),
              quick_hs=(1 / 20, 1 / 40, 1 / 80))
_AXIS = dict(lower=(0.0, 0.0), upper=(1.0, 0.5), hs=(1 / 20, 1 / 40, 1 / 80, 1 / 160),
             quick_hs=(1 / 20, 1 / 40, 1 / 80), norm="max", layers=2)
_AXIS1D = dict(lower=(0.0,), upper=(1.0,), hs=(1 / 20, 1 / 40, 1 / 80, 1 / 160, 1 / 320),
               quick_hs=(1 / 20, 1 / 40, 1 / 80), fields=_analytic.axis_1d, norm="max", layers=2)

SETUPS = {s.name: s for s in (
    Setup("lattice", "paper's 2D set-up (Table 3 domain, delta = 1.5, ghosts with exact "
          "values), Eq. 36 mean error", "cartesian", fields=_analytic.paper_2d, **_PAPER),
    Setup("lattice-cyl", "the same in cylindrical (r, z)", "cylindrical",
          fields=_analytic.paper_2d, **_PAPER),
    Setup("jittered", "paper's 2D fields on a 20 %-jittered cloud without ghosts (Voronoi "
          "volumes), mean error", "cartesian", fields=_analytic.paper_2d, ghosts="none",
          jitter=0.2, **_PAPER),
    Setup("jittered-max", "the same, max error (boundary rows included)", "cartesian",
          fields=_analytic.paper_2d, ghosts="none", jitter=0.2, norm="max", **_PAPER),
    Setup("axis", "cylindrical (r, z), ghosts beyond every face, max error over the first "
          "2 layers next to the axis", "cylindrical", fields=_analytic.axis_2d,
          extra=("dissipation_eq44",), **_AXIS),
    Setup("axis-no-ghosts", "the same without ghosts beyond the axis", "cylindrical",
          fields=_analytic.axis_2d, ghosts="no-axis", extra=("dissipation_eq44",), **_AXIS),
    Setup("axis-vertex", "cylindrical (r, z), particles on the axis (r = 0, h, ...), no ghosts "
          "beyond it, max error at r = 0", "cylindrical", fields=_analytic.axis_2d,
          ghosts="no-axis", vertex=True, extra=("dissipation_eq44",),
          **{**_AXIS, "layers": 1}),
    Setup("axis-cyl1d", "cylindrical 1D r, no ghosts beyond the axis, f = cos(2 pi r), max "
          "error over the first 2 layers", "cylindrical", ghosts="no-axis", **_AXIS1D),
    Setup("axis-sph1d", "spherical 1D r, no ghosts beyond the axis, f = cos(2 pi r), max "
          "error over the first 2 layers", "spherical", ghosts="no-axis", **_AXIS1D),
    Setup("axis-vertex-sph1d", "spherical 1D r, particles on the axis, no ghosts beyond it, "
          "max error at r = 0", "spherical", ghosts="no-axis", vertex=True,
          **{**_AXIS1D, "layers": 1}),
)}


def particles(setup: Setup, h: float, seed: int = 0):
    """Points, volumes, targets and measured rows of ``setup`` at spacing ``h``.

    Returns
    -------
    points : (N, d) float array
    volumes : (N,) float array
    targets : (M,) int array
    measured : (M,) bool array
        Targets entering the error norm.
    """
    if setup.jitter > 0:
        p = jittered_lattice(setup.lower, setup.upper, h, setup.jitter, seed=seed,
                             coords=setup.coords)
        pts = np.array(p.points)
        if setup.volumes == "nominal":
            vol = np.array(p.volumes)
        else:
            vol = estimate_volumes(pts, method=setup.volumes, h=h, delta=setup.delta,
                                   bounds=(setup.lower, setup.upper)
                                   if setup.volumes == "voronoi" else None)
        targets = np.arange(len(pts))
    else:
        layers = 0 if setup.ghosts == "none" else int(np.ceil(2 * setup.delta)) + 1
        p = lattice(setup.lower, setup.upper, h, ghost_layers=layers, coords=setup.coords)
        pts, vol, inside = np.array(p.points), np.array(p.volumes), np.array(p.interior)
        if setup.vertex:
            pts[:, 0] -= 0.5 * h
        if setup.ghosts == "no-axis":
            keep = pts[:, 0] >= setup.lower[0]
            pts, vol, inside = pts[keep], vol[keep], inside[keep]
        targets = np.flatnonzero(inside)
    measured = np.ones(len(targets), dtype=bool)
    if setup.layers is not None:
        measured = pts[targets, 0] - setup.lower[0] < setup.layers * h
    return pts, vol, targets, measured


def evaluate(ops: Operators, fields: dict, names) -> dict:
    """Apply the operators ``names`` to the fields; every result is ``(M, c)``.

    ``"dissipation_eq44"`` is the dissipation with the conductivity ``fields["lam_eq44"]``.
    """
    ops.assemble(*[n for n in names if not n.startswith("dissipation")])  # one pass
    out = {}
    for name in names:
        op, lam = ("dissipation", fields["lam_eq44"]) if name == "dissipation_eq44" else \
            (name, fields.get("lam"))
        spec = get_operator(op)
        field = fields["V"] if spec.input_rank else fields["phi"] if spec.parameter else \
            fields["f"]
        # the study's lam (Eq. 44's sin) changes sign: a test field, not a conductivity
        value = spec.apply(ops.dissipation(lam, allow_negative=True), field, ops.dim) \
            if spec.parameter else ops.apply(op, field)
        out[name] = value.reshape(len(value), -1)
    return out


def run_many(setup: Setup, h: float, corrections, seed: int = 0) -> list[dict]:
    """Errors and cost of every operator of ``setup`` at spacing ``h``, for each correction.

    The particles (and their volumes) are built once for all corrections.

    Returns
    -------
    list of dict
        One per correction: ``errors`` (operator -> float), ``seconds``
        (neighbour search and assembly of every operator, one run),
        ``nnz`` (pairs), ``n`` (targets).
    """
    pts, vol, targets, measured = particles(setup, h, seed)
    k = {"cartesian": 0, "cylindrical": 1, "spherical": 2}[setup.coords]
    fields = setup.fields(pts, k)
    out = []
    for correction in corrections:
        t0 = time.perf_counter()
        ops = Operators(pts, vol, h=h, delta=setup.delta, coords=setup.coords,
                        correction=correction, targets=targets)
        got = evaluate(ops, fields, setup.operators)
        seconds = time.perf_counter() - t0
        errors = {}
        for name, value in got.items():
            exact = fields["exact"][name][targets].reshape(len(targets), -1)
            err = np.abs(value - exact)[measured]
            errors[name] = float(err.mean() if setup.norm == "mean" else err.max())
        out.append({"errors": errors, "seconds": seconds, "nnz": ops.pattern.nnz,
                    "n": len(targets)})
    return out


def run(setup: Setup, h: float, correction, seed: int = 0) -> dict:
    """:func:`run_many` for one correction."""
    return run_many(setup, h, [correction], seed)[0]


#: (coords, dim, h) of the exactness check: 20 %-jittered clouds on the unit cube, no ghosts.
EXACTNESS_CLOUDS = (("cartesian", 1, 0.02), ("cartesian", 2, 0.05), ("cartesian", 3, 0.1),
                    ("cylindrical", 1, 0.02), ("cylindrical", 2, 0.05), ("spherical", 1, 0.02))


def _relative(got, want):
    return float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-300))


def exactness(coords: str, dim: int, h: float, correction=1, *, fraction: float = 0.2,
              seed: int = 0, delta: float = 1.5) -> dict:
    """Largest relative error of each operator on the polynomials it should reproduce.

    On a ``fraction``-jittered lattice of the unit cube without ghosts, with
    Voronoi volumes: linear fields for the interpolation, gradient, divergence
    (``V_1 = a + b . x`` in radial systems: ``div V`` has ``k V_1 / xi_1``) and
    curl; a quadratic for the Laplacian (its metric term included); constant
    ``lam`` with a quadratic ``phi`` and linear ``lam`` with linear ``phi`` for
    the dissipation.

    Returns
    -------
    dict of str to float
        ``max |error| / max |exact|`` per check.
    """
    p = jittered_lattice([0.0] * dim, [1.0] * dim, h, fraction, seed=seed)
    pts = np.array(p.points)
    ops = Operators(pts, None, h=h, delta=delta, coords=coords, correction=correction)
    k = ops.coords.metric_exponent
    x1 = pts[:, 0]
    rng = np.random.default_rng(seed + 4)
    a, c0 = rng.normal(size=dim), 0.7
    f = pts @ a + c0
    out = {"interpolation": _relative(ops.apply("interpolation", f), f),
           "gradient": _relative(ops.apply("gradient", f), np.broadcast_to(a, (len(pts), dim)))}
    A, v0 = rng.normal(size=(dim, dim)), rng.normal(size=dim)
    V = pts @ A.T + v0
    div = np.trace(A) + (k * V[:, 0] / x1 if k else 0.0)
    out["divergence"] = _relative(ops.apply("divergence", V), div)
    if dim > 1:
        want = ([A[1, 0] - A[0, 1]] if dim == 2 else
                [A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
        curl = ops.apply("curl", V)
        out["curl"] = _relative(curl, np.broadcast_to(want, curl.shape))
    H = rng.normal(size=(dim, dim))
    H = H + H.T
    q = 0.5 * np.einsum("pi,ij,pj->p", pts, H, pts) + pts @ a
    lap = np.trace(H) + (k * (pts @ H[:, 0] + a[0]) / x1 if k else 0.0)
    out["laplacian"] = _relative(ops.laplacian() @ q, lap)
    out["dissipation (lam const, phi quadratic)"] = _relative(ops.dissipation(2.5) @ q,
                                                               2.5 * lap)
    g = rng.normal(size=dim)
    lam = pts @ g + 3.0
    phi = pts @ a
    want = lam * (k * a[0] / x1 if k else 0.0) + g @ a
    lam_phi = ops.dissipation(lam, allow_negative=True) @ phi  # a test field: it may be < 0
    out["dissipation (lam, phi linear)"] = _relative(lam_phi, want)
    return out
