"""Implicit time-stepping schemes for ``rho_c du/dt = F(u, t)``, one class each.

Each step solves one stage equation ``diag(a) u^{n+1} - beta F(u^{n+1}, t^{n+1}) = r``
with ``a = alpha rho_c / dt`` and

``r = (rho_c / dt) sum_k w_k u^{n-k} + gamma F(u^n, t^n)``;

a scheme gives ``alpha``, ``beta``, ``w`` and ``gamma`` from the last step sizes:

==================  =====  ================  ==============================  ====  =====
scheme              order  alpha             w                               beta  gamma
==================  =====  ================  ==============================  ====  =====
``backward_euler``  1      1                 ``[1]``                         1     0
``crank_nicolson``  2      1                 ``[1]``                         1/2   1/2
``bdf2``            2      ``(1+2w)/(1+w)``  ``[1 + w, -w^2 / (1 + w)]``     1     0
==================  =====  ================  ==============================  ====  =====

(``w = dt_n / dt_{n-1}`` for BDF2, variable steps.)

Crank-Nicolson takes its first step as two backward-Euler half steps (Rannacher's
start, see :class:`CrankNicolson`). BDF2 takes its first step by backward Euler (a
local error ``O(dt^2)``, which keeps the global error ``O(dt^2)``). Its local error
has the estimate used by the adaptive steps of :mod:`.transient`: with ``p`` the
quadratic extrapolation of the last three solutions to ``t^{n+1}``,

``u(t^{n+1}) - u^{n+1} ~ -A_B / (A_B + A_P) (u^{n+1} - p)``,

``A_B = h_n^2 (h_n + h_{n-1})^2 / (6 (2 h_n + h_{n-1}))`` (BDF2's error,
``2/9 h^3 u'''`` for equal steps) and ``A_P = h_n (h_n + h_{n-1})
(h_n + h_{n-1} + h_{n-2}) / 6`` (the extrapolation's, ``h^3 u'''``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BDF2", "SCHEMES", "BackwardEuler", "CrankNicolson", "Stage", "extrapolate",
           "get_scheme"]


@dataclass(frozen=True)
class Stage:
    """Coefficients of one implicit stage (see the module docstring)."""

    alpha: float
    weights: tuple[float, ...]
    beta: float
    gamma: float


class BackwardEuler:
    """``rho_c (u^{n+1} - u^n) / dt = F(u^{n+1})``: first order, L-stable."""

    name = "backward_euler"
    order = 1

    def stage(self, steps) -> Stage:
        """The stage of a step of size ``steps[-1]`` (earlier sizes before it).

        Parameters
        ----------
        steps : sequence of float
            The sizes of the steps taken so far, the new one last.

        Returns
        -------
        Stage
        """
        return Stage(1.0, (1.0,), 1.0, 0.0)


class CrankNicolson:
    """``rho_c (u^{n+1} - u^n) / dt = (F(u^{n+1}) + F(u^n)) / 2``: second order, A-stable.

    Not L-stable: its factor tends to -1 for the stiff modes of the system, so
    what excites them (an initial field that is not the discrete system's smooth
    solution, e.g. the exact one next to the axis in r-z) decays slowly and
    oscillates. The first step is therefore taken as :attr:`startup` backward
    Euler steps of ``dt / startup`` (Rannacher's start), which damps them; its
    local error ``O(dt^2)`` keeps the global error ``O(dt^2)``.
    """

    name = "crank_nicolson"
    order = 2
    #: Backward-Euler substeps of the first step.
    startup = 2

    def stage(self, steps) -> Stage:
        """The trapezoidal stage (see :meth:`BackwardEuler.stage`)."""
        return Stage(1.0, (1.0,), 0.5, 0.5)


class BDF2:
    """Variable-step BDF2: second order, L-stable; its first step is backward Euler."""

    name = "bdf2"
    order = 2

    def stage(self, steps) -> Stage:
        """The BDF2 stage for the ratio ``w = dt_n / dt_{n-1}`` of the last two steps."""
        if len(steps) < 2:
            return BackwardEuler().stage(steps)
        w = steps[-1] / steps[-2]
        return Stage((1.0 + 2.0 * w) / (1.0 + w), (1.0 + w, -w * w / (1.0 + w)), 1.0, 0.0)

    @staticmethod
    def error_weight(steps) -> float:
        """``A_B / (A_B + A_P)``: the local error is this times ``u^{n+1} - p`` (needs 3 steps)."""
        h, h1, h2 = steps[-1], steps[-2], steps[-3]
        a_b = h * h * (h + h1) ** 2 / (6.0 * (2.0 * h + h1))
        a_p = h * (h + h1) * (h + h1 + h2) / 6.0
        return a_b / (a_b + a_p)


#: Scheme name -> class.
SCHEMES = {cls.name: cls for cls in (BackwardEuler, CrankNicolson, BDF2)}


def get_scheme(name: str):
    """The scheme called ``name`` (a key of :data:`SCHEMES`), an instance."""
    if not isinstance(name, str) or name not in SCHEMES:
        raise ValueError(f"scheme must be one of {list(SCHEMES)}, got {name!r}")
    return SCHEMES[name]()


def extrapolate(times, values, t: float) -> np.ndarray:
    """The polynomial through the points ``(times[k], values[k])``, at ``t`` (Lagrange form).

    Parameters
    ----------
    times : sequence of float
        One to three distinct times.
    values : sequence of (M,) float arrays
    t : float

    Returns
    -------
    (M,) float array

    Examples
    --------
    >>> float(extrapolate([0.0, 1.0, 2.0], [np.array(0.0), np.array(1.0), np.array(4.0)], 3.0))
    9.0
    """
    out = np.zeros_like(values[-1], dtype=float)
    for k, (tk, vk) in enumerate(zip(times, values, strict=True)):
        weight = 1.0
        for j, tj in enumerate(times):
            if j != k:
                weight *= (t - tj) / (tk - tj)
        out += weight * vk
    return out
