"""The row pass: one skeleton, every correction's row step, every requested operator.

For each target row (sequentially, in one thread) the pass gathers the pairs
and the kernel values (:func:`row_pairs`), hands the row to the correction's
step, which writes the corrected values, gradients and Laplacian weights
(:mod:`~sparse_meshfree._compiled.steps`, :mod:`~sparse_meshfree._compiled.high_order`),
and calls the writer of every requested operator (:func:`write_row`, generated
from the registry: one line per operator with a row writer), which stores the
row's entries straight into the final CSR data arrays.

:func:`row_pass` makes the pass of one correction from the skeleton by binding its
``step`` and ``make_work`` (each correction's pass is compiled on its own, so a
program compiles only what it uses): the loop over the rows :func:`_row_loop`, which
allocates nothing and is compiled without reference counting (numba's atomic counts of
the arrays of every call, on arrays all threads share, were 11 % of a Laplacian), and a
Python entry (:func:`_entry`) that allocates the chunk's scratch with numpy. Every
pass releases the GIL, and :func:`~sparse_meshfree._compiled._threads.run_rows`
calls it on contiguous ranges of rows on every thread; a row's entries depend
only on the row, so the result does not depend on the thread count or the ranges.
"""

from __future__ import annotations

import math

import numpy as np

from ..registry import OPERATORS
from .cache import compiled, compiled_with, with_constants
from .kernels import kernel_values
from .layout import read_only
from .metric import on_axis
from .pairs import gather
from .search import CELLS, FILL_ROW, LATTICE, STORED
from .structures import OPERATOR_SLOTS, SYSTEMS, Outputs, Row, Scratch, outputs_of

__all__ = ["SCRATCH_ROWS", "row_pairs", "row_pass", "row_scratch", "write_row"]

#: Scratch arrays of one row's length per thread, beside ``2 d`` gradient rows: separations
#: (3), distances, volumes, kernel values and factors, values, Laplacian, two temporaries,
#: neighbour radii, the fill's two index buffers, and the two bases of the small systems.
SCRATCH_ROWS = 3 + 4 + 4 + 1 + 2 + 2 * 9


def row_scratch(maxc, d, indices):
    """One thread's :data:`~sparse_meshfree._compiled.structures.Scratch` of a row of at
    most ``maxc`` pairs: ``sep`` ``(3, maxc)``, ``r2, bv, w, f, vals, lap, tmp, rj``
    ``(maxc,)`` each, ``grads`` ``(d, maxc)``, ``grad_s`` ``(d,)`` and the fill's
    buffers ``cols, where`` ``(maxc + 1,)`` of the indices' dtype, with ``placed``, a
    read-only view of ``where`` (what :func:`row_pairs` gathers from, so that ``gather``
    has the types of the stored pattern's read-only ``indices``: one compile for both
    sources)."""
    where = np.empty(maxc + 1, dtype=indices.dtype)
    return Scratch(np.zeros((3, maxc)), np.empty(maxc), np.empty(maxc), np.empty(maxc),
                   np.empty(maxc), np.empty(maxc), np.empty(maxc), np.empty(maxc),
                   np.empty(maxc), np.empty((d, maxc)), np.zeros(d),
                   np.empty(maxc + 1, dtype=indices.dtype), where, read_only(where))


#: The pattern's source, bound into each pass by :func:`row_pass` as a compile-time
#: constant (so a pass compiles one search's fill, or none), and its row fill.
SOURCE = STORED
FILL = None


@compiled(inline="always")
def row_pairs(r, pattern, xb, prm, fill, sc):
    """Row ``r``'s pairs and raw kernel values (filling the pattern's row first, when the
    pass fills it): the :data:`~sparse_meshfree._compiled.structures.Row` over the
    scratch ``sc``.

    ``fill`` is :meth:`~sparse_meshfree._compiled.search.SearchPlan.fill_args` of a
    search whose fill pass runs here, row by row, into the pattern's ``indices`` and
    ``self_positions`` (which ``pattern`` holds read-only views of), or
    :func:`~sparse_meshfree._compiled.search.no_fill` when the pattern is given; the
    pass's ``SOURCE`` is the search's.
    """
    arrays, cut2s, fill_indices, fill_self = fill
    xs = arrays.xs  # the cell list's sorted columns (empty for the other sources)
    k = prm.metric_exponent
    p0 = pattern.indptr[r]
    t = pattern.targets[r]
    # both sources call gather with the same types (an int64 offset, a read-only index
    # array), so that a program that assembles from both compiles it once
    if SOURCE == STORED:
        cnt = pattern.indptr[r + 1] - p0
        gather(np.int64(p0), cnt, pattern.indices, t, xb, xs, k, sc.sep, sc.r2, sc.bv,
               sc.rj)
    else:
        cnt = FILL(r, pattern.targets, xb, arrays, cut2s, pattern.indptr, fill_indices,
                   fill_self, sc.cols, sc.where)
        gather(np.int64(0), cnt, sc.placed, t, xb, xs, k, sc.sep, sc.r2, sc.bv, sc.rj)
    ri = xb[t, 0]
    u = t if prm.lengths.shape[0] > 1 else 0
    l = prm.lengths[u]
    kernel_values(prm.kernel, cnt, sc.r2, l, prm.value_scales[u], prm.gradient_scales[u], sc.w,
                  sc.f)
    cut = prm.coincidence_tolerance * l
    return Row(p0, cnt, pattern.self_positions[r] - p0, t, ri,
               on_axis(k, ri, prm.axis_tolerance * l), l, cut * cut, sc.sep, sc.r2, sc.bv, sc.w,
               sc.f, sc.rj, sc.vals, sc.grads, sc.lap, sc.tmp, sc.grad_s)


def _write_row_source(names=OPERATOR_SLOTS) -> str:
    """``write_row(outs, nnz, row, prm)``: the writer of each operator of ``names`` in
    registry order; bit ``s`` of the result is set when operator slot ``s`` stored a
    non-finite entry (``outs``: the :data:`~sparse_meshfree._compiled.structures.Outputs`,
    size 0 when not requested)."""
    lines = ["def write_row(outs, nnz, row, prm):", "    bad = 0"]
    for slot, name in enumerate(OPERATOR_SLOTS):
        if name in names:
            lines += [f"    if outs.{name}.shape[0] > 0 and not math.isfinite("
                      f"write_{name}(outs.{name}, nnz, row, prm)):",
                      f"        bad |= {1 << slot}"]
    return "\n".join([*lines, "    return bad", ""])


def _written(systems=SYSTEMS) -> list:
    """The operators whose writers read ``systems``, in registry order."""
    return [n for n in OPERATOR_SLOTS if OPERATORS[n].system in systems]


def _generated_write_row(systems=SYSTEMS):
    """The compiled :func:`write_row` of the operators whose writers read ``systems``."""
    names = _written(systems)
    tag = "".join(name[0] for name in names)
    namespace = {"__name__": __name__, "math": math, **{f"write_{name}": OPERATORS[name].writer
                                                       for name in OPERATOR_SLOTS}}
    exec(compile(_write_row_source(names), f"<sparse_meshfree_write_row_{tag}>", "exec"),
         namespace)
    fn = namespace["write_row"]
    fn.__doc__ = _write_row_source.__doc__
    fn.__qualname__ = f"write_row_{tag}"
    return compiled(fn, inline="always")


#: Every requested operator's entries of one row (generated from the registry).
write_row = _generated_write_row()


#: The pass of the rows whose step fell back (see :func:`row_pass`), bound per pass.
FALLBACK = False


def _entry(loop, make_work, qualname: str, outputs=Outputs):
    """The pass of :func:`row_pass`: a Python function that allocates the chunk's scratch
    (:func:`row_scratch`) and the step's ``work`` with numpy and calls the compiled
    ``loop`` over its rows, handing it the fields ``outputs`` of the
    :data:`~sparse_meshfree._compiled.structures.Outputs` (those the pass writes). Not
    compiled: a compiled entry linked and optimised the whole loop a second time, which was
    a fifth of a first call's compile (issue 21)."""

    def row_pass(r0, r1, pattern, xb, prm, outs, fill, tables, rows, pending):
        """Rows ``[r0, r1)`` of the requested operators, or rows ``rows[r0:r1]`` in the
        fallback pass (see :func:`~sparse_meshfree._compiled.rows.row_pass`)."""
        scratch = row_scratch(prm.max_count, prm.dim, pattern.indices)
        work = make_work(prm, tables)
        written = outputs(*(getattr(outs, name) for name in outputs._fields))
        return loop(r0, r1, pattern, xb, prm, written, fill, tables, rows, pending,
                    (scratch, work))

    row_pass.__qualname__ = row_pass.__name__ = qualname
    return row_pass


def _row_loop(r0, r1, pattern, xb, prm, outs, fill, tables, rows, pending, scratch_work):
    """Rows ``[r0, r1)`` (or ``rows[r0:r1]`` in the fallback pass), given the chunk's
    scratch and the step's ``work`` (see :func:`_entry`): compiled without reference
    counting (it allocates nothing; the caller holds every array it reads)."""
    scratch, work = scratch_work
    nnz = pattern.indices.shape[0]
    bad = 0
    for i in range(r0, r1):
        r = rows[i] if FALLBACK else i
        row = row_pairs(r, pattern, xb, prm, fill, scratch)
        if step(r, row, prm, tables, work):  # noqa: F821 - bound per correction by row_pass
            bad |= write_row(outs, nnz, row, prm)
        else:
            pending[r] = True
    return bad


def row_pass(step, make_work, name: str, systems=SYSTEMS, renormalised: bool = False,
             source: int = STORED, fallback: bool = False):
    """The compiled row pass of one correction: the skeleton with its row step bound.

    Parameters
    ----------
    step : compiled function
        ``step(r, row, prm, tables, work)``: the corrected ``row.vals``, ``row.grads``
        and ``row.lap`` of row ``r``, recording per-row results in ``tables``. It
        returns False when a system of the row needs the correction's fallback (the
        paper's Shepard kernel) and the pass is not the fallback pass (``FALLBACK``).
    make_work : compiled function
        ``make_work(prm, tables)``: the step's scratch, once per chunk of rows.
    name : str
        The step's name (its compiled cache entries carry it).
    systems : iterable of str, optional
        What the pass computes (of :data:`~sparse_meshfree._compiled.structures.SYSTEMS`):
        bound into the step, the scratch and the writer dispatch as compile-time constants
        (``VALUES``, ``GRADIENTS``, ``LAPLACIAN``), so a pass compiles only the branches it
        takes and the writers of the operators that read them.
    renormalised : bool, optional
        ``correction=1``'s renormalised Laplacian (``RENORMALISED``; else least squares).
    source : int, optional
        Where the rows' pairs come from (``SOURCE``): the given pattern
        (:data:`~sparse_meshfree._compiled.search.STORED`), or the fill of the cell list
        or lattice search (``CELLS``, ``LATTICE``) run row by row in the pass. Each
        source is its own pass, which compiles only that search's fill.
    fallback : bool, optional
        The fallback pass (``FALLBACK``): it computes the rows the main pass marked in
        ``pending``, fallback included, from the stored pattern. The main pass compiles
        no fallback: a call whose rows all have usable systems never compiles it.

    Returns
    -------
    compiled function
        ``pass(r0, r1, pattern, xb, prm, outs, fill, tables, rows, pending)`` over rows
        ``[r0, r1)``: the :data:`~sparse_meshfree._compiled.structures.Pattern`, the
        ``(N, 4)`` particles of :func:`~sparse_meshfree._compiled.pairs.pack`, the
        :data:`~sparse_meshfree._compiled.structures.Pass`, the
        :data:`~sparse_meshfree._compiled.structures.Outputs`, the ``fill`` argument of
        :func:`row_pairs`, the correction's tables, ``rows`` (int64; the fallback pass
        computes rows ``rows[r0:r1]``, the main pass does not read it) and ``pending``
        (``(M,)`` bool: the main pass marks the rows whose step returned False, and does
        not write them). Returns the bit mask of :func:`write_row`, or-ed over the rows.
    """
    systems = tuple(s for s in SYSTEMS if s in set(systems))
    flags = dict(zip(("VALUES", "GRADIENTS", "LAPLACIAN"), (s in systems for s in SYSTEMS),
                     strict=True), RENORMALISED=bool(renormalised),
                 FALLBACK=bool(fallback))
    if source not in (STORED, CELLS, LATTICE):
        raise ValueError(f"source must be STORED, CELLS or LATTICE, got {source!r}")
    if fallback and source != STORED:
        raise ValueError("the fallback pass reads the stored pattern (source=STORED)")
    tag = (f"{name}_" + "".join(k[0] for k, v in flags.items() if v)
           + ("", "_cells", "_lattice")[source])
    bound_step = compiled_with(step.py_func, flags, f"{name}_step_{tag}", inline="always")
    bound_work = with_constants(make_work.py_func, flags, f"{name}_work_{tag}")
    bound_pairs = compiled_with(row_pairs.py_func,
                                {"SOURCE": source, "FILL": FILL_ROW.get(source)},
                                f"row_pairs_{tag}", inline="always")
    loop = compiled_with(_row_loop, {"step": bound_step, "row_pairs": bound_pairs,
                                     "FALLBACK": bool(fallback),
                                     "write_row": _generated_write_row(systems)},
                         f"row_loop_{tag}", refcounts=False)
    return _entry(loop, bound_work, f"row_pass_{tag}", outputs_of(_written(systems)))
