"""The first hour of a new user (issue 16): a main job that leaves the checkout clean,
honest progress, one definition of each order label, help texts, size announcements."""

from __future__ import annotations

import argparse
import io
import json
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from sparse_meshfree import files
from sparse_meshfree.cli import build_parser, main, sub_commands
from sparse_meshfree.cli._progress import ProgressBar
from sparse_meshfree.convergence import eq38_label, finest_order, fitted_order, slope_label
from sparse_meshfree.paper.comparison import compare, markdown_table, order_label, text_table
from sparse_meshfree.paper.problems import paper_problem
from sparse_meshfree.paper.reproduction import plan, plan_work, reproduce
from sparse_meshfree.paper.tables import TABLES
from sparse_meshfree.paper.verification import run_level, run_study
from sparse_meshfree.scenes import runner
from sparse_meshfree.scenes.runner import run_scene
from sparse_meshfree.scenes.schema import load_scene, parse_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "examples" / "scenes"


# -- the main job --------------------------------------------------------------------------
sys.path.insert(0, str(ROOT / "benchmarks"))
try:
    import bench_first_run  # the README's main job, and a fresh environment to run it in
    import bench_quick_start  # the README's python blocks
finally:
    sys.path.pop(0)


def _readme_main_job() -> str:
    """The README's main-job command line (the first of its two commands)."""
    return bench_first_run.readme_main_job(ROOT / "README.md")


@pytest.mark.main_job
def test_main_job_leaves_the_checkout_clean(tmp_path):
    """The README's main job, run as a new user would (an editable install into a fresh
    environment, then ``sparse-meshfree reproduce``) in a copy of this checkout made into
    its own git repository: afterwards ``git status --porcelain`` is empty.

    The environment sees the packages of the interpreter running the tests, also when that
    is a virtual environment's (``bench_first_run.make_environment``; a venv made with
    ``--system-site-packages`` from ``sys.executable`` would see the base interpreter's)."""
    command = _readme_main_job()
    assert command == "python3 -m pip install -q -e . && sparse-meshfree reproduce", command
    repo = tmp_path / "repo"
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                            capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        src = ROOT / name
        if src.is_file():
            (repo / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, repo / name)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "copy"]):
        subprocess.run(git + args, cwd=repo, check=True, capture_output=True)
    # a fresh environment that sees the installed dependencies (--no-deps: nothing is
    # downloaded but the build backend) and leaves the machine's own packages alone
    env = bench_first_run.make_environment(tmp_path / "venv")
    py = tmp_path / "venv" / "bin" / "python3"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "-e", "."], cwd=repo,
                   env=env, check=True, capture_output=True)
    where = subprocess.run([str(py), "-c", "import numba, sparse_meshfree; "
                            "print(sparse_meshfree.__file__)"], cwd=tmp_path, env=env,
                           capture_output=True, text=True)
    assert where.returncode == 0, where.stderr[-2000:]
    assert Path(where.stdout.strip()).is_relative_to(repo), where.stdout  # the copy's package
    t0 = time.perf_counter()
    done = subprocess.run(["sparse-meshfree", "reproduce"], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=1200)
    seconds = time.perf_counter() - t0
    assert done.returncode == 0, done.stderr[-2000:]
    status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=repo,
                            capture_output=True, text=True, check=True).stdout
    assert status == "", status
    out = repo / "sparse-meshfree-output"
    assert (out / "verification.md").exists() and (out / "figures").is_dir()
    assert "Table 2 (1D, cartesian)" in done.stdout and "Checks: 4 passed, 0 failed" in \
        done.stdout, done.stdout[-3000:]
    assert done.stdout.index("Table 2 (1D, cartesian)") < done.stdout.index("Summary")
    print(f"main job: {seconds:.0f} s wall")


def test_readme_is_a_front_door():
    """At most 200 lines, the first shell block (the two commands) within the first 40, the
    main job's time on a fresh machine and on later runs stated, and a changelog."""
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines"
    first = next(k for k, line in enumerate(lines, 1) if line.strip() == "```bash")
    assert first <= 40, f"the first ```bash block opens at line {first}"
    block = lines[first:lines.index("```", first)]
    assert any("reproduce" in x and "pip install" in x for x in block), block
    assert any("pytest" in x and "pip install" in x for x in block), block
    assert bench_first_run.stated_times(ROOT / "README.md") is not None
    text = " ".join(lines)
    for needed in ("sparse-meshfree-output", "bash tools/mpi.sh setup && bash tools/mpi.sh test",
                   "-m slow", "CHANGELOG.md", "docs/api.rst"):
        assert needed in text, needed
    assert (ROOT / "CHANGELOG.md").exists()


def test_readme_python_blocks_run(tmp_path):
    """Every ```python block of the README runs, in order, in a fresh interpreter (as a
    newcomer pastes them), and the last solve takes the iterations its comment states.
    The quick start's dissipation took ``sin(x + y)``, negative at the ghosts, for a
    conductivity: refused since negative lambdas are errors, and nothing ran the block."""
    blocks = bench_quick_start.readme_blocks(ROOT / "README.md")
    assert len(blocks) >= 3, "the README's quick start has lost its python blocks"
    stated = re.findall(r"# (\d+) iterations", blocks[-1])
    code = "\n".join(blocks) + "\nprint('ITERATIONS', report.iterations, report.converged)\n"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    last = out.stdout.strip().splitlines()[-1].split()
    assert last[2] == "True", out.stdout
    if stated:
        assert last[1] == stated[-1], (last, stated)


def test_readme_and_gitignore_cover_the_outputs():
    ignored = (ROOT / ".gitignore").read_text().splitlines()
    assert "/sparse-meshfree-output/" in ignored
    from sparse_meshfree.cli.reproduce import DEFAULT_OUT

    assert str(DEFAULT_OUT) == "sparse-meshfree-output"
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import _common
    finally:
        sys.path.pop(0)
    assert _common.OUTPUT.startswith("sparse-meshfree-output/")


def test_reproduce_prints_tables_then_a_summary(capsys, tmp_path):
    assert main(["reproduce", "--dims", "1", "2", "--no-variants", "--out",
                 str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert out.index("Table 2 (1D, cartesian)") < out.index("Table 4 (2D, cartesian)") \
        < out.index("Summary")
    summary = out[out.index("Summary"):]
    assert re.search(r"Table 2 \(1D, cartesian\)\n    matched:     f, Δf, ∇·V, ∇·\(λ∇φ\) "
                     r"\(within 0\.0\d+ %\)", summary), summary
    assert re.search(r"Table 4 \(2D, cartesian\)\n    near:        f \(within 1\.\d %\)\n"
                     r"    not matched: Δf \(paper/ours [0-9.]+ to 16\.5\d+\)", summary), summary
    section = "2. The 2D derivative rows: the lattice moment 1.0033 at δ = 1.5"
    under = "Where our figures differ from the paper's, and why"
    assert f'why: {tmp_path / "o" / "verification.md"}, section "{section}" (under "{under}")' \
        in summary
    report = (tmp_path / "o" / "verification.md").read_text().splitlines()
    assert f"### {section}" in report and f"## {under}" in report  # the headings it names
    assert report.index(f"## {under}") < report.index(f"### {section}")
    assert "not explained" not in summary
    assert "ours only:   [∇f]_i (the paper prints no such row)" in summary
    assert "(no printed row in Table 4)" in out
    assert "Checks: 3 passed, 0 failed, 1 not run" in summary
    assert "[not run] 3D, delta = 2.0: h = 0.02, every row (its tables were not run: --dims)" \
        in summary and "None" not in summary
    assert re.search(r"\[pass\] 1D: every entry of Table 2: 0\.0\d\d % \(target <= 3\.000 %",
                     summary)


# -- progress ---------------------------------------------------------------------------
class _Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_clock_starts_with_the_work_and_gives_an_eta():
    clock, tty = _Clock(), _Terminal()
    bar = ProgressBar("level", 100, unit="rows", stream=tty, clock=clock, interval=0.0)
    clock.t += 4.0  # the first block takes 4 s: the bar says 4 s, not 0
    bar.update(10)
    assert "[00:04<00:36" in bar.line(100)
    clock.t += 6.0
    bar.update(50)
    assert "50%" in bar.line(100) and "[00:10<00:10" in bar.line(100)
    clock.t += 10.0
    bar.update(100)
    bar.close()
    last = tty.getvalue().rstrip("\n").split("\r")[-1]
    assert "100%" in last and "00:20<00:00" in last
    assert bar.elapsed == 20.0


def test_progress_is_off_when_not_a_terminal():
    plain, clock = io.StringIO(), _Clock()
    with ProgressBar("x", 10, stream=plain, clock=clock) as bar:
        bar.update(5)
        bar.write("a table", file=io.StringIO())
    assert plain.getvalue() == ""


def test_progress_redraws_are_throttled():
    clock, tty = _Clock(), _Terminal()
    bar = ProgressBar("x", 1000, stream=tty, clock=clock, interval=0.5)
    for k in range(100):
        clock.t += 0.01
        bar.update(k)
    assert tty.getvalue().count("\r") == 2  # at the first update and after 0.5 s


def test_reproduce_reports_progress_from_the_start():
    calls = []
    rep = reproduce(dims=(1,), variants=False, progress=lambda *a: calls.append(a))
    total = plan_work(plan(dims=(1,), variants=False), scan=False)
    assert calls[0][1:] == (0, total) and calls[-1] == ("done", total, total)
    done = [c[1] for c in calls]
    assert done == sorted(done) and len(rep.studies) == 3


def test_run_level_reports_zero_before_building():
    seen = []
    run_level(paper_problem(2), 0.05, 1.5, progress=lambda d, n: seen.append((d, n)))
    assert seen[0] == (0, 200) and seen[-1] == (200, 200)


# -- orders ----------------------------------------------------------------------------------
def test_order_labels_are_the_same_everywhere(tmp_path, capsys):
    t = TABLES[2]
    study = run_study(paper_problem(2), t.h, 1.5, coords="cartesian")
    rows = compare(study, t)
    label = order_label(t)
    assert label == eq38_label("0.0067", "0.005") == "p-hat (Eq. 38, h = 0.0067 -> 0.005)"
    assert f"p-hat column: {label}" in text_table(rows, t)
    assert label in markdown_table(rows, t).splitlines()[0]
    js = study.to_json()["laplacian"]
    assert js["p_hat"]["label"] == eq38_label(1 / 150, 0.005)
    assert js["p_hat"]["value"] == pytest.approx(rows[1].order)  # the table's p-hat
    assert js["fit"]["label"] == slope_label(t.h) == \
        "least-squares slope (h = 0.02 ... 0.005, 4 levels)"
    # a scene over three levels: both orders, each with its label
    data = tomllib.loads((SCENES / "table4_cartesian.toml").read_text())
    scene = parse_scene(data, base=SCENES)
    result = run_scene(scene, h=[0.02, 0.01, 0.005], out_dir=False)
    lap = next(n for n in result.orders if "laplacian" in n)
    p_hat, slope = result.orders[lap]["p_hat"], result.orders[lap]["slope"]
    errors = [lv.outputs[lap]["error"] for lv in result.levels]
    assert p_hat == finest_order([0.02, 0.01, 0.005], errors)
    assert slope == fitted_order([0.02, 0.01, 0.005], errors)
    assert p_hat.label == "p-hat (Eq. 38, h = 0.01 -> 0.005)"
    assert main(["run", str(SCENES / "table4_cartesian.toml"), "--h", "0.02", "0.01", "0.005",
                 "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert f"order of {lap}: {p_hat}; {slope}" in out
    assert "observed order" not in out


def test_compare_headers_say_which_order():
    from sparse_meshfree.cli.compare import _case_report
    from sparse_meshfree.paper.correction_study import SETUPS

    setup = SETUPS["lattice"]
    hs = setup.quick_hs
    import numpy as np

    errors = {"1": {op: np.array([4e-2, 1e-2, 2.5e-3]) for op in setup.operators}}
    seconds = {"1": np.ones(3)}
    text = _case_report(setup, hs, errors, seconds, np.ones(3), markdown=True)
    assert f"p-hat: {eq38_label(hs[-2], hs[-1])}; slope: {slope_label(hs)}" in text
    assert "Eq. 35" not in text


# -- help --------------------------------------------------------------------------------
def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


@pytest.mark.parametrize("name", sorted(sub_commands(build_parser())))
def test_every_command_and_option_has_help_with_defaults_and_choices(name):
    sub = _subparsers()[name]
    assert sub.description and len(sub.description) > 40, name
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        what = f"{name} {'/'.join(action.option_strings) or action.dest}"
        assert action.help, f"{what} has no help"
        takes_value = action.nargs != 0
        if takes_value and action.option_strings:
            assert "default" in action.help, f"{what}: the help does not give the default"
        if action.choices is not None and action.metavar is not None:
            missing = [c for c in action.choices if str(c) not in action.help]
            assert not missing or ("1-4" in action.help), f"{what}: choices {missing} unlisted"


def test_reproduce_help_says_what_the_default_runs(capsys):
    """The default runs Table 6 at h = 0.02 at both deltas (the plan, and the help)."""
    runs = [r for r in plan() if r.dim == 3 and r.main]
    assert sorted({r.delta for r in runs}) == [2.0, 2.5] and {r.hs for r in runs} == {(0.02,)}
    assert main(["reproduce", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "both of the paper's deltas (2 and 2.5)" in text and "2.0 only" not in text, text


def test_help_renders(capsys):
    for name in sub_commands(build_parser()):
        assert main([name, "--help"]) == 0
        text = capsys.readouterr().out
        assert "default" in text or name == "run", name


# -- size announcements ------------------------------------------------------------------
def test_large_outputs_are_announced_before_they_are_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(files, "LARGE_OUTPUT_BYTES", 1)
    real = runner.save_operators
    said_first = []

    def save(ops, path, names=None):
        said_first.append("writing" in capsys.readouterr().err)
        return real(ops, path, names=names)

    monkeypatch.setattr(runner, "save_operators", save)
    code = main(["run", str(SCENES / "interpolation_only.toml"), "--h", "0.1", "--out",
                 str(tmp_path / "out"), "--save-operators", str(tmp_path / "ops.npz"),
                 "--no-plots"])
    assert code == 0 and said_first == [True]
    err = capsys.readouterr().err
    assert re.search(r"writing .*results\.npz \(\d+ MiB\)", err), err
    assert (tmp_path / "ops.npz").exists()
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["scene"] == load_scene(SCENES / "interpolation_only.toml").name


# -- the commands of issue 25 --------------------------------------------------------------
def test_version(capsys):
    import sparse_meshfree

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"sparse-meshfree {sparse_meshfree.__version__}"


def test_problem_line_is_readable_text():
    import numpy as np

    from sparse_meshfree.cli.run import problem_text

    text = problem_text({"solution": np.zeros(3), "exact": None, "error": 1.5e-4,
                         "converged": True, "method": "cg", "time_steps": 8,
                         "step_size": {"min": 0.01, "max": 0.02}, "solver_setups": 2,
                         "solver": {"solves": 19, "setups": 2, "setup_seconds": 0.25},
                         "seconds": {"fold": 0.5}, "operators": ["dissipation"]})
    flat = " ".join(text.split())
    assert flat == ("problem: error 0.00015; converged yes; method cg; time steps 8; step size "
                    "0.01 to 0.02; solver (solves 19, setups 2, setup seconds 0.25 s); seconds "
                    "(fold 0.5 s); operators dissipation"), flat
    assert "{" not in text and "'" not in text and "_" not in text


@pytest.mark.parametrize("command", ["memory", "info"])
@pytest.mark.parametrize("correction, delta", [("none", 1.5), ("0", 1.5), ("1", 1.5),
                                               ("2", 1.5), ("3", 1.75), ("4", 1.75)])
def test_memory_and_info_take_every_correction(command, correction, delta, capsys):
    """The higher orders default to their recommended delta (more neighbours a row)."""
    assert main([command, "--dim", "2", "--h", "0.05", "--correction", correction]
                + (["--delta", "1.5"] if command == "info" and correction in "none01" else [])) == 0
    out = capsys.readouterr().out
    want = {"none": "None"}.get(correction, correction)
    assert f"correction={want}," in out and f"delta={delta:g})" in out, out
