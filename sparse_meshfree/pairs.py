"""Pairs of the neighbour pattern: the near-coincidence rule shared by every scheme.

For the pairs of a target row the compiled row pass
(:mod:`sparse_meshfree._compiled.pairs`) gathers the separations
``r_ij = x_i - x_j``, the neighbour volumes ``b_j`` and the raw kernel values;
the corrections (:mod:`~sparse_meshfree.correction`) turn them into the
corrected ones. Every Brookshaw-type weight divides by ``|r_ij|^2``, and this
module states how pairs at (or near) zero separation are treated.
"""

from __future__ import annotations

__all__ = ["COINCIDENCE_TOLERANCE"]

#: Pairs closer than ``COINCIDENCE_TOLERANCE * l`` are *near-coincident*: the
#: ``1 / |r_ij|^2`` of every Brookshaw-type weight (Eqs. 8-9 and the consistent
#: Laplacians) becomes ``1 / max(|r_ij|^2, (COINCIDENCE_TOLERANCE l)^2)``, so their
#: weight fades to the coincident value 0 as ``r_ij -> 0`` instead of growing like
#: ``1 / r_ij`` (the Shepard term ``W^R r . grad S / (S r^2)``). Below the smallest
#: separation of any lattice or of any lattice jittered by up to 45 % of ``h``
#: (``0.1 h >= 0.033 l`` for ``delta <= 3``), so those are unchanged.
COINCIDENCE_TOLERANCE = 1e-3
