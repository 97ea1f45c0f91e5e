"""The compiled (numba) pipeline: reference agreement, thread independence, small systems."""

from __future__ import annotations

import types

import numpy as np
import pytest
from _reference import evaluate, evaluate_first_order
from cases import CASES

import sparse_meshfree as sm
from sparse_meshfree._compiled import linalg as _linalg
from sparse_meshfree._compiled.cache import compiled
from sparse_meshfree._compiled.search import sort_pairs as _sort_pairs
from sparse_meshfree.assembly import run_pass
from sparse_meshfree.correction import get_correction
from sparse_meshfree.neighbours import find_neighbours
from sparse_meshfree.registry import get_operator

NAMES = ("interpolation", "gradient", "curl", "divergence", "laplacian")

#: Python-callable copies of helpers that the passes call from compiled code only
#: (``compiled(python=False)``: no CPython wrapper).
sort_pairs = compiled(_sort_pairs.py_func)
linalg = types.SimpleNamespace(**{name: compiled(getattr(_linalg, name).py_func) for name in (
    "symmetric_condition", "general_condition", "solve_symmetric", "solve_general",
    "certify_symmetric")})


def _assemble(ops, names=NAMES, **kw):
    names = [n for n in names if n != "curl" or ops.dim > 1]
    return run_pass(ops.pattern, ops.particles.points, ops.particles.volumes, ops.kernel,
                    ops.smoothing_length, ops.correction, ops.coords, names, **kw)


def condition_numbers(a, *, symmetric=False):
    """The rule of the correction matrices, with numpy's LAPACK (the oracle of ``linalg``)."""
    finite = np.isfinite(a).all(axis=(1, 2))
    safe = np.where(finite[:, None, None], a, 0.0)
    if symmetric:
        ev = np.linalg.eigvalsh(safe)
        lo, hi = ev[:, 0], np.abs(ev).max(axis=1)
    else:
        sv = np.linalg.svd(safe, compute_uv=False)
        lo, hi = sv[:, -1], sv[:, 0]
    out = np.full(a.shape[0], np.inf)
    good = finite & (lo > 0.0)
    out[good] = np.maximum(hi[good], 1.0) / lo[good]
    return out


def _fields(case, seed=0):
    rng = np.random.default_rng(seed)
    n, d = case.points.shape
    return {"f": rng.normal(size=n), "V": rng.normal(size=(n, d)),
            "lam": rng.uniform(0.5, 2.0, size=n), "phi": rng.normal(size=n)}


def _applied(mats, ops, fl):
    d, m = ops.dim, ops.n_targets
    v = sm.stack_components(fl["V"])
    lap = mats["laplacian"]
    lam, phi = fl["lam"], fl["phi"]
    # D(lam) phi = [lam_t L phi + L (lam phi) - phi_t L lam] / 2 for any L with zero row sums
    t = ops.targets
    out = {"interpolation": mats["interpolation"] @ fl["f"],
           "gradient": sm.split_components(mats["gradient"] @ fl["f"], d),
           "divergence": mats["divergence"] @ v, "laplacian": lap @ fl["f"],
           "dissipation": 0.5 * (lam[t] * (lap @ phi) + lap @ (lam * phi) - phi[t] * (lap @ lam))}
    if d > 1:
        out["curl"] = sm.split_components(mats["curl"] @ v, 1 if d == 2 else 3)
    assert all(len(val) == m for val in out.values())
    return out


@pytest.mark.parametrize("kernel", ["cubic_spline", "quintic_spline", "wendland_c2"])
@pytest.mark.parametrize("correction", [None, 0, 1, "renormalised"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_matches_reference(name, correction, kernel):
    """Every operator of every case, kernel and correction against the pair-by-pair oracle."""
    case = CASES[name]()
    corr = sm.FirstOrder(laplacian="renormalised") if correction == "renormalised" else correction
    ops = case.operators(kernel=kernel, correction=corr)
    mats, _ = _assemble(ops)
    fl = _fields(case)
    args = (case.points, case.volumes, case.h, case.delta, case.coords, kernel)
    if correction in (None, 0):
        ref = evaluate(*args, correction, case.targets, fl["f"], fl["V"], fl["lam"], fl["phi"])
        rtol = 1e-12
    else:
        ref = evaluate_first_order(*args, case.targets, fl["f"], fl["V"], fl["lam"], fl["phi"],
                                   laplacian=corr.laplacian if correction != 1 else
                                   "least_squares")
        rtol = 1e-11  # the oracle solves the same small systems another way
    for op, value in _applied(mats, ops, fl).items():
        want = ref[op].reshape(value.shape)
        err = np.abs(value - want).max() / np.abs(want).max()
        assert err <= rtol, f"{name} {kernel} c={correction} {op}: relative error {err:.2e}"


@pytest.mark.parametrize("correction", [None, 0, 1, "renormalised"])
def test_independent_of_threads(monkeypatch, correction):
    """1, 2 and 3 threads, chunks of 1 to 4096 pairs: the same bits."""
    corr = sm.FirstOrder(laplacian="renormalised") if correction == "renormalised" else correction
    p = sm.jittered_lattice([0.0] * 3, [1.0] * 3, 1 / 12, 0.3, seed=1)
    ops = sm.Operators(p.points, p.volumes, h=1 / 12, delta=1.5, correction=corr)
    runs = []
    for threads, pairs in (("1", 1 << 16), ("2", 1 << 16), ("3", 97), ("2", 4096)):
        monkeypatch.setenv("SPARSE_MESHFREE_THREADS", threads)
        runs.append(_assemble(ops, max_block_pairs=pairs)[0])
    for other in runs[1:]:
        for name, mat in runs[0].items():
            assert np.array_equal(mat.data, other[name].data), name
            assert np.array_equal(mat.indices, other[name].indices), name


@pytest.mark.parametrize("threads", ["1", "2", "3"])
def test_pass_reports_its_groups_in_row_order(monkeypatch, threads):
    """A pass reports ``progress(rows_done, rows)`` after each group of chunks, rows done
    rising to every row, whatever thread finishes first; the groups cover the rows."""
    from sparse_meshfree import assembly
    from sparse_meshfree._compiled._threads import run_rows

    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", threads)
    p = sm.jittered_lattice([0.0] * 3, [1.0] * 3, 1 / 10, 0.3, seed=3)
    ops = sm.Operators(p.points, p.volumes, h=1 / 10, delta=1.5)
    monkeypatch.setattr(assembly, "GROUP_PAIRS", 4096)
    seen = []
    _assemble(ops, ["laplacian"], max_block_pairs=1024,
              progress=lambda done, total: seen.append((done, total)))
    m = ops.pattern.shape[0]
    assert len(seen) >= ops.pattern.nnz // 4096 - 1
    assert [d for d, _ in seen] == sorted({d for d, _ in seen}) and seen[-1] == (m, m)
    assert all(total == m for _, total in seen)
    # run_rows: one call per group of chunks, results and progress in row order
    bounds = np.arange(0, 101, 10)
    ends = []
    got = run_rows(lambda r0, r1: (r0, r1), bounds, group_chunks=3, progress=ends.append)
    assert got == [(0, 30), (30, 60), (60, 90), (90, 100)] and ends == [30, 60, 90, 100]


def _same_pattern(a, b):
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("indptr", "indices", "self_positions", "targets"))


@pytest.mark.parametrize("correction", [0, 1, 3])
def test_filled_in_pass_equals_stored_in_every_coordinate_system(case, correction,
                                                                  compiled_search):
    """Every small particle set (1D-3D, Cartesian, cylindrical and spherical, lattices and
    clouds, targets on the axis), whose ``"auto"`` search is the k-d tree with the row
    pass on the stored pattern: the pass that fills the pattern (the lattice or cell
    search, as for a large problem) gives the same pattern and every matrix bit for bit,
    the dissipation's pieces included."""
    names = [n for n in (*NAMES, "dissipation") if case.points.shape[1] in get_operator(n).dims]
    delta = case.delta if correction < 2 else \
        get_correction(correction).recommended_delta(case.points.shape[1])
    stored = sm.Operators(case.points, case.volumes, h=case.h, delta=delta,
                          coords=case.coords, targets=case.targets, correction=correction,
                          search="kdtree")
    stored.pattern  # noqa: B018 - found first: the row pass reads it
    fused = sm.Operators(case.points, case.volumes, h=case.h, delta=delta,
                         coords=case.coords, targets=case.targets, correction=correction)
    mats = fused.assemble(*names)  # no pattern yet: the pass fills it
    assert fused.pattern.method in ("lattice", "cells")
    assert _same_pattern(fused.pattern, stored.pattern)
    for name, mat in stored.assemble(*names).items():
        assert np.array_equal(mat.indptr, mats[name].indptr), name
        assert np.array_equal(mat.indices, mats[name].indices), name
        assert np.array_equal(mat.data, mats[name].data, equal_nan=True), name


@pytest.mark.parametrize("threads", ["1", "2", "3"])
def test_search_independent_of_threads(monkeypatch, threads):
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", threads)
    pts = sm.jittered_lattice([0.0] * 3, [1.0] * 3, 1 / 14, 0.3, seed=2).points
    tg = np.arange(len(pts))
    ref = find_neighbours(pts, tg, 3 / 14, method="kdtree")
    for spacing in (None, 1 / 14):
        assert _same_pattern(ref, find_neighbours(pts, tg, 3 / 14, method="cells",
                                                  spacing=spacing))


@pytest.mark.parametrize("cloud", ["lattice", "permuted lattice", "jittered", "random"])
@pytest.mark.parametrize("correction", [0, 1, 3])
def test_first_assembly_fills_the_pattern(cloud, correction, compiled_search):
    """The fused fill (pattern found by the first assembly) equals search-then-assemble."""
    h = 1 / 10
    p = sm.lattice([0.0] * 3, [1.0] * 3, h, ghost_layers=3)
    pts, vol = np.array(p.points), np.array(p.volumes)
    rng = np.random.default_rng(1)
    if cloud == "permuted lattice":
        pts = pts[rng.permutation(len(pts))]
    elif cloud == "jittered":
        pts = pts + rng.uniform(-0.3 * h, 0.3 * h, pts.shape)
    elif cloud == "random":
        pts = rng.uniform(-0.3, 1.3, pts.shape)
    targets = np.flatnonzero(np.all((pts > 0) & (pts < 1), axis=1))
    delta = 1.5 if correction < 2 else get_correction(correction).recommended_delta(3)
    fused = sm.Operators(pts, vol, h=h, delta=delta, targets=targets, correction=correction)
    mats = fused.assemble(*NAMES)  # no pattern yet: the pass fills it
    split = sm.Operators(pts, vol, h=h, delta=delta, targets=targets, correction=correction)
    assert _same_pattern(fused.pattern, split.pattern)
    assert fused.pattern.method == ("lattice" if "lattice" in cloud else "cells")
    for name, mat in split.assemble(*NAMES).items():
        assert np.array_equal(mat.data, mats[name].data), name
        assert np.array_equal(mat.indices, mats[name].indices), name


@pytest.mark.parametrize("correction", [1, 3])
def test_fallback_rows_have_their_own_pass(monkeypatch, correction):
    """The Shepard fallback is a pass over the rows that need it, after the main pass: a
    call whose systems are all usable never asks for it; with a stray particle (only
    itself in its support) the fallback pass writes that row, the other rows keep the
    main pass's bits, and the result does not depend on the thread count."""
    import sparse_meshfree.correction as corr_module

    asked = []
    real = corr_module._row_pass
    monkeypatch.setattr(corr_module, "_row_pass",
                        lambda *args: asked.append(args[-1]) or real(*args))
    p = sm.jittered_lattice([0.0] * 2, [1.0] * 2, 1 / 12, 0.3, seed=3)
    clean = sm.Operators(p.points, p.volumes, h=1 / 12, delta=2.0, correction=correction)
    before = clean.assemble(*NAMES)
    assert asked and not any(asked), "a call without fallback rows asked for the fallback pass"
    pts = np.vstack([p.points, [[5.0, 5.0]]])  # a stray particle: its systems are singular
    vol = np.r_[p.volumes, p.volumes[0]]
    runs = []
    for threads in ("1", "2", "3"):
        monkeypatch.setenv("SPARSE_MESHFREE_THREADS", threads)
        ops = sm.Operators(pts, vol, h=1 / 12, delta=2.0, correction=correction)
        runs.append(ops.assemble(*NAMES))
        assert ops.diagnostics().fallback["interpolation"][-1]
    assert any(asked), "the stray particle's row did not ask for the fallback pass"
    m = len(p.points)
    stray = runs[0]["interpolation"]
    assert stray[[m]].toarray()[0, m] == 1.0  # Shepard: the row of a lone particle is 1
    n = m + 1
    for name, mat in before.items():  # the other rows: the main pass's bits
        r, c = mat.shape[0] // m, mat.shape[1] // m
        got = runs[0][name].toarray().reshape(r, n, c, n)[:, :m, :, :m]
        assert np.array_equal(got, mat.toarray().reshape(r, m, c, m)), name
    for other in runs[1:]:
        for name, mat in runs[0].items():
            assert np.array_equal(mat.data, other[name].data), name


def test_certified_solve_is_the_deciding_one_where_it_solves():
    """The main pass's solve (``certify_symmetric``) solves a system exactly as
    ``solve_symmetric`` does where the bound certifies it, bit for bit, and elsewhere
    returns ``(nan, False)`` with the solution untouched; a system it does not certify
    occurs in the sample, and with ``exact`` it certifies nothing."""
    rng = np.random.default_rng(4)
    c, w = np.empty((11, 9)), np.empty((9, 9))
    counts = {True: 0, False: 0}
    for n in (3, 6, 9):
        for _ in range(100):
            a = _spd(n, rng, 10)
            a = 0.5 * (a + a.T)
            b = rng.normal(size=(n, 1))
            want, got = np.zeros((9, 1)), np.full((9, 1), 7.0)
            cond, ok = linalg.solve_symmetric(a, n, b, want, 1, 1e8, False, c, w)
            cert, certified = linalg.certify_symmetric(a, n, b, got, 1, 1e8, False, c, w)
            counts[bool(certified)] += 1
            assert np.isnan(cert)
            if certified:
                assert ok and np.isnan(cond)
                assert np.array_equal(got[:n], want[:n])
            else:
                assert np.all(got == 7.0)
            assert not linalg.certify_symmetric(a, n, b, got, 1, 1e8, True, c, w)[1]
    assert counts[True] and counts[False], counts


def test_uncertified_rows_are_decided_in_the_fallback_pass(monkeypatch):
    """correction=1's main pass solves only what the bound certifies, with the solve that
    compiles no Jacobi iteration; a row it leaves undecided goes to the fallback pass,
    which decides it by the exact rule. The matrices and usable rows are those of exact
    condition numbers everywhere, bit for bit, on any thread count, and a call whose rows
    the bound certifies never asks for the deciding solve."""
    import sparse_meshfree.correction as corr_module

    asked = []
    real = corr_module.symmetric_solver
    monkeypatch.setattr(corr_module, "symmetric_solver",
                        lambda decide=True: asked.append(decide) or real(decide))
    p = sm.jittered_lattice([0.0] * 2, [1.0] * 2, 1 / 12, 0.3, seed=3)
    sm.Operators(p.points, p.volumes, h=1 / 12, delta=2.0, correction=1).assemble(*NAMES)
    assert asked and not any(asked), "certified rows asked for the deciding solve"
    exact = _assemble(sm.Operators(p.points, p.volumes, h=1 / 12, delta=2.0,
                                   correction=sm.FirstOrder(on_singular="fallback")),
                      exact=True)[1]
    # a max_condition among the rows' exact numbers: some rows are usable, some not, and
    # some usable ones lie between their number and their bound
    limit = float(np.quantile(exact.condition["gradient"], 0.5))
    corr = sm.FirstOrder(max_condition=limit, on_singular="fallback")
    runs = []
    for threads in ("1", "2", "3"):
        monkeypatch.setenv("SPARSE_MESHFREE_THREADS", threads)
        ops = sm.Operators(p.points, p.volumes, h=1 / 12, delta=2.0, correction=corr)
        runs.append((*_assemble(ops), _assemble(ops, exact=True)))
    mats, systems, (want, want_systems) = runs[0]
    decided = np.isfinite(systems.condition["gradient"]) & systems.ok["gradient"]
    assert decided.any(), "no row was left undecided by the bound and usable"
    assert not systems.ok["gradient"].all()
    for name in mats:
        assert np.array_equal(mats[name].data, want[name].data), name
    for s in systems.ok:
        assert np.array_equal(systems.ok[s], want_systems.ok[s]), s
        known = ~np.isnan(systems.condition[s])
        assert np.array_equal(systems.condition[s][known], want_systems.condition[s][known]), s
    for other, other_systems, _ in runs[1:]:
        for name in mats:
            assert np.array_equal(mats[name].data, other[name].data), name
        for s in systems.ok:
            assert np.array_equal(systems.condition[s], other_systems.condition[s],
                                  equal_nan=True), s


def test_compiled_only_helpers_refuse_a_python_call():
    """The row passes' helpers are compiled without a CPython wrapper (python=False): a
    call from Python raises TypeError, before and after the passes compiled them."""
    from sparse_meshfree._compiled.cache import compiled
    from sparse_meshfree._compiled.pairs import dot

    @compiled(python=False)
    def twice(a):
        return 2.0 * a[0]

    @compiled
    def caller(a):
        return twice(a) + dot(a, a, a.shape[0])

    a = np.array([1.5, 2.0])
    assert caller(a) == 3.0 + 6.25
    for fn, args in ((twice, (a,)), (dot, (a, a, 2))):
        with pytest.raises(TypeError, match="compiled for calls from compiled code only"):
            fn(*args)


@pytest.mark.parametrize("kind", ["sorted", "nearly", "reversed", "random"])
def test_sort_pairs(kind):
    rng = np.random.default_rng(4)
    a = np.arange(200, dtype=np.int32) * 3
    if kind == "nearly":
        a[::7], a[1::7] = a[1::7].copy(), a[::7][: len(a[1::7])].copy()
    elif kind == "reversed":
        a = a[::-1].copy()
    elif kind == "random":
        rng.shuffle(a)
    keys, vals = a.copy(), -a.copy()
    sort_pairs(keys, vals, 150)
    assert np.array_equal(keys[:150], np.sort(a[:150])) and np.array_equal(keys[150:], a[150:])
    assert np.array_equal(vals, -keys)


def _spd(n, rng, spread):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (q * 10.0 ** rng.uniform(-spread, 0, n)) @ q.T


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6, 9])
def test_condition_numbers_match_numpy(n):
    """Jacobi eigenvalues / singular values give the condition numbers of numpy's rule."""
    rng = np.random.default_rng(n)
    w = np.empty((9, 9))
    for _ in range(50):
        a = _spd(n, rng, 7)
        a = 0.5 * (a + a.T)
        want = condition_numbers(a[None], symmetric=True)[0]
        assert linalg.symmetric_condition(a, n, w) == pytest.approx(want, rel=1e-6)
        g = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-7, 0, n)
        assert linalg.general_condition(g, n, w) == pytest.approx(
            condition_numbers(g[None])[0], rel=1e-6)
    for bad in (np.zeros((n, n)), np.full((n, n), np.nan)):
        assert linalg.symmetric_condition(bad, n, w) == np.inf
        assert linalg.general_condition(bad, n, w) == np.inf


@pytest.mark.parametrize("exact", [False, True])
def test_solve_decides_as_the_exact_rule(exact):
    """The certified bound never changes a decision: usable iff condition <= max_condition."""
    rng = np.random.default_rng(9)
    c, w, lu = np.empty((11, 9)), np.empty((9, 9)), np.empty((9, 9))
    piv = np.empty(9, dtype=np.int64)
    x = np.zeros((9, 1))
    for n in (3, 6, 9):
        for _ in range(100):
            a = _spd(n, rng, 10)
            a = 0.5 * (a + a.T)
            b = rng.normal(size=(n, 1))
            want = condition_numbers(a[None], symmetric=True)[0]
            cond, ok = linalg.solve_symmetric(a, n, b, x, 1, 1e8, exact, c, w)
            if abs(np.log10(want / 1e8)) > 1e-6:  # not on the threshold itself
                assert ok == (want <= 1e8), (want, cond)
            if ok:
                np.testing.assert_allclose(a @ x[:n], b, atol=1e-6 * np.abs(b).max())
            if exact or not ok:
                assert cond == pytest.approx(want, rel=1e-5)
            g = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-10, 0, n)
            want = condition_numbers(g[None])[0]
            cond, ok = linalg.solve_general(g, n, b[:, 0], x[:, 0], 1e8, exact, lu, w, piv)
            if abs(np.log10(want / 1e8)) > 1e-6:
                assert ok == (want <= 1e8), (want, cond)
            if ok:
                np.testing.assert_allclose(g @ x[:n, 0], b[:, 0], atol=1e-6 * np.abs(b).max())


def test_every_compiled_function_uses_numpys_error_model():
    """Every dispatcher of the package's compiled modules is compiled with
    ``cache.ERROR_MODEL`` ("numpy": no zero test per divisor, which kept row loops from
    vectorising), and such a function divides by zero as IEEE arithmetic does."""
    import importlib
    import math
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import sparse_meshfree._compiled as package
    from sparse_meshfree._compiled.cache import ERROR_MODEL

    assert ERROR_MODEL == "numpy"
    seen = 0
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and \
                    value.py_func.__module__.startswith("sparse_meshfree"):
                assert value.targetoptions.get("error_model") == ERROR_MODEL, value
                seen += 1
    assert seen > 40, seen

    divide = compiled(lambda a, b: a / b)
    assert divide(1.0, 0.0) == math.inf and math.isnan(divide(0.0, 0.0))
