"""The paper's test problems (Eqs. 39-53) and the exact values of every operator.

A test function is a small expression (:class:`Polynomial`, :class:`Sin`,
:class:`Cos`, :class:`Product`) that knows its value, gradient and pure second
partial derivatives in closed form. The exact operators are then written once
for every coordinate system, with the metric exponent ``k`` of the volume
element ``dV ~ xi_1^k`` (0 Cartesian, 1 cylindrical, 2 spherical):

* ``grad f = (d_1 f, ..., d_d f)``
* ``div V = sum_a d_a V_a + k V_1 / xi_1``  (Eqs. 15, 18)
* ``Lap f = sum_a d_aa f + k d_1 f / xi_1``  (Eqs. 16, 19)
* ``div(lam grad phi) = sum_a (d_a lam d_a phi + lam d_aa phi) + k lam d_1 phi / xi_1``
  (Eqs. 17, 20)
* ``curl V``: the formal cross product in ``(xi_1, xi_2, xi_3)`` order; in 2D the
  single component ``d_1 V_2 - d_2 V_1`` (the paper's ``[curl V]_z`` in both
  systems, as the assembled curl).

:data:`PAPER_PROBLEMS` holds the paper's three problems by dimension.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..coordinates import get_coordinate_system
from ..registry import OPERATORS
from ..validation import as_float_array

__all__ = ["EXACT_OPERATORS", "PAPER_PROBLEMS", "Cos", "Function", "Polynomial", "Problem",
           "Product", "Sin", "paper_problem"]

#: Operators with exact values, in the order of the paper's tables.
EXACT_OPERATORS = ("f", "laplacian", "gradient", "divergence", "curl", "dissipation")


def _columns(points) -> np.ndarray:
    p = as_float_array("points", points, ndim=2)
    return p.T


class Function:
    """A scalar test function of ``d`` coordinates with exact derivatives.

    Subclasses implement ``_eval(x)`` returning ``(value (N,), gradient (d, N),
    second (d, N))`` for coordinates ``x`` of shape ``(d, N)``; ``second`` holds
    the pure second derivatives ``d^2 f / d xi_a^2``.

    Attributes
    ----------
    dim : int
        Number of coordinates.
    """

    dim: int = 0

    def _eval(self, x: np.ndarray):  # pragma: no cover - interface
        raise NotImplementedError

    def _checked(self, points) -> np.ndarray:
        x = _columns(points)
        if x.shape[0] != self.dim:
            raise ValueError(f"points must have {self.dim} columns for {self}, got "
                             f"{x.shape[0]}")
        return x

    def __call__(self, points) -> np.ndarray:
        """Values at ``points (N, d)``: ``(N,)`` float array."""
        return self._eval(self._checked(points))[0]

    def gradient(self, points) -> np.ndarray:
        """Gradient ``(N, d)`` at ``points (N, d)``."""
        return self._eval(self._checked(points))[1].T

    def second(self, points) -> np.ndarray:
        """Pure second derivatives ``d^2 f / d xi_a^2``, ``(N, d)``, at ``points (N, d)``."""
        return self._eval(self._checked(points))[2].T

    def __mul__(self, other: Function) -> Product:
        return Product(self, other)


class Polynomial(Function):
    """``sum_t c_t prod_a xi_a^(p_ta)``.

    Parameters
    ----------
    terms : sequence of (float, tuple of int)
        Coefficient and exponents (one per coordinate) of each monomial.

    Examples
    --------
    >>> p = Polynomial([(2.0, (1, 1))])          # 2 x y
    >>> p([[3.0, 0.5]]).tolist(), p.gradient([[3.0, 0.5]]).tolist()
    ([3.0], [[1.0, 6.0]])
    """

    def __init__(self, terms):
        terms = [(float(c), tuple(int(e) for e in p)) for c, p in terms]
        dims = {len(p) for _, p in terms}
        if len(dims) != 1 or any(e < 0 for _, p in terms for e in p):
            raise ValueError(f"terms need one non-negative exponent per coordinate, got {terms!r}")
        self.terms = terms
        self.dim = dims.pop()

    def _eval(self, x):
        n = x.shape[1]
        value = np.zeros(n)
        grad = np.zeros((self.dim, n))
        second = np.zeros((self.dim, n))
        for c, p in self.terms:
            powers = [x[a] ** p[a] for a in range(self.dim)]
            value += c * np.prod(powers, axis=0)
            for a in range(self.dim):
                if p[a] == 0:
                    continue
                rest = np.prod([powers[b] for b in range(self.dim) if b != a], axis=0) \
                    if self.dim > 1 else 1.0
                grad[a] += c * p[a] * x[a] ** (p[a] - 1) * rest
                if p[a] > 1:
                    second[a] += c * p[a] * (p[a] - 1) * x[a] ** (p[a] - 2) * rest
        return value, grad, second

    def __repr__(self):
        def mono(c, p):
            factors = [f"x{a + 1}" + (f"^{e}" if e > 1 else "") for a, e in enumerate(p) if e]
            return "*".join([f"{c:g}", *factors]) if factors else f"{c:g}"
        return " + ".join(mono(c, p) for c, p in self.terms)


class _Trig(Function):
    """``g(u)`` for ``g`` = sin or cos of an inner function ``u``."""

    name = ""

    def __init__(self, inner: Function):
        self.inner = inner
        self.dim = inner.dim

    def _outer(self, u):  # (g, g', g'')
        raise NotImplementedError

    def _eval(self, x):
        u, du, ddu = self.inner._eval(x)
        g, g1, g2 = self._outer(u)
        return g, g1 * du, g2 * du * du + g1 * ddu

    def __repr__(self):
        return f"{self.name}({self.inner!r})"


class Sin(_Trig):
    """``sin(u)`` of an inner function ``u``.

    Examples
    --------
    >>> s = Sin(Polynomial([(math.pi, (1,))]))   # sin(pi x)
    >>> bool(np.allclose(s.second([[0.5]]), -math.pi**2))
    True
    """

    name = "sin"

    def _outer(self, u):
        s, c = np.sin(u), np.cos(u)
        return s, c, -s


class Cos(_Trig):
    """``cos(u)`` of an inner function ``u``."""

    name = "cos"

    def _outer(self, u):
        s, c = np.sin(u), np.cos(u)
        return c, -s, -c


class Product(Function):
    """``f g`` (Leibniz rule for the derivatives)."""

    def __init__(self, f: Function, g: Function):
        if f.dim != g.dim:
            raise ValueError(f"factors must have the same dimension, got {f.dim} and {g.dim}")
        self.f, self.g = f, g
        self.dim = f.dim

    def _eval(self, x):
        f, df, ddf = self.f._eval(x)
        g, dg, ddg = self.g._eval(x)
        return f * g, df * g + f * dg, ddf * g + 2.0 * df * dg + f * ddg

    def __repr__(self):
        return f"{self.f!r} * {self.g!r}"


def _linear(*k) -> Polynomial:
    """``sum_a k_a xi_a`` (a plane-wave phase)."""
    d = len(k)
    return Polynomial([(c, tuple(int(a == b) for b in range(d))) for a, c in enumerate(k) if c])


@dataclass(frozen=True)
class Problem:
    """A test problem: the fields ``f``, ``lambda``, ``phi``, ``V`` on a box.

    Parameters
    ----------
    name : str
    lower, upper : tuple of float
        Domain corners (``d`` entries each).
    f, lam, phi : Function
        The scalar fields (``lam`` and ``phi`` enter the dissipation term
        ``div(lam grad phi)``).
    V : tuple of Function
        Components of the vector field (``d`` of them).
    equations : str
        Where the paper defines them.
    """

    name: str
    lower: tuple
    upper: tuple
    f: Function
    lam: Function
    phi: Function
    V: tuple
    equations: str = ""

    @property
    def dim(self) -> int:
        """Number of coordinates d."""
        return len(self.lower)

    def sample(self, points, *, mirror_axis: bool = False) -> dict[str, np.ndarray]:
        """The fields at particles (ghosts included): the input of the operators.

        Parameters
        ----------
        points : (N, d) float array
        mirror_axis : bool, optional
            Ghosts beyond ``xi_1 = 0`` (``xi_1 < 0``) carry the values at the
            mirror point ``(-xi_1, xi_2, ...)``, with the ``xi_1`` component of
            ``V`` reversed: the symmetry condition at an axis (even scalars, odd
            radial component). Default: the exact values at the ghost positions.

        Returns
        -------
        dict
            ``"f", "lam", "phi"``: (N,) float arrays; ``"V"``: (N, d) float array.
        """
        pts = as_float_array("points", points, ndim=2, shape=(None, self.dim))
        sign = np.ones(len(pts))
        if mirror_axis:
            beyond = pts[:, 0] < 0.0
            pts = pts.copy()
            pts[beyond, 0] *= -1.0
            sign[beyond] = -1.0
        V = np.stack([c(pts) for c in self.V], axis=1)
        V[:, 0] *= sign
        return {"f": self.f(pts), "lam": self.lam(pts), "phi": self.phi(pts), "V": V}

    def exact(self, operator: str, points, coords="cartesian") -> np.ndarray:
        """Exact value of one operator at ``points``.

        Parameters
        ----------
        operator : str
            One of :data:`EXACT_OPERATORS`.
        points : (M, d) float array
            Evaluation points (``xi_1 > 0`` in radial systems).
        coords : str or CoordinateSystem, optional

        Returns
        -------
        (M,) float array, or (M, c) for ``"gradient"`` (c = d) and ``"curl"``
        (c = 1 in 2D, 3 in 3D).
        """
        cs = get_coordinate_system(coords)
        pts = as_float_array("points", points, ndim=2, shape=(None, self.dim))
        cs.check_dim(self.dim)
        k = cs.metric_exponent
        r = pts[:, 0]
        if k and (r <= 0).any():
            raise ValueError(f"points must have xi_1 > 0 for exact values in {cs.name} "
                             f"coordinates, got min xi_1 = {float(r.min())!r}")
        def laplacian():
            out = self.f.second(pts).sum(axis=1)
            return out + k * self.f.gradient(pts)[:, 0] / r if k else out

        def divergence():
            out = sum(c.gradient(pts)[:, a] for a, c in enumerate(self.V))
            return out + k * self.V[0](pts) / r if k else out

        def dissipation():
            dl, dp = self.lam.gradient(pts), self.phi.gradient(pts)
            lam = self.lam(pts)
            out = (dl * dp).sum(axis=1) + lam * self.phi.second(pts).sum(axis=1)
            return out + k * lam * dp[:, 0] / r if k else out

        exact = {"f": lambda: self.f(pts), "gradient": lambda: self.f.gradient(pts),
                 "laplacian": laplacian, "divergence": divergence,
                 "dissipation": dissipation, "curl": lambda: self._curl(pts)}
        if not isinstance(operator, str) or operator not in exact:
            raise ValueError(f"operator must be one of {list(EXACT_OPERATORS)}, got "
                             f"{operator!r}")
        return exact[operator]()

    def _curl(self, pts):
        d = self.dim
        if d not in (2, 3):
            raise ValueError(f"the curl needs 2 or 3 coordinates, got a {d}D problem")
        J = np.stack([c.gradient(pts) for c in self.V], axis=1)  # J[:, a, b] = d_b V_a
        if d == 2:
            return (J[:, 1, 0] - J[:, 0, 1])[:, None]
        return np.stack([J[:, 2, 1] - J[:, 1, 2], J[:, 0, 2] - J[:, 2, 0],
                         J[:, 1, 0] - J[:, 0, 1]], axis=1)

    def operators(self) -> tuple[str, ...]:
        """The operators with exact values for this problem (no curl in 1D)."""
        return tuple(op for op in EXACT_OPERATORS
                     if op not in OPERATORS or self.dim in OPERATORS[op].dims)


_PI = math.pi

PAPER_PROBLEMS: dict[int, Problem] = {
    1: Problem(
        "1D", (0.0,), (1.0,),
        f=Polynomial([(1.0, (2,))]) * Sin(_linear(2.5 * _PI)),
        lam=Sin(_linear(6.0 * _PI)),
        phi=Cos(_linear(2.5 * _PI)),
        V=(Polynomial([(1.0, (2,))]) * Sin(_linear(2.5 * _PI)),),
        equations="Eqs. 39-42",
    ),
    2: Problem(
        "2D", (0.0, 0.0), (1.0, 0.5),
        f=Cos(_linear(2 * _PI, 0)) * Sin(_linear(0, 6 * _PI)),
        lam=Sin(_linear(4 * _PI, 4 * _PI)),
        phi=Cos(Polynomial([(2 * _PI, (1, 1))])),
        V=(Sin(_linear(2 * _PI, 0)) * Cos(_linear(0, 2 * _PI)),
           Cos(_linear(2 * _PI, 0)) * Sin(_linear(0, 6 * _PI))),
        equations="Eqs. 43-47",
    ),
    3: Problem(
        "3D", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0),
        f=Sin(Polynomial([(2 * _PI, (1, 1, 1))])),
        lam=Sin(_linear(2 * _PI, 2 * _PI, 2 * _PI)),
        phi=Sin(Polynomial([(2 * _PI, (1, 1, 1))])),
        V=(Sin(_linear(2 * _PI, 2 * _PI, 0)), Sin(_linear(0, 2 * _PI, 2 * _PI)),
           Sin(_linear(2 * _PI, 0, 2 * _PI))),
        equations="Eqs. 48-53",
    ),
}


def paper_problem(dim: int) -> Problem:
    """The paper's test problem in ``dim`` dimensions (1: Eqs. 39-42, 2: 43-47, 3: 48-53).

    Examples
    --------
    >>> p = paper_problem(2)
    >>> round(float(p.exact("laplacian", [[0.0, 1.0 / 12.0]])[0] / (40 * math.pi**2)), 12)
    -1.0
    """
    if dim not in PAPER_PROBLEMS:
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    return PAPER_PROBLEMS[dim]
