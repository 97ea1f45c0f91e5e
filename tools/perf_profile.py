"""Profile the compiled passes with Linux ``perf``, their symbols resolved.

``perf`` cannot name code that numba compiled at run time (or loaded from its cache):
it has no file on disk. This script loads the passes of the first Laplacian of a 3D
jittered cloud, writes ``/tmp/perf-<pid>.map`` (the address, size and name of every
compiled function of the process, which ``perf report`` reads), then assembles that
Laplacian ``--repeat`` times. Inlined helpers are counted in their caller; the
kernel's row callback, the ``python=False`` helpers and numba's runtime
(``NRT_incref``/``NRT_decref``) show by name.

Run:  perf record -o /tmp/perf.data python tools/perf_profile.py [--cells 80] [--repeat 3]
      perf report -i /tmp/perf.data --no-children --sort symbol
      (SPARSE_MESHFREE_THREADS=1 for one thread; --search for the search alone)
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numba

import sparse_meshfree as sm


def write_perf_map(path: str | None = None) -> int:
    """Write the perf map of every compiled function loaded in this process.

    Parameters
    ----------
    path : str, optional
        Default ``/tmp/perf-<pid>.map``.

    Returns
    -------
    int
        The number of functions written.
    """
    libraries, seen = [], set()
    for obj in gc.get_objects():
        try:
            if isinstance(obj, numba.core.dispatcher.Dispatcher):
                libs = [c.library for c in obj.overloads.values()]
            elif type(obj).__name__ == "CFunc":
                libs = [obj._library]
            else:
                continue
        except Exception:
            continue
        for lib in libs:
            if id(lib) not in seen:
                seen.add(id(lib))
                libraries.append(lib)
    symbols = {}
    for lib in libraries:
        names = set()
        for attr in ("_final_module", "_shared_module"):
            module = getattr(lib, attr, None)
            if module is not None:
                names.update(f.name for f in module.functions)
        engine = lib._codegen._engine
        for name in names:
            address = engine.get_function_address(name)
            if address:
                symbols[address] = name
    addresses = sorted(symbols)
    path = path or f"/tmp/perf-{os.getpid()}.map"
    with open(path, "w") as fh:
        for k, a in enumerate(addresses):  # a function runs to the next one (at most 1 MB)
            size = min(addresses[k + 1] - a if k + 1 < len(addresses) else 1 << 16, 1 << 20)
            fh.write(f"{a:x} {size:x} {symbols[a]}\n")
    return len(addresses)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=80)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--search", action="store_true", help="the search alone")
    a = ap.parse_args()
    h = 1.0 / a.cells
    p = sm.jittered_lattice([0.0] * 3, [1.0] * 3, h, 0.3, seed=0)
    w = sm.jittered_lattice([0.0] * 3, [1.0] * 3, 1 / 8, 0.3, seed=0)
    warm = sm.Operators(w.points, w.volumes, h=1 / 8, delta=1.5)
    warm.pattern  # noqa: B018 - load both paths' compiled code
    warm.laplacian()
    sm.Operators(w.points, w.volumes, h=1 / 8, delta=1.5).laplacian()
    print(f"perf map: {write_perf_map()} functions", file=sys.stderr)
    for _ in range(a.repeat):
        ops = sm.Operators(p.points, p.volumes, h=h, delta=1.5)
        t = time.perf_counter()
        ops.pattern if a.search else ops.laplacian()
        print(f"{'search' if a.search else 'laplacian'} {time.perf_counter() - t:.3f} s",
              flush=True)


if __name__ == "__main__":
    main()
