"""The memory estimate matches what an assembly holds, and the budget stops it before."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree.memory import estimate_memory, format_bytes, parse_bytes

NAMES_3D = ["interpolation", "gradient", "curl", "divergence", "laplacian"]


def _ops(dim=3, cells=8, delta=1.5, **kw):
    p = sm.lattice([0.0] * dim, [1.0] * dim, 1.0 / cells, ghost_layers=int(np.ceil(2 * delta)))
    return sm.Operators.from_particles(p, delta=delta, **kw)


def _own_bytes(mat, pattern) -> int:
    shared = {pattern.indices.__array_interface__["data"][0],
              pattern.indptr.__array_interface__["data"][0]}
    return sum(a.nbytes for a in (mat.data, mat.indices, mat.indptr)
               if a.__array_interface__["data"][0] not in shared)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("dim", [2, 3])
def test_estimate_equals_actual_bytes(dim, dtype):
    ops = _ops(dim=dim, cells=10 if dim == 2 else 6, dtype=dtype)
    names = NAMES_3D
    before = ops.estimate_memory(*names)  # no search yet: lattice count, exact
    assert before.exact and ops._pattern is None
    mats = ops.assemble(*names)
    after = ops.estimate_memory(*names)
    assert before.n_pairs == after.n_pairs == ops.pattern.nnz
    assert before.pattern_bytes == ops.pattern.nbytes
    for est in after.operators:
        assert est.nnz == mats[est.name].nnz, est.name
        assert est.shape == mats[est.name].shape, est.name
        assert est.nbytes == _own_bytes(mats[est.name], ops.pattern), est.name


def test_dissipation_counts_a_second_matrix():
    ops = _ops()
    est = ops.estimate_memory("dissipation")
    assert [o.name for o in est.operators] == ["laplacian", "dissipation"]
    assert est.operators[1].data_bytes == ops.pattern.nnz * 8


@pytest.mark.parametrize("names", [["laplacian"], ["gradient", "curl"], NAMES_3D])
def test_peak_within_estimate(names):
    """tracemalloc's peak of search + assembly stays below the estimated total.

    The compiled code is loaded first: unpickling it from the on-disk cache allocates
    Python objects that are not the assembly's (the first test of a process to use it
    measured about 18 MiB of them).
    """
    _ops(cells=4).assemble(*names)
    ops = _ops(cells=10, max_block_pairs=1 << 14)
    est = ops.estimate_memory(*names)
    tracemalloc.start()
    ops.assemble(*names)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak <= est.total, f"peak {format_bytes(peak)} > estimate {format_bytes(est.total)}"
    # and the estimate is not a wild overshoot: the kept arrays are most of it
    kept = est.pattern_bytes + est.operator_bytes
    assert peak >= 0.9 * kept


def test_budget_stops_search_before_it_runs():
    ops = _ops(cells=10, memory_budget=10_000)
    with pytest.raises(sm.MemoryBudgetError, match=r"memory_budget=9.77 KiB") as info:
        ops.laplacian()
    assert ops._pattern is None  # nothing was searched or allocated
    assert "pattern" in str(info.value) and "laplacian" in str(info.value)


def test_budget_stops_assembly_but_keeps_what_fits():
    ops = _ops(cells=10, memory_budget="1 GiB")
    ops.pattern  # noqa: B018 - run the search
    ops.memory_budget = int(ops.estimate_memory("laplacian").total * 1.05)
    ops.laplacian()  # fits
    with pytest.raises(sm.MemoryBudgetError, match="assembling curl"):
        ops.curl()
    assert ops.assembled == ("laplacian",)


def test_budget_stops_new_dissipation_but_not_in_place():
    ops = _ops(cells=10, memory_budget="1 GiB")
    est = ops.estimate_memory("dissipation")
    ops.laplacian()
    budget = est.pattern_bytes + est.operators[0].nbytes + 1000
    ops.memory_budget = budget
    with pytest.raises(sm.MemoryBudgetError, match="a new dissipation matrix"):
        ops.dissipation(1.0)
    # with room for one D(lam), later lambdas can reuse it in place
    ops.memory_budget = budget + est.operators[1].nbytes
    d = ops.dissipation(1.0)
    ops.memory_budget = budget + est.operators[1].nbytes // 2
    assert ops.dissipation(2.0, out=d) is d


def test_estimate_before_search_on_a_cloud_is_sampled():
    rng = np.random.default_rng(0)
    pts = rng.uniform(size=(6000, 2))
    ops = sm.Operators(pts, 1.0 / 6000, h=6000 ** -0.5, delta=1.5)
    est = ops.estimate_memory("laplacian")
    assert not est.exact
    assert abs(est.n_pairs - ops.pattern.nnz) <= 0.1 * ops.pattern.nnz
    assert ops.estimate_memory("laplacian").exact  # once the pattern exists


def test_estimate_table_lists_every_item():
    text = str(_ops().estimate_memory("laplacian", "gradient"))
    for word in ("pattern", "laplacian", "gradient", "workspace", "total", "exact"):
        assert word in text


def test_int64_indices_beyond_int32():
    est = estimate_memory(n_pairs=3 * 2**30, n_targets=10**7, n_columns=10**7, dim=3,
                          names=["laplacian"])
    assert est.pattern_bytes >= 3 * 2**30 * 8


@pytest.mark.parametrize("text, value", [("8 GiB", 8 * 2**30), ("500MB", 500 * 10**6),
                                         ("1e9", 10**9), (" 2 kib ", 2048), (4096, 4096)])
def test_parse_bytes(text, value):
    assert parse_bytes(text) == value


@pytest.mark.parametrize("bad, err, match", [
    ("lots", ValueError, "memory_budget='lots' is not a byte count"),
    ("5 parsecs", ValueError, "is not a byte count"),
    (-1, ValueError, "memory_budget must be finite and > 0, got -1"),
    (True, TypeError, "memory_budget must be a byte count"),
    ([1], TypeError, "memory_budget must be a byte count"),
])
def test_parse_bytes_errors(bad, err, match):
    with pytest.raises(err, match=match):
        parse_bytes(bad)
    with pytest.raises(err, match=match):
        _ops(memory_budget=bad)


def test_dissipation_in_place_equals_fresh():
    ops = _ops(cells=6)
    rng = np.random.default_rng(2)
    lam1, lam2 = rng.uniform(1, 2, ops.n_particles), rng.uniform(1, 2, ops.n_particles)
    d = ops.dissipation(lam1)
    fresh = ops.dissipation(lam2)
    again = ops.dissipation(lam2, out=d)
    assert again is d
    np.testing.assert_array_equal(d.data, fresh.data)
    with pytest.raises(ValueError, match="out must be a matrix returned by this object"):
        ops.dissipation(lam2, out=ops.laplacian())
    with pytest.raises(ValueError, match="out must be a matrix returned by this object"):
        ops.dissipation(lam2, out=_ops(cells=6).dissipation(lam2))


def test_memory_command(capsys):
    from sparse_meshfree.cli import main

    assert main(["memory", "--dim", "2", "--h", "0.05", "laplacian", "gradient"]) == 0
    out = capsys.readouterr().out
    assert "gradient" in out and "exact pair count" in out
