"""The compiled steps of one Laplacian row, each timed alone: nanoseconds per pair.

A row of the correction=0 (Shepard) Laplacian is a chain of short loops over the row's
pairs: the kernel values (:func:`~sparse_meshfree._compiled.kernels.kernel_values`), the
Shepard sums (:func:`~sparse_meshfree._compiled.pairs.shepard_sums`), the Brookshaw
weights (:func:`~sparse_meshfree._compiled.corrections.brookshaw_weights`), the Eq. 8
weights (:func:`~sparse_meshfree._compiled.laplacians.paper_weights`), the diagonal's sum
and the store into the CSR data (:func:`~sparse_meshfree._compiled.writers.put`). This
times each one on a real row (the middle particle of a 3D 30 %-jittered lattice at delta
= 1.5), called ``--rows`` times in a compiled loop, so that the row stays in the cache and
the figure is the step's arithmetic alone (the store writes each row in turn into data of
the CSR's size, as the pass does); minimum of ``--repeat`` runs.

Two references for the Brookshaw weights, compiled here without the cache: the same
function under numba's default error model (``"python"``: every divisor tested for zero,
which the package's :data:`~sparse_meshfree._compiled.cache.ERROR_MODEL` turns off), and
the loop as it was written before 2026-12-21 (``r_ij . grad S_i`` summed into ``out`` in
one pass per axis, then a second loop) under that default. All three give the same bits
(checked below). And one for the store: the row indexed ``out[start + p]``, as
``writers.put`` did before 2026-12-21, where it now indexes a view of the row (see
:mod:`sparse_meshfree._compiled.cache` for both rules).

The last two lines time the CSR product (``products.csr_matvec``, what
:func:`sparse_meshfree.jit.matvec` runs on every thread; ``Operators.apply`` uses
scipy's) on one thread against its loop as it was before 2026-12-21, on the Laplacian of
a ``--cells``^3 jittered cloud.

Run:  python benchmarks/bench_row_steps.py [--rows 512000] [--repeat 5] [--cells 64]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numba
import numpy as np

from sparse_meshfree._compiled.corrections import brookshaw_weights
from sparse_meshfree._compiled.kernels import kernel_scales, kernel_values
from sparse_meshfree._compiled.laplacians import paper_weights
from sparse_meshfree._compiled.pairs import shepard_sums, total
from sparse_meshfree._compiled.products import csr_matvec
from sparse_meshfree._compiled.writers import put
from sparse_meshfree.kernels import CubicSpline

#: The package's function under numba's default error model.
brookshaw_python_errors = numba.njit(inline="always", error_model="python")(
    brookshaw_weights.py_func)


@numba.njit(inline="always", error_model="python")
def brookshaw_in_passes(corr, cnt, d, sep, r2, bv, w, f, inv_s, grad_s, cut2, out):
    """The Shepard branch (``corr`` is not read) of ``brookshaw_weights`` before 2026-12-21
    (reference)."""
    for p in range(cnt):
        out[p] = 0.0
    for a in range(d):
        gs = grad_s[a]
        for p in range(cnt):
            out[p] += sep[a, p] * gs
    for p in range(cnt):
        s = r2[p]
        near = s < cut2
        fp = f[p] * (s / cut2) if near else f[p]
        rdot = (out[p] / (cut2 if near else s)) * (w[p] * inv_s)
        out[p] = ((fp - rdot) * inv_s) * bv[p]


@numba.njit(nogil=True)
def _kernel(rows, kern, cnt, r2, l, s0, s1, w, f):
    for _ in range(rows):
        kernel_values(kern, cnt, r2, l, s0, s1, w, f)


@numba.njit(nogil=True)
def _shepard(rows, cnt, d, sep, bv, w, f, grad_s, tmp):
    s = 0.0
    for _ in range(rows):
        s += shepard_sums(cnt, d, sep, bv, w, f, grad_s, tmp)
    return s


def _repeated_brookshaw(weights):
    """A compiled loop calling the Brookshaw function ``weights`` (the package's, or a
    reference of the same signature) ``rows`` times on the Shepard branch."""

    @numba.njit(nogil=True)
    def repeated(rows, cnt, d, sep, r2, bv, w, f, inv_s, grad_s, cut2, out):
        for _ in range(rows):
            weights(0, cnt, d, sep, r2, bv, w, f, inv_s, grad_s, cut2, out)

    return repeated


@numba.njit(nogil=True)
def _paper(rows, cnt, d, sep, r2, rj, brook, out):
    for _ in range(rows):
        paper_weights(cnt, 0, d, 0.0, False, sep, r2, rj, brook, out)


@numba.njit(inline="always")
def put_indexed(out, start, values, cnt, sp, self_add, scale):
    """``writers.put`` before 2026-12-21: ``out[start + p]`` (reference)."""
    for p in range(cnt):
        out[start + p] = scale * values[p]
    out[start + sp] = scale * values[sp] + self_add
    return total(out[start:start + cnt], cnt)


def _repeated_store(write):
    """A compiled loop storing a row with ``write`` (``put``, or the reference of its
    signature) into each of ``rows`` rows in turn, starts read from ``indptr``."""

    @numba.njit(nogil=True)
    def repeated(rows, indptr, cnt, sp, lap, data):
        s = 0.0
        for i in range(rows):
            s += write(data, indptr[i], lap, cnt, sp, -total(lap, cnt), 1.0)
        return s

    return repeated


def _best(fn, repeat: int) -> float:
    """The least of ``repeat`` wall times of ``fn()`` [s]."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


@numba.njit(nogil=True)
def csr_matvec_indexed(r0, r1, indptr, indices, data, x, y):
    """``products.csr_matvec`` before 2026-12-21: ``data[k]`` for ``k`` in the row's range
    (reference)."""
    for i in range(r0, r1):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += data[k] * x[indices[k]]
        y[i] = s


def products(cells: int, repeat: int) -> tuple[str, bool]:
    """Table rows of the CSR product ``y = L x`` of a ``cells^3`` jittered cloud's Laplacian
    (one thread), the package's against the indexed reference, and whether they agree."""
    import sparse_meshfree as sm
    from sparse_meshfree.bench._worker import _cloud

    pts, vol, h = _cloud(cells, 0.3)
    lap = sm.Operators(pts, vol, h=h, delta=1.5).laplacian()
    x = np.random.default_rng(0).uniform(size=lap.shape[1])
    ys = {}
    lines = []
    for name, fn in (("CSR product y = L x (one thread)", csr_matvec),
                     ("the same, indexed data[k] (before 2026-12-21)", csr_matvec_indexed)):
        y = np.empty(lap.shape[0])
        fn(0, lap.shape[0], lap.indptr, lap.indices, lap.data, x, y)
        best = _best(lambda fn=fn, y=y: fn(0, lap.shape[0], lap.indptr, lap.indices,
                                            lap.data, x, y), repeat)
        ys[name] = y
        lines.append(f"| {name}, {cells}^3 cloud, {lap.nnz:,} nonzeros | {best:.3f} | "
                     f"{best / lap.nnz * 1e9:.2f} |")
    a, b = ys.values()
    return "\n".join(lines), bool(np.array_equal(a, b))


def row(cells: int = 12, delta: float = 1.5):
    """One row's scratch, as the pass fills it: the middle particle of a ``cells^3``
    lattice jittered by 30 % (spacing ``h``, smoothing length ``delta h``)."""
    rng = np.random.default_rng(0)
    h = 1.0 / cells
    g = (np.arange(cells) + 0.5) * h
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x += rng.uniform(-0.15, 0.15, x.shape) * h
    l = delta * h
    t = int(np.argmin(((x - 0.5) ** 2).sum(1)))
    r = x[t] - x
    r2 = (r * r).sum(1)
    near = np.flatnonzero(r2 < (2 * l) ** 2)
    cnt = len(near)
    sep = np.ascontiguousarray(r[near].T)
    r2 = sep[0] * sep[0] + sep[1] * sep[1] + sep[2] * sep[2]
    bv = np.full(cnt, h ** 3)
    kern = CubicSpline()
    s0, s1 = kernel_scales(kern, 3, l)
    w, f = np.empty(cnt), np.empty(cnt)
    return dict(cnt=cnt, sp=int(np.flatnonzero(near == t)[0]), sep=sep, r2=r2, bv=bv, w=w,
                f=f, l=l, s0=s0, s1=s1, kern=kern.row_function, cut2=(1e-9 * l) ** 2)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=512_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--cells", type=int, default=64,
                        help="particles a side of the CSR product's cloud")
    args = parser.parse_args(argv)
    z = row()
    cnt, d, n = z["cnt"], 3, args.rows
    sep, r2, bv, w, f = z["sep"], z["r2"], z["bv"], z["w"], z["f"]
    grad_s, tmp, rj = np.zeros(d), np.empty(cnt), np.empty(cnt)
    brook, ref, lap = np.empty(cnt), np.empty(cnt), np.empty(cnt)
    ref_errors = np.empty(cnt)
    data = np.zeros(n * cnt)  # the CSR data of ``--rows`` rows, touched once here
    indptr = (np.arange(n + 1) * cnt).astype(np.int32)  # the rows' starts, read as the pass does
    kernel_values_args = (cnt, r2, z["l"], z["s0"], z["s1"], w, f)
    _kernel(1, z["kern"], *kernel_values_args)
    inv_s = 1.0 / _shepard(1, cnt, d, sep, bv, w, f, grad_s, tmp)
    loops = {fn: _repeated_brookshaw(fn) for fn in (brookshaw_weights,
                                                    brookshaw_python_errors,
                                                    brookshaw_in_passes)}
    loops.update({fn: _repeated_store(fn) for fn in (put, put_indexed)})
    brookshaw_args = (cnt, d, sep, r2, bv, w, f, inv_s, grad_s, z["cut2"])
    steps = {
        "kernel values": lambda k: _kernel(k, z["kern"], *kernel_values_args),
        "Shepard sums": lambda k: _shepard(k, cnt, d, sep, bv, w, f, grad_s, tmp),
        "brookshaw": lambda k: loops[brookshaw_weights](k, *brookshaw_args, brook),
        "brookshaw, numba's default error model":
            lambda k: loops[brookshaw_python_errors](k, *brookshaw_args, ref_errors),
        "brookshaw before 2026-12-21 (axes in passes, default error model)":
            lambda k: loops[brookshaw_in_passes](k, *brookshaw_args, ref),
        "Eq. 8 weights": lambda k: _paper(k, cnt, d, sep, r2, rj, brook, lap),
        "diagonal and store (each row in turn, into CSR-sized data)":
            lambda k: loops[put](k, indptr, cnt, z["sp"], lap, data),
        "the same, the row indexed out[start + p] (before 2026-12-21)":
            lambda k: loops[put_indexed](k, indptr, cnt, z["sp"], lap, data),
    }
    for fn in steps.values():  # compile, and fill the outputs
        fn(1)
    same = np.array_equal(brook, ref) and np.array_equal(brook, ref_errors)
    print(f"one row of {cnt} pairs (3D, 30 % jitter, delta 1.5), {n:,} times; "
          f"min of {args.repeat}; numba threads not used")
    print("| step | s per row pass (or product) | ns/pair (or per nonzero) |\n|---|---|---|")
    for name, fn in steps.items():
        best = _best(lambda fn=fn: fn(n), args.repeat)
        print(f"| {name} | {best:.3f} | {best / n / cnt * 1e9:.2f} |")
    table, same_y = products(args.cells, args.repeat)
    print(table)
    print(f"\nthe three Brookshaw loops give the same bits: {same}; the two CSR products: "
          f"{same_y}")
    return 0 if same and same_y else 1


if __name__ == "__main__":
    sys.exit(main())
