"""Kernel corrections: from raw kernel values per pair to corrected ones.

A correction turns ``W_ij`` and ``grad_i W_ij`` into ``W^R_ij`` and
``grad_i W^R_ij``, the kernel of Eqs. 4-9. Each is one class with an ``order``
(the degree of the polynomials it reproduces) registered in
:data:`CORRECTIONS`: ``None`` the raw kernel, ``0`` Shepard (the paper's),
``1`` :class:`FirstOrder` (linear RKPM values and the Bonet-Lok kernel-gradient
correction; see ``docs/corrections.md``). A class declares the formulas and
the parameters; the compiled row pass evaluates them
(:mod:`sparse_meshfree._compiled.corrections`, by :attr:`Correction.compiled_id`).
"""

from __future__ import annotations

import numbers

import numpy as np

from .second_derivatives import LAPLACIAN_SCHEMES

__all__ = ["CORRECTIONS", "Correction", "FirstOrder", "NoCorrection", "Shepard",
           "get_correction"]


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
    compiled_id : int
        Its id in the compiled row pass (``-1`` raw, ``0`` Shepard, ``1`` first order).

    Notes
    -----
    Every correction's Brookshaw pair weight of Eqs. 8-9 (13-14) is
    ``b_j (r_ij . grad_i W^R_ij) / max(|r_ij|^2, (COINCIDENCE_TOLERANCE l)^2)``:
    0 at coincident pairs, fading to it at near-coincident ones (see
    :data:`~sparse_meshfree.pairs.COINCIDENCE_TOLERANCE`).
    """

    order: int | None = None
    scheme: str = "paper"
    compiled_id: int = -1

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class NoCorrection(Correction):
    """The plain SPH kernel, ``W^R = W`` (for comparison only).

    Its Brookshaw weight is ``b_j F'_ij`` with ``grad_i W_ij = F_ij r_ij`` (``F'``:
    ``F`` faded at near-coincident pairs), computed without the gradient.
    """

    order = None
    compiled_id = -1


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
    compiled_id = 0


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
    compiled_id = 1

    def __init__(self, *, laplacian: str = "least_squares", max_condition: float = 1e8,
                 on_singular: str = "fallback"):
        if not isinstance(laplacian, str) or laplacian not in LAPLACIAN_SCHEMES:
            raise ValueError(f"laplacian must be one of {list(LAPLACIAN_SCHEMES)}, "
                             f"got {laplacian!r}")
        if isinstance(max_condition, bool) or not isinstance(max_condition, (int, float)) \
                or not max_condition >= 1.0:
            raise ValueError(f"max_condition must be a number >= 1, got {max_condition!r}")
        if not isinstance(on_singular, str) or on_singular not in ("fallback", "raise"):
            raise ValueError(f"on_singular must be 'fallback' or 'raise', got {on_singular!r}")
        self.laplacian = laplacian
        self.max_condition = float(max_condition)
        self.on_singular = on_singular

    def __repr__(self) -> str:
        return (f"FirstOrder(laplacian={self.laplacian!r}, max_condition={self.max_condition:g}, "
                f"on_singular={self.on_singular!r})")


CORRECTIONS: dict[int | None, type[Correction]] = {None: NoCorrection, 0: Shepard, 1: FirstOrder}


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
