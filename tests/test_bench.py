"""The benchmark machinery: its reference pieces are right and the command runs end to end."""

from __future__ import annotations

import re

import numpy as np
import pytest

import sparse_meshfree as sm
from sparse_meshfree import jit
from sparse_meshfree.bench import (
    accuracy,
    compiled,
    dissipation,
    evaluation,
    irregular,
    report,
    scaling,
    spmv,
)
from sparse_meshfree.bench._util import unit_lattice
from sparse_meshfree.bench.functions import exact, fields
from sparse_meshfree.cli import main


def test_exact_derivatives_match_finite_differences():
    """The hand-written derivatives of Eqs. 48-53 against central differences."""
    rng = np.random.default_rng(0)
    x = rng.uniform(0.1, 0.9, size=(50, 3))
    eps = 1e-4
    fl, ex = fields(x), exact(x)

    def d(fn, a, k=1):
        e = np.zeros(3)
        e[a] = eps
        if k == 1:
            return (fn(x + e) - fn(x - e)) / (2 * eps)
        return (fn(x + e) - 2 * fn(x) + fn(x - e)) / eps**2

    f = lambda p: fields(p)["f"]  # noqa: E731
    lam = lambda p: fields(p)["lam"]  # noqa: E731
    comp = [lambda p, c=c: fields(p)["V"][:, c] for c in range(3)]
    grad = np.stack([d(f, a) for a in range(3)], axis=1)
    np.testing.assert_allclose(ex["gradient"], grad, atol=1e-6)
    np.testing.assert_allclose(ex["laplacian"], sum(d(f, a, 2) for a in range(3)), atol=1e-4)
    np.testing.assert_allclose(ex["divergence"], sum(d(comp[a], a) for a in range(3)),
                               atol=1e-6)
    curl = np.stack([d(comp[2], 1) - d(comp[1], 2), d(comp[0], 2) - d(comp[2], 0),
                     d(comp[1], 0) - d(comp[0], 1)], axis=1)
    np.testing.assert_allclose(ex["curl"], curl, atol=1e-6)
    diss = sum(d(lam, a) * grad[:, a] for a in range(3)) + fl["lam"] * ex["laplacian"]
    np.testing.assert_allclose(ex["dissipation"], diss, atol=1e-4)
    np.testing.assert_allclose(ex["interpolation"], fl["f"])


@pytest.mark.parametrize("name", evaluation.NAMES)
def test_matrix_free_equals_assembled(name):
    p = unit_lattice(3, 6, 1.5)
    ops = sm.Operators.from_particles(p, delta=1.5, max_block_pairs=500)
    f = np.random.default_rng(1).normal(size=p.n)
    want = ops.assemble(name)[name] @ f
    np.testing.assert_allclose(evaluation.matrix_free(ops, name, f), want, rtol=0,
                               atol=1e-12 * np.abs(want).max())


def test_pareto_front():
    rows = [{"operator": "laplacian", "seconds": s, "error": e}
            for s, e in [(1, 5.0), (2, 3.0), (3, 4.0), (4, 1.0), (0.5, 9.0), (5, 1.0)]]
    front = accuracy.pareto(rows)
    assert [(r["seconds"], r["error"]) for r in front] == [(0.5, 9.0), (1, 5.0), (2, 3.0),
                                                           (4, 1.0)]


def test_findiff_baseline_converges_at_its_order():
    pytest.importorskip("findiff")
    cells = [8, 12, 16]
    err = {acc: [] for acc in (2, 4)}
    for c in cells:
        for r in accuracy.findiff_rows(unit_lattice(3, c, 1.5), c, [2, 4]):
            if r["operator"] == "laplacian":
                err[int(r["kernel"][-1])].append(r["error"])
    for acc, e in err.items():
        rate = -np.polyfit(np.log(cells), np.log(e), 1)[0]
        assert abs(rate - acc) < 0.4, f"findiff acc={acc}: observed rate {rate:.2f}"


def test_meshfree_gradient_error_falls_with_h():
    """Shepard gradient at delta = 2: the study's errors fall at about second order."""
    cells = [8, 12, 16]
    errs = []
    for c in cells:
        rows = accuracy._ours(unit_lattice(3, c, 2.0), c, 2.0, "cubic_spline", 0, None)
        errs.append(next(r["error"] for r in rows if r["operator"] == "gradient"))
    rate = -np.polyfit(np.log(cells), np.log(errs), 1)[0]
    assert 1.5 < rate < 2.6, f"observed gradient rate {rate:.2f}, errors {errs}"


def test_threads_from_the_environment(monkeypatch):
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "1")
    assert jit.threads() == 1
    seen = []
    jit.run_rows(lambda r0, r1: seen.append((r0, r1)), np.arange(0, 101, 10))
    assert seen == [(0, 100)]  # one thread: one call over every chunk
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "3")
    seen.clear()
    jit.run_rows(lambda r0, r1: seen.append((r0, r1)), np.arange(0, 101, 10))
    assert sorted(seen)[0][0] == 0 and sorted(seen)[-1][1] == 100 and len(seen) == 10
    monkeypatch.delenv("SPARSE_MESHFREE_THREADS")
    assert jit.threads() >= 1
    monkeypatch.setenv("SPARSE_MESHFREE_THREADS", "two")
    with pytest.raises(ValueError, match=r"SPARSE_MESHFREE_THREADS must be a whole number"):
        jit.threads()


def test_compiled_matvec_equals_scipy():
    a = sm.Operators.from_particles(unit_lattice(3, 6, 1.5), delta=1.5).gradient()
    x = np.random.default_rng(3).random(a.shape[1])
    np.testing.assert_allclose(jit.matvec(a, x), a @ x, rtol=1e-13, atol=1e-13 * abs(a @ x).max())
    with pytest.raises(ValueError, match="x must have shape"):
        jit.matvec(a, x[:-1])


@pytest.fixture
def tiny(monkeypatch):
    """Shrink every preset to seconds."""
    monkeypatch.setitem(scaling.SIZES, "small", {1: [50, 100], 2: [8, 12], 3: [5, 6]})
    monkeypatch.setitem(spmv.SIZES, "small", [6])
    monkeypatch.setattr(spmv, "TRIAD_ELEMENTS", 1 << 15)
    monkeypatch.setitem(dissipation.SIZES, "small", [6])
    monkeypatch.setitem(evaluation.SIZES, "small", [6])
    monkeypatch.setitem(accuracy.PRESETS, "small", {
        "cells": [5], "delta": [1.5], "kernel": ["cubic_spline"], "correction": [0, None],
        "acc": [2]})
    monkeypatch.setitem(report.TARGET_CELLS, "small", 6)
    monkeypatch.setitem(report.SPEED_CELLS, "small", 6)
    monkeypatch.setitem(irregular.PRESETS, "small", {"h": [1 / 8, 1 / 16], "jitter": [0.0, 0.3],
                                                     "repeat": 1})
    monkeypatch.setitem(compiled.SIZES, "small", {"cloud": 8, "scaling": [6, 8], "big": None,
                                                  "peak": 8})
    # the first-call measurement loads from the suite's compile cache instead of compiling
    # into an empty one (25 s); tests/test_compiled_cache.py checks an empty cache
    real_worker = compiled._worker

    def warm_worker(spec, root, **env):
        if spec["task"] == "compile":
            env.pop("NUMBA_CACHE_DIR", None)
        return real_worker(spec, root, **env)

    monkeypatch.setattr(compiled, "_worker", warm_worker)


def test_timed_counts_the_page_faults_of_fresh_memory():
    """``_timed``'s second figure is the system time: touching 256 MB of fresh memory
    takes the kernel's page faults, computing on a small array does not."""
    from sparse_meshfree.bench._worker import _timed

    wall, kernel = _timed(lambda: np.ones(1 << 25))
    assert 0.0 < kernel <= wall + 0.01
    small = np.ones(1 << 10)
    _, quiet = _timed(lambda: [small.sum() for _ in range(20000)])
    assert quiet < 0.5 * kernel


def test_bench_command_end_to_end(tiny, tmp_path, capsys):
    path = tmp_path / "performance.md"
    assert main(["bench", "--write", str(path)]) == 0
    printed = capsys.readouterr().out
    text = path.read_text()
    for title in ("Issue 21: the speed targets", "-particle Laplacian", "Assembly time against N",
                  "SpMV against memory bandwidth", "A new lambda against a full assembly",
                  "Assembled matrix against matrix-free evaluation", "Accuracy against cost",
                  "Accuracy against cost on irregular clouds"):
        assert title in printed and title in text
    assert "python -m sparse_meshfree bench --preset small --only spmv" in text
    # the process floor beside the peak: numpy, scipy and numba alone
    assert re.search(r"numpy, scipy and numba only \(one cached numba function called\) / CSR \| "
                     r"\d+\.\d\d", text)
    # the speed rounds carry the seconds spent in the operating system (page faults)
    assert re.search(r"2 threads \d+\.\d\d \(\d+\.\d\d\)( / \d+\.\d\d \(\d+\.\d\d\))* s", text)
    # and the first ratio again, the first touch of fresh memory left out
    assert re.search(r"keeps freed memory \(the first touch of fresh memory left out: a "
                     r"diagnostic\) \| \d+\.\d\d \|", text)
    assert re.search(r"keeps freed memory \(rounds after a first, fresh one\): query_pairs "
                     r"\d+\.\d\d \(\d+\.\d\d\)", text)
    assert "Pareto front in time" in text and "findiff" in text
    for img in ("scaling.png", "accuracy_time.png", "accuracy_memory.png",
                "irregular_pareto.png"):
        assert (tmp_path / "img" / img).stat().st_size > 1000
    assert (tmp_path / "accuracy_cost.csv").read_text().count("\n") > 10


def test_partial_run_replaces_its_sections_only(tiny, tmp_path):
    path = tmp_path / "performance.md"
    path.write_text("# Performance\n\nnotes\n\n## Assembled matrix against matrix-free evaluation"
                    "\n\nold evaluation\n\n## SpMV against memory bandwidth\n\nold spmv\n")
    assert main(["bench", "--only", "evaluation", "--write", str(path)]) == 0
    text = path.read_text()
    assert text.startswith("# Performance\n\nnotes\n") and "old spmv" in text
    assert "old evaluation" not in text and "matrix-free" in text and "a partial run" in text
    # sections keep the report's order
    assert text.index("## SpMV against") < text.index("## Assembled matrix against")


def test_bench_command_one_section(tiny, capsys):
    assert main(["bench", "--only", "evaluation"]) == 0
    out = capsys.readouterr().out
    assert "matrix-free" in out and "SpMV against" not in out


def test_bench_rejects_bad_preset():
    with pytest.raises(ValueError, match="preset must be one of"):
        report.run_all("huge")
    with pytest.raises(ValueError, match="unknown section"):
        report.run_all("small", only=["everything"])


def _load_benchmark(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, path


def test_reused_memory_benchmark_runs_without_system_time():
    """benchmarks/bench_reused_memory.py runs itself again with glibc keeping freed memory
    and prints each round with its system seconds and the ratios (a tiny cloud)."""
    import subprocess
    import sys

    _, path = _load_benchmark("bench_reused_memory")
    out = subprocess.run([sys.executable, str(path), "--cells", "10", "--rounds", "2"],
                         capture_output=True, text=True, check=True).stdout
    assert "1,000 particles" in out and "round 2: query_pairs" in out
    assert re.search(r"Laplacian \(2 threads\) / query_pairs: \d+\.\d\d", out)
    assert re.search(r"2 threads / 1 thread: \d+\.\d\d", out)


def test_compile_benchmark_pairs_and_refuses_a_non_checkout(tmp_path):
    """bench_compile.py --against: per-round ratios and their median; a directory that is
    not a checkout is refused by name."""
    from pathlib import Path

    bench, _ = _load_benchmark("bench_compile")
    text = bench.paired_table({1: [(1.0, 2.0), (3.0, 3.0), (2.0, 1.0)]}, Path("old"))
    assert "| 1 | 0.50, 1.00, 2.00 | 1.00 |" in text
    with pytest.raises(SystemExit):
        bench.main(["--against", str(tmp_path)])


def test_compile_benchmark_names_functions_compiled_twice():
    """bench_compile.py's table: the ratio to the loop, and the functions a first call
    compiled for more than one signature (none, or each with its count)."""
    bench, _ = _load_benchmark("bench_compile")
    one = {"loop": [2.0], "first": [6.0], "cached": [0.5], "top": [("a", 1.0), ("b", 0.5)]}
    text = bench.table({0: dict(one, again={}), 3: dict(one, again={"sort_pairs": 2})}, top=1)
    assert "| 0 | 2.00 | 6.0 | 3.0 | 0.50 |" in text
    assert "correction 0: a 1.00 (sum of these 1.0 s, of all 2 functions 1.5 s; the " \
           "package's compiled for more than one signature: none)" in text
    assert "compiled for more than one signature: sort_pairs 2x)" in text


def test_compile_arguments_benchmark_sees_the_row_pass_arguments():
    """bench_compile_arguments.py: a compile per count of arrays, and the arrays a row pass
    is handed, captured from the pass's real entry (so the script follows ``rows._entry``)."""
    bench, _ = _load_benchmark("bench_compile_arguments")
    by_count, by_pass = bench.measure([4], [0], 1, views=[3])
    assert len(by_count[4]) == 1 and by_count[4][0] > 0
    assert by_count["view 3"][0] > 0 and by_count["carray 3"][0] > 0
    # the pattern, particles, parameters, outputs, search, tables and the chunk's scratch
    assert 20 <= by_pass[0]["arrays"] <= 60 and by_pass[0]["seconds"][0] > 0
    text = bench.table(by_count, by_pass)
    assert f"| 0 | {by_pass[0]['arrays']} |" in text and "| 4 arguments |" in text
    assert "| 3 views by an intrinsic (of 2 arguments) |" in text
    assert "| 3 numba.carray views (of 2 arguments) |" in text


def test_thread_busy_benchmark_prints_the_idle_share():
    """bench_thread_busy.py: per call the parallel calls' wall time, each thread's busy
    seconds and the idle share (in a subprocess: it wraps the assembly's run_rows)."""
    import subprocess
    import sys

    _, path = _load_benchmark("bench_thread_busy")
    out = subprocess.run([sys.executable, str(path), "--cells", "10", "--repeat", "2"],
                         capture_output=True, text=True, check=True).stdout
    assert re.search(r"call 2: \d+\.\d\d s, in \d+ parallel calls \d+\.\d\d s, busy per "
                     r"thread [\d., ]+ s, idle -?\d+\.\d %", out)
    assert re.search(r"median of the later calls: -?\d+\.\d %", out)


def _speed_result(alone, both):
    """A ``speed.run`` result with the given single-thread times (alone, two at once)."""
    rounds = {f"{k} {kind}": [1.0] for k in ("kdtree", "laplacian c0 t2", "laplacian c0 t1")
              for kind in ("rounds", "kernel rounds")}
    after = {"laplacian c0 t2": 1.0, "laplacian c0 t1": 1.8, "kdtree": 2.0, "N": 1000,
             "nnz": 10_000, "laplacian c0 t2 / kdtree": 0.5,
             "laplacian c0 t2 / laplacian c0 t1": 1 / 1.8, **rounds}
    peak = {"peak_over_csr": 1.2, "added_over_csr": 1.0, "rss_with_points": 1e8,
            "csr_bytes": 1e9}
    return {"after": after, "alone": [{"laplacian c0 t1": t} for t in alone],
            "both": [{"laplacian c0 t1": t} for t in both], "peak": peak, "before": None}


def test_speed_section_flags_a_ceiling_the_machine_cannot_give():
    """Two single-thread processes at once faster than one alone (a ceiling above 2), or the
    two lone runs 20 % apart: the section says its ceiling row is not a measurement."""
    from sparse_meshfree.bench import speed

    steady = speed.markdown(_speed_result([2.0, 2.02], [2.2, 2.1]))
    assert "| two processes at once / one alone (the ceiling) | 1.83 |" in steady
    assert "not a measurement" not in steady
    above = speed.markdown(_speed_result([3.2, 3.3], [3.1, 3.0]))
    assert "| two processes at once / one alone (the ceiling) | 2.10 |" in above
    assert "a ceiling above 2" in above and "3.20 and 3.30 s" in above
    drift = speed.markdown(_speed_result([2.0, 2.6], [2.4, 2.5]))
    assert "not a measurement" in drift and "a ceiling above 2" not in drift


def test_speed_section_shows_the_ratio_without_the_first_touch():
    """The worker's ``reused`` rounds give a row beside the first target, without a
    threshold of its own (a diagnostic), and a sentence with each round."""
    from sparse_meshfree.bench import speed

    res = _speed_result([2.0, 2.02], [2.2, 2.1])
    assert "keeps freed memory" not in speed.markdown(res)
    res["reused"] = {"kdtree rounds": [[2.0, 0.01], [2.2, 0.0]],
                     "laplacian rounds": [[0.9, 0.02], [1.0, 0.0]], "ratio": 0.45}
    text = speed.markdown(res)
    assert "| the same in a process that keeps freed memory (the first touch of fresh memory " \
           "left out: a diagnostic) | 0.45 |  |  |" in text
    assert "query_pairs 2.00 (0.01) / 2.20 (0.00) s, 2 threads 0.90 (0.02) / 1.00 (0.00) s." \
        in text


def test_cell_runs_benchmark_compares_the_same_pattern():
    """bench_cell_runs.py: the trimmed runs and whole columns give the same pattern and
    Laplacian (the benchmark asserts it), and the whole-columns table scans more."""
    bench, _ = _load_benchmark("bench_cell_runs")
    from sparse_meshfree.bench._worker import _cloud

    pts, vol, h = _cloud(10, 0.3)
    assert set(bench.time_fill(pts, vol, h, 1)) == {"trimmed", "whole columns"}
    assert all(len(v) == 1 for v in bench.time_laplacian(pts, vol, h, 1).values())
    from sparse_meshfree._compiled import search

    assert bench.search._cell_arrays is search._cell_arrays  # restored
    cells = search.CellList(np.c_[pts, vol], 3, 3 * h, spacing=h)
    trimmed = search._cell_arrays(cells).runs
    whole = bench.whole_columns(search._cell_arrays(cells)).runs
    span = lambda r: np.where(r[..., 1] >= r[..., 0], r[..., 1] - r[..., 0] + 1, 0).sum()  # noqa: E731
    assert span(trimmed) < span(whole)


def test_row_steps_benchmark_checks_the_same_bits(capsys):
    """bench_row_steps.py times each step of a Laplacian row and checks that the package's
    Brookshaw loop and CSR product give the bits of their references (numba's default
    error model, the indexed loops of before): exit status 0 only if they do."""
    bench, _ = _load_benchmark("bench_row_steps")
    assert bench.main(["--rows", "200", "--repeat", "1", "--cells", "10"]) == 0
    out = capsys.readouterr().out
    assert "the three Brookshaw loops give the same bits: True" in out
    assert "the two CSR products: True" in out
    assert re.search(r"\| brookshaw \| \d+\.\d{3} \| \d+\.\d\d \|", out)


@pytest.mark.slow
def test_side_by_side_benchmark_against_this_checkout():
    """bench_side_by_side.py imports another checkout under its own name (here this one):
    both packages assemble the same matrix, and each round prints both."""
    import subprocess
    import sys

    _, path = _load_benchmark("bench_side_by_side")
    root = path.parents[1]
    out = subprocess.run([sys.executable, str(path), "--checkout", str(root), "--cells", "10",
                          "--rounds", "2"], capture_output=True, text=True, check=True).stdout
    assert "round 2: other stored" in out and "the same matrix: True" in out
    assert re.search(r"Laplacian with the search, this / .*: median \d+\.\d\d", out)


def test_side_by_side_benchmark_refuses_a_non_checkout(tmp_path):
    """--checkout must hold sparse_meshfree/__init__.py; the message names the directory."""
    bench, _ = _load_benchmark("bench_side_by_side")
    with pytest.raises(SystemExit, match=str(tmp_path)):
        bench.import_other(tmp_path, tmp_path / "copy")


def test_first_touch_idle_mode(capsys):
    """bench_first_touch.py --idle: the first touch after the pause and after none, one
    line each; a negative pause is refused by name."""
    bench, _ = _load_benchmark("bench_first_touch")
    bench.idle_touch(0.0, 1, nbytes=8 << 20)
    out = capsys.readouterr().out
    assert out.count("after 0 s idle: wall") == 2 and "first touch of 8 MB" in out
    with pytest.raises(SystemExit):
        bench.main(["--idle", "-1"])
    assert "--idle must be >= 0" in capsys.readouterr().err
