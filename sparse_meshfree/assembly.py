"""One pass over the neighbour pattern that writes several operators at once.

Each operator is declared in :mod:`~sparse_meshfree.registry` (its block
layout) and written by its :mod:`~sparse_meshfree.writers` class (the values
of its entries for one :class:`~sparse_meshfree.pairs.PairBlock`).
:func:`assemble` evaluates the kernel once per block and feeds every requested
writer, so that operators requested together share the neighbour search and
the kernel evaluation, and peak memory is the final arrays plus one block of
pairs.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from scipy import sparse

from .blocks import BlockLayout
from .pairs import PairBlock
from .registry import OPERATOR_NAMES, OPERATORS
from .writers import curl_components

__all__ = ["CONSISTENT_WRITERS", "DEFAULT_BLOCK_PAIRS", "OPERATOR_NAMES", "WRITERS", "assemble",
           "check_finite", "curl_components", "writers_for"]

log = logging.getLogger(__name__)

#: Default pairs per assembly block (measured fastest on 3D lattices: the
#: per-pair temporaries of a block stay in cache).
DEFAULT_BLOCK_PAIRS = 1 << 16


def _writers(scheme: str) -> dict:
    return {name: spec.writer(scheme) for name, spec in OPERATORS.items() if spec.writers}


#: Writers of the paper's scheme (orders ``None`` and ``0``), by operator.
WRITERS = _writers("paper")

#: Writers of the consistent corrections (``correction.order >= 1``), by operator.
CONSISTENT_WRITERS = _writers("consistent")


def writers_for(correction) -> dict:
    """The writer class of each assembled operator for ``correction``.

    Parameters
    ----------
    correction : Correction

    Returns
    -------
    dict of str to type
        :data:`WRITERS` or :data:`CONSISTENT_WRITERS`, by ``correction.scheme``.
    """
    return _writers(correction.scheme)


def check_finite(name: str, matrix: sparse.csr_array, pattern) -> None:
    """Raise ``ValueError`` if an assembled matrix has a non-finite entry (never return one).

    Every entry is finite for inputs of a sensible scale; an ``Inf`` or ``NaN``
    means that an intermediate quantity overflowed (e.g. volumes near 1e308, or
    entries beyond the float32 range with ``dtype=float32``).

    Parameters
    ----------
    name : str
        Operator name, for the message.
    matrix : csr_array
        Its rows are blocks of ``pattern``'s rows (component-major).
    pattern : NeighbourPattern
    """
    data = matrix.data
    # fast path: a sum is finite iff every entry is (an overflowing sum of finite entries
    # is rechecked entry by entry)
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


def assemble(pattern, components, volumes, kernel, smoothing_length, correction, coords,
             names, *, dtype=np.float64, max_block_pairs: int = DEFAULT_BLOCK_PAIRS,
             progress=None) -> dict[str, sparse.csr_array]:
    """Assemble the operators ``names`` in one blocked pass over ``pattern``.

    Parameters
    ----------
    pattern : NeighbourPattern
        Target-neighbour pairs, ``(M, N)``.
    components : (d, N) float array
        Particle coordinates.
    volumes : (N,) float array
        Particle volumes.
    kernel : Kernel
    smoothing_length : float
    correction : Correction
    coords : CoordinateSystem
    names : iterable of str
        Operators with a writer (see :mod:`~sparse_meshfree.registry`; the writer
        classes are those of ``correction.scheme``).
    dtype : numpy dtype, optional
        Dtype of the matrix entries (values are computed in float64).
    max_block_pairs : int, optional
        Pairs per block: bounds the temporaries (about 40 per-pair arrays of
        8 bytes for the heaviest operators); the default keeps them in the
        processor's L2/L3 cache, which is faster than larger blocks.
    progress : callable, optional
        Called as ``progress(rows_done, rows_total)`` after each block.

    Returns
    -------
    dict of str to csr_array
    """
    dim = components.shape[0]
    t0 = time.perf_counter()
    writers = {}
    for name in names:
        spec = OPERATORS[name]
        layout = BlockLayout(pattern, spec.present(dim))
        writers[name] = spec.writer(correction.scheme)(layout, dtype, coords)
    m = pattern.shape[0]
    vol = np.asarray(volumes)
    if vol.ndim and vol.size and (vol == vol.flat[0]).all():
        vol = vol.flat[0]  # equal volumes: PairBlock skips the per-pair gather
    for start, stop in pattern.row_blocks(max_block_pairs):
        blk = PairBlock(pattern, components, vol, kernel, smoothing_length, correction,
                        start, stop)
        for w in writers.values():
            w.write(blk)
        if progress is not None:
            progress(stop, m)
    out = {name: w.finish() for name, w in writers.items()}
    for name, mat in out.items():
        if writers[name].suspect:
            check_finite(name, mat, pattern)
    log.info("assembled %s: %d pairs in %.3f s", ", ".join(out), pattern.nnz,
             time.perf_counter() - t0)
    return out
