"""Particle sets: points, volumes, a coordinate system, an in-domain mask and, from
:func:`~sparse_meshfree.fill`, per-particle spacings, boundary flags and normals."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from .coordinates import CoordinateSystem, get_coordinate_system
from .validation import as_float_array, nonnegative_int, positive_scalar

__all__ = ["MAX_LATTICE_POINTS", "Particles", "lattice"]


@dataclass(frozen=True, eq=False)
class Particles:
    """A particle set.

    Parameters
    ----------
    points : (N, d) float array
        Coordinates ``(xi_1, ..., xi_d)``; in cylindrical/spherical systems
        ``xi_1`` is the radius (negative only for ghosts beyond the axis).
    volumes : (N,) float array or float
        Particle volumes ``b_j > 0`` (a scalar is broadcast).
    coords : str
        ``"cartesian"`` (d = 1, 2, 3), ``"cylindrical"`` (d = 1: r; 2: r, z) or
        ``"spherical"`` (d = 1: r).
    interior : (N,) bool array, optional
        True for in-domain particles, False for ghosts. Default: all True.
    h : float or (N,) float array, optional
        Nominal particle spacing: one number (set by :func:`lattice`), or each
        particle's local spacing (set by :func:`~sparse_meshfree.fill`).
    boundary : (N,) bool array, optional
        True for particles on the domain's boundary. Default: all False.
    normals : (N, d) float array, optional
        Outward unit normals of the boundary particles, zero elsewhere. Default: zero.
    axis : (N,) bool array, optional
        Cylindrical/spherical systems only: True for particles on the axis ``r = 0``
        (a part of the boundary that needs no condition). Default: all False.

    Examples
    --------
    >>> p = Particles([[0.0], [0.5], [1.0]], 0.5)
    >>> p.n, p.dim, p.coords.name
    (3, 1, 'cartesian')
    """

    points: np.ndarray
    volumes: np.ndarray
    coords: CoordinateSystem = field(default="cartesian")
    interior: np.ndarray | None = None
    h: float | np.ndarray | None = None
    boundary: np.ndarray | None = None
    normals: np.ndarray | None = None
    axis: np.ndarray | None = None

    def __post_init__(self):
        pts = as_float_array("points", self.points, ndim=2)
        n, d = pts.shape
        if n == 0:
            raise ValueError("points must hold at least one particle, got shape (0, d)")
        cs = get_coordinate_system(self.coords)
        if d not in cs.dims and n in cs.dims and d > max(cs.dims):
            raise ValueError(f"points has shape {pts.shape}: {n} particles of dimension {d}? "
                             f"points must be (N, d), one row per particle; pass points.T "
                             f"if these are {d} particles of dimension {n}")
        cs.check_dim(d)
        vol = self.volumes
        try:
            scalar = np.ndim(vol) == 0
        except ValueError as exc:  # ragged lists
            raise ValueError(f"volumes could not be read as an array: {exc}") from None
        if scalar:
            vol = np.full(n, positive_scalar("volumes", vol))
        vol = as_float_array("volumes", vol, ndim=1, shape=(n,))
        if (vol <= 0).any():
            k = int(np.flatnonzero(vol <= 0)[0])
            raise ValueError(f"volumes must be > 0, got volumes[{k}] = {float(vol[k])!r}")
        inside = np.ones(n, dtype=bool) if self.interior is None else \
            _flags("interior", self.interior, n, True)
        boundary = _flags("boundary", self.boundary, n, False)
        axis = _flags("axis", self.axis, n, False)
        if axis.any() and not cs.is_radial:
            raise ValueError(f"axis marks {int(axis.sum())} particles, but coords={cs.name!r} "
                             f"has no axis (cylindrical and spherical systems do)")
        if self.normals is None:
            normals = np.broadcast_to(np.zeros(d), (n, d))
        else:
            normals = as_float_array("normals", self.normals, ndim=2, shape=(n, d)).copy()
        h = self.h
        if h is not None:
            if np.ndim(h) == 0:
                h = positive_scalar("h", h)
            else:
                h = as_float_array("h", h, ndim=1, shape=(n,)).copy()
                if (h <= 0).any():
                    k = int(np.flatnonzero(h <= 0)[0])
                    raise ValueError(f"h must be > 0, got h[{k}] = {float(h[k])!r}")
                h.flags.writeable = False
        for name, value in (("points", pts), ("volumes", vol), ("interior", inside),
                            ("boundary", boundary), ("normals", normals), ("axis", axis)):
            if value.flags.writeable:  # a broadcast default is read-only already
                value.flags.writeable = False
            object.__setattr__(self, name, value)
        object.__setattr__(self, "coords", cs)
        object.__setattr__(self, "h", h)

    @property
    def n(self) -> int:
        """Number of particles N."""
        return self.points.shape[0]

    @property
    def dim(self) -> int:
        """Number of coordinates d."""
        return self.points.shape[1]

    @property
    def ghost(self) -> np.ndarray:
        """(N,) bool array: True for particles outside the domain."""
        return ~self.interior


def _flags(name: str, value, n: int, default: bool) -> np.ndarray:
    """A boolean (N,) array argument of :class:`Particles` (a fresh copy; the default a
    broadcast view, no memory per particle)."""
    if value is None:
        return np.broadcast_to(np.bool_(default), (n,))
    a = np.array(value)
    if a.dtype != bool or a.shape != (n,):
        raise ValueError(f"{name} must be a boolean array of shape ({n},), "
                         f"got dtype {a.dtype} shape {a.shape}")
    return a


#: Most particles :func:`lattice` builds (beyond it the points alone take 16 GiB per axis);
#: it also refuses a lattice whose points would not fit in the machine's memory.
MAX_LATTICE_POINTS = 2**31


def _physical_memory() -> float:
    """Bytes of physical memory (``inf`` where the platform does not say)."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - non-POSIX
        return math.inf


def lattice_bytes(dim: int, n: float) -> float:
    """Peak bytes :func:`lattice` allocates for ``n`` points in ``dim`` coordinates.

    The points, their meshgrid temporaries and the interior flags: measured with
    ``tracemalloc`` at 35, 42 and 58 bytes a particle in 1D, 2D and 3D
    (``tests/test_trust.py::test_lattice_bytes_bound_the_measured_peak``); this bound
    is ``16 d + 20``.

    Parameters
    ----------
    dim : int
    n : float
        Particles.

    Returns
    -------
    float
    """
    return (16.0 * dim + 20.0) * n


def _memory_room() -> tuple[float, str]:
    """Bytes the machine has available now, and their source (physical memory if unknown)."""
    from .memory import available_memory  # the core's memory module imports the assembly

    avail = available_memory()
    if avail is None:
        return _physical_memory(), "physical memory"
    return float(avail[0]), avail[1]


def _as_corner(name: str, value) -> np.ndarray:
    try:
        return np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or one number per axis, got {value!r}") \
            from None


def _per_axis(name: str, value, d: int) -> np.ndarray:
    a = _as_corner(name, value)
    if a.shape == (1,) and d > 1:
        a = np.repeat(a, d)
    if a.shape != (d,):
        raise ValueError(f"{name} must have one entry per axis ({d}), got {value!r}")
    return a


def lattice(lower, upper, h, *, ghost_layers: int = 0, coords: str = "cartesian",
            part=None) -> Particles:
    """Cell-centred lattice of the paper: ``x_i = lower + (i + 1/2) h`` on each axis.

    Parameters
    ----------
    lower, upper : (d,) float array or float
        Domain corners; each side length must be a whole number of cells.
    h : float
        Spacing; volumes are ``h^d``.
    ghost_layers : int, optional
        Layers of ghost particles beyond every face (``interior`` is False for
        them). In cylindrical/spherical systems they continue to negative radius
        beyond the axis, as in the paper's set-up. ``ceil(kernel radius * delta)``
        layers give every in-domain particle a full support.
    coords : str, optional
        Coordinate system of the points.
    part : (int, int), optional
        ``(k, count)``: only the ``k``-th of ``count`` contiguous, nearly equal
        ranges of the points (``numpy.array_split`` of the order below), e.g. one
        MPI rank's share, so that no process builds the whole lattice.

    Returns
    -------
    Particles
        N = prod(n_a + 2 * ghost_layers) points (or the part's), ordered C-style
        with the first axis slowest.

    Examples
    --------
    >>> p = lattice([0.0], [1.0], 0.25, ghost_layers=1)
    >>> p.points[:, 0].tolist()
    [-0.125, 0.125, 0.375, 0.625, 0.875, 1.125]
    >>> p.interior.tolist()
    [False, True, True, True, True, False]
    >>> lattice([0.0], [1.0], 0.25, ghost_layers=1, part=(1, 2)).points[:, 0].tolist()
    [0.625, 0.875, 1.125]
    """
    lo = _as_corner("lower", lower)
    d = lo.size
    lo = _per_axis("lower", lower, d)
    hi = _per_axis("upper", upper, d)
    h = positive_scalar("h", h)
    g = nonnegative_int("ghost_layers", ghost_layers)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or (hi <= lo).any():
        raise ValueError(f"need finite lower < upper on every axis, got lower={lower!r}, "
                         f"upper={upper!r}")
    with np.errstate(over="ignore"):
        cells = (hi - lo) / h
    total = math.prod(float(c) + 2 * g for c in cells)
    first, stop = 0, None
    if part is not None:
        k, count = (nonnegative_int("part", v) for v in part)
        if count < 1 or k >= count:
            raise ValueError(f"part must be (k, count) with 0 <= k < count, got {part!r}")
        if total <= MAX_LATTICE_POINTS:
            base, extra = divmod(int(total), count)
            first = k * base + min(k, extra)
            stop = first + base + (k < extra)
            total = float(stop - first)
    need = lattice_bytes(d, total)
    room, source = _memory_room()
    if not (total <= MAX_LATTICE_POINTS and need <= room):
        raise ValueError(
            f"h={h!r} with ghost_layers={g} gives a lattice of {total:.3g} particles "
            f"({' x '.join(f'{c + 2 * g:.3g}' for c in cells)}), about {need / 2**30:.3g} GiB "
            f"to build; the limit is {MAX_LATTICE_POINTS} particles and the "
            f"{room / 2**30:.3g} GiB available ({source}): use a larger h")
    n = np.rint(cells).astype(np.int64)
    if (np.abs(cells - n) > 1e-6 * np.maximum(cells, 1.0)).any() or (n < 1).any():
        axis = int(np.argmax(np.abs(cells - n)))
        side = float(hi[axis] - lo[axis])
        raise ValueError(
            f"h={h!r} does not divide the side {side!r} of axis {axis} into whole cells "
            f"({cells[axis]:.6g}); try h={side / max(int(n[axis]), 1)!r}"
        )
    axes = [lo[a] + (np.arange(-g, n[a] + g) + 0.5) * h for a in range(d)]
    inside_axes = [(np.arange(-g, n[a] + g) >= 0) & (np.arange(-g, n[a] + g) < n[a])
                   for a in range(d)]
    if part is None:
        grid = np.meshgrid(*axes, indexing="ij")
        points = np.stack([x.ravel() for x in grid], axis=1)
        inside = np.logical_and.reduce(
            [m.ravel() for m in np.meshgrid(*inside_axes, indexing="ij")]
        )
    else:  # the same points, picked by their C-order index
        index = np.unravel_index(np.arange(first, stop), [len(x) for x in axes])
        points = np.stack([axes[a][index[a]] for a in range(d)], axis=1)
        inside = np.logical_and.reduce([inside_axes[a][index[a]] for a in range(d)])
        if len(points) == 0:
            raise ValueError(f"part {part!r} of a lattice of {stop} particles is empty")
    return Particles(points, h**d, coords=coords, interior=inside, h=h)
