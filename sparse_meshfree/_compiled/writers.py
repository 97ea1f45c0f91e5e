"""Compiled row writers: one small function per operator, writing one row in place.

Each writer, ``write_<operator>(out, nnz, row, prm)`` (the CSR data array, the
pattern's pairs, the :data:`~sparse_meshfree._compiled.structures.Row` and the
:data:`~sparse_meshfree._compiled.structures.Pass`), puts the entries of one target
row of its operator straight into the final CSR data array, at the positions of
:class:`~sparse_meshfree.blocks.BlockLayout`:
block ``(br, bc)`` of a block row with ``nb`` blocks holds row ``i``'s pairs at
``base_br + nb * indptr[i] + rank(bc) * count_i + (0 .. count_i - 1)``
(component-major block rows, blocks in column order). Entries are computed in
float64 and stored once in the matrix dtype. Every writer returns the sum of
the entries it stored (as stored), which is finite iff they all are (a sum of
finite entries that overflows only makes the caller search the matrix).
"""

from __future__ import annotations

from .cache import compiled
from .metric import axis_factor, divergence_factor, hoop, ratio
from .pairs import total

__all__ = ["put", "write_curl", "write_divergence", "write_gradient", "write_interpolation",
           "write_laplacian"]


@compiled(inline="always")
def put(out, start, values, cnt, sp, self_add, scale):
    """``out[start + p] = scale * values[p]`` (plus ``self_add`` at ``p = sp``); sum of stored.

    The row is written through a view of it (see :mod:`~sparse_meshfree._compiled.cache`)."""
    row = out[start:start + cnt]
    for p in range(cnt):
        row[p] = scale * values[p]
    row[sp] = scale * values[sp] + self_add
    return total(row, cnt)


@compiled(inline="always")
def write_interpolation(out, nnz, row, prm):
    """Eq. 4: the entries ``b_j W^R_ij`` of the single block."""
    return put(out, row.p0, row.vals, row.cnt, row.sp, 0.0, 1.0)


@compiled(inline="always")
def write_laplacian(out, nnz, row, prm):
    """Eq. 8 or a consistent Laplacian: off-diagonal ``L_ij`` (0 at the self pair), and
    ``-sum_j L_ij`` on the diagonal."""
    return put(out, row.p0, row.lap, row.cnt, row.sp, -total(row.lap, row.cnt), 1.0)


@compiled(inline="always")
def write_gradient(out, nnz, row, prm):
    """Eq. 5: block row ``a`` holds ``G_a,ij = b_j d_a W^R_ij``."""
    s = 0.0
    for a in range(prm.dim):
        s += put(out, a * nnz + row.p0, row.grads[a], row.cnt, row.sp, 0.0, 1.0)
    return s


@compiled(inline="always")
def write_divergence(out, nnz, row, prm):
    """Eq. 7 (``prm.consistent`` false) or the exact metric of ``correction >= 1``.

    Block ``a`` of the single block row: ``G_a,ij`` and ``-sum_j G_a,ij`` on the
    diagonal; the radial block ``a = 0`` of a radial system is weighted per pair
    by ``rho^k`` (Eq. 11; ``1 + k`` on the axis; ``rj`` the neighbours' radii)
    and on the diagonal by the axis factor, or
    (consistent) by the axis factor throughout plus the hoop term ``k / xi_1i``
    on the diagonal.
    """
    d, k, consistent = prm.dim, prm.metric_exponent, prm.consistent
    cnt, grads, axis, ri = row.cnt, row.grads, row.axis, row.ri
    start = d * row.p0
    s = 0.0
    for a in range(d):
        add = -total(grads[a], cnt)
        if a == 0 and k > 0:
            axis_f = axis_factor(k, axis)
            for p in range(cnt):
                fac = axis_f if consistent else divergence_factor(k, ratio(ri, row.rj[p], axis),
                                                                  axis)
                row.tmp[p] = grads[0, p] * fac
            add = add * axis_f + (hoop(k, ri, axis) if consistent else 0.0)
            s += put(out, start, row.tmp, cnt, row.sp, add, 1.0)
        else:
            s += put(out, start + a * cnt, grads[a], cnt, row.sp, add, 1.0)
    return s


@compiled(inline="always")
def write_curl(out, nnz, row, prm):
    """Eq. 6: ``sum_j b_j (V_i - V_j) x grad_i W^R_ij``, the formal cross product.

    Block row ``c`` (one in 2D, three in 3D) has the blocks of the two components
    ``a`` it involves, entry ``-eps_cab G_b,ij`` and ``eps_cab sum_j G_b,ij`` on
    the diagonal.
    """
    d, cnt, grads = prm.dim, row.cnt, row.grads
    rows = 1 if d == 2 else 3
    s = 0.0
    for c in range(rows):
        a1, a2 = (0, 1) if d == 2 else ((c + 1) % 3, (c + 2) % 3)
        lo = min(a1, a2)
        for a, b, eps in ((a1, a2, 1.0), (a2, a1, -1.0)):
            start = c * 2 * nnz + 2 * row.p0 + (0 if a == lo else cnt)
            s += put(out, start, grads[b], cnt, row.sp, eps * total(grads[b], cnt), -eps)
    return s
