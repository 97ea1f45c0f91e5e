"""The named structures the row passes read: parameters, pattern, one row, outputs.

Compiled functions take these named tuples instead of packed parameter
arrays (``prm.max_condition``, not ``fp[4]``); numba passes them by value
and caches the functions that take them like any other argument type.
"""

from __future__ import annotations

from collections import namedtuple

from ..registry import OPERATORS

__all__ = ["OPERATOR_SLOTS", "SYSTEMS", "Outputs", "Pass", "Pattern", "Row", "Scratch",
           "outputs_of"]

#: The corrected quantities of a row (and the correction systems that give them): values
#: ``b_j W^R_ij``, gradients ``b_j grad_i W^R_ij``, the Laplacian's pair weights.
SYSTEMS = ("interpolation", "gradient", "laplacian")

#: The parameters of one assembly pass.
#:
#: ``kernel`` (the kernel's compiled row callback); per particle (``(N,)``, or ``(1,)``
#: for one smoothing length everywhere) ``lengths`` ``l_i`` and the kernel's
#: ``value_scales`` / ``gradient_scales`` (``sigma_d / l_i^d``, ``sigma_d / l_i^(d+2)``):
#: row ``i`` takes its target's (the *gather* support, see ``docs/graded.md``);
#: ``coincidence_tolerance`` and ``axis_tolerance`` (in units of ``l_i``),
#: ``max_condition``, ``dim`` ``d``, ``metric_exponent`` ``k``,
#: ``exact`` (exact condition numbers), ``max_count`` (longest row), ``consistent`` (the
#: writers' exact-metric scheme). What a pass computes is bound at compile time
#: (:func:`~sparse_meshfree._compiled.rows.row_pass`).
Pass = namedtuple("Pass", [
    "kernel", "lengths", "value_scales", "gradient_scales", "coincidence_tolerance",
    "axis_tolerance", "max_condition", "dim", "metric_exponent", "exact", "max_count",
    "consistent"])

#: The neighbour pattern (read-only CSR arrays): ``indptr``, ``indices``,
#: ``self_positions`` and ``targets`` (the particle of each row).
Pattern = namedtuple("Pattern", ["indptr", "indices", "self_positions", "targets"])

#: One thread's scratch of a row of at most ``max_count`` pairs (see
#: :func:`~sparse_meshfree._compiled.rows.row_scratch`).
Scratch = namedtuple("Scratch", ["sep", "r2", "bv", "w", "f", "vals", "lap", "tmp", "rj",
                                 "grads", "grad_s", "cols", "where", "placed"])

#: One target row: ``p0`` (its first entry), ``cnt`` (pairs), ``sp`` (the self pair's
#: local index), ``t`` (the target particle), ``ri`` (its ``xi_1``), ``axis`` (on the
#: axis), ``l`` (its smoothing length), ``cut2`` (``(COINCIDENCE_TOLERANCE l)^2``),
#: and the scratch arrays holding its pairs: ``sep`` (``(3, P)``: ``r_ij``),
#: ``r2``, ``bv`` (``b_j``), ``w``, ``f`` (kernel values and ``w'/q`` factors), ``rj``
#: (the neighbours' ``xi_1``), and the corrected outputs ``vals`` (``b_j W^R_ij``),
#: ``grads`` (``(d, P)``: ``b_j grad_i W^R_ij``), ``lap`` (Laplacian pair weights),
#: with ``tmp`` and ``grad_s`` scratch.
Row = namedtuple("Row", ["p0", "cnt", "sp", "t", "ri", "axis", "l", "cut2", "sep", "r2", "bv",
                         "w", "f", "rj", "vals", "grads", "lap", "tmp", "grad_s"])

#: The operators with a row writer, in the registry's order: the fields of :data:`Outputs`.
OPERATOR_SLOTS = tuple(name for name, spec in OPERATORS.items() if spec.writer is not None)

#: The CSR data arrays of the operators with a row writer (size 0: not requested).
Outputs = namedtuple("Outputs", OPERATOR_SLOTS)


def outputs_of(names) -> type:
    """The named tuple of the :data:`Outputs` fields ``names`` (those a row pass writes: a
    pass takes only the arrays it reads, since numba's compile grows faster than the
    number of array arguments, ``benchmarks/bench_compile_arguments.py``).

    Made once per process and kept in this module under its name, so that numba's cache,
    which names argument types by module and name, finds it again in the next process.

    Parameters
    ----------
    names : iterable of str
        Fields of :data:`Outputs`, in its order.

    Returns
    -------
    type
        ``Outputs_<names joined by _>`` (``Outputs`` itself for every field).
    """
    names = tuple(names)
    if names == OPERATOR_SLOTS:
        return Outputs
    if not set(names) <= set(OPERATOR_SLOTS):
        raise ValueError(f"not fields of Outputs: {sorted(set(names) - set(OPERATOR_SLOTS))}")
    label = "_".join(("Outputs", *names))
    cls = globals().get(label)
    if cls is None:
        cls = namedtuple(label, names, module=__name__)
        globals()[label] = cls
    return cls
