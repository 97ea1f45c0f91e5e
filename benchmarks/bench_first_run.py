"""The README's main job as a new user meets it: a fresh clone, an empty compile cache, one
core busy, timed twice (the first run compiles, the second loads the compiled code).

    python benchmarks/bench_first_run.py            # clone this checkout's HEAD, time it
    python benchmarks/bench_first_run.py --runs 3 --busy 0

It clones the repository (``git clone``: the committed HEAD, as a new user gets it) into a
temporary directory, makes a fresh virtual environment there that sees the packages of the
interpreter running this script (no download; ``--download`` installs the dependencies from
the package index instead, as a machine without them would), runs the install half of the
README's main-job line, then its ``sparse-meshfree reproduce`` half ``--runs`` times with
``XDG_CACHE_HOME`` pointing at an empty directory (numba's cache lives under it) while
``--busy`` CPU-bound processes run beside it, and prints each wall time with the load
average and the CPU time the run used (a load beyond one busy core, e.g. other jobs on a
shared machine, shows as a wall time well above the CPU time over the cores). The README
states both figures (first run, later runs); this script prints them
beside the README's and checks that each run is within 1.25x of what is stated and the first
within two minutes (exit status 1 if not).

The helpers (:func:`make_environment`, :func:`readme_main_job`) are also what
``tests/test_first_hour.py`` uses to run the main job in a copy of the checkout.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The README's statement of the main job's times, e.g. "about 70 s the first time (empty
#: compile cache) and about 30 s on later runs"; the script compares its figures with them.
STATED = re.compile(r"about (\d+) s the first time \(empty compile cache\)[^.]*?"
                    r"about (\d+) s on later runs", re.S)

#: Limits of the check: each run within this factor of the stated time ...
FACTOR = 1.25
#: ... and the first within this many seconds.
LIMIT = 120.0


def readme_main_job(readme: Path = ROOT / "README.md") -> str:
    """The README's main-job command line: the first command of its first ``bash`` block.

    Parameters
    ----------
    readme : Path
        The README to read.

    Returns
    -------
    str
        The command, e.g. ``python3 -m pip install -q -e . && sparse-meshfree reproduce``.
    """
    text = readme.read_text()
    block = text.split("```bash", 1)[1].split("```", 1)[0]
    return next(x for x in block.splitlines()
                if "reproduce" in x and not x.lstrip().startswith("#")).strip()


def stated_times(readme: Path = ROOT / "README.md") -> tuple[float, float] | None:
    """The main job's times that the README states: (first run, later runs) in seconds,
    or None when it states none in the form of :data:`STATED`."""
    found = STATED.search(" ".join(readme.read_text().split()))
    return None if found is None else (float(found.group(1)), float(found.group(2)))


def running_site_dirs() -> list[str]:
    """The site-packages directories of the running interpreter, as it sees them.

    For an interpreter inside a virtual environment these are the environment's own (and
    the base's, if it was made with ``--system-site-packages``), which ``python -m venv
    --system-site-packages`` from ``sys.executable`` would not give: it exposes the base
    interpreter's packages only.

    Returns
    -------
    list of str
    """
    return [p for p in sys.path
            if Path(p).name in ("site-packages", "dist-packages") and Path(p).is_dir()]


def make_environment(venv: Path, *, inherit: bool = True) -> dict:
    """A fresh virtual environment at ``venv`` and the process environment to run in it.

    Parameters
    ----------
    venv : Path
        Where to make it (must not exist).
    inherit : bool
        True: it sees the running interpreter's packages (a ``.pth`` file that adds
        :func:`running_site_dirs` after its own site-packages, so what is installed into it,
        e.g. the editable package, comes first) and has no pip of its own. False: an
        isolated environment with its own pip (installs download their dependencies).

    Returns
    -------
    dict
        ``os.environ`` without ``PYTHONPATH``, with the environment's ``bin`` first on
        ``PATH`` and ``VIRTUAL_ENV`` set (as ``source bin/activate`` does).
    """
    args = [sys.executable, "-m", "venv", str(venv)]
    if inherit:
        args.insert(3, "--without-pip")
    subprocess.run(args, check=True)
    if inherit:
        py = venv / "bin" / "python3"
        own = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path("
                              "'purelib'))"], check=True, capture_output=True,
                             text=True).stdout.strip()
        # "zz": processed after the environment's own .pth files (the editable install's)
        lines = [f"import site; site.addsitedir({d!r})" for d in running_site_dirs()]
        Path(own, "zz_running_interpreter.pth").write_text("\n".join(lines) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env['PATH']}"
    env["VIRTUAL_ENV"] = str(venv)
    return env


def _busy(count: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(count)]


def main(argv: list[str] | None = None) -> int:
    """Clone, install, time the main job ``--runs`` times; print and check the figures."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--repo", default=str(ROOT),
                    help="repository to clone (default: this checkout; its committed HEAD)")
    ap.add_argument("--runs", type=int, default=2,
                    help="runs of the main job, the first on an empty cache (default: 2)")
    ap.add_argument("--busy", type=int, default=1,
                    help="CPU-bound processes running beside it (default: 1)")
    ap.add_argument("--download", action="store_true",
                    help="an isolated environment: pip downloads the dependencies "
                         "(default: reuse the running interpreter's packages)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    a = ap.parse_args(argv)
    command = readme_main_job(ROOT / "README.md")
    install, _, job = command.partition(" && ")
    tmp = Path(tempfile.mkdtemp(prefix="sparse-meshfree-first-run-"))
    busy = []
    try:
        clone = tmp / "clone"
        subprocess.run(["git", "clone", "-q", a.repo, str(clone)], check=True)
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=clone, check=True,
                              capture_output=True, text=True).stdout.strip()
        env = make_environment(tmp / "venv", inherit=not a.download)
        env["XDG_CACHE_HOME"] = str(tmp / "cache")
        env.pop("NUMBA_CACHE_DIR", None)
        print(f"clone of {a.repo} at {head} in {clone}; cache {env['XDG_CACHE_HOME']} (empty)")
        print(f"README's main job: {command}")
        busy = _busy(a.busy)
        t0 = time.perf_counter()
        subprocess.run(install, shell=True, cwd=clone, env=env, check=True)
        print(f"install ({install}): {time.perf_counter() - t0:.1f} s wall")
        times = []
        for k in range(a.runs):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            done = subprocess.run(job, shell=True, cwd=clone, env=env, capture_output=True,
                                  text=True)
            times.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            if done.returncode != 0:
                print(done.stderr[-3000:], file=sys.stderr)
                return 2
            what = "empty cache" if k == 0 else "compiled cache"
            print(f"run {k + 1} ({what}, {a.busy} core(s) busy, load average "
                  f"{os.getloadavg()[0]:.1f}): {times[-1]:.1f} s wall, {cpu:.1f} s CPU "
                  f"(user + system, every thread)")
            for line in done.stderr.splitlines():  # what the run announced about compiling
                if "compil" in line.lower():
                    print(f"    stderr: {line.strip()[-200:]}")
    finally:
        for p in busy:
            p.kill()
            p.wait()
        if a.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    stated = stated_times(ROOT / "README.md")
    if stated is None:
        print("the README states no times in the form 'about N s the first time (empty "
              "compile cache) ... about M s on later runs'")
        return 0
    ok = times[0] <= min(FACTOR * stated[0], LIMIT)
    ok = ok and all(t <= FACTOR * stated[1] for t in times[1:])
    print(f"README states {stated[0]:.0f} s (first run) and {stated[1]:.0f} s (later runs); "
          f"measured {times[0]:.0f} s and " + ", ".join(f"{t:.0f} s" for t in times[1:])
          + f": {'within' if ok else 'NOT within'} {FACTOR}x (and the first within "
          f"{LIMIT:.0f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
