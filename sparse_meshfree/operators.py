"""The public assembler: the paper's six operators (Eqs. 4-9) as CSR matrices."""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy import sparse

from . import assembly
from ._dissipation import dissipation_values
from ._jacobian import dissipation_jacobian_values
from .coordinates import NEAR_AXIS
from .correction import get_correction
from .diagnostics import Diagnostics, diagnose
from .kernels import get_kernel
from .memory import (
    MemoryBudgetError,
    MemoryEstimate,
    available_memory,
    check_available,
    estimate_memory,
    format_bytes,
    parse_bytes,
)
from .neighbours import (
    CELL_COUNT_NEIGHBOURS,
    SEARCH_METHODS,
    NeighbourPattern,
    estimate_pair_count,
    find_neighbours,
    mean_neighbours,
    pattern_of_plan,
    plan_neighbours,
    search_method,
    search_workspace_bytes,
)
from .particles import Particles
from .registry import OPERATOR_NAMES, get_operator
from .validation import as_float_array, check_spacing, index_array, positive_scalar, spacing
from .volumes import VOLUME_METHODS, estimate_volumes

__all__ = ["Operators"]

log = logging.getLogger(__name__)

#: Largest decimal exponent of ``l^(d+2)`` (and of its inverse) accepted: kernel values
#: and gradients, ``sigma / l^d`` and ``sigma / l^(d+2)``, stay far from over/underflow.
_MAX_EXPONENT = 250

#: Largest coordinate magnitude accepted (squared distances stay finite).
_MAX_COORDINATE = 1e150

#: Largest accepted ``|log10(b_j / h^d)|``: kernel sums ``sum_j b_j W_ij`` stay far
#: from over/underflow (a silent zero row after ``1 / S`` overflowed, or NaN).
_MAX_VOLUME_RATIO = 30

def _same_buffer(a: np.ndarray, b: np.ndarray) -> bool:
    """True when ``a`` and ``b`` are the same memory (views of one array)."""
    return a.shape == b.shape and a.dtype == b.dtype and \
        a.__array_interface__["data"][0] == b.__array_interface__["data"][0]


def _h_text(h) -> str:
    """``h`` for a message: the number, or the range of a per-particle array."""
    if np.ndim(h) == 0:
        return repr(float(h))
    return f"<{np.size(h)} values from {float(np.min(h)):.4g} to {float(np.max(h)):.4g}>"


class Operators:
    """Meshfree operators of one particle set, assembled once into ``scipy.sparse`` CSR.

    Rows are the evaluation particles (``targets``), columns all particles
    (ghosts included), so evaluating an operator is a matrix-vector product.
    Vector fields are stacked component-major, ``v = V.T.ravel()`` for ``V`` of
    shape ``(N, d)`` (see :func:`~sparse_meshfree.fields.stack_components`).
    Each operator is assembled on its first call and cached; operators wanted
    together are best assembled in one pass with :meth:`assemble`.

    Parameters
    ----------
    points : (N, d) float array
        Particle coordinates. In cylindrical/spherical systems ``points[:, 0]``
        is the radius; non-target particles (ghosts) may have negative radius.
    volumes : (N,) float array, float, None or str
        Particle volumes ``b_j > 0``. ``None`` estimates them from the points
        with clipped Voronoi cells (the box of the points padded by ``h / 2``);
        ``"voronoi"`` or ``"number_density"`` chooses the estimator (see
        :func:`~sparse_meshfree.volumes.estimate_volumes`).
    h : float or (N,) float array
        Particle spacing: one, or each particle's (a graded cloud, e.g.
        :func:`~sparse_meshfree.fill`'s ``Particles.h``). Row ``i`` then uses its
        target's smoothing length ``l_i = delta h_i`` for its support and kernel (the
        *gather* support: every correction, operator and the dissipation's refills
        stay row-wise exact; see ``docs/graded.md``). A constant array gives the
        matrices of its scalar bit for bit.
    delta : float
        Support scale factor: smoothing length ``l = delta * h``.
    coords : str, optional
        ``"cartesian"`` (d = 1, 2, 3), ``"cylindrical"`` (d = 1: r; 2: r, z) or
        ``"spherical"`` (d = 1: r).
    kernel : str or Kernel, optional
        ``"cubic_spline"`` (the paper's, support ``2 l``), ``"quintic_spline"``
        or ``"wendland_c2"``.
    correction : int, None or Correction, optional
        ``0``: zero-order RKPM (Shepard), the paper's; ``1``: first-order
        consistent (linear RKPM values, Bonet-Lok corrected gradients, exact
        metric near the axis, a Laplacian exact for quadratics; see
        :class:`~sparse_meshfree.correction.FirstOrder` and
        ``docs/corrections.md``); ``None``: raw kernel. An instance such as
        ``FirstOrder(on_singular="raise")`` sets the singular-row policy.
    targets : (M,) int array or (N,) bool array, optional
        Evaluation particles (rows); default all.
    dtype : numpy dtype, optional
        ``float64`` (default) or ``float32`` matrix entries.
    max_block_pairs : int, optional
        Pairs per assembly block; bounds the temporary memory.
    search : {"auto", "lattice", "cells", "kdtree"}, optional
        Neighbour search (all give the same pattern): ``"auto"`` uses scipy's k-d tree
        for a small problem (up to
        :data:`~sparse_meshfree.neighbours.KDTREE_PAIRS` pairs, where it is the faster
        one), else the lattice stencil when the points lie on the grid of spacing
        ``h``, else the cell list. A program that builds many small operators in one
        process is faster with ``"lattice"`` or ``"cells"``: the compiled search is
        loaded once, and one row pass serves every size.
    memory_budget : int or str, optional
        Bytes this object may hold (pattern, cached matrices and the temporaries
        of the next step), e.g. ``"4 GiB"``. Each neighbour search, assembly and
        new dissipation first estimates what it needs (see
        :meth:`estimate_memory`) and raises
        :class:`~sparse_meshfree.memory.MemoryBudgetError` before allocating
        anything if that would exceed the budget. Default: no limit. With or
        without a budget, a step whose estimate exceeds the memory the machine
        has available (:func:`~sparse_meshfree.memory.available_memory`) raises
        the same error, stating both figures, before it starts.
    pattern : NeighbourPattern, optional
        The pattern of another :class:`Operators` with the same points, targets
        and support radius (e.g. another correction or a kernel of the same
        radius): skips the neighbour search.

    Examples
    --------
    >>> import numpy as np
    >>> from sparse_meshfree import Operators, lattice
    >>> p = lattice([0.0], [1.0], 0.02, ghost_layers=3)
    >>> ops = Operators(p.points, p.volumes, h=0.02, delta=1.0, targets=p.interior)
    >>> L = ops.laplacian()
    >>> L.shape
    (50, 56)
    >>> x = p.points[:, 0]
    >>> bool(np.allclose(L @ x**2, 2.0))
    True
    """

    def __init__(self, points, volumes, *, h, delta, coords="cartesian",
                 kernel="cubic_spline", correction=0, targets=None, dtype=np.float64,
                 max_block_pairs: int = assembly.DEFAULT_BLOCK_PAIRS, search="auto",
                 memory_budget=None, pattern=None):
        if isinstance(volumes, str) and volumes not in VOLUME_METHODS:
            raise ValueError(f"volumes={volumes!r} is not a volume estimator; pass an array, a "
                             f"number, None or one of {list(VOLUME_METHODS)}")
        if volumes is None or isinstance(volumes, str):
            volumes = estimate_volumes(points, method="voronoi" if volumes is None else volumes,
                                       h=float(np.max(spacing("h", h, len(np.asarray(points))))),
                                       kernel=kernel, delta=positive_scalar("delta", delta))
        self.particles = Particles(points, volumes, coords=coords)
        self.h = spacing("h", h, self.particles.n)
        self.delta = positive_scalar("delta", delta)
        self._check_scale()
        self.kernel = get_kernel(kernel)
        self.correction = get_correction(correction)
        try:
            self.dtype = np.dtype(dtype)
        except TypeError:
            raise TypeError(f"dtype must be float32 or float64, got {dtype!r}") from None
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
        if isinstance(max_block_pairs, bool) \
                or not isinstance(max_block_pairs, (int, np.integer)) or max_block_pairs < 1:
            raise ValueError(f"max_block_pairs must be a positive integer, got {max_block_pairs!r}")
        self.max_block_pairs = int(max_block_pairs)
        if not isinstance(search, str) or search not in SEARCH_METHODS:
            raise ValueError(f"search must be one of {list(SEARCH_METHODS)}, got {search!r}")
        self.search = search
        self.memory_budget = None if memory_budget is None else parse_bytes(memory_budget)
        n = self.particles.n
        self.targets = np.arange(n) if targets is None else index_array("targets", targets, n)
        self.targets.flags.writeable = False
        if self.coords.is_radial:
            r = self.particles.points[self.targets, 0]
            if (r < 0).any():
                k = int(np.flatnonzero(r < 0)[0])
                raise ValueError(
                    f"targets must have radius >= 0 in {self.coords.name} coordinates; target "
                    f"{k} (particle {self.targets[k]}) has radius {float(r[k])!r}. Ghosts beyond "
                    f"the axis can be columns but not rows: pass targets= (e.g. "
                    f"particles.interior)"
                )
            self._warn_next_to_axis(r)
        self._pattern: NeighbourPattern | None = None
        self._pair_estimate: tuple[int, bool] | None = None
        self._plan = None  # the search's count pass, until an assembly or fill stores it
        if pattern is not None:
            self._pattern = self._check_pattern(pattern)
        self._cache: dict[str, sparse.csr_array] = {}
        self._served: set[str] = set()
        self._adopted_pattern: NeighbourPattern | None = None
        self._row_bound: tuple | None = None  # (Laplacian, bound on its row abs-sums)

    def _check_scale(self) -> None:
        """Raise ``ValueError`` for length scales float64 cannot assemble (never Inf/NaN entries).

        Kernel gradients carry ``l^-(d+2)`` and squared distances ``|x|^2``: both must
        be representable. Every scale in ``[1e-30, 1e30]`` is, and the relative errors
        do not depend on it (``docs/hard-cases.md``).
        """
        d = self.dim
        for l in (float(np.min(self.smoothing_length)), float(np.max(self.smoothing_length))):
            exponent = (d + 2) * math.log10(l)
            if not -_MAX_EXPONENT < exponent < _MAX_EXPONENT:
                raise ValueError(
                    f"h={_h_text(self.h)} with delta={self.delta!r}: the smoothing length "
                    f"l = {l:.3g} is outside the range float64 can assemble in {d}D (kernel "
                    f"gradients scale like l^-{d + 2} = 1e{-exponent:+.0f}); rescale the "
                    f"coordinates (and the operators by l^-order afterwards)")
        extent = float(np.abs(self.particles.points).max())
        if extent > _MAX_COORDINATE:
            raise ValueError(f"points: coordinates up to {extent:.3g} overflow the squared "
                             f"distances (at most {_MAX_COORDINATE:.0e}); rescale them")
        check_spacing(self.particles.points, self.h)
        ratio = np.log10(self.particles.volumes) - d * np.log10(self.h)
        worst = int(np.argmax(np.abs(ratio)))
        if abs(ratio[worst]) > _MAX_VOLUME_RATIO:
            h_w = float(self.h if np.ndim(self.h) == 0 else self.h[worst])
            raise ValueError(
                f"volumes[{worst}] = {float(self.particles.volumes[worst]):.3g} is "
                f"1e{ratio[worst]:+.0f} times h^d = {h_w ** d:.3g}: particle volumes are "
                f"b_j ~ h^d (at most 1e{_MAX_VOLUME_RATIO} away); check the units of "
                f"volumes and h")

    def _warn_next_to_axis(self, r: np.ndarray) -> None:
        """Log a warning for Eq. 11 targets next to (not on) the axis, see ``NEAR_AXIS``."""
        if self.correction.order not in (None, 0):
            return
        near = self.coords.next_to_axis(r, self.row_smoothing_length)
        if near.any():
            k = int(np.flatnonzero(near)[np.argmin(r[near])])
            log.warning(
                "%d targets lie next to the axis, 0 < r < %g l (closest: target %d, r = %.3g = "
                "%.3g h): Eq. 11's ratio (r_j / r_i)^k amplifies the errors of correction=%s "
                "there like (l / r)^k. Put them on the axis (r = 0 gets the limit form), or "
                "use correction=1 (exact metric)", int(near.sum()), NEAR_AXIS, k, float(r[k]),
                float(r[k]) / float(np.take(self.h, self.targets[k]) if np.ndim(self.h) else
                                    self.h), self.correction.order)

    @classmethod
    def from_particles(cls, particles: Particles, *, delta, h=None, targets="interior",
                       **options) -> Operators:
        """Operators of a :class:`Particles` set (e.g. from :func:`lattice`).

        Parameters
        ----------
        particles : Particles
        delta : float
            Support scale factor.
        h : float, optional
            Spacing; default ``particles.h``.
        targets : "interior", None or index array, optional
            Default: the in-domain particles (ghosts are columns only).
        **options
            Further keywords of :class:`Operators`.

        Returns
        -------
        Operators
        """
        if not isinstance(particles, Particles):
            raise TypeError(f"particles must be a Particles set (e.g. from lattice()), got "
                            f"{type(particles).__name__}")
        if h is None:
            if particles.h is None:
                raise ValueError("h is required: the particle set has no nominal spacing")
            h = particles.h
        if isinstance(targets, str):
            if targets != "interior":
                raise ValueError(f"targets must be 'interior', None or indices, got {targets!r}")
            targets = particles.interior
        fixed = sorted({"points", "volumes", "coords"} & set(options))
        if fixed:
            raise TypeError(f"from_particles takes {fixed[0]} from the particle set "
                            f"(particles.{fixed[0]}); build a new Particles to change it")
        return cls(particles.points, particles.volumes, h=h, delta=delta,
                   coords=particles.coords, targets=targets, **options)

    # -- sizes and parameters ---------------------------------------------
    @property
    def coords(self):
        """The :class:`~sparse_meshfree.coordinates.CoordinateSystem`."""
        return self.particles.coords

    @property
    def dim(self) -> int:
        """Number of coordinates d."""
        return self.particles.dim

    @property
    def n_particles(self) -> int:
        """Number of columns N (all particles)."""
        return self.particles.n

    @property
    def n_targets(self) -> int:
        """Number of rows M (targets)."""
        return len(self.targets)

    @property
    def smoothing_length(self) -> float | np.ndarray:
        """``l = delta * h``: a float, or ``(N,)`` per particle."""
        return self.delta * self.h

    @property
    def row_smoothing_length(self) -> float | np.ndarray:
        """Each row's smoothing length (its target's): a float, or ``(M,)``."""
        l = self.smoothing_length
        return l if np.ndim(l) == 0 else l[self.targets]

    @property
    def support_radius(self) -> float | np.ndarray:
        """``kernel.radius * l`` (``2 l`` for the cubic spline): a float, or ``(N,)``."""
        return self.kernel.radius * self.smoothing_length

    @property
    def _row_radius(self) -> float | np.ndarray:
        """The search radius of each row (its target's support), or of all."""
        return self.kernel.radius * self.row_smoothing_length

    @property
    def _lattice_spacing(self):
        """The spacing that lets the search use a lattice (none for a per-particle ``h``)."""
        return self.h if np.ndim(self.h) == 0 else None

    @property
    def _search_method(self) -> str:
        """The search ``search`` stands for (:func:`~sparse_meshfree.neighbours.search_method`:
        ``"auto"`` is the k-d tree on a small problem)."""
        return search_method(self.particles.points, self.n_targets, self._row_radius,
                             self.search)

    @property
    def pattern(self) -> NeighbourPattern:
        """The target-neighbour pattern, found on first use and shared by every operator."""
        if self._pattern is None:
            plan = self._search_plan((), "the neighbour search")
            if plan is None:
                self._pattern = find_neighbours(self.particles.points, self.targets,
                                                self._row_radius, method=self._search_method,
                                                spacing=self._lattice_spacing)
            else:
                plan.fill()
                self._pattern = pattern_of_plan(plan, self._row_radius)
            self._plan = None
            self._log_pattern()
        return self._pattern

    def _search_plan(self, names, what: str):
        """The count pass of the search (kept until its pattern is filled), the memory of
        ``what`` checked on its exact pair count before any pair is stored.

        The count pass enumerates the pairs without storing them. The pair count is
        estimated before it (a sampled count, :meth:`estimate_memory`) only with a
        ``memory_budget`` (which then stops the search before it runs), for the k-d tree
        search (``None`` is returned) and where the bounding box's density already means
        more than :data:`~sparse_meshfree.neighbours.CELL_COUNT_NEIGHBOURS` neighbours a
        row (a wide support, whose count pass would take long). ``names`` are the
        operators to be assembled with the pattern.
        """
        if self._plan is None:
            method = self._search_method
            first = self.memory_budget is not None or method == "kdtree" or \
                mean_neighbours(self.particles.points, float(np.max(self._row_radius))) \
                > CELL_COUNT_NEIGHBOURS
            if first and not self._fits_anyway(names):
                self._check_budget(self.estimate_memory(*names), what)
            if method == "kdtree":
                return None
            if not first:  # the count pass's own arrays, O(N), against the machine
                check_available(search_workspace_bytes("cells", self.n_particles,
                                                       self.n_targets, 0), what,
                                "coarsen h or use fewer particles")
            self._plan = plan_neighbours(self.particles.points, self.targets, self._row_radius,
                                         method=method, spacing=self._lattice_spacing,
                                         volumes=self.particles.volumes)
        if not self._fits_anyway(names):
            self._check_budget(self.estimate_memory(*names), what)
        return self._plan

    def _log_pattern(self) -> None:
        log.info("neighbour pattern (%s search): %d targets, %d pairs (%.1f per row)",
                 self._pattern.method, self.n_targets, self._pattern.nnz,
                 self._pattern.nnz / max(self.n_targets, 1))

    def _check_pattern(self, pattern) -> NeighbourPattern:
        if not isinstance(pattern, NeighbourPattern):
            raise TypeError(f"pattern must be a NeighbourPattern, got {type(pattern).__name__}")
        want = (self.n_targets, self.n_particles)
        radius = self._row_radius
        if pattern.shape != want or not np.array_equal(pattern.targets, self.targets) or \
                np.shape(pattern.radius) != np.shape(radius) or \
                not np.allclose(pattern.radius, radius, rtol=1e-14, atol=0.0):
            raise ValueError(
                f"pattern was found for shape {pattern.shape} and radius "
                f"{_h_text(pattern.radius)}; these operators need shape {want}, the same "
                f"targets and radius {_h_text(radius)}")
        return pattern

    # -- memory -------------------------------------------------------------
    def estimate_memory(self, *names: str) -> MemoryEstimate:
        """Bytes the pattern and the operators ``names`` will hold, before assembling them.

        From the neighbour counts: exact once the pattern exists or the search's
        count pass has run (an assembly runs it first and checks this estimate before
        any pair is stored), and before the search exact for a lattice (a cheap
        stencil count) and otherwise a sampled estimate (``exact`` is False). Includes
        the temporaries of the search (until it has run) and of one assembly block.

        Parameters
        ----------
        *names : str
            Operator names (as for :meth:`assemble`); none: the pattern alone.

        Returns
        -------
        MemoryEstimate
            ``print()`` it for a table.

        Examples
        --------
        >>> from sparse_meshfree import Operators, lattice
        >>> p = lattice([0.0] * 3, [1.0] * 3, 0.1, ghost_layers=3)
        >>> est = Operators.from_particles(p, delta=1.5).estimate_memory("laplacian", "curl")
        >>> est.n_pairs, est.exact, [op.nnz for op in est.operators]
        (93000, True, [93000, 558000])
        """
        for name in names:
            get_operator(name)
        m, n = self.n_targets, self.n_particles
        search_bytes = 0
        if self._pattern is not None:
            n_pairs, exact = self._pattern.nnz, True
        elif self._plan is not None:  # counted, not yet stored: exact too
            n_pairs, exact = self._plan.nnz, True
            search_bytes = self._plan.workspace_bytes
        else:
            if self._pair_estimate is None:  # counted once, before the search
                self._pair_estimate = estimate_pair_count(
                    self.particles.points, self.targets, self._row_radius,
                    spacing=self._lattice_spacing)
            n_pairs, exact = self._pair_estimate
            method = self._search_method
            method = "lattice" if exact and method in ("auto", "lattice") else method
            search_bytes = search_workspace_bytes(method, n, m, n_pairs)
        max_count = None if self._pattern is None else int(self._pattern.counts.max(initial=1))
        return estimate_memory(n_pairs=n_pairs, n_targets=m, n_columns=n, dim=self.dim,
                               names=names, dtype=self.dtype, exact=exact,
                               max_block_pairs=self.max_block_pairs, search_bytes=search_bytes,
                               max_count=max_count,
                               first_order=(self.correction.order or 0) >= 1,
                               degree=getattr(self.correction, "laplacian_degree", 0))

    def _fits_anyway(self, names) -> bool:
        """True when even every pair (M x N) would fit in half the available memory.

        Then no pair count (a k-d tree sample on irregular clouds) is needed before the
        search; with a ``memory_budget``, or once the pattern exists (its count is exact
        and free), the estimate is always made and checked.
        """
        if self.memory_budget is not None or self._pattern is not None:
            return False
        avail = available_memory()
        if avail is None:
            return True
        bound = estimate_memory(n_pairs=self.n_targets * self.n_particles,
                                n_targets=self.n_targets, n_columns=self.n_particles,
                                dim=self.dim, names=names, dtype=self.dtype,
                                max_block_pairs=self.max_block_pairs)
        return 2 * bound.total <= avail[0]

    def _held_bytes(self) -> int:
        """Bytes of the pattern and of the cached matrices (shared arrays counted once)."""
        seen, total = set(), 0
        arrays = [] if self._pattern is None else [
            self._pattern.indptr, self._pattern.indices, self._pattern.targets,
            self._pattern.self_positions]
        for mat in self._cache.values():
            arrays += [mat.data, mat.indices, mat.indptr]
        for a in arrays:
            key = a.__array_interface__["data"][0]
            if key not in seen:
                seen.add(key)
                total += a.nbytes
        return total

    def _check_budget(self, estimate: MemoryEstimate, what: str, *, new_bytes=None) -> None:
        """Raise MemoryBudgetError if ``what`` would take this object over its budget, or
        need more than the machine has available (checked with or without a budget)."""
        if new_bytes is None:
            new_bytes = estimate.total if self._pattern is None else \
                estimate.operator_bytes + estimate.workspace_bytes
        check_available(new_bytes, what, "coarsen h, lower delta, assemble fewer operators at "
                                         "once or use dtype=float32")
        if self.memory_budget is None:
            return
        held = self._held_bytes()
        need = held + new_bytes
        if need <= self.memory_budget:
            return
        detail = estimate.table() if estimate is not None else ""
        raise MemoryBudgetError(
            f"{what} would need about {format_bytes(need)} (held {format_bytes(held)} + new "
            f"{format_bytes(new_bytes)}), over memory_budget={format_bytes(self.memory_budget)}; "
            f"assemble fewer operators at once, use dtype=float32, coarsen h or lower delta, "
            f"or raise the budget.\n{detail}")

    @property
    def assembled(self) -> tuple[str, ...]:
        """Names of the operators assembled so far."""
        return tuple(name for name in OPERATOR_NAMES if name in self._served)

    # -- assembly -----------------------------------------------------------
    def assemble(self, *names: str, progress=None) -> dict[str, sparse.csr_array]:
        """Assemble several operators in one pass (one kernel evaluation per pair).

        Parameters
        ----------
        *names : str
            Any of ``"interpolation", "gradient", "curl", "divergence",
            "laplacian", "dissipation"`` (the last assembles the
            lambda-independent pieces; the same matrix as ``"laplacian"``).
        progress : callable, optional
            ``progress(rows_done, rows_total)``, called after each block.

        Returns
        -------
        dict of str to csr_array
            The requested matrices (``"dissipation"`` maps to its fixed piece,
            the Laplacian matrix).
        """
        keys = []
        for name in names:
            spec = get_operator(name)
            spec.check_dim(self.dim)
            keys.append(spec.piece or name)
        wanted = [k for k in dict.fromkeys(keys) if k not in self._cache]
        if wanted:
            what = f"assembling {', '.join(wanted)}"
            if self._pattern is None:
                # the first assembly fills the pattern row by row (one pass for the
                # search's fill and the operators); later ones read it
                source = self._search_plan(wanted, what) or self.pattern
            else:
                if not self._fits_anyway(wanted):
                    self._check_budget(self.estimate_memory(*wanted), what)
                source = self._pattern
            built = assembly.assemble(source, self.particles.points, self.particles.volumes,
                                      self.kernel, self.smoothing_length, self.correction,
                                      self.coords, wanted, dtype=self.dtype,
                                      max_block_pairs=self.max_block_pairs, progress=progress)
            if self._pattern is None:
                self._pattern = pattern_of_plan(source, self._row_radius)
                self._plan = None
                self._log_pattern()
            self._cache.update(built)
        self._served.update(names)
        return {name: self._cache[key] for name, key in zip(names, keys, strict=True)}

    def expected_shape(self, name: str) -> tuple[int, int]:
        """Shape of operator ``name``'s matrix (see the method of that name).

        Returns
        -------
        tuple of int
            ``(R*M, C*N)`` for its ``R x C`` blocks (:mod:`~sparse_meshfree.registry`).
        """
        return get_operator(name).shape(self.dim, self.n_targets, self.n_particles)

    def apply(self, name: str, field, lam=None) -> np.ndarray:
        """Apply operator ``name`` to a field: its matrix times the stacked field, reshaped.

        Assembles the operator on first use (as its method would).

        Parameters
        ----------
        name : str
            An operator name (``"interpolation"``, ``"gradient"``, ``"curl"``,
            ``"divergence"``, ``"laplacian"``, ``"dissipation"``).
        field : (N,) or (N, d) float array
            A scalar field (``(N,)``) for the interpolation, gradient, Laplacian
            and dissipation; a vector field (``(N, d)``, one row per particle)
            for the curl and divergence. Ghost particles included.
        lam : (N,) float array or float, optional
            The conductivity of the dissipation (required for it, refused for
            the others).

        Returns
        -------
        (M,) or (M, c) float array
            ``(M,)`` for a scalar result; ``(M, d)`` for the gradient, ``(M, c)``
            for the curl (``c = 1`` in 2D, 3 in 3D).

        Examples
        --------
        >>> import numpy as np
        >>> from sparse_meshfree import Operators, lattice
        >>> p = lattice([0.0, 0.0], [1.0, 1.0], 0.1, ghost_layers=3)
        >>> ops = Operators.from_particles(p, delta=1.2, correction=1)
        >>> x, y = p.points.T
        >>> g = ops.apply("gradient", 2 * x + 3 * y)
        >>> g.shape, bool(np.allclose(g, [2.0, 3.0]))
        ((100, 2), True)
        >>> ops.apply("divergence", p.points).shape
        (100,)
        """
        spec = get_operator(name)
        spec.check_dim(self.dim)
        n, d = self.n_particles, self.dim
        if spec.parameter is None and lam is not None:
            raise ValueError(f"lam is only taken by the dissipation, not the {name}")
        if spec.parameter is not None and lam is None:
            raise ValueError(f"the {name} needs lam (the conductivity at every particle)")
        shape = (n,) if spec.input_rank == 0 else (n, d)
        try:
            got = np.shape(field)
        except ValueError:  # ragged: as_float_array says so
            got = None
        if got is not None and got != shape:
            kind = "vector field, one row per particle," if spec.input_rank else "scalar field"
            raise ValueError(f"field: the {name} acts on a {kind} of shape {shape}; got shape "
                             f"{got}")
        values = as_float_array("field", field, ndim=len(shape), shape=shape)
        mat = self.dissipation(lam) if spec.parameter is not None else \
            self.assemble(name)[name]
        return spec.apply(mat, values, d)

    def adopt(self, matrices: dict) -> None:
        """Use matrices assembled elsewhere (e.g. loaded from a file) as this object's cache.

        Parameters
        ----------
        matrices : dict of str to csr_array
            Operator name to matrix of the shape :meth:`expected_shape` gives.
        """
        for name, mat in matrices.items():
            want = self.expected_shape(name)
            if not isinstance(mat, sparse.csr_array) or mat.shape != want:
                raise ValueError(f"matrices[{name!r}] must be a csr_array of shape {want}, got "
                                 f"{type(mat).__name__} of shape {getattr(mat, 'shape', None)}")
            self._cache[get_operator(name).piece or name] = mat
            self._served.add(name)

    def interpolation(self) -> sparse.csr_array:
        """Kernel estimate of the function itself, Eq. 4.

        ``<f>_i = sum_j b_j f_j W^R_ij``.

        Returns
        -------
        (M, N) csr_array
        """
        return self.assemble("interpolation")["interpolation"]

    def gradient(self) -> sparse.csr_array:
        """Gradient, Eq. 5: ``<grad f>_i = sum_j b_j f_j grad_i W^R_ij``.

        Returns
        -------
        (d*M, N) csr_array
            Component-major rows: row ``a*M + i`` is ``d f / d xi_a`` at target ``i``.
        """
        return self.assemble("gradient")["gradient"]

    def curl(self) -> sparse.csr_array:
        """Curl, Eq. 6: ``<curl V>_i = sum_j b_j (V_i - V_j) x grad_i W^R_ij``.

        The formal cross product in ``(xi_1, xi_2, xi_3)`` order; in 2D its one
        component is ``d_1 V_2 - d_2 V_1``. Needs d = 2 or 3.

        Returns
        -------
        (c*M, d*N) csr_array
            ``c = 1`` in 2D, 3 in 3D; acts on ``V.T.ravel()``.
        """
        return self.assemble("curl")["curl"]

    def divergence(self) -> sparse.csr_array:
        """Divergence, Eq. 7, with the metric factors ``2Omega`` of Eq. 11.

        ``<div V>_i = sum_j b_j [2Omega_ij : V_j - V_i] . grad_i W^R_ij``.

        Returns
        -------
        (M, d*N) csr_array
            Acts on ``V.T.ravel()``.
        """
        return self.assemble("divergence")["divergence"]

    def laplacian(self) -> sparse.csr_array:
        """Laplacian, Eq. 8 (Brookshaw form with the metric factor ``1Omega`` of Eq. 11).

        ``<Lap f>_i = sum_j 2 b_j (f_i - f_j) 1Omega_ij (r_ij . grad_i W^R_ij) / r_ij^2``.

        Returns
        -------
        (M, N) csr_array
        """
        return self.assemble("laplacian")["laplacian"]

    def dissipation(self, lam, *, out=None, allow_negative=False) -> sparse.csr_array:
        """Dissipation term ``div(lambda grad phi)``, Eq. 9, for one ``lambda``.

        ``<div(lam grad phi)>_i = sum_j b_j (lam_i + lam_j)(phi_i - phi_j) K'_ij``
        with ``K'_ij = 1Omega_ij (r_ij . grad_i W^R_ij) / r_ij^2``. In matrix form,
        with ``L`` the Laplacian (Eq. 8) and ``L_off`` its off-diagonal part,

        ``D(lam) = (diag(lam_t) L_off + L_off diag(lam)) / 2 - diag(row sums)``,

        so a new ``lam`` costs one pass over the nonzeros and no neighbour search
        or kernel evaluation (the Laplacian is assembled on the first call and
        reused).

        Parameters
        ----------
        lam : (N,) float array or float
            Conductivity ``lambda`` at every particle (ghosts included).
        out : csr_array, optional
            A matrix returned by an earlier ``dissipation`` call of this object:
            its entries are overwritten in place and it is returned. This skips
            allocating fresh memory for the entries, which on many machines costs
            more than computing them (see ``docs/performance.md``).
        allow_negative : bool, optional
            Accept negative entries of ``lam`` (an anti-diffusion, whose implicit
            solves are unstable). By default a negative entry is a ``ValueError``
            naming the first one.

        Returns
        -------
        (M, N) csr_array
            Shares its (read-only) index arrays with the Laplacian.

        Examples
        --------
        >>> import numpy as np
        >>> from sparse_meshfree import Operators, lattice
        >>> p = lattice([0.0], [1.0], 0.1, ghost_layers=2)
        >>> ops = Operators.from_particles(p, delta=1.0)
        >>> D = ops.dissipation(1.0 + p.points[:, 0])
        >>> D2 = ops.dissipation(2.0, out=D)      # in place: D2 is D
        >>> D2 is D, bool(np.allclose(D.toarray(), 2.0 * ops.laplacian().toarray()))
        (True, True)
        """
        lam = self._per_particle("lam", lam)
        if not allow_negative and lam.size and float(lam.min()) < 0.0:  # before assembling
            k = int(np.argmax(lam < 0))
            raise ValueError(f"lam[{k}] = {float(lam[k])!r} is negative (particle {k}; "
                             f"{int((lam < 0).sum())} of {lam.size} entries): a conductivity "
                             f"is >= 0; pass allow_negative=True to mean it")
        lap = self.assemble("dissipation")["dissipation"]
        pat = self._pattern_of(lap)
        data = self._entries_for(out, lap, pat, "dissipation")
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            dissipation_values(pat, lap.data, lam, data)
        # |D_ij| <= max|lam| * (row nonzeros) * max|L|: below the dtype's range no entry
        # can overflow, and the pass over the entries that would look for one is skipped.
        bound = float(np.abs(lam).max(initial=0.0)) * self._laplacian_row_bound(lap, pat)
        if not bound < 0.5 * float(np.finfo(data.dtype).max) and not np.isfinite(data).all():
            k = int(np.flatnonzero(~np.isfinite(data))[0])
            raise ValueError(f"lam: the dissipation overflows {data.dtype} (entry {k} is "
                             f"{float(data[k])!r}; lam up to {float(np.abs(lam).max()):.3g} times "
                             f"Laplacian entries up to {float(np.abs(lap.data).max()):.3g})")
        return self._on_pattern(out, data, lap, pat)

    def dissipation_jacobian(self, lam_prime, u, *, out=None) -> sparse.csr_array:
        """The Newton term of a conductivity ``lambda(u)``: ``d(D(lam) u)/d lam diag(lam')``.

        The derivative of ``D(lambda(u)) u`` (Eq. 9) with respect to ``u`` is
        ``D(lambda(u)) + J`` with ``J`` on the Laplacian's pattern,

        * ``J_ij = L_ij (u_j - u_i) lam'_j / 2`` for ``j != i``,
        * ``J_ii = lam'_i sum_j L_ij (u_j - u_i) / 2``,

        one pass over the nonzeros like :meth:`dissipation` (no neighbour search,
        no kernel evaluation; ``out=`` refills an earlier result in place).

        Parameters
        ----------
        lam_prime : (N,) float array or float
            ``d lambda / d u`` at every particle (ghosts included).
        u : (N,) float array
            The field at every particle.
        out : csr_array, optional
            A matrix returned by an earlier ``dissipation_jacobian`` call of this
            object: overwritten in place and returned.

        Returns
        -------
        (M, N) csr_array
            On the Laplacian's pattern (its read-only index arrays).

        Examples
        --------
        ``D(lam(u)) u`` with ``lam = 1 + u``: its derivative against a difference quotient.

        >>> import numpy as np
        >>> from sparse_meshfree import Operators, lattice
        >>> p = lattice([0.0], [1.0], 0.1, ghost_layers=2)
        >>> ops = Operators.from_particles(p, delta=1.0)
        >>> u, v = np.sin(p.points[:, 0]), np.cos(p.points[:, 0])
        >>> jac = ops.dissipation(1.0 + u) + ops.dissipation_jacobian(1.0, u)
        >>> e = 1e-6
        >>> fd = (ops.dissipation(1 + u + e * v) @ (u + e * v) - ops.dissipation(1 + u) @ u) / e
        >>> bool(np.allclose(jac @ v, fd, rtol=1e-4, atol=1e-4))
        True
        """
        lap = self.assemble("dissipation")["dissipation"]
        lam_prime = self._per_particle("lam_prime", lam_prime)
        u = as_float_array("u", u, ndim=1, shape=(self.n_particles,))
        pat = self._pattern_of(lap)
        data = self._entries_for(out, lap, pat, "dissipation_jacobian")
        dissipation_jacobian_values(pat, lap.data, lam_prime, u, data)
        return self._on_pattern(out, data, lap, pat)

    def _per_particle(self, name: str, value) -> np.ndarray:
        """``value`` (a number, or one per particle) as an ``(N,)`` float64 array."""
        if np.ndim(value) == 0 and not isinstance(value, (str, bytes)) and value is not None:
            value = np.full(self.n_particles, value)
        return as_float_array(name, value, ndim=1, shape=(self.n_particles,))

    def _entries_for(self, out, lap, pat, method: str) -> np.ndarray:
        """The entries to write: fresh ones, or those of ``out`` (checked) refilled in place."""
        if out is None:  # checked against the budget, if any, and the machine's memory
            self._check_budget(None, f"a new {method} matrix", new_bytes=lap.data.nbytes)
            return np.empty_like(lap.data)
        if not (isinstance(out, sparse.csr_array) and out.shape == lap.shape
                and _same_buffer(out.indices, pat.indices)
                and _same_buffer(out.indptr, pat.indptr)
                and out.data.dtype == lap.data.dtype
                and not np.shares_memory(out.data, lap.data)):
            raise ValueError(
                f"out must be a matrix returned by this object's {method}() "
                f"(shape {lap.shape}, dtype {lap.data.dtype}, sharing its index arrays), "
                f"got {type(out).__name__} of shape {getattr(out, 'shape', None)}")
        return out.data

    @staticmethod
    def _on_pattern(out, data, lap, pat) -> sparse.csr_array:
        """``out`` if refilled, else a new canonical CSR of ``data`` on the shared pattern."""
        if out is not None:
            return out
        out = sparse.csr_array((data, pat.indices, pat.indptr), shape=lap.shape, copy=False)
        out.has_canonical_format = True
        return out

    def _laplacian_row_bound(self, lap, pat) -> float:
        """``max_ij |L_ij|`` times the most nonzeros of a row: bounds every row's abs-sum."""
        cached = self._row_bound
        if cached is None or cached[0] is not lap:
            amax = max(float(lap.data.max(initial=0.0)), -float(lap.data.min(initial=0.0)))
            longest = int(np.diff(pat.indptr).max(initial=0))
            cached = self._row_bound = (lap, amax * longest)
        return cached[1]

    def _pattern_of(self, mat) -> NeighbourPattern:
        """The neighbour pattern of a pattern-shaped matrix, without a search if it was adopted."""
        if self._pattern is not None:
            return self._pattern
        if self._adopted_pattern is None:  # matrices adopted (e.g. loaded): no search needed
            rows = np.repeat(np.arange(self.n_targets), np.diff(mat.indptr))
            selfp = np.flatnonzero(mat.indices == self.targets[rows]).astype(mat.indices.dtype)
            if selfp.size != self.n_targets:  # the compiled passes read one per row
                k = int(np.argmax(np.bincount(rows[selfp], minlength=self.n_targets) != 1))
                raise ValueError(f"the Laplacian's row {k} (target {int(self.targets[k])}) has "
                                 f"no diagonal entry: adopted matrices must hold every pair of "
                                 f"the neighbour pattern")
            tg = np.asarray(self.targets, dtype=mat.indices.dtype)
            for a in (selfp, tg):
                a.flags.writeable = False
            self._adopted_pattern = NeighbourPattern(mat.indptr, mat.indices, tg, selfp,
                                                     self.n_particles, self._row_radius)
        return self._adopted_pattern

    def diagnostics(self) -> Diagnostics:
        """Per-particle diagnostics of the correction (assembles what it checks).

        Condition number of each correction matrix, residual of the reproducing
        conditions of the assembled interpolation, gradient and Laplacian, and
        the rows that fell back to the zero-order scheme; see
        :mod:`sparse_meshfree.diagnostics`.

        Returns
        -------
        Diagnostics

        Examples
        --------
        >>> import numpy as np
        >>> from sparse_meshfree import Operators
        >>> pts = np.random.default_rng(1).uniform(0, 1, (200, 2))
        >>> d = Operators(pts, 1 / 200, h=0.07, delta=1.5, correction=1).diagnostics()
        >>> bool(d.residual["gradient"].max() < 1e-10), int(d.fallback["gradient"].sum())
        (True, 0)
        """
        return diagnose(self)

    def __repr__(self) -> str:
        return (f"Operators(N={self.n_particles}, M={self.n_targets}, d={self.dim}, "
                f"coords={self.coords.name!r}, kernel={self.kernel.name!r}, "
                f"correction={self.correction.order!r}, h={_h_text(self.h)}, delta={self.delta!r})")
