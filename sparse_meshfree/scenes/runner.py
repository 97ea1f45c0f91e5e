"""Running a scene: assemble only the operators it calls for, apply them, write results.

:func:`run_scene` works out from the outputs (and the problem) which operators
are needed, builds one :class:`~sparse_meshfree.operators.Operators` per
resolution level, assembles exactly those operators in one pass (one neighbour
search, one kernel evaluation per pair), applies them, and writes the results
(``.npz``, plots, optionally VTK). :class:`SceneResult` records what was
assembled, loaded from a saved copy, and skipped.
"""

from __future__ import annotations

import contextlib
import logging
import math
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..convergence import error_norm, finest_order, fitted_order, max_magnitude
from ..files import large_output_note
from ..jit import stopwatch
from ..kernels import get_kernel
from ..memory import (
    USABLE_FRACTION,
    MemoryBudgetError,
    available_memory,
    estimate_memory,
    format_bytes,
    lattice_pairs_per_row,
)
from ..operators import Operators
from ..particles import Particles, lattice
from ..registry import OPERATOR_NAMES, get_operator
from .geometry import GeometryError, fill_scene, operator_h
from .namespace import Namespace
from .problems import solve_problem
from .schema import Scene, SceneError
from .storage import SavedOperatorError, load_operators, save_operators, saved_bytes
from .transient import solve_transient

__all__ = ["BASE_BYTES", "SOLVE_PAIR_BYTES", "LevelResult", "SceneResult", "check_scene_memory",
           "field_values", "level_particles", "output_entry", "resolutions", "run_scene",
           "scene_memory", "scene_result"]

log = logging.getLogger(__name__)


@dataclass
class LevelResult:
    """Results at one resolution.

    Attributes
    ----------
    h : float
    particles : Particles
    targets : (M,) int array
    operators : dict
        Name to ``{"nnz", "bytes", "source"}`` (``source`` is ``"assembled"`` or ``"loaded"``).
    neighbour_seconds, assembly_seconds : float
    outputs : dict
        Output name to ``{"value": (M,) or (M, c) array, "exact": same or None,
        "error": float or None, "relative_error": float or None}``.
    problem : dict or None
        What the problem solver returned.
    """

    h: float
    particles: Particles
    targets: np.ndarray
    operators: dict = field(default_factory=dict)
    neighbour_seconds: float = 0.0
    assembly_seconds: float = 0.0
    outputs: dict = field(default_factory=dict)
    problem: dict | None = None


@dataclass
class SceneResult:
    """What a scene run did.

    Attributes
    ----------
    scene : Scene
    assembled : tuple of str
        Operators assembled (at any level), in ``Operators`` naming.
    loaded : tuple of str
        Operators taken from a saved copy instead.
    skipped : tuple of str
        Operators neither assembled nor loaded.
    levels : list of LevelResult
    orders : dict of str to dict
        Per output (and ``"solution"``) with errors at 2+ levels: ``{"p_hat": Order,
        "slope": Order}`` (:func:`~sparse_meshfree.convergence.finest_order`, Eq. 38
        between the two finest levels, and :func:`~sparse_meshfree.convergence.fitted_order`,
        the least-squares slope over every level; either may be None, e.g. for an exact
        result).
    files : list of Path
        Files written.
    """

    scene: Scene
    assembled: tuple
    loaded: tuple
    skipped: tuple
    levels: list
    orders: dict
    files: list

    def summary(self) -> dict:
        """JSON-ready summary: ``{"assembled": [...], "skipped": [...], ...}``."""
        return {
            "scene": self.scene.name,
            "assembled": list(self.assembled),
            "loaded": list(self.loaded),
            "skipped": list(self.skipped),
            "levels": [
                {
                    "h": lv.h,
                    "n_particles": lv.particles.n,
                    "n_targets": len(lv.targets),
                    "neighbour_seconds": lv.neighbour_seconds,
                    "assembly_seconds": lv.assembly_seconds,
                    "operators": lv.operators,
                    "outputs": {k: {"error": v["error"], "relative_error": v["relative_error"]}
                                for k, v in lv.outputs.items()},
                    **({"problem": _jsonable(lv.problem)} if lv.problem else {}),
                }
                for lv in self.levels
            ],
            "orders": {name: {k: (None if o is None else o.to_json()) for k, o in v.items()}
                       for name, v in self.orders.items()},
            "files": [str(f) for f in self.files],
        }


def _jsonable(d):
    out = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            continue
        if isinstance(v, (np.floating, np.integer)):
            v = v.item()
        if isinstance(v, dict):
            v = _jsonable(v)
        out[k] = v
    return out


def level_particles(scene: Scene, h: float, part=None) -> Particles:
    """The particles of one level of a scene.

    Parameters
    ----------
    scene : Scene
    h : float
    part : (int, int), optional
        ``(k, count)``: only the ``k``-th of ``count`` contiguous ranges (one MPI rank's).

    Returns
    -------
    Particles
    """
    src = scene.particles
    if src["source"] == "fill":
        try:
            particles = fill_scene(scene, h)
        except GeometryError as exc:
            raise SceneError(str(exc)) from None
        if part is None:
            return particles
        keep = np.array_split(np.arange(particles.n), part[1])[part[0]]
        return Particles(particles.points[keep], particles.volumes[keep], coords=scene.coords,
                         interior=particles.interior[keep], h=particles.h[keep],
                         boundary=particles.boundary[keep], normals=particles.normals[keep],
                         axis=particles.axis[keep] if particles.coords.is_radial else None)
    if src["source"] == "lattice":
        g = src.get("ghost_layers")
        if g is None:
            g = math.ceil(get_kernel(scene.kernel).radius * scene.delta) + 1
        try:
            return lattice(scene.lower, scene.upper, h, ghost_layers=g, coords=scene.coords,
                           part=part)
        except ValueError as exc:
            raise SceneError(f"discretisation.h: {exc}") from None
    path = scene.resolve(src["file"])
    with _open_npz(path, "particles.file") as z:
        missing = [k for k in ("points", "volumes") if k not in z.files]
        if missing:
            raise SceneError(f"particles.file: {path} has no array {missing[0]!r} "
                             f"(needs points, volumes, optional interior)")
        points, volumes = (_npz_array(z, k, path, "particles.file") for k in ("points", "volumes"))
        interior = _npz_array(z, "interior", path, "particles.file") if "interior" in z.files \
            else None
    if interior is not None:
        if interior.dtype != bool and not np.isin(interior, (0, 1)).all():
            raise SceneError(f"particles.file: 'interior' in {path} must be booleans (or 0/1), "
                             f"got values {np.unique(interior)[:5].tolist()}")
        interior = interior.astype(bool)
    if points.ndim != 2 or points.shape[1] != scene.dim:
        raise SceneError(f"particles.file: points in {path} must have shape (N, {scene.dim}), "
                         f"got {points.shape}")
    if part is not None:  # a file is read whole; each rank keeps its range
        keep = np.array_split(np.arange(len(points)), part[1])[part[0]]
        points, volumes = points[keep], volumes[keep] if np.ndim(volumes) else volumes
        interior = None if interior is None else interior[keep]
    try:
        return Particles(points, volumes, coords=scene.coords, interior=interior, h=h)
    except (ValueError, TypeError) as exc:
        raise SceneError(f"particles.file: {path}: {exc}") from None


@contextlib.contextmanager
def _open_npz(path: Path, where: str):
    """``np.load`` of an ``.npz`` (no pickles), or a SceneError naming the scene key."""
    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        raise SceneError(f"{where}: {path} does not exist") from None
    except OSError as exc:
        raise SceneError(f"{where}: {path} cannot be read ({exc})") from None
    with fh:
        try:
            z = np.load(fh, allow_pickle=False)
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise SceneError(f"{where}: {path} is not a readable .npz file ({exc})") from None
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise SceneError(f"{where}: {path} is a single .npy array, not an .npz archive of "
                             f"named arrays (write it with numpy.savez)")
        with z:
            yield z


def _npz_array(z, key: str, path: Path, where: str) -> np.ndarray:
    """One array of an open ``.npz``, or a SceneError naming the key (object arrays, ...)."""
    try:
        return np.asarray(z[key])
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise SceneError(f"{where}: array {key!r} in {path} cannot be read ({exc})") from None


def field_values(scene: Scene, name: str, ns: Namespace, rows=None, n_rows=None) -> np.ndarray:
    """A scene field at the namespace's points.

    Parameters
    ----------
    scene : Scene
    name : str
    ns : Namespace
        The points (``(n, d)``) expressions are evaluated at.
    rows : (n,) int array, optional
        For a field read from a file: the rows to take (default all).
    n_rows : int, optional
        For a field read from a file: the rows it must have (default ``ns.n``).

    Returns
    -------
    (n,) or (n, d) float array
    """
    spec = scene.fields[name]
    where = f"fields.{name}"
    if isinstance(spec, str):
        return ns.evaluate(spec, where)
    if isinstance(spec, list):
        return np.stack([ns.evaluate(e, f"{where}[{c}]") for c, e in enumerate(spec)], axis=1)
    path = scene.resolve(spec["file"])
    with _open_npz(path, f"{where}.file") as z:
        # z.files, not z: numpy < 1.25 answers "key in z" by loading the array
        if spec["key"] not in z.files:
            raise SceneError(f"{where}.key: {spec['key']!r} is not in {path}; "
                             f"allowed: {', '.join(z.files)}")
        a = _npz_array(z, spec["key"], path, where)
        if not (np.issubdtype(a.dtype, np.number) or a.dtype == bool) or np.iscomplexobj(a):
            raise SceneError(f"{where}: array {spec['key']!r} in {path} must hold real numbers, "
                             f"got dtype {a.dtype}")
        a = a.astype(float)
    n = ns.n if n_rows is None else n_rows
    if a.shape not in ((n,), (n, scene.dim)):
        raise SceneError(f"{where}: array {spec['key']!r} must have shape ({n},) or "
                         f"({n}, {scene.dim}), got {a.shape}")
    if not np.isfinite(a).all():
        raise SceneError(f"{where}: array {spec['key']!r} is not finite everywhere")
    return a if rows is None else a[rows]


def _error(value, exact):
    """Eq. 36 error over targets (and components), and relative to Lambda (None if 0)."""
    err = error_norm(value, exact)
    scale = max_magnitude(exact)
    return err, (err / scale if scale > 0 else None)


def output_entry(out, value, ns_t) -> dict:
    """One entry of ``LevelResult.outputs``: the value, its exact value and errors.

    Parameters
    ----------
    out : Output
    value : (M,) or (M, c) float array
        The output at the targets.
    ns_t : Namespace
        The targets' points.

    Returns
    -------
    dict
    """
    _check_finite(value, f"outputs.{out.name}")  # never written as a result
    entry = {"value": value, "exact": None, "error": None, "relative_error": None}
    if out.exact is not None:
        ex = out.exact if isinstance(out.exact, list) else [out.exact]
        exact = np.stack([ns_t.evaluate(e, f"outputs.{out.name}.exact") for e in ex], axis=1)
        exact = exact[:, 0] if value.ndim == 1 else exact
        entry["exact"] = exact
        entry["error"], entry["relative_error"] = _error(value, exact)
    return entry


def _orders(scene, levels_h, levels) -> dict:
    """Both orders (:func:`_order_pair`) of every output and the solution, 2+ levels."""
    orders = {}
    if len(levels) < 2:
        return orders
    for out in scene.outputs:
        errs = [lv.outputs[out.name]["error"] for lv in levels]
        if all(e is not None for e in errs):
            orders[out.name] = _order_pair(levels_h, errs)
    if scene.problem is not None and all(lv.problem.get("error") is not None for lv in levels):
        orders["solution"] = _order_pair(levels_h, [lv.problem["error"] for lv in levels])
    return orders


def scene_result(scene, levels_h, levels, assembled, loaded, out_dir, plots, vtk, *,
                 say=None) -> SceneResult:
    """The :class:`SceneResult` of the levels run, with its files written.

    Parameters
    ----------
    scene : Scene
    levels_h : list of float
    levels : list of LevelResult
    assembled, loaded : set of str
    out_dir, plots, vtk
        As in :func:`run_scene` (``out_dir=False`` writes nothing).
    say : callable, optional
        ``say(message)``: what the writer replaced, large outputs before they are written.

    Returns
    -------
    SceneResult
    """
    result = SceneResult(
        scene=scene,
        assembled=tuple(n for n in OPERATOR_NAMES if n in assembled),
        loaded=tuple(n for n in OPERATOR_NAMES if n in loaded and n not in assembled),
        skipped=tuple(n for n in OPERATOR_NAMES if n not in assembled and n not in loaded),
        levels=levels, orders=_orders(scene, levels_h, levels), files=[],
    )
    if out_dir is not False:
        from .output import write_results

        directory = Path(out_dir or scene.output_directory or Path("results") / scene.name)
        result.files = write_results(
            result, directory, say=say,
            plots=scene.output.get("plots", True) if plots is None else plots,
            vtk=scene.output.get("vtk", False) if vtk is None else vtk)
    return result


def resolutions(scene, h) -> list[float]:
    """The resolutions to run: the scene's, or the override ``h`` (a float or a list).

    Returns
    -------
    list of float
    """
    return scene.h if h is None else (list(h) if np.ndim(h) else [float(h)])


def _apply(ops: Operators, out, fields, ns_all) -> np.ndarray:
    """One output: its operator applied to its field, ``(M,)`` or ``(M, c)``."""
    spec = get_operator(out.operator)
    if spec.parameter is not None:  # an output, not a solve: lam may change sign (Eq. 44)
        lam = fields[out.lam] if out.lam in fields else ns_all.evaluate(out.lam, "lam")
        return spec.apply(getattr(ops, out.operator)(lam, allow_negative=True),
                          fields[out.field], ops.dim)
    return ops.apply(out.operator, fields[out.field])


def _order_pair(h, err) -> dict:
    """``{"p_hat": Order or None, "slope": Order or None}`` of one output over the levels."""
    return {"p_hat": finest_order(h, err), "slope": fitted_order(h, err)}


#: Bytes per particle a level holds besides the operators (points and volumes as given and
#: as the operators copy them, the interior mask, coordinates for expressions), and per
#: component of each field; an upper estimate used by :func:`check_scene_memory`.
_FIELD_BYTES = 16


def _particle_bytes(d: int) -> int:
    return 8 * (4 * d + 3) + 1


#: Resident bytes of the interpreter with numpy, scipy, numba's compiled passes and pyamg
#: loaded, before any particle (measured: ``benchmarks/bench_scene_memory.py``).
BASE_BYTES = 224 * 2**20

#: Bytes per neighbour pair of a problem's matrices beside the operators: the negated
#: matrix and the reduced one (entries and indices each, 12 B a pair), the temporaries of
#: the reduction's sparse products and the smoothed-aggregation hierarchy (operator
#: complexity about 1.5, with its prolongation and restriction); fitted to the measured
#: peaks of ``benchmarks/bench_scene_memory.py`` and rounded up.
SOLVE_PAIR_BYTES = {"poisson": 80, "heat": 95, "transient_heat": 160}


def scene_memory(scene: Scene, h: float) -> dict:
    """Bytes one level of a scene holds at its peak, item by item (before it runs).

    The whole run: the interpreter and libraries, the particles and fields, the
    neighbour pattern and the operators (:func:`~sparse_meshfree.memory.estimate_memory`
    with the lattice stencil's pairs per row), a problem's matrices and solver hierarchy
    (``SOLVE_PAIR_BYTES`` a pair), a transient problem's stored records, and the
    outputs. Within 1.3x of the measured peak resident memory
    (``benchmarks/bench_scene_memory.py``).

    Parameters
    ----------
    scene : Scene
        With lattice particles (a file's particles are counted as the lattice of the
        domain at ``h``, the same spacing).
    h : float
        The level's spacing.

    Returns
    -------
    dict
        ``particles``, ``rows``, ``pairs`` (counts) and the bytes of ``base``,
        ``particle_data``, ``operators`` (pattern, matrices, assembly workspace),
        ``problem``, ``records``, ``outputs`` and their ``total``.
    """
    kern = get_kernel(scene.kernel)
    g = scene.particles.get("ghost_layers")
    g = math.ceil(kern.radius * scene.delta) + 1 if g is None else g
    d = scene.dim
    comps = sum(1 if isinstance(v, str) else d for v in scene.fields.values())
    per_row = lattice_pairs_per_row(d, kern.radius * scene.delta)
    cells = [max(1, round((b - a) / h)) for a, b in zip(scene.lower, scene.upper, strict=True)]
    m = math.prod(cells)
    n = math.prod(c + 2 * g for c in cells)
    pairs = int(min(m * per_row, m * n))
    est = estimate_memory(n_pairs=pairs, n_targets=m, n_columns=n, dim=d,
                          names=scene.operators_needed)
    outputs = sum(m * get_operator(o.operator).components(d) * 8 * 3 for o in scene.outputs)
    problem = records = 0
    pr = scene.problem
    if pr is not None:
        problem = SOLVE_PAIR_BYTES[pr["type"]] * pairs + 8 * 12 * n  # and a dozen vectors
        outputs += 8 * 3 * m
        if pr["type"] == "transient_heat":
            tm = pr["time"]
            from .transient import DEFAULT_RECORDS

            steps = tm["steps"] or 0
            every = tm["output_every"] or (max(1, steps // DEFAULT_RECORDS) if steps
                                           and not tm["adaptive"] else DEFAULT_RECORDS)
            kept = (steps // every + 2) if steps else DEFAULT_RECORDS + 2
            records = 3 * 8 * kept * m  # the records, their stack and the exact series
    items = {"particles": n, "rows": m, "pairs": pairs, "base": BASE_BYTES,
             "particle_data": n * (_particle_bytes(d) + _FIELD_BYTES * comps),
             "operators": est.total, "problem": problem, "records": records,
             "outputs": outputs}
    items["total"] = sum(items[k] for k in ("base", "particle_data", "operators", "problem",
                                            "records", "outputs"))
    return items


def check_scene_memory(scene: Scene, levels_h) -> None:
    """Raise MemoryBudgetError before a scene starts if a level cannot fit in memory.

    For lattice particles the size of every level is known from the domain, ``h`` and
    the ghost layers: :func:`scene_memory` counts the whole run of each level and it
    must stay within ``USABLE_FRACTION`` of the available memory. Particles from a file
    are checked by ``Operators`` itself.

    Parameters
    ----------
    scene : Scene
    levels_h : sequence of float
    """
    avail = available_memory()
    if avail is None or scene.particles["source"] != "lattice":
        return
    g = scene.particles.get("ghost_layers")
    for h in levels_h:
        est = scene_memory(scene, h)
        total = est["total"]
        if total > USABLE_FRACTION * avail[0]:
            big = max(("operators", "problem", "records", "outputs", "particle_data"),
                      key=est.get)
            raise MemoryBudgetError(
                f"discretisation.h: the level h = {h:g}"
                + (f" with particles.ghost_layers = {g}" if g is not None else "")
                + f" would need about {format_bytes(total)} "
                f"({est['particles']:.3g} particles, {est['rows']:.3g} rows, "
                f"~{est['pairs']:.3g} neighbour pairs, operators "
                f"{', '.join(scene.operators_needed)}; the largest part: {big.replace('_', ' ')}"
                f" {format_bytes(est[big])}), but the machine has {format_bytes(avail[0])} "
                f"available ({avail[1]}; at most {USABLE_FRACTION:.0%} of it is used); "
                f"coarsen h, lower delta or ghost_layers"
                + ("" if big != "records" else ", or keep fewer records "
                   "(problem.time.output_every)"))


def _check_finite(value: np.ndarray, where: str) -> None:
    """SceneError naming ``where`` if ``value`` is not finite everywhere (never written)."""
    bad = ~np.isfinite(value)
    if bad.any():
        rows = np.flatnonzero(bad.reshape(len(value), -1).any(axis=1))
        raise SceneError(f"{where}: the result is not finite at {rows.size} of {len(value)} "
                         f"particles (first: target {int(rows[0])}): the values overflow "
                         f"float64; rescale the fields")


def run_scene(scene: Scene, *, h=None, out_dir=None, plots=None, vtk=None,
              save_operators_to=None, progress=None, work=None) -> SceneResult:
    """Run a scene.

    Parameters
    ----------
    scene : Scene
    h : float or list of float, optional
        Override the scene's resolution(s) (e.g. a small size for a quick run).
    out_dir : str or Path, optional
        Where to write results; default the scene's ``[output] directory`` (relative to
        the scene file) or ``results/<name>`` (relative to the working directory).
        ``False`` writes nothing. Nothing is written unless every level succeeded, and a
        result that is not finite is a :class:`SceneError`.
    plots, vtk : bool, optional
        Override the scene's ``[output]`` switches.
    save_operators_to : str or Path, optional
        Save the assembled operators of the last level here (the scene's ``[cache] file`` is
        used, read and written, when this is not given).
    progress : callable, optional
        ``progress(message)`` for each step (a level starts with ``"level k/n: ..."``).
    work : callable, optional
        ``work(rows_done, rows_total)`` during each level's assembly, from 0 rows on.

    Returns
    -------
    SceneResult
    """
    levels_h = resolutions(scene, h)
    needed = scene.operators_needed
    say = progress or (lambda msg: None)
    levels, assembled, loaded = [], set(), set()
    cache = scene.resolve(scene.cache) if scene.cache else None
    check_scene_memory(scene, levels_h)
    if out_dir is not False:  # a directory it may not write into: refused before any work
        from .output import check_directory

        check_directory(out_dir or scene.output_directory or Path("results") / scene.name)
    for k, hk in enumerate(levels_h):
        particles = level_particles(scene, hk)
        ops = Operators.from_particles(particles, h=operator_h(particles, hk),
                                       delta=scene.delta, kernel=scene.kernel,
                                       correction=scene.correction)
        lv = LevelResult(h=hk, particles=particles, targets=np.asarray(ops.targets))
        got = ()
        if cache is not None:
            try:
                got = load_operators(ops, cache)
            except SavedOperatorError as exc:
                if exc.foreign:  # someone else's file: read, never overwritten
                    warnings.warn(f"cache.file: {exc}; assembling anew, and leaving the file "
                                  f"as it is (no cache is written over it)", stacklevel=2)
                    cache = None
                else:
                    warnings.warn(f"cache.file: {exc}; assembling anew", stacklevel=2)
        todo = [n for n in needed if n not in got]
        say(f"level {k + 1}/{len(levels_h)}: h={hk:g}, N={particles.n}, M={ops.n_targets}; "
            f"assembling {', '.join(todo) or 'nothing'}"
            + (f" (loaded {', '.join(got)})" if got else ""))
        if todo:
            clock = stopwatch()  # the work alone: a first compile is announced, not timed
            _ = ops.pattern
            lv.neighbour_seconds = clock()
            clock = stopwatch()
            if work is not None:
                work(0, ops.n_targets)
            ops.assemble(*todo, progress=work)
            lv.assembly_seconds = clock()
        for name in needed:
            mat = ops.assemble(name)[name]
            nbytes = mat.data.nbytes + mat.indices.nbytes + mat.indptr.nbytes
            lv.operators[name] = {"nnz": int(mat.nnz), "bytes": int(nbytes),
                                  "source": "loaded" if name in got else "assembled"}
        assembled.update(todo)
        loaded.update(got)
        ns_all = Namespace(scene, np.asarray(particles.points))
        ns_t = Namespace(scene, np.asarray(particles.points)[lv.targets])
        fields = {name: field_values(scene, name, ns_all) for name in scene.fields}
        for out in scene.outputs:
            lv.outputs[out.name] = output_entry(out, _apply(ops, out, fields, ns_all), ns_t)
        if scene.problem is not None:
            solver = solve_transient if scene.problem["type"] == "transient_heat" else \
                solve_problem
            lv.problem = solver(scene, ops, particles, fields, ns_all)
        if k == len(levels_h) - 1:
            # an explicit destination is always written; the cache only when this run
            # assembled something (a cache that was loaded is not rewritten)
            target = save_operators_to or (cache if todo else None)
            if target is not None:
                note = large_output_note(target, saved_bytes(ops, needed))
                if note:
                    say(note)
                save_operators(ops, target, names=needed)
        levels.append(lv)
    return scene_result(scene, levels_h, levels, assembled, loaded, out_dir, plots, vtk,
                        say=say)
