"""Assemble several operators in one compiled, multi-core pass over the neighbour pattern.

Each operator is declared in :mod:`~sparse_meshfree.registry` (its block
layout, and the compiled row writer that computes its entries). :func:`assemble`
allocates every requested matrix's final arrays once and runs the compiled row
pass (:mod:`sparse_meshfree._compiled.rows`) over chunks of rows on every
core: per row, the kernel values, the correction (and its small dense
systems), then each requested operator's entries written in order straight
into the final CSR arrays. Operators requested together share the pass (one
kernel evaluation per pair); a row is computed by one thread, sequentially, so
the matrices do not depend on the number of threads. For ``correction >= 1`` it
reports the rows whose correction matrices were ill-conditioned (the fallback
policies of :class:`~sparse_meshfree.correction.FirstOrder` and
:class:`~sparse_meshfree.correction.HighOrder`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from . import coordinates, pairs
from ._compiled._threads import run_rows, threads
from ._compiled.kernels import kernel_scales
from ._compiled.layout import block_index_arrays, even_chunks, read_only, row_chunks
from ._compiled.pairs import pack
from ._compiled.rows import SCRATCH_ROWS
from ._compiled.search import STORED, SearchPlan, no_fill
from ._compiled.structures import OPERATOR_SLOTS, SYSTEMS, Outputs, Pass, Pattern
from .neighbours import index_dtype
from .polynomials import basis_size
from .registry import OPERATOR_NAMES, OPERATORS

__all__ = ["DEFAULT_BLOCK_PAIRS", "GROUP_PAIRS", "OPERATOR_NAMES", "SYSTEMS", "RowSystems",
           "assemble", "check_finite", "run_pass", "workspace_bytes"]

log = logging.getLogger(__name__)

#: Default pairs per chunk of rows (one thread's unit of work; chunks are handed to
#: threads dynamically).
DEFAULT_BLOCK_PAIRS = 1 << 16

#: Pairs per call of a row pass (a group of chunks, one thread's at a time; ``progress`` is
#: called after each, in row order).
GROUP_PAIRS = 1 << 19

#: Rows per chunk of the fallback pass (the rows whose systems fall back to the paper's
#: Shepard kernel, computed after the main pass).
FALLBACK_ROWS = 256

#: How a system's rows are named in the fallback messages ("12 of 400 Laplacian rows").
ROW_WORD = {"laplacian": "Laplacian "}


@dataclass(frozen=True)
class RowSystems:
    """Condition numbers and usable rows of the correction matrices of ``correction >= 1``.

    Attributes
    ----------
    condition : dict of str to (M,) float array
        Per system (``"interpolation"``: the moment matrix, ``"gradient"``: the
        kernel-gradient matrix, ``"laplacian"``: the consistent Laplacian's
        system); NaN where a row was certified usable by a bound without the
        exact number (exact everywhere with ``exact=True``).
    ok : dict of str to (M,) bool array
        Rows that used the consistent scheme of the requested degree (the others
        fell back).
    degree : dict of str to (M,) int8 array or None
        ``correction >= 2``: the polynomial degree each row reached (0: the paper's
        Shepard scheme); ``None`` otherwise.
    """

    condition: dict
    ok: dict
    degree: dict | None = None


def _messages(corr, pattern, systems: RowSystems, computed, check: bool) -> None:
    """Apply the singular-row policy of ``corr`` (raise or log) to the computed systems."""
    if not check:
        return
    high = systems.degree is not None
    bad = {}
    for name in computed:
        rows = corr.reported(name, ~systems.ok[name], systems.ok, computed)
        if rows.any():
            bad[name] = rows
    if not bad:
        return
    counts = pattern.counts
    m = len(counts)

    def detail(name, r):
        cond = systems.condition[name][r]
        reached = (f"; it reached degree {int(systems.degree[name][r])}" if high else "")
        return (f"the {corr.describe(name)[0]} of target {r} (particle {int(pattern.targets[r])}, "
                f"{int(counts[r])} neighbours incl. itself) has condition number {cond:.3g} > "
                f"max_condition={corr.max_condition:g}{reached}")

    firsts = {name: int(np.flatnonzero(rows)[0]) for name, rows in bad.items()}
    label = f"correction={corr.order}"
    if corr.on_singular == "raise":
        name = min(firsts, key=lambda s: (firsts[s], SYSTEMS.index(s)))
        raise ValueError(f"{label}: {detail(name, firsts[name])} (too few or degenerate "
                         f"neighbours; increase delta, or use {type(corr).__name__}("
                         f"on_singular='fallback'))")
    for name, rows in bad.items():
        target = corr.describe(name)[1]
        if high:
            target += f" (lowest {int(systems.degree[name][rows].min())}; 0: Shepard)"
        log.warning("%s: %d of %d %srows fall back to %s; first: %s. See "
                    "Operators.diagnostics()", label, int(rows.sum()), m,
                    ROW_WORD.get(name, ""), target,
                    detail(name, firsts[name]))


def check_finite(name: str, matrix: sparse.csr_array, pattern) -> None:
    """Raise ``ValueError`` naming the first non-finite entry of an assembled matrix, if any.

    Every entry is finite for inputs of a sensible scale; an ``Inf`` or ``NaN``
    means that an intermediate quantity overflowed (e.g. volumes near 1e308, or
    entries beyond the float32 range with ``dtype=float32``). The row pass flags
    the operators to search (see :func:`run_pass`).

    Parameters
    ----------
    name : str
        Operator name, for the message.
    matrix : csr_array
        Its rows are blocks of ``pattern``'s rows (component-major).
    pattern : NeighbourPattern
    """
    data = matrix.data
    with np.errstate(over="ignore", invalid="ignore"):
        total = data.sum(dtype=np.float64)
    if np.isfinite(total) or np.isfinite(data).all():
        return
    k = int(np.flatnonzero(~np.isfinite(data))[0])
    row = int(np.searchsorted(matrix.indptr, k, side="right")) - 1
    m = pattern.shape[0]
    particle = int(pattern.targets[row % m])
    raise ValueError(
        f"{name}: entry ({row}, {int(matrix.indices[k])}) is {float(data[k])!r} (target particle "
        f"{particle}): the inputs overflow {data.dtype} (points, volumes, h and delta "
        f"should be of sensible relative scale: b_j ~ h^d; with dtype=float32 the "
        f"entries must stay below {np.finfo(np.float32).max:.1e})")


def workspace_bytes(n_particles: int, n_targets: int, max_count: int, dim: int, *,
                    first_order: bool = False, degree: int = 0,
                    n_threads: int | None = None) -> int:
    """Bytes a pass allocates beside the matrices it returns (an upper bound).

    The packed particles ``(N, 4)``, the neighbour counts, the per-row condition
    numbers and flags of ``correction >= 1``, and each thread's scratch of one row.

    Parameters
    ----------
    n_particles, n_targets : int
        ``N`` and ``M``.
    max_count : int
        Most neighbours of a row.
    dim : int
        Number of coordinates d.
    first_order : bool, optional
        ``correction >= 1`` (per-row conditions and flags of three systems).
    degree : int, optional
        ``correction >= 2``: its largest polynomial degree (each thread's monomials up
        to twice it, weighted basis and moment matrices).
    n_threads : int, optional
        Threads (default :func:`~sparse_meshfree._compiled._threads.threads`).

    Returns
    -------
    int
    """
    nt = threads() if n_threads is None else int(n_threads)
    per_row = 8 * 3 + (3 * 8 + 2 * 3 if first_order else 0)  # counts, chunks; conditions
    nb = basis_size(dim, degree) if degree else 0
    ne = basis_size(dim, 2 * degree) if degree else 0
    scratch = 8 * max(int(max_count), 1) * (SCRATCH_ROWS + 2 * dim + nb + ne) \
        + 8 * 9 * 9 * 8 + 8 * (4 * nb + 2) * nb + 8 * ne
    return 32 * int(n_particles) + per_row * int(n_targets) + nt * scratch + 4096


def assemble(pattern, points, volumes, kernel, smoothing_length, correction, coords, names,
             **options) -> dict[str, sparse.csr_array]:
    """Assemble the operators ``names`` in one compiled pass over ``pattern``.

    The matrices of :func:`run_pass` (same parameters).

    Returns
    -------
    dict of str to csr_array
    """
    return run_pass(pattern, points, volumes, kernel, smoothing_length, correction, coords,
                    names, **options)[0]


def _kernel_lengths(kernel, dim: int, smoothing_length, n: int):
    """``(lengths, sigma_d / l^d, sigma_d / l^(d+2))``, each ``(1,)`` for one smoothing
    length or ``(N,)`` per particle (:data:`~sparse_meshfree._compiled.structures.Pass`)."""
    if np.ndim(smoothing_length) == 0:
        s0, s1 = kernel_scales(kernel, dim, float(smoothing_length))
        return (np.array([float(smoothing_length)]), np.array([s0]), np.array([s1]))
    lengths = np.ascontiguousarray(smoothing_length, dtype=np.float64)
    if lengths.shape != (n,):
        raise ValueError(f"smoothing_length must be a number or one per particle, shape "
                         f"({n},); got shape {lengths.shape}")
    sigma = kernel.sigma(dim)
    return lengths, sigma / lengths**dim, sigma / lengths ** (dim + 2)


def _wanted_systems(correction, names, systems) -> set:
    """The row quantities (:data:`SYSTEMS`) the pass computes: those the operators'
    writers read (:attr:`~sparse_meshfree.registry.OperatorSpec.system`), the correction
    systems asked for, and what the correction needs for them."""
    want = {OPERATORS[name].system for name in names}
    if correction.systems:
        want |= set(systems)
    return correction.quantities(want)


def run_pass(pattern, points, volumes, kernel, smoothing_length, correction, coords, names, *,
             dtype=np.float64, max_block_pairs: int = DEFAULT_BLOCK_PAIRS, progress=None,
             systems=(), exact: bool = False, check: bool = True):
    """Assemble the operators ``names`` in one compiled pass over ``pattern``.

    Parameters
    ----------
    pattern : NeighbourPattern or SearchPlan
        Target-neighbour pairs, ``(M, N)``; or a search whose count pass has run
        (:func:`~sparse_meshfree.neighbours.plan_neighbours`, with the volumes):
        its fill pass then runs inside this pass, row by row, which reads each
        neighbour's coordinates from where the search has just read them.
    points : (N, d) float array
        Particle coordinates.
    volumes : (N,) float array
        Particle volumes.
    kernel : Kernel
    smoothing_length : float or (N,) float array
        One smoothing length, or each particle's (row ``i`` takes its target's).
    correction : Correction
    coords : CoordinateSystem
    names : iterable of str
        Operators with a row writer (:data:`~sparse_meshfree.registry.OPERATORS`):
        ``"interpolation", "gradient", "curl", "divergence", "laplacian"``.
    dtype : numpy dtype, optional
        Entry dtype (values are computed in float64 and stored once).
    max_block_pairs : int, optional
        Pairs per chunk of rows (one chunk is one thread's unit of work).
    progress : callable, optional
        ``progress(rows_done, rows_total)``, called after each group of chunks
        (:data:`GROUP_PAIRS`), in row order.
    systems : iterable of str, optional
        For ``correction=1``: also solve these correction systems
        (``"interpolation"``, ``"gradient"``, ``"laplacian"``) when their operator is
        not requested (for the diagnostics).
    exact : bool, optional
        Exact condition numbers in every row (the diagnostics; slower).
    check : bool, optional
        Apply the correction's ``on_singular`` policy (warn or raise).

    Returns
    -------
    matrices : dict of str to csr_array
    row_systems : RowSystems or None
        For ``correction=1``.
    """
    t0 = time.perf_counter()
    names = list(dict.fromkeys(names))
    for name in names:
        if name not in OPERATOR_SLOTS:
            raise ValueError(f"operator {name!r} has no row writer; choose from "
                             f"{list(OPERATOR_SLOTS)}")
    x = np.asarray(points, dtype=np.float64)
    m, n = pattern.shape
    dim = x.shape[1]
    nnz = pattern.nnz
    dtype = np.dtype(dtype)
    fused = isinstance(pattern, SearchPlan) and not pattern.filled
    if fused:
        if not pattern.has_volumes:
            raise ValueError("a search plan assembled from must carry the volumes "
                             "(plan_neighbours(..., volumes=))")
        xb, fill, source = pattern.xb, pattern.fill_args(), pattern.source
    else:
        xb = pack(x, np.broadcast_to(np.asarray(volumes, dtype=np.float64), (n,)))
        fill, source = no_fill(pattern.indices.dtype), STORED
    want = _wanted_systems(correction, names, systems)
    lengths, value_scales, gradient_scales = _kernel_lengths(kernel, dim, smoothing_length, n)
    # module constants read at call time (tools/hard_cases_report.py switches the guards off)
    prm = Pass(kernel=kernel.row_function, lengths=lengths, value_scales=value_scales,
               gradient_scales=gradient_scales,
               coincidence_tolerance=float(pairs.COINCIDENCE_TOLERANCE),
               axis_tolerance=float(coordinates.AXIS_TOLERANCE),
               max_condition=float(getattr(correction, "max_condition", np.inf)), dim=dim,
               metric_exponent=coords.metric_exponent, exact=bool(exact),
               max_count=int(pattern.counts.max(initial=1)),
               consistent=correction.scheme == "consistent")
    blocks = {name: OPERATORS[name].present(dim) for name in names}
    outs = Outputs(*[np.empty(int(blocks[s].sum()) * nnz if s in blocks else 0, dtype=dtype)
                     for s in OPERATOR_SLOTS])
    tables = correction.row_tables(dim, m if correction.systems else 0)
    main_tables = correction.deciding_tables(tables) if exact else tables
    rows = correction.row_pass(want, source)
    bounds = row_chunks(pattern.indptr, max_block_pairs)
    bad = 0
    pat = Pattern(read_only(pattern.indptr), read_only(pattern.indices),
                  read_only(pattern.self_positions), read_only(pattern.targets))
    pending = np.zeros(m, dtype=np.bool_)
    no_rows = np.empty(0, dtype=np.int64)
    # groups of at most GROUP_PAIRS pairs and at least 8 per thread, handed to the threads
    # as they come free: the pass waits for its threads once, and its last group briefly
    # (a wait per slab of rows left a thread idle 5-9 % of the time)
    group_pairs = min(GROUP_PAIRS, nnz // (8 * threads()))
    group = max(1, group_pairs // max(int(max_block_pairs), 1))
    for flags in run_rows(rows, bounds, pat, xb, prm, outs, fill, main_tables, no_rows, pending,
                          group_chunks=group,
                          progress=None if progress is None else lambda r1: progress(r1, m)):
        bad |= flags
    if pending.any():  # rows that fall back, or that the bound left undecided: their own pass
        redo = np.flatnonzero(pending).astype(np.int64)
        fallback = correction.row_pass(want, STORED, fallback=True)
        stored = no_fill(pattern.indices.dtype) if fused else fill
        for flags in run_rows(fallback, even_chunks(len(redo), FALLBACK_ROWS), pat, xb, prm,
                              outs, stored, correction.deciding_tables(tables), redo,
                              pending):
            bad |= flags
    if fused:
        pattern.filled = True
    row_systems = None
    if correction.systems:
        high = hasattr(tables, "reached")
        row_systems = RowSystems({s: tables.cond[i] for i, s in enumerate(SYSTEMS)},
                                 {s: tables.ok[i] for i, s in enumerate(SYSTEMS)},
                                 {s: tables.reached[i] for i, s in enumerate(SYSTEMS)}
                                 if high else None)
        direct = {OPERATORS[name].system for name in names}
        computed = [s for s in SYSTEMS
                    if s in direct or s in systems or s in correction.quantities(direct)]
        _messages(correction, pattern, row_systems, computed, check)
    out = {}
    for name in names:
        slot = OPERATOR_SLOTS.index(name)
        present = blocks[name]
        shape = (present.shape[0] * m, present.shape[1] * n)
        if present.size == 1:
            indices, indptr = pattern.indices, pattern.indptr
        else:
            itype = index_dtype(len(getattr(outs, name)), shape[1])
            indices, indptr = block_index_arrays(pattern.indptr, pattern.indices, n, present,
                                                 itype, max_block_pairs)
        mat = sparse.csr_array((getattr(outs, name), indices, indptr), shape=shape, copy=False)
        mat.has_canonical_format = True
        out[name] = mat
        if bad & (1 << slot):
            check_finite(name, mat, pattern)
    log.info("assembled %s (compiled): %d pairs in %.3f s", ", ".join(out), nnz,
             time.perf_counter() - t0)
    return out, row_systems
