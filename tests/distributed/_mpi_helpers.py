"""Helpers of the distributed tests: random splits, collective verdicts, CSR comparison."""

from __future__ import annotations

import numpy as np


def pieces(n: int, size: int, seed: int, *, empty_rank: int | None = None) -> list[np.ndarray]:
    """A random split of ``range(n)`` into ``size`` pieces of random sizes (alike on all ranks)."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    cuts = np.sort(rng.integers(0, n + 1, size - 1))
    out = np.split(perm, cuts)
    if empty_rank is not None and size > 1:
        k = empty_rank % size
        out[(k + 1) % size] = np.concatenate([out[(k + 1) % size], out[k]])
        out[k] = perm[:0]
    return out


def verdict(comm, check) -> None:
    """Run ``check()`` (a message, or None when fine) on rank 0; assert on every rank."""
    message = None
    if comm.rank == 0:
        try:
            message = check()
        except Exception as exc:  # reported on every rank, not only on rank 0
            message = f"{type(exc).__name__}: {exc}"
    message = comm.bcast(message, root=0)
    assert message is None, message


def compare_csr(got, want, rtol: float = 1e-14) -> str | None:
    """None when ``got`` has ``want``'s shape and pattern and entries to ``rtol`` x max|want|."""
    if got.shape != want.shape:
        return f"shape {got.shape} != {want.shape}"
    want = want.copy()
    want.sort_indices()
    if not (np.array_equal(got.indptr, want.indptr) and np.array_equal(got.indices, want.indices)):
        rows = np.flatnonzero(np.diff(got.indptr) != np.diff(want.indptr))
        return (f"pattern differs: nnz {got.nnz} vs {want.nnz}; rows with other counts: "
                f"{rows[:5].tolist()}")
    scale = float(np.abs(want.data).max(initial=0.0))
    err = float(np.abs(got.data - want.data).max(initial=0.0))
    if err > rtol * scale:
        return f"entries differ by {err:.3g} (relative {err / scale:.3g} > {rtol:g})"
    return None
