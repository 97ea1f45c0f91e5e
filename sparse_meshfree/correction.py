"""Kernel corrections: from raw kernel values per pair to corrected ones.

A correction turns ``W_ij`` and ``grad_i W_ij`` of a :class:`~sparse_meshfree.pairs.PairBlock`
into ``W^R_ij`` and ``grad_i W^R_ij``, the kernel of Eqs. 4-9. Each is one class
with an ``order`` (the degree of the polynomials it reproduces) registered in
:data:`CORRECTIONS`: ``None`` the raw kernel, ``0`` Shepard (the paper's),
``1`` :class:`FirstOrder` (linear RKPM values and the Bonet-Lok kernel-gradient
correction; see ``docs/corrections.md``).
"""

from __future__ import annotations

import logging
import numbers
import weakref
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from ._small_linalg import condition_numbers
from .second_derivatives import LAPLACIAN_SCHEMES

if TYPE_CHECKING:  # pragma: no cover
    from .pairs import PairBlock

__all__ = ["CORRECTIONS", "Correction", "FirstOrder", "FirstOrderState", "NoCorrection",
           "Shepard", "get_correction", "shepard_gradient", "shepard_value"]

log = logging.getLogger(__name__)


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
    """

    order: int | None = None
    scheme: str = "paper"

    def prepare(self, block: PairBlock):
        """Per-row data the correction shares between operators (``None`` if it needs none).

        Called once per block, through ``block.correction_state``.
        """
        return None

    def value(self, block: PairBlock) -> np.ndarray:
        """Corrected kernel ``W^R_ij`` for every pair of ``block``.

        Returns
        -------
        (P,) float array
        """
        raise NotImplementedError

    def gradient(self, block: PairBlock) -> np.ndarray:
        """Corrected kernel gradient ``grad_i W^R_ij`` for every pair of ``block``.

        Returns
        -------
        (d, P) float array
        """
        raise NotImplementedError

    def brookshaw_weight(self, block: PairBlock) -> np.ndarray:
        """Brookshaw pair weight ``b_j (r_ij . grad_i W^R_ij) / r_ij^2`` of Eqs. 8-9 (13-14).

        With the denominator ``block.brookshaw_denominator`` (0 at coincident
        pairs, fading to it at near-coincident ones; see
        :data:`~sparse_meshfree.pairs.COINCIDENCE_TOLERANCE`).

        Returns
        -------
        (P,) float array
        """
        dot = np.einsum("ap,ap->p", block.separation, block.corrected_gradient)
        return block.volume * (dot / block.brookshaw_denominator)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class NoCorrection(Correction):
    """The plain SPH kernel, ``W^R = W`` (for comparison only)."""

    order = None

    def value(self, block):
        return block.kernel_value

    def gradient(self, block):
        return block.kernel_gradient

    def brookshaw_weight(self, block):
        """``b_j (r . grad W) / r^2 = b_j factor`` (``grad W = factor r``), 0 at ``r = 0``.

        Computed from the kernel's gradient factor, without the ``(d, P)`` gradient.
        """
        return block.fade_near_coincident(block.volume * block.kernel_gradient_factor)


class Shepard(Correction):
    """Zero-order RKPM (Shepard) correction, the paper's ``n_c = 0``.

    ``W^R_ij = W_ij / S_i`` with ``S_i = sum_k b_k W_ik``, and its exact gradient
    ``grad_i W^R_ij = grad_i W_ij / S_i - W_ij grad_i S_i / S_i^2``,
    ``grad_i S_i = sum_k b_k grad_i W_ik``. ``S_i >= b_i W(0) > 0``, so the
    correction is never singular. It makes ``sum_j b_j W^R_ij = 1`` and
    ``sum_j b_j grad_i W^R_ij = 0`` exactly: interpolation reproduces constants
    and every derivative operator annihilates them.
    """

    order = 0

    def value(self, block):
        return shepard_value(block)

    def gradient(self, block):
        return shepard_gradient(block, block.corrected_value)

    def brookshaw_weight(self, block):
        """``r . grad W^R = (factor r^2 - W^R r . grad S_i) / S_i``, without the gradient.

        ``grad S_i = sum_k b_k factor_ik r_ik`` (the gradient of the Shepard sum), so
        the weight is ``b_j / S_i (factor - W^R_ij (r_ij . grad S_i) / r_ij^2)``: the
        value of the generic formula to rounding, without the ``(d, P)`` corrected
        gradient.
        """
        sep = block.separation
        bf = block.volume * block.kernel_gradient_factor
        r_dot_grad_s = np.zeros(sep.shape[1])
        term = np.empty(sep.shape[1])
        for a in range(block.dim):
            np.multiply(bf, sep[a], out=term)
            grad_s = block.row_sum(term)
            np.multiply(sep[a], block.per_row(grad_s), out=term)
            r_dot_grad_s += term
        np.divide(r_dot_grad_s, block.brookshaw_denominator, out=r_dot_grad_s)
        r_dot_grad_s *= block.corrected_value
        out = block.kernel_gradient_factor - r_dot_grad_s
        if block.has_near_coincident:  # the factor term as x r^2 / max(r^2, cut^2) too
            near = block.near_coincident
            out[near] = block.fade_near_coincident(block.kernel_gradient_factor[near].copy(),
                                                   near) - r_dot_grad_s[near]
        out *= block.per_row(1.0 / block.shepard_sum)
        out *= block.volume
        return out


def shepard_value(block: PairBlock) -> np.ndarray:
    """Shepard kernel ``W_ij / S_i`` of every pair (the zero-order RKPM value).

    Returns
    -------
    (P,) float array
    """
    return block.kernel_value * block.per_row(1.0 / block.shepard_sum)


def shepard_gradient(block: PairBlock, value: np.ndarray) -> np.ndarray:
    """Exact gradient of the Shepard kernel, given its values ``value = W_ij / S_i``.

    Returns
    -------
    (d, P) float array
        ``grad_i W_ij / S_i - (W_ij / S_i) grad_i S_i / S_i``.
    """
    inv_s = block.per_row(1.0 / block.shepard_sum)
    grad_s = block.row_sum(block.volume * block.kernel_gradient)
    return (block.kernel_gradient - value * block.per_row(grad_s)) * inv_s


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

    def prepare(self, block):
        return FirstOrderState(self, block)

    def value(self, block):
        return block.correction_state.value

    def gradient(self, block):
        return block.correction_state.gradient

    def __repr__(self) -> str:
        return (f"FirstOrder(laplacian={self.laplacian!r}, max_condition={self.max_condition:g}, "
                f"on_singular={self.on_singular!r})")


class FirstOrderState:
    """Correction matrices of one block of rows for :class:`FirstOrder`, computed lazily.

    Parameters
    ----------
    correction : FirstOrder
    block : PairBlock
    check : bool, optional
        Apply ``on_singular`` (log or raise) to ill-conditioned rows; the
        diagnostics pass uses ``check=False`` and reports instead.
    """

    def __init__(self, correction: FirstOrder, block: PairBlock, *, check: bool = True):
        self.correction = correction
        # the block caches this state: a weak reference keeps the pair of them out of a
        # reference cycle, so each block's arrays are freed as soon as the block is done
        self.block = weakref.proxy(block)
        self.check = check

    # -- helpers -------------------------------------------------------------
    def _accept(self, what: str, condition: np.ndarray, fallback: str) -> np.ndarray:
        """Rows whose matrix is usable; apply the singular-row policy to the others."""
        ok = condition <= self.correction.max_condition
        if self.check and not ok.all():
            blk = self.block
            bad = np.flatnonzero(~ok)
            r = int(bad[0])
            particle = int(blk.pattern.targets[blk.start + r])
            detail = (f"the {what} matrix of target {blk.start + r} (particle {particle}, "
                      f"{int(blk.counts[r])} neighbours incl. itself) has condition number "
                      f"{condition[r]:.3g} > max_condition={self.correction.max_condition:g}")
            if self.correction.on_singular == "raise":
                raise ValueError(f"correction=1: {detail} (too few or degenerate neighbours; "
                                 f"increase delta, or use FirstOrder(on_singular='fallback'))")
            log.warning("correction=1: %d of %d rows in rows [%d, %d) fall back to the %s; "
                        "first: %s. See Operators.diagnostics()", len(bad), len(ok),
                        blk.start, blk.stop, fallback, detail)
        return ok

    def _symmetric_sums(self, n: int, term) -> np.ndarray:
        """(R, n, n) float array: the row sums of ``term(a, b)`` (P,), for ``a <= b``, mirrored."""
        blk = self.block
        out = np.empty((blk.stop - blk.start, n, n))
        for a in range(n):
            for b in range(a, n):
                out[:, a, b] = out[:, b, a] = blk.row_sum(term(a, b))
        return out

    def _spread(self, per_row: np.ndarray) -> np.ndarray:
        """Per-row ``(R, ...)`` arrays to per-pair ``(P, ...)``."""
        return np.repeat(per_row, self.block.counts, axis=0)

    @cached_property
    def separation(self) -> np.ndarray:
        """(d, P) float array: ``d_ij = x_j - x_i``."""
        return -self.block.separation

    # -- zero-order pieces (fallback) -------------------------------------------
    @cached_property
    def shepard_value(self) -> np.ndarray:
        """(P,) float array: the Shepard kernel ``W_ij / S_i``."""
        return shepard_value(self.block)

    @cached_property
    def shepard_gradient(self) -> np.ndarray:
        """(d, P) float array: the exact gradient of the Shepard kernel."""
        return shepard_gradient(self.block, self.shepard_value)

    # -- kernel-gradient correction (Bonet & Lok) ---------------------------------
    @cached_property
    def gradient_matrix(self) -> np.ndarray:
        """(R, d, d) float array: ``B_i = sum_j b_j grad_i W_ij (x_j - x_i)^T``."""
        g = self.block.volume * self.block.kernel_gradient
        d = self.separation
        return self._symmetric_sums(self.block.dim, lambda a, b: g[a] * d[b])

    @cached_property
    def gradient_condition(self) -> np.ndarray:
        """(R,) float array: condition number of ``B_i`` (``inf`` if singular)."""
        return condition_numbers(self.gradient_matrix, symmetric=True)

    @cached_property
    def gradient_ok(self) -> np.ndarray:
        """(R,) bool array: rows with a usable ``B_i``."""
        return self._accept("kernel-gradient", self.gradient_condition,
                            "Shepard (correction=0) kernel gradient")

    @cached_property
    def gradient(self) -> np.ndarray:
        """(d, P) float array: ``grad_i W^R_ij`` in difference form (see :class:`FirstOrder`)."""
        blk = self.block
        ok = self.gradient_ok
        inv = np.zeros_like(self.gradient_matrix)
        if ok.any():
            inv[ok] = np.linalg.inv(self.gradient_matrix[ok])
        out = np.einsum("pab,bp->ap", self._spread(inv), blk.kernel_gradient)
        out[:, blk.self_pairs] = 0.0
        out[:, blk.self_pairs] = -blk.row_sum(blk.volume * out) / blk.volume[blk.self_pairs]
        if not ok.all():
            bad = self._spread(~ok)
            out[:, bad] = self.shepard_gradient[:, bad]
        return out

    # -- linear RKPM values ---------------------------------------------------------
    @cached_property
    def value_basis(self) -> np.ndarray:
        """(d + 1, P) float array: ``p(d_ij) = [1, d_ij / l]``."""
        blk = self.block
        return np.concatenate([np.ones((1, blk.p1 - blk.p0)),
                               self.separation / blk.smoothing_length])

    @cached_property
    def value_matrix(self) -> np.ndarray:
        """(R, d + 1, d + 1) float array: ``M_i = sum_j b_j W_ij p p^T``."""
        blk = self.block
        p = self.value_basis
        bw = blk.volume * blk.kernel_value
        return self._symmetric_sums(len(p), lambda a, b: bw * (p[a] * p[b]))

    @cached_property
    def value_condition(self) -> np.ndarray:
        """(R,) float array: condition number of ``M_i`` (``inf`` if singular)."""
        return condition_numbers(self.value_matrix, symmetric=True)

    @cached_property
    def value_ok(self) -> np.ndarray:
        """(R,) bool array: rows with a usable ``M_i``."""
        return self._accept("linear RKPM moment", self.value_condition,
                            "Shepard (correction=0) kernel")

    @cached_property
    def value(self) -> np.ndarray:
        """(P,) float array: the linear RKPM kernel ``W^R_ij``."""
        ok = self.value_ok
        m = self.value_matrix
        coef = np.zeros(m.shape[:2])
        if ok.any():
            rhs = np.zeros((int(ok.sum()), m.shape[1]))
            rhs[:, 0] = 1.0
            coef[ok] = np.linalg.solve(m[ok], rhs[..., None])[..., 0]
        out = self.block.kernel_value * np.einsum("pa,ap->p", self._spread(coef),
                                                  self.value_basis)
        if not ok.all():
            bad = self._spread(~ok)
            out[bad] = self.shepard_value[bad]
        return out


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
