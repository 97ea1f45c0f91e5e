"""What the array arguments of a compiled function cost to compile (issue 21's compile time).

numba compiles, for every function called from Python, a wrapper that unboxes each array
argument (a named tuple of arrays is unboxed array by array) and cleans up after a failed
one; the wrapper and the function's own handling of each array value grow the machine code
that LLVM optimises, and the cost grows faster than the number of arrays. This script
measures it, each compile in a fresh process (after one small compile, so that numba's
start-up is not counted):

* a function of ``n`` one-dimensional float arrays that returns its first argument, for
  ``n`` = 8 ... 96;
* the same ``n`` arrays built inside a function of two array arguments (addresses and
  sizes) instead, by a small intrinsic or by ``numba.carray`` (``--views``);
* a function of the same trivial body that takes the exact arguments of each correction's
  row pass (``_compiled/rows.py``), as the first Laplacian of the ``bench_compile.py`` cloud
  hands them to it: the compile that the pass's arguments alone cost, beside the number of
  arrays in them.

It prints the medians of ``--repeat`` processes. Compare the second table with the row
pass's own compile in ``python benchmarks/bench_compile.py --top 8`` (``row_loop_*``).

Run:  python benchmarks/bench_compile_arguments.py [--repeat 3] [--corrections 0 1 3] [--views 64]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: ``n`` one-dimensional float arrays: seconds of the first call.
ARRAYS = r'''
import sys, time
import numpy as np, numba
n = int(sys.argv[1])
numba.njit(lambda x: x[0])(np.zeros(2))  # numba's start-up, not counted
ns = {}
exec("def f(r0, " + ", ".join(f"a{i}" for i in range(n)) + "):\n    return r0", ns)
f = numba.njit(nogil=True)(ns["f"])
args = [np.zeros(3) for _ in range(n)]
t = time.perf_counter()
f(1, *args)
print(time.perf_counter() - t)
'''

#: The other way in: ``n`` arrays built inside the compiled function from their addresses
#: and sizes (two array arguments), by a small intrinsic (``view``) or ``numba.carray``.
VIEWS = r'''
import sys, time
import numpy as np, numba
from numba import types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array
n, how = int(sys.argv[1]), sys.argv[2]
numba.njit(lambda x: x[0])(np.zeros(2))  # numba's start-up, not counted
F1 = types.Array(types.float64, 1, "C")

@intrinsic
def view(typingctx, addr, size):
    def codegen(context, builder, signature, args):
        ary = make_array(F1)(context, builder)
        ptr = builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))
        itemsize = context.get_constant(types.intp, 8)
        populate_array(ary, data=ptr, shape=[args[1]], strides=[itemsize], itemsize=itemsize,
                       meminfo=None)
        return ary._getvalue()
    return F1(types.int64, types.int64), codegen

@intrinsic
def voidptr(typingctx, addr):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))
    return types.voidptr(types.int64), codegen

make = ("view(ptrs[{i}], sizes[{i}])" if how == "view"
        else "numba.carray(voidptr(ptrs[{i}]), (sizes[{i}],), np.float64)")
lines = ["def f(ptrs, sizes):"] + [f"    a{i} = " + make.format(i=i) for i in range(n)]
lines += ["    s = 0.0"] + [f"    s += a{i}[0]" for i in range(n)] + ["    return s"]
ns = {"view": view, "voidptr": voidptr, "numba": numba, "np": np}
exec("\n".join(lines), ns)
f = numba.njit(nogil=True, _nrt=how == "carray")(ns["f"])  # carray needs numba's runtime
arrays = [np.full(3, float(i)) for i in range(n)]
ptrs = np.array([a.ctypes.data for a in arrays], dtype=np.int64)
t = time.perf_counter()
assert f(ptrs, np.full(n, 3, dtype=np.int64)) == sum(range(n))
print(time.perf_counter() - t)
'''

#: The arguments of one correction's row pass, captured at its first call, then the compile
#: of a trivial function taking them (as the pass is compiled: no reference counting).
PASS_ARGUMENTS = r'''
import json, sys, time
import numpy as np, numba
import sparse_meshfree as sm
from sparse_meshfree._compiled import rows

corr = int(sys.argv[1])
captured = {}

class Captured(Exception):
    pass

real_entry = rows._entry

def spy(loop, *rest):
    """The pass's entry, with a loop that records what it is handed instead of running."""
    def capture(*args):
        captured["args"] = args
        raise Captured
    return real_entry(capture, *rest)

rows._entry = spy
rng = np.random.default_rng(0)
x = rng.uniform(0.0, 1.0, (400, 2))
delta = sm.correction.get_correction(corr).recommended_delta(2) if corr >= 2 else 1.5
try:
    sm.Operators(x, 1 / 400, h=0.05, delta=delta, correction=corr).laplacian()
except Captured:
    pass
args = captured["args"]

def arrays(a):
    if isinstance(a, np.ndarray):
        return 1
    return sum(arrays(b) for b in a) if isinstance(a, tuple) else 0

numba.njit(lambda x: x[0])(np.zeros(2))  # numba's start-up, not counted

def trivial(r0, r1, pattern, xb, prm, outs, fill, tables, rows_, pending, scratch_work):
    return r0

f = numba.njit(nogil=True, _nrt=False)(trivial)
t = time.perf_counter()
f(*args)
print(json.dumps({"arrays": arrays(args), "seconds": time.perf_counter() - t}))
'''


def _run(code: str, *args: str) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def measure(counts, corrections, repeat: int, views=()) -> tuple[dict, dict]:
    """``({n: [seconds, ...]}, {correction: {"arrays": int, "seconds": [...]}})``; with
    ``views`` (counts), also ``{"view n": [...], "carray n": [...]}`` in the first."""
    by_count = {n: [] for n in counts}
    by_count.update({f"{how} {n}": [] for n in views for how in ("view", "carray")})
    by_pass = {c: {"arrays": None, "seconds": []} for c in corrections}
    for k in range(repeat):
        for n in counts:
            by_count[n].append(float(_run(ARRAYS, str(n))))
            print(f"round {k + 1}/{repeat}: {n} arrays {by_count[n][-1]:.2f} s", file=sys.stderr,
                  flush=True)
        for n in views:
            for how in ("view", "carray"):
                by_count[f"{how} {n}"].append(float(_run(VIEWS, str(n), how)))
        for c in corrections:
            res = json.loads(_run(PASS_ARGUMENTS, str(c)))
            by_pass[c]["arrays"] = res["arrays"]
            by_pass[c]["seconds"].append(res["seconds"])
            print(f"round {k + 1}/{repeat}: correction {c}'s row-pass arguments "
                  f"({res['arrays']} arrays) {res['seconds']:.2f} s", file=sys.stderr, flush=True)
    return by_count, by_pass


def table(by_count: dict, by_pass: dict) -> str:
    """The two markdown tables (medians)."""
    lines = ["| arrays | compile of a trivial function [s] | per array [ms] |", "|---|---|---|"]
    for key, secs in by_count.items():
        m = statistics.median(secs)
        if isinstance(key, int):
            lines.append(f"| {key} arguments | {m:.2f} | {1e3 * m / key:.1f} |")
        else:
            how, n = key.split()
            what = "views by an intrinsic" if how == "view" else "numba.carray views"
            lines.append(f"| {n} {what} (of 2 arguments) | {m:.2f} | {1e3 * m / int(n):.1f} |")
    lines += ["", "| correction | arrays in the row pass's arguments | compile of a trivial "
              "function taking them [s] |", "|---|---|---|"]
    for c, res in by_pass.items():
        lines.append(f"| {c} | {res['arrays']} | {statistics.median(res['seconds']):.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--counts", type=int, nargs="+", default=[8, 16, 32, 64, 96])
    parser.add_argument("--corrections", type=int, nargs="+", default=[0, 1, 3])
    parser.add_argument("--views", type=int, nargs="*", default=[64],
                        help="also build this many arrays inside the compiled code")
    args = parser.parse_args(argv)
    print(table(*measure(args.counts, args.corrections, args.repeat, args.views)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
