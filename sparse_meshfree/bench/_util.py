"""Timing, environment and table helpers shared by the benchmarks."""

from __future__ import annotations

import contextlib
import logging
import os
import platform
import subprocess
import sys
import time

import numpy as np
import scipy

from .. import __version__, jit, lattice
from ..kernels import get_kernel

__all__ = ["KEEP_FREED_MEMORY", "environment", "ghost_layers", "logged_warnings",
           "markdown_table", "median_time", "rerun_keeping_freed_memory", "unit_lattice"]

#: glibc's settings that keep freed memory in the process for the next allocation: no
#: ``mmap`` for large blocks, and a trim threshold beyond any size (nothing given back).
KEEP_FREED_MEMORY = {"MALLOC_MMAP_MAX_": "0", "MALLOC_TRIM_THRESHOLD_": str(1 << 46)}


class _Captured(logging.Handler):
    """The messages of the warnings (and worse) the library logs."""

    def __init__(self, messages: list):
        super().__init__(logging.WARNING)
        self.messages = messages

    def emit(self, record):
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def logged_warnings():
    """Collect the warnings the library logs inside the block (e.g. fallback rows).

    Yields
    ------
    list of str
        The messages, filled while the block runs.
    """
    messages: list[str] = []
    handler = _Captured(messages)
    logger = logging.getLogger("sparse_meshfree")
    logger.addHandler(handler)
    try:
        yield messages
    finally:
        logger.removeHandler(handler)


def median_time(fn, repeat: int = 3, *, min_time: float = 0.0, setup=None) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs (more while under ``min_time`` s).

    ``setup()``, if given, runs untimed before each run.
    """
    times = []
    while len(times) < repeat or sum(times) < min_time:
        if setup is not None:
            setup()
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        if len(times) > 200:
            break
    return float(np.median(times))


def ghost_layers(kernel, delta: float) -> int:
    """Ghost layers that give every in-domain particle a full support."""
    return int(np.ceil(get_kernel(kernel).radius * delta))


def unit_lattice(dim: int, cells: int, delta: float, kernel="cubic_spline"):
    """The paper's cell-centred lattice on ``[0, 1]^d`` with full-support ghost layers."""
    return lattice([0.0] * dim, [1.0] * dim, 1.0 / cells,
                   ghost_layers=ghost_layers(kernel, delta))


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict:
    """Versions and machine facts printed beside every result."""
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {"sparse_meshfree": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": jit.numba.__version__, "threads": jit.threads(),
            "cpu": _cpu(), "cores": os.cpu_count(), "load (1 min)": f"{load:.2f}",
            "date": time.strftime("%Y-%m-%d %H:%M")}


def _fmt(value, spec):
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    return format(value, spec) if spec else str(value)


def markdown_table(rows, columns) -> str:
    """A markdown table of ``rows`` (dicts); ``columns`` is a list of (key, header, format)."""
    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    rule = "|" + "|".join(" --- " for _ in columns) + "|"
    body = ["| " + " | ".join(_fmt(r.get(k), f) for k, _, f in columns) + " |" for r in rows]
    return "\n".join([head, rule, *body])


def rerun_keeping_freed_memory(script: str, argv=None):
    """Run the Python ``script`` again with ``argv`` (default: this process's arguments)
    under :data:`KEEP_FREED_MEMORY`, unless this process already runs so.

    Parameters
    ----------
    script : str
        Path of the script.
    argv : list of str, optional

    Returns
    -------
    int or None
        The rerun's exit status, or ``None`` when this process keeps freed memory already.
    """
    if all(os.environ.get(k) == v for k, v in KEEP_FREED_MEMORY.items()):
        return None
    argv = sys.argv[1:] if argv is None else list(argv)
    return subprocess.run([sys.executable, os.path.abspath(script), *argv],
                          env=dict(os.environ, **KEEP_FREED_MEMORY), check=False).returncode
