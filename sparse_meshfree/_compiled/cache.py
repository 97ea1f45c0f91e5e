"""How every compiled function of the package is compiled and cached: :func:`compiled`.

Numba keys its on-disk cache on each function's own source file, so a change
in a helper module would leave the compiled callers stale (a silent wrong
answer after an upgrade or an edit). Every compiled function of the package is
therefore made by :func:`compiled` (or :func:`compiled_callback`), which caches
it in one directory named after a hash of *all* the package's sources
(:func:`cache_directory`): any change of them compiles afresh, and nothing is
ever written inside the installed package.

The cache is trusted no further than it deserves:

* an unwritable cache directory falls back to a directory under the system's
  temporary directory, with one :class:`CacheWarning`;
* a corrupted cache file (random bytes, empty, truncated) is removed and its
  function compiled again, with one :class:`CacheWarning` naming the directory.

While a function of the package compiles (a cache miss), one line goes to
stderr, once per process (:data:`ANNOUNCEMENT`), and the seconds spent are
counted (:func:`compile_seconds`), so that callers can keep them out of the
timings of the work.

Two rules keep the short loops over a row's pairs vectorised (measured by
``benchmarks/bench_row_steps.py``):

* the error model is numpy's (:data:`ERROR_MODEL`), so that no divisor is tested
  for zero;
* a loop over a row of a long array indexes a view of the row (``row =
  out[start:start + cnt]``, then ``row[p]``), not ``out[start + p]``: numba wraps
  a negative index around, and it tests every index whose offset it cannot prove
  non-negative, which kept such a loop scalar (a row's store into the CSR data
  took 2-8x as long). An index that no view can cover (a running count, as in
  ``where[n] = q``) is cast to ``np.uint64``, which numba does not test.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import sys
import tempfile
import threading
import time
import types
import warnings

import numba
from numba.core import event
from numba.core.caching import FunctionCache, _CacheLocator
from numba.core.ccallback import CFunc
from numba.core.registry import CPUDispatcher

__all__ = ["ANNOUNCEMENT", "ERROR_MODEL", "CacheWarning", "cache_directory", "compile_seconds",
           "compiled", "compiled_callback"]

#: The package's root folder (every ``.py`` below it enters the cache hash).
PACKAGE = pathlib.Path(__file__).resolve().parent.parent

#: The line written to stderr when the package's compiled code is first compiled in a
#: process (``{directory}``: the cache directory).
ANNOUNCEMENT = ("sparse_meshfree: compiling the assembly once for this installation "
                "(cached in {directory}) ...")


class CacheWarning(UserWarning):
    """The compile cache could not be used as it is (unwritable, or a corrupted file)."""


_lock = threading.RLock()
_state = {"hash": None, "directory": None, "announced": False, "seconds": 0.0,
          "warned": set()}


def _source_hash() -> str:
    if _state["hash"] is None:
        import numpy

        h = hashlib.sha256(f"numba {numba.__version__} numpy {numpy.__version__}".encode())
        for path in sorted(PACKAGE.rglob("*.py")):
            h.update(str(path.relative_to(PACKAGE)).encode())
            h.update(path.read_bytes())
        _state["hash"] = h.hexdigest()[:16]
    return _state["hash"]


def cache_directory() -> str:
    """Where the compiled code of this version of the sources is cached.

    ``$NUMBA_CACHE_DIR`` if set, else the user's cache directory
    (``$XDG_CACHE_HOME`` or ``~/.cache``) then ``sparse_meshfree``, then
    ``sparse_meshfree-<hash of the package's sources, numba's and numpy's versions>``.

    Returns
    -------
    str
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "sparse_meshfree")
    return os.path.join(base, f"sparse_meshfree-{_source_hash()}")


def _warn_once(key: str, message: str) -> None:
    with _lock:
        if key in _state["warned"]:
            return
        _state["warned"].add(key)
    warnings.warn(message, CacheWarning, stacklevel=3)


def _writable(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _directory() -> str:
    """The cache directory in use: :func:`cache_directory`, or the fallback (decided once)."""
    with _lock:
        if _state["directory"] is None:
            path = cache_directory()
            if not _writable(path):
                fallback = os.path.join(tempfile.gettempdir(),
                                        f"sparse_meshfree-{os.getuid()}-{_source_hash()}")
                _warn_once("unwritable", f"the compile cache directory {path} is not "
                           f"writable; caching in {fallback} instead (set NUMBA_CACHE_DIR "
                           f"or XDG_CACHE_HOME to a writable directory)")
                path = fallback if _writable(fallback) else ""
            _state["directory"] = path
        return _state["directory"]


class _Locator(_CacheLocator):
    """Every function in :func:`_directory`, its freshness the hash of the package."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno

    def get_cache_path(self):
        return _directory()

    def get_source_stamp(self):
        return _source_hash()

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        return cls(py_func, py_file)


class _Cache(FunctionCache):
    """numba's function cache in :func:`_directory`; a corrupted file is removed and the
    function compiled again, with one warning."""

    #: The last load found nothing (the function is being compiled).
    missed = False

    def _corrupted(self, exc: BaseException) -> None:
        _warn_once("corrupted", f"a corrupted file in the compile cache {self._cache_path} "
                   f"({type(exc).__name__}: {exc}) was removed and the code compiled again")
        index = self._cache_file._index_path
        with contextlib.suppress(OSError):
            os.remove(index)

    def load_overload(self, sig, target_context):
        try:
            data = super().load_overload(sig, target_context)
        except Exception as exc:
            self._corrupted(exc)
            data = None
        self.missed = data is None
        if self.missed:
            announce()
        return data

    def save_overload(self, sig, data):
        try:
            super().save_overload(sig, data)
        except Exception as exc:
            self._corrupted(exc)
            with contextlib.suppress(Exception):
                super().save_overload(sig, data)


# numba's implementation keeps its locator list on the class: ours alone.
class _Impl(FunctionCache._impl_class):
    _locator_classes = (_Locator,)


_Cache._impl_class = _Impl


def _cache_of_kind(suffix: str):
    """A :class:`_Cache` whose files carry ``suffix`` after the line number: the code of one
    kind of compiled function (``python=False``, a callback, without reference counts)
    gets its own files. numba's cache index is keyed on the signature, not on the options,
    so a Python-callable copy of the same function would otherwise load, say, the code
    without a CPython wrapper, and crash when called."""

    class Locator(_Locator):
        def get_disambiguator(self):
            return f"{self._lineno}-{suffix}"

    class Impl(FunctionCache._impl_class):
        _locator_classes = (Locator,)

    return type(f"_Cache_{suffix.replace('-', '_')}", (_Cache,), {"_impl_class": Impl})


_CompiledOnlyCache = _cache_of_kind("compiled-only")
_CALLBACK_CACHES = {True: _cache_of_kind("callback"),
                    False: _cache_of_kind("callback-no-refcounts")}


def _attach(dispatcher, py_func, kind=None):
    if _directory():
        if kind is None:
            kind = _CompiledOnlyCache if isinstance(dispatcher, _CompiledOnly) else _Cache
        dispatcher._cache = kind(py_func)


class _CompiledOnly(CPUDispatcher):
    """A dispatcher whose code is called from compiled code only: numba generates no
    CPython (or C) wrapper for its overloads, which for functions taking named tuples of
    arrays is a large part of their compile. Its overloads are kept out of the table that
    calls from Python go through, so such a call raises :class:`TypeError` instead of
    jumping to a wrapper that does not exist."""

    def add_overload(self, cres):
        self.overloads[tuple(cres.signature.args)] = cres

    def _compile_for_args(self, *args, **kws):
        fn = self.py_func
        raise TypeError(f"{fn.__module__}.{fn.__qualname__} is compiled for calls from "
                        "compiled code only (compiled(..., python=False))")


#: numba's error model of every compiled function: ``"numpy"``, IEEE arithmetic (a float
#: division by zero gives inf or NaN, which the passes' checks of every stored entry
#: report). numba's default, ``"python"``, tests every divisor for zero to raise
#: ``ZeroDivisionError``; in a loop whose divisor changes per pair that test kept the loop
#: from vectorising: the Brookshaw weights of a row took 3.5-3.7x as long
#: (``benchmarks/bench_row_steps.py``). The quotients themselves are the same.
ERROR_MODEL = "numpy"


def compiled(fn=None, *, python: bool = True, refcounts: bool | None = None, **options):
    """``numba.njit(nogil=True, **options)``, cached in :func:`cache_directory`.

    Parameters
    ----------
    fn : callable, optional
        The function (``@compiled`` or ``@compiled(inline="always")``).
    python : bool, optional
        Callable from Python (default). ``False``: called from compiled code only, which
        compiles no CPython wrapper (the helpers of the row passes; a call from Python
        raises ``TypeError``).
    refcounts : bool, optional
        Count the references of the arrays the function handles (numba's runtime).
        Default: for a Python-callable function only. Without, the function may not
        allocate or return a new array (numba refuses to compile it), and it pays no
        atomic increment and decrement of each array argument per call: the row passes
        and their helpers run once per row on every thread, where those increments of
        shared arrays took 11 % of a Laplacian's time (``perf``, issue 21).
    **options
        More options of ``numba.njit`` (``inline``, ``fastmath``). ``error_model`` is
        ``"numpy"`` unless given (:data:`ERROR_MODEL`).

    Returns
    -------
    numba dispatcher, or a decorator
    """
    if fn is None:
        return lambda f: compiled(f, python=python, refcounts=refcounts, **options)
    options.setdefault("error_model", ERROR_MODEL)
    if refcounts is None:
        refcounts = python
    if not refcounts:
        options["_nrt"] = False
    if python:
        dispatcher = numba.njit(nogil=True, **options)(fn)
    else:
        dispatcher = _CompiledOnly(py_func=fn, locals={}, targetoptions={
            "nopython": True, "nogil": True, "no_cpython_wrapper": True,
            "no_cfunc_wrapper": True, **options})
    _attach(dispatcher, dispatcher.py_func)
    return dispatcher


def with_constants(fn, constants: dict, qualname: str):
    """A copy of the Python function ``fn`` with ``constants`` among its globals.

    Numba freezes a compiled function's globals at compile time (branches on them are
    pruned before typing, a global compiled function is called directly), so a copy per
    set of constants is a specialisation that the cache keeps under ``qualname``. A
    compiled function taken as an argument instead is not: numba cannot cache a function
    of such an argument, and compiles it again in every process.

    Parameters
    ----------
    fn : function
    constants : dict
        Global names of ``fn`` and their values in the copy.
    qualname : str
        The copy's qualified name (its cache entries carry it).

    Returns
    -------
    function
    """
    copy = types.FunctionType(fn.__code__, {**fn.__globals__, **constants}, qualname)
    copy.__qualname__ = qualname
    copy.__doc__ = fn.__doc__
    return copy


def compiled_with(fn, constants: dict, qualname: str, **options):
    """:func:`compiled` of the copy :func:`with_constants` makes of ``fn``.

    Parameters
    ----------
    fn, constants, qualname
        As :func:`with_constants`.
    **options
        Options of :func:`compiled`.

    Returns
    -------
    numba dispatcher
    """
    return compiled(with_constants(fn, constants, qualname), **options)


def compiled_callback(fn, signature, *, refcounts: bool = True):
    """A C callback (``numba.cfunc``) of ``fn`` with ``signature``, compiled now and cached
    in :func:`cache_directory`.

    Parameters
    ----------
    fn : callable
    signature : numba signature
    refcounts : bool, optional
        Count the references of the arrays it handles (see :func:`compiled`); False for
        callbacks that allocate nothing and take arrays their callers hold.

    Returns
    -------
    numba CFunc
        Passed to compiled functions as a first-class function of that signature.
    """
    from numba.core import sigutils

    options = {"nogil": True, "error_model": ERROR_MODEL}
    if not refcounts:
        options["_nrt"] = False
    res = _Callback(fn, sigutils.normalize_signature(signature), locals={}, options=options)
    _attach(res, fn, _CALLBACK_CACHES[bool(refcounts)])
    res.compile()
    return res


class _Callback(CFunc):
    """numba's ``CFunc`` whose compile (a cache miss) is one of numba's compile events, as a
    dispatcher's is: announced, counted in :func:`compile_seconds` once with the functions
    it compiles, and listed by ``benchmarks/bench_compile.py``."""

    @property
    def py_func(self):
        return self._pyfunc

    def _compile_uncached(self):
        data = {"dispatcher": self, "args": self._sig.args, "return_type": self._sig.return_type}
        with event.trigger_event("numba:compile", data=data):
            return super()._compile_uncached()


def compile_seconds() -> float:
    """Seconds this process has spent compiling the package's code (cache misses).

    Returns
    -------
    float
    """
    return _state["seconds"]


def _ours(data) -> bool:
    disp = data.get("dispatcher") if data else None
    mod = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
    return mod.startswith("sparse_meshfree") or isinstance(getattr(disp, "_cache", None), _Cache)


class _Announcer(event.Listener):
    """Writes :data:`ANNOUNCEMENT` at the first compile of the package's code and counts
    the seconds of the outermost compiles."""

    def __init__(self):
        self._starts = threading.local()

    def on_start(self, ev):
        if not _ours(ev.data):
            return
        stack = getattr(self._starts, "stack", None)
        if stack is None:
            stack = self._starts.stack = []
        stack.append(time.perf_counter())

    def on_end(self, ev):
        stack = getattr(self._starts, "stack", None)
        if not stack or not _ours(ev.data):
            return
        t0 = stack.pop()
        if not stack:
            with _lock:
                _state["seconds"] += time.perf_counter() - t0


def announce() -> None:
    """Write :data:`ANNOUNCEMENT` to stderr, once per process."""
    with _lock:
        if _state["announced"]:
            return
        _state["announced"] = True
    print(ANNOUNCEMENT.format(directory=_directory() or "no cache"), file=sys.stderr,
          flush=True)


event.register("numba:compile", _Announcer())
