"""SpMV time per nonzero against the memory bandwidth of a STREAM-like triad.

Two products of each matrix: scipy's (one thread) and the compiled one of
:func:`sparse_meshfree.jit.matvec` (rows over every core;
:meth:`~sparse_meshfree.Operators.apply` keeps scipy's).

The triad ``a = b + s c`` on arrays far larger than the last-level cache is
measured in the same run as the products (numpy in cache-sized chunks, so that
its temporary never leaves the cache, and one compiled loop on every core; the
faster one counts), at STREAM's 24 bytes per element. An SpMV
``y = A x`` must move at least its entries, column indices and row pointers,
``x`` once and ``y`` once (the "compulsory" bytes); counting every gather of
``x`` instead (8 bytes per nonzero) gives the "gather-counted" bandwidth, which
can exceed the triad's because ``x`` is mostly read from cache. Both are
reported; the target (SpMV at >= 60 % of the triad) is judged on the
compulsory bytes, the stricter count.
"""

from __future__ import annotations

import gc

import numpy as np

from .. import Operators, jit
from ._util import median_time, unit_lattice

__all__ = ["SIZES", "run", "triad_bandwidth"]

#: Elements per triad array: 128 MiB each, 4x a 32 MiB last-level cache.
TRIAD_ELEMENTS = 1 << 24

#: Cells per axis of the 3D lattices (delta = 1.5).
SIZES = {"small": [20], "full": [40, 100]}


def _triads(n: int):
    """The triad variants ``{name: callable}`` on fresh arrays of ``n`` elements."""
    rng = np.random.default_rng(0)
    b, c = rng.random(n), rng.random(n)
    a = np.zeros(n)
    s = 3.0
    chunk = 1 << 14  # 128 KiB: the chunk of a stays in L1/L2 between its two passes

    def numpy_triad():
        for i in range(0, n, chunk):
            out = a[i:i + chunk]
            np.multiply(c[i:i + chunk], s, out=out)
            out += b[i:i + chunk]

    jit.triad(a[:16], b[:16], c[:16], s)  # compile outside the timing
    return {"numpy": numpy_triad, "compiled": lambda: jit.triad(a, b, c, s)}


def triad_bandwidth(n: int = TRIAD_ELEMENTS, *, min_time: float = 1.0) -> dict:
    """STREAM-like triad bandwidth in bytes/s (24 bytes per element).

    Parameters
    ----------
    n : int, optional
        Elements per array (default 2^24: 128 MiB each, 4x a 32 MiB L3).
    min_time : float, optional
        Seconds of repetitions per variant.

    Returns
    -------
    dict
        ``{"numpy": bw, "compiled": bw}``.
    """
    variants = _triads(n)
    out = {}
    for name, fn in variants.items():
        out[name] = 24 * n / median_time(fn, 3, min_time=min_time)
    return out


def _bytes(a, x_len):
    y = a.shape[0] * a.data.itemsize
    base = a.data.nbytes + a.indices.nbytes + a.indptr.nbytes + y
    return base + x_len * a.data.itemsize, base + a.nnz * a.data.itemsize


def run(preset: str = "small", *, delta: float = 1.5, rounds: int = 7, progress=None) -> dict:
    """SpMV of the 3D Laplacian (float64, float32) and gradient against the triad.

    The triad (its faster variant) and each product are timed alternately,
    ``rounds`` times (each a median of 3 runs); the ratio is the median of the
    per-round ratios, so that load from other processes affects both sides.

    Returns
    -------
    dict
        ``{"triad": triad_bandwidth(), "rows": [...]}``; each row has the matrix,
        nnz, seconds per product, ns per nonzero, both bandwidths in GB/s, the
        triad's, and their ratios.
    """
    if progress:
        progress("spmv: triad")
    triad = triad_bandwidth(min_time=0.3)
    variants = _triads(TRIAD_ELEMENTS)
    best = max((k for k in triad if triad[k]), key=lambda k: triad[k])
    triad_fn = variants[best]
    triad["used"] = best
    rows = []
    for cells in SIZES[preset]:
        p = unit_lattice(3, cells, delta)
        for dtype, names in ((np.float64, ("laplacian", "gradient")),
                             (np.float32, ("laplacian",))):
            ops = Operators.from_particles(p, delta=delta, dtype=dtype)
            for name in names:
                if progress:
                    progress(f"spmv: {cells}^3 {name} {np.dtype(dtype).name}")
                a = ops.assemble(name)[name]
                x = np.random.default_rng(1).random(a.shape[1]).astype(dtype)
                compulsory, gathered = _bytes(a, len(x))
                products = {"scipy": lambda a=a, x=x: a @ x,
                            "compiled": lambda a=a, x=x: jit.matvec(a, x)}
                for product, fn in products.items():
                    fn()  # warm
                    t_spmv, t_triad = [], []
                    for _ in range(rounds):
                        t_triad.append(median_time(triad_fn, 3))
                        t_spmv.append(median_time(fn, 3))
                    t_spmv, t_triad = np.array(t_spmv), np.array(t_triad)
                    bw_triad = 24 * TRIAD_ELEMENTS / t_triad
                    sec = float(np.median(t_spmv))
                    rows.append({
                        "matrix": f"{name} {cells}^3", "dtype": np.dtype(dtype).name,
                        "product": product, "nnz": a.nnz, "seconds": sec,
                        "ns_per_nnz": sec / a.nnz * 1e9,
                        "gbs_compulsory": compulsory / sec / 1e9,
                        "gbs_gathered": gathered / sec / 1e9,
                        "triad_gbs": float(np.median(bw_triad)) / 1e9,
                        "ratio_compulsory": float(np.median(compulsory / t_spmv / bw_triad)),
                        "ratio_gathered": float(np.median(gathered / t_spmv / bw_triad))})
                del a
            del ops
            gc.collect()
    return {"triad": triad, "rows": rows}
