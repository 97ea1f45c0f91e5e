"""Kernel corrections: from raw kernel values per pair to corrected ones.

A correction turns ``W_ij`` and ``grad_i W_ij`` into ``W^R_ij`` and
``grad_i W^R_ij``, the kernel of Eqs. 4-9. Each is one class with an ``order``
(the degree of the polynomials it reproduces) registered in
:data:`CORRECTIONS`: ``None`` the raw kernel, ``0`` Shepard (the paper's),
``1`` :class:`FirstOrder` (linear RKPM values and the Bonet-Lok kernel-gradient
correction; see ``docs/corrections.md``), ``2, 3, 4`` :class:`HighOrder`
(polynomial reproduction of degree ``p``: RKPM values, GMLS derivatives; see
``docs/higher-order.md``). A class declares the formulas, the parameters,
and the compiled row step that evaluates them in the one row-pass skeleton
(:meth:`Correction.row_pass`, :meth:`Correction.row_tables`; the steps are in
:mod:`sparse_meshfree._compiled.steps` and :mod:`sparse_meshfree._compiled.high_order`).
"""

from __future__ import annotations

import numbers
from functools import cache
from typing import ClassVar

import numpy as np

from ._compiled import high_order, steps
from ._compiled.laplacians import least_squares_tables
from ._compiled.linalg import symmetric_solver
from ._compiled.rows import row_pass
from ._compiled.search import STORED
from .polynomials import basis_table, moment_index
from .second_derivatives import LAPLACIAN_SCHEMES

__all__ = ["CORRECTIONS", "Correction", "FirstOrder", "FourthOrder", "HighOrder", "NoCorrection",
           "SecondOrder", "Shepard", "ThirdOrder", "get_correction"]


class Correction:
    """Interface of a kernel correction.

    Attributes
    ----------
    order : int or None
        Degree of the polynomials the corrected interpolation reproduces exactly
        (``None``: the raw kernel reproduces nothing exactly on a general cloud).
    scheme : str
        The writers it needs (:mod:`~sparse_meshfree.registry`): ``"paper"``
        (Eqs. 4-9 with the metric factors of Eq. 11) or ``"consistent"`` (the
        exact metric and a Laplacian exact for quadratics).
    step : str
        Its row step in the compiled row pass: ``"paper"``
        (:func:`~sparse_meshfree._compiled.steps.paper_step`), ``"first_order"`` or
        ``"high_order"``.

    Notes
    -----
    Every correction's Brookshaw pair weight of Eqs. 8-9 (13-14) is
    ``b_j (r_ij . grad_i W^R_ij) / max(|r_ij|^2, (COINCIDENCE_TOLERANCE l)^2)``:
    0 at coincident pairs, fading to it at near-coincident ones (see
    :data:`~sparse_meshfree.pairs.COINCIDENCE_TOLERANCE`).
    """

    order: int | None = None
    scheme: str = "paper"
    step: str = "paper"
    #: The systems of the correction (conditions and usable rows per row), if any.
    systems: tuple[str, ...] = ()

    def row_pass(self, systems, source=STORED, fallback=False):
        """The compiled row pass of this correction's :attr:`step` computing ``systems``
        from the pairs of ``source`` (compiled once per installation, set of systems,
        source and kind of pass).

        Parameters
        ----------
        systems : iterable of str
            The row quantities to compute (:meth:`quantities` of the operators' systems).
        source : int, optional
            The pattern's source (see :func:`~sparse_meshfree._compiled.rows.row_pass`):
            a stored pattern, or the search that fills it in the pass.
        fallback : bool, optional
            The pass of the rows whose systems fall back to the paper's Shepard kernel
            (compiled only when a call has such rows).

        Returns
        -------
        compiled function
            See :func:`~sparse_meshfree._compiled.rows.row_pass`.
        """
        return _row_pass(self.step, frozenset(systems),
                         getattr(self, "laplacian", None) == "renormalised", int(source),
                         bool(fallback))

    def quantities(self, wanted: set) -> set:
        """The row quantities (``"interpolation"``, ``"gradient"``, ``"laplacian"``) the row
        step computes to give ``wanted``.

        Parameters
        ----------
        wanted : set of str

        Returns
        -------
        set of str
        """
        return set(wanted)

    def reported(self, system: str, bad: np.ndarray, ok: dict, computed) -> np.ndarray:
        """The rows of ``bad`` (ill-conditioned in ``system``) that its message reports:
        rows where a system it needs (:meth:`quantities`) and that was computed is bad
        too are reported there.

        Parameters
        ----------
        system : str
        bad : (M,) bool array
        ok : dict of str to (M,) bool array
        computed : iterable of str

        Returns
        -------
        (M,) bool array
        """
        for other in (self.quantities({system}) - {system}) & set(computed):
            bad = bad & ok[other]
        return bad

    def row_tables(self, dim: int, n_rows: int):
        """What the row step reads and records per row.

        Parameters
        ----------
        dim : int
        n_rows : int
            ``M``, the pass's target rows.

        Returns
        -------
        named tuple
            :data:`~sparse_meshfree._compiled.steps.PaperTables` here.
        """
        return steps.PaperTables(self.order == 0)

    def deciding_tables(self, tables):
        """The tables of :meth:`row_tables` for a pass whose solves decide every system
        (the exact condition number where the bound does not certify it): the fallback
        pass's, and the main pass's with exact condition numbers. The same records.

        Parameters
        ----------
        tables : named tuple
            Of :meth:`row_tables`.

        Returns
        -------
        named tuple
        """
        if "solve" not in tables._fields:
            return tables
        return tables._replace(solve=symmetric_solver(decide=True))

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


@cache
def _row_pass(step: str, systems: frozenset, renormalised: bool, source: int, fallback: bool):
    module = high_order if step == "high_order" else steps
    return row_pass(getattr(module, f"{step}_step"), getattr(module, f"{step}_work"), step,
                    systems, renormalised, source, fallback)


def _records(n_rows: int):
    """``cond`` ``(3, M)`` (NaN) and ``ok`` ``(3, M)`` (True): a correction's per-row records."""
    return np.full((3, n_rows), np.nan), np.ones((3, n_rows), dtype=np.bool_)


class NoCorrection(Correction):
    """The plain SPH kernel, ``W^R = W`` (for comparison only).

    Its Brookshaw weight is ``b_j F'_ij`` with ``grad_i W_ij = F_ij r_ij`` (``F'``:
    ``F`` faded at near-coincident pairs), computed without the gradient.
    """

    order = None


class Shepard(Correction):
    """Zero-order RKPM (Shepard) correction, the paper's ``n_c = 0``.

    ``W^R_ij = W_ij / S_i`` with ``S_i = sum_k b_k W_ik``, and its exact gradient
    ``grad_i W^R_ij = grad_i W_ij / S_i - W_ij grad_i S_i / S_i^2``,
    ``grad_i S_i = sum_k b_k grad_i W_ik``. ``S_i >= b_i W(0) > 0``, so the
    correction is never singular. It makes ``sum_j b_j W^R_ij = 1`` and
    ``sum_j b_j grad_i W^R_ij = 0`` exactly: interpolation reproduces constants
    and every derivative operator annihilates them.

    Its Brookshaw weight is computed without the gradient:
    ``r . grad W^R = (F r^2 - W^R r . grad S_i) / S_i``, so the weight is
    ``b_j / S_i (F'_ij - W^R_ij (r_ij . grad S_i) / max(r_ij^2, cut^2))``.
    """

    order = 0


class FirstOrder(Correction):
    """First-order consistent correction, ``correction=1``.

    With ``d_ij = x_j - x_i`` and ``p(d) = [1, d / l]``:

    * values (Eq. 4): linear RKPM (Liu, Jun & Zhang 1995),
      ``W^R_ij = W_ij p(d_ij) . M_i^-1 e_0`` with the moment matrix
      ``M_i = sum_j b_j W_ij p(d_ij) p(d_ij)^T``, so that
      ``sum_j b_j W^R_ij = 1`` and ``sum_j b_j W^R_ij d_ij = 0``: interpolation
      reproduces linear fields;
    * gradients (Eqs. 5-7): the kernel-gradient correction of Bonet & Lok
      (Comput. Methods Appl. Mech. Engrg. 180, 97-115, 1999) in difference form,
      ``<grad f>_i = sum_j b_j (f_j - f_i) B_i^-1 grad_i W_ij`` with
      ``B_i = sum_j b_j grad_i W_ij d_ij^T`` (symmetric positive semi-definite).
      It is returned as ``grad_i W^R_ij = B_i^-1 grad_i W_ij`` for ``j != i`` and
      ``-sum_k b_k B_i^-1 grad_i W_ik / b_i`` on the self pair, so Eqs. 5-7
      written with it are exactly the difference form: the gradient, curl and
      divergence of every linear field are exact on any cloud with a
      non-singular ``B_i`` (truncated supports included).

    The Laplacian and dissipation of ``correction=1`` are the consistent
    schemes of :mod:`sparse_meshfree.second_derivatives` (exact for quadratic
    fields, metric terms included).

    Parameters
    ----------
    laplacian : {"least_squares", "renormalised"}, optional
        The consistent Laplacian: weighted least squares (generalised finite
        differences, the default: robust at truncated supports) or the
        renormalised Brookshaw form of Fatehi & Manzari (2011; the smaller
        error constant on lattices).
    max_condition : float, optional
        A row whose correction matrix has a 2-norm condition number above this
        (or is singular: too few neighbours, collinear or coplanar supports) is
        *ill-conditioned*.
    on_singular : {"fallback", "raise"}, optional
        ``"fallback"`` (default): ill-conditioned rows use the paper's
        zero-order (Shepard) kernel for that operator, with a logged warning;
        :meth:`~sparse_meshfree.operators.Operators.diagnostics` flags them.
        ``"raise"``: a ``ValueError`` naming the first such particle.

    Examples
    --------
    >>> import numpy as np
    >>> from sparse_meshfree import Operators
    >>> x = np.sort(np.random.default_rng(0).uniform(0, 1, 30))[:, None]
    >>> ops = Operators(x, 1 / 30, h=1 / 30, delta=1.5, correction=1)
    >>> bool(np.allclose(ops.gradient() @ (3 * x[:, 0] + 1), 3.0))
    True
    """

    order = 1
    scheme = "consistent"
    step = "first_order"
    systems = ("interpolation", "gradient", "laplacian")
    #: Degree each system reproduces where usable.
    DEGREES: ClassVar[dict] = {"interpolation": 1, "gradient": 1, "laplacian": 2}

    def __init__(self, *, laplacian: str = "least_squares", max_condition: float = 1e8,
                 on_singular: str = "fallback"):
        if not isinstance(laplacian, str) or laplacian not in LAPLACIAN_SCHEMES:
            raise ValueError(f"laplacian must be one of {list(LAPLACIAN_SCHEMES)}, "
                             f"got {laplacian!r}")
        self.laplacian = laplacian
        self.max_condition, self.on_singular = _check_policy(max_condition, on_singular)

    def quantities(self, wanted: set) -> set:
        """As :meth:`Correction.quantities`; the renormalised Laplacian needs the corrected
        gradients."""
        needs = {"laplacian": {"gradient"}} if self.laplacian == "renormalised" else {}
        return set(wanted).union(*(needs.get(s, ()) for s in wanted))

    def degree_of(self, system: str) -> int:
        """The polynomial degree ``system`` reproduces in a usable row."""
        return self.DEGREES[system]

    def describe(self, system: str) -> tuple[str, str]:
        """``(the system, what its ill-conditioned rows fall back to)``, for messages."""
        return {"interpolation": ("linear RKPM moment matrix",
                                  "the Shepard (correction=0) kernel"),
                "gradient": ("kernel-gradient matrix",
                             "the Shepard (correction=0) kernel gradient"),
                "laplacian": (f"{self.laplacian} Laplacian system",
                              "Eq. 8 (Shepard kernel)")}[system]


    def row_tables(self, dim: int, n_rows: int):
        """:data:`~sparse_meshfree._compiled.steps.FirstOrderTables`: the least-squares
        tables, fresh per-row records and the solve that certifies only (see
        :meth:`Correction.row_tables`): a row the bound cannot certify is decided in the
        fallback pass (:meth:`~Correction.deciding_tables`), so the Jacobi iterations
        compile only for a program that has such a row."""
        return steps.FirstOrderTables(*least_squares_tables(dim), *_records(n_rows),
                                      symmetric_solver(decide=False))

    def __repr__(self) -> str:
        return (f"FirstOrder(laplacian={self.laplacian!r}, max_condition={self.max_condition:g}, "
                f"on_singular={self.on_singular!r})")


def _check_policy(max_condition, on_singular) -> tuple[float, str]:
    if isinstance(max_condition, bool) or not isinstance(max_condition, (int, float)) \
            or not max_condition >= 1.0:
        raise ValueError(f"max_condition must be a number >= 1, got {max_condition!r}")
    if not isinstance(on_singular, str) or on_singular not in ("fallback", "raise"):
        raise ValueError(f"on_singular must be 'fallback' or 'raise', got {on_singular!r}")
    return float(max_condition), on_singular


class HighOrder(Correction):
    """Polynomial reproduction of degree ``p = 2, 3, 4``: ``correction=p``.

    With ``d_ij = x_j - x_i``, the monomials ``P(d) = [(d / l)^alpha]``,
    ``|alpha| <= q`` (:mod:`~sparse_meshfree.polynomials`) and the kernel
    weights ``omega_ij = b_j W_ij``:

    * values (Eq. 4): RKPM of degree ``p`` (Liu, Jun & Zhang 1995),
      ``W^R_ij = W_ij P(d_ij) . M_i^-1 e_0``, ``M_i = sum_j omega_ij P P^T``:
      interpolation reproduces every polynomial of degree ``p``;
    * gradients (Eqs. 5-7): generalised moving least squares (GMLS; Mirzaei,
      Schaback & Dehghan 2012) in difference form, the gradient of the
      ``omega``-weighted least-squares fit of ``f_j - f_i`` by the monomials of
      degree ``1..p``: ``G_a,ij = omega_ij P~(d_ij) . A_i^-1 e_a / l``,
      ``A_i = sum_j omega_ij P~ P~^T`` (``P~``: ``P`` without the constant), and
      ``-sum_{j != i} G_a,ij`` on the diagonal; the gradient, curl and divergence
      are exact for degree ``p`` (divergence with the exact metric of
      ``correction=1``, ``+ k u_1i / xi_1i`` and ``(1 + k) d u_1 / d xi_1`` on the
      axis);
    * Laplacian (Eq. 8) and dissipation (Eq. 9): the same GMLS fit of degree
      ``laplacian_degree`` with the targets of ``correction=1``'s least-squares
      Laplacian (``Lap_cart + (k / xi_1) d/d xi_1``, the limit form on the axis),
      exact for polynomials of that degree; the dissipation
      ``D(lam) = (diag(lam) L_off + L_off diag(lam)) / 2 - diag(row sums)`` is
      exact where ``phi``, ``lam`` and ``lam phi`` are.

    All three are leading blocks of one moment matrix, so a row costs one
    moment matrix of the largest degree and one Cholesky factorisation per
    system.

    Parameters
    ----------
    laplacian_degree : int, optional
        Degree of the Laplacian's fit, ``>= max(2, p)``; default ``p`` rounded up
        to even (2, 4, 4 for ``p = 2, 3, 4``): an odd degree adds little on
        near-symmetric supports, and the degree-4 fit gives the ``p = 3``
        Laplacian third-order truncation error on irregular clouds.
    max_condition : float, optional
        A system whose 2-norm condition number exceeds this (default ``1e6``; or is
        singular) is retried at the next lower degree: the row falls back degree by degree to
        1 (values, gradients) or 2 (Laplacian), then to the paper's Shepard
        kernel (Eqs. 4-8). :meth:`~sparse_meshfree.operators.Operators.diagnostics`
        reports the degree each row reached.
    on_singular : {"fallback", "raise"}, optional
        ``"fallback"`` (default): rows below the requested degree are logged in one
        warning per operator; ``"raise"``: a ``ValueError`` naming the first.

    Notes
    -----
    The support each degree needs: see :meth:`recommended_delta`. A row needs at
    least as many neighbours (with non-zero kernel weight) as monomials,
    ``C(d + q, q) - 1`` in difference form, and in practice twice that.

    Examples
    --------
    A 30 %-jittered 1D cloud without ghosts: the gradient is exact for cubics in every
    row; the two end rows cannot carry the degree-4 Laplacian (one-sided supports) and
    fall back to degree 3 (logged):

    >>> import numpy as np
    >>> from sparse_meshfree import Operators, jittered_lattice
    >>> p = jittered_lattice([0.0], [1.0], 1 / 40, 0.3, seed=0)
    >>> x = p.points[:, 0]
    >>> ops = Operators(p.points, 1 / 40, h=1 / 40, delta=2.0, correction=3)
    >>> bool(np.allclose(ops.gradient() @ x ** 3, 3 * x ** 2))
    True
    >>> degree = ops.diagnostics().degree
    >>> int(degree["gradient"].min()), np.bincount(degree["laplacian"]).tolist()
    (3, [0, 0, 0, 2, 38])
    """

    order = 2
    scheme = "consistent"
    step = "high_order"
    systems = ("interpolation", "gradient", "laplacian")

    #: Per order and dim: ``delta`` (support ``2 delta h``) for clouds with and without
    #: ghosts. With full supports every row of a 45 %-jittered cloud has condition numbers
    #: below 1.5e3 from 1.5 on; without ghosts, at 1.5 rows next to the boundary reach 1e6
    #: for ``p >= 3`` and at 1.75 none falls back (``docs/higher-order.md``).
    RECOMMENDED_DELTA: ClassVar[dict] = {2: {1: 1.5, 2: 1.5, 3: 1.5},
                                         3: {1: 1.75, 2: 1.75, 3: 1.75},
                                         4: {1: 1.75, 2: 1.75, 3: 1.75}}

    def __init__(self, *, laplacian_degree: int | None = None, max_condition: float = 1e6,
                 on_singular: str = "fallback"):
        p = self.order
        default = max(2, p + p % 2)
        if laplacian_degree is None:
            laplacian_degree = default
        if isinstance(laplacian_degree, (bool, np.bool_)) or not isinstance(
                laplacian_degree, numbers.Integral) or not max(2, p) <= laplacian_degree <= 4:
            raise ValueError(f"laplacian_degree must be an integer from {max(2, p)} to 4, got "
                             f"{laplacian_degree!r}")
        self.laplacian_degree = int(laplacian_degree)
        self.max_condition, self.on_singular = _check_policy(max_condition, on_singular)

    @classmethod
    def recommended_delta(cls, dim: int) -> float:
        """The ``delta`` to use with this order in ``dim`` coordinates (``docs/higher-order.md``).

        Parameters
        ----------
        dim : int
            1, 2 or 3.

        Returns
        -------
        float
        """
        if dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
        return cls.RECOMMENDED_DELTA[cls.order][dim]

    def degree_of(self, system: str) -> int:
        """The polynomial degree ``system`` reproduces in a row that reached it."""
        return {"laplacian": self.laplacian_degree}.get(system, self.order)

    def describe(self, system: str) -> tuple[str, str]:
        """``(the system, what its rows below the degree fall back to)``, for messages."""
        kind = {"interpolation": "RKPM moment matrix", "gradient": "GMLS gradient system",
                "laplacian": "GMLS Laplacian system"}[system]
        return f"degree-{self.degree_of(system)} {kind}", "lower degrees"

    def row_tables(self, dim: int, n_rows: int):
        """:data:`~sparse_meshfree._compiled.high_order.HighOrderTables`: the monomials up to
        twice the Laplacian's degree and fresh per-row records (with the degree reached)."""
        qmax = self.laplacian_degree
        table = basis_table(dim, 2 * qmax)
        sizes = np.searchsorted(table[:, 4], np.arange(2 * qmax + 1), side="right")
        degrees = np.array([self.order, qmax], dtype=np.int64)
        return high_order.HighOrderTables(table, moment_index(dim, qmax), sizes, degrees,
                                          *_records(n_rows),
                                          np.zeros((3, n_rows), dtype=np.int8),
                                          symmetric_solver(decide=True))

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(laplacian_degree={self.laplacian_degree}, "
                f"max_condition={self.max_condition:g}, on_singular={self.on_singular!r})")


class SecondOrder(HighOrder):
    """``correction=2``: :class:`HighOrder` of degree 2 (Laplacian of degree 2)."""

    order = 2


class ThirdOrder(HighOrder):
    """``correction=3``: :class:`HighOrder` of degree 3 (Laplacian of degree 4)."""

    order = 3


class FourthOrder(HighOrder):
    """``correction=4``: :class:`HighOrder` of degree 4 (Laplacian of degree 4)."""

    order = 4


CORRECTIONS: dict[int | None, type[Correction]] = {None: NoCorrection, 0: Shepard, 1: FirstOrder,
                                                   2: SecondOrder, 3: ThirdOrder, 4: FourthOrder}


def get_correction(correction) -> Correction:
    """Return a correction instance from an order or an instance.

    Parameters
    ----------
    correction : int, None or Correction
        ``0`` (Shepard, the paper's), ``1`` (:class:`FirstOrder` with its
        defaults), ``None`` (raw kernel), or an instance (e.g.
        ``FirstOrder(on_singular="raise")``).

    Returns
    -------
    Correction

    Examples
    --------
    >>> get_correction(0).order
    0
    """
    if isinstance(correction, Correction):
        return correction
    if isinstance(correction, (bool, np.bool_)) or not (
            correction is None or isinstance(correction, numbers.Integral)):
        raise TypeError(f"correction must be an integer order or None, got "
                        f"{type(correction).__name__}: {correction!r}")
    try:
        return CORRECTIONS[None if correction is None else int(correction)]()
    except KeyError:
        raise ValueError(f"correction={correction!r} is not available; choose one of "
                         f"{sorted(CORRECTIONS, key=lambda c: -1 if c is None else c)}") from None
