"""Scene files: a problem declared once in TOML, validated before anything runs.

A scene names the coordinate system and domain, the resolution, kernel and
correction, the particle set, the fields (safe expressions, see
:mod:`~sparse_meshfree.scenes.expressions`, or arrays from a ``.npz``), and what is
wanted: operator outputs and/or a problem to solve. :func:`load_scene` checks
every key against :data:`SCHEMA` and reports errors by key path with the
allowed values, e.g. ``discretisation.kernel: 'gauss' is not allowed; allowed:
cubic_spline, quintic_spline, wendland_c2``. Running a scene is
:func:`sparse_meshfree.scenes.runner.run_scene`.

A minimal scene::

    [domain]
    coords = "cartesian"
    lower = [0.0, 0.0]
    upper = [1.0, 0.5]

    [discretisation]
    h = [0.02, 0.01]          # one value, or a refinement sequence
    delta = 1.5

    [fields]
    f = "cos(2*pi*x) * sin(6*pi*y)"

    [[outputs]]
    operator = "laplacian"
    field = "f"
    exact = "-40*pi**2 * cos(2*pi*x) * sin(6*pi*y)"
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..coordinates import COORDINATE_SYSTEMS, get_coordinate_system
from ..correction import CORRECTIONS
from ..kernels import KERNELS, get_kernel
from ..registry import OPERATOR_NAMES, OPERATORS
from ..solvers.base import backend_names
from ..solvers.nonlinear import METHODS as NONLINEAR_METHODS
from ..solvers.schemes import SCHEMES
from ..solvers.transient import MIN_RTOL, TOLERANCE_MARGIN
from .expressions import Expression, ExpressionError
from .geometry import SHAPE_KEYS, GeometryError, build_domain

__all__ = ["OUTPUT_RANKS", "PROBLEM_TYPES", "RESERVED_OUTPUT_NAMES", "SCHEMA", "Output", "Scene",
           "SceneError", "contained_path", "load_scene", "parse_scene", "plain_name",
           "problem_operator"]


class SceneError(ValueError):
    """An invalid scene; the message names the key path and the allowed values."""


_RANKS = ("scalar", "vector")

#: operator -> (rank of its input field, rank of its output), from the registry: "vector"
#: is a field of d components; a vector result has ``OPERATORS[name].components(d)``.
OUTPUT_RANKS = {name: (_RANKS[spec.input_rank], _RANKS[spec.output_rank])
                for name, spec in OPERATORS.items()}

#: problem type -> the operator it needs: ``poisson`` is ``-Lap u = source`` (Eq. 8),
#: ``heat`` is ``-div(lambda grad T) = heat_source`` (Eq. 9), ``transient_heat`` is
#: ``rho_c du/dt = div(lambda(u, x, t) grad u) + q(u, x, t)`` (Eq. 9; the Laplacian alone
#: for a constant conductivity, see :func:`problem_operator`)
PROBLEM_TYPES = {"poisson": "laplacian", "heat": "dissipation", "transient_heat": "dissipation"}

#: Names a transient problem's expressions may use besides the coordinates and parameters:
#: the time everywhere, the solution in the conductivity and the heat source.
TIME_NAME, SOLUTION_NAME = "t", "u"

_CORRECTION_NAMES = {"none": None, **{str(k): k for k in CORRECTIONS if k is not None}}


# -- a tiny schema language ----------------------------------------------------
@dataclass(frozen=True)
class _Key:
    kind: str  # "str", "number", "positive", "int", "bool", "vector", "choice", "h",
    #            "table", "tables", "field", "fields", "expr", "exprs"
    required: bool = False
    default: object = None
    choices: tuple = ()
    keys: dict | None = None  # for tables


def _t(keys, required=False):
    return _Key("table", required=required, keys=keys)


#: ``type`` of a ``[[boundary]]`` entry: a rule of the boundary particles (no ghosts).
BOUNDARY_ROW_TYPES = ("dirichlet", "flux", "robin")

SCHEMA: dict[str, _Key] = {
    "name": _Key("str"),
    "description": _Key("str"),
    "domain": _t({
        "coords": _Key("choice", default="cartesian", choices=tuple(COORDINATE_SYSTEMS)),
        "lower": _Key("vector"),
        "upper": _Key("vector"),
        # a geometry filled by sparse_meshfree.fill (scenes/geometry.py)
        "geometry": _Key("str"),
        "center": _Key("vector"),
        "radius": _Key("positive"),
        "vertices": _Key("matrix"),
        "mesh": _Key("str"),
        "spacing": _Key("str"),
        "shapes": _Key("shapes"),
    }, required=True),
    "discretisation": _t({
        "h": _Key("h", required=True),
        "delta": _Key("positive", required=True),
        "kernel": _Key("choice", default="cubic_spline", choices=tuple(KERNELS)),
        "correction": _Key("choice", default="0", choices=tuple(_CORRECTION_NAMES)),
    }, required=True),
    "particles": _t({
        "source": _Key("choice", choices=("lattice", "npz", "fill")),
        "ghost_layers": _Key("int"),
        "file": _Key("str"),
    }),
    "parameters": _Key("parameters"),
    "fields": _Key("fields"),
    "outputs": _Key("tables", keys={
        "operator": _Key("choice", required=True, choices=tuple(OPERATOR_NAMES)),
        "field": _Key("str", required=True),
        "lam": _Key("str"),
        "exact": _Key("exprs"),
        "name": _Key("str"),
    }),
    "problem": _t({
        "type": _Key("choice", required=True, choices=tuple(PROBLEM_TYPES)),
        "source": _Key("exprs"),
        "conductivity": _Key("str"),
        "heat_source": _Key("exprs"),
        "exact": _Key("exprs"),
        "initial": _Key("exprs"),
        "capacity": _Key("exprs"),
        "time": _t({
            "start": _Key("number", default=0.0),
            "end": _Key("number", required=True),
            "steps": _Key("int"),
            "scheme": _Key("choice", default="bdf2", choices=tuple(SCHEMES)),
            "nonlinear": _Key("choice", default="newton", choices=NONLINEAR_METHODS),
            "output_every": _Key("int"),
            "adaptive": _Key("bool", default=False),
            "rtol": _Key("positive", default=1e-4),
            "atol": _Key("positive", default=1e-8),
            "tol": _Key("positive", default=1e-8),
            "max_iterations": _Key("int", default=25),
        }),
        "boundary": _t({
            "dirichlet": _Key("exprs"),
            "axis": _Key("choice", choices=("symmetry", "dirichlet")),
            "neumann": _Key("tables", keys={
                "axis": _Key("int", required=True),
                "position": _Key("number", required=True),
                "flux": _Key("exprs"),
            }),
        }),
        "solver": _t({
            "tol": _Key("positive", default=1e-8),
            "maxiter": _Key("int", default=200),
            "method": _Key("choice", default="auto", choices=backend_names()),
        }),
    }),
    "boundary": _Key("tables", keys={
        "type": _Key("choice", required=True, choices=BOUNDARY_ROW_TYPES),
        "where": _Key("str", required=True),
        "value": _Key("exprs"),
        "alpha": _Key("exprs"),
        "beta": _Key("exprs"),
        "normal": _Key("exprs"),
    }),
    "cache": _t({"file": _Key("str", required=True)}),
    "output": _t({
        "directory": _Key("str"),
        "plots": _Key("bool", default=True),
        "vtk": _Key("bool", default=False),
    }),
}


def _join(path, key):
    """``path.key`` for messages, the key quoted unless it is a name (e.g. '' or 'a b')."""
    key = key if isinstance(key, str) and key.isidentifier() else repr(key)
    return f"{path}.{key}" if path else key


def _fail(path, msg):
    raise SceneError(f"{path}: {msg}")


def _check_value(path, spec: _Key, value):
    kind = spec.kind
    if kind == "str":
        if not isinstance(value, str):
            _fail(path, f"must be a string, got {type(value).__name__} {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            _fail(path, f"must be true or false, got {value!r}")
        return value
    if kind in ("number", "positive", "int"):
        ok = isinstance(value, int if kind == "int" else (int, float)) \
            and not isinstance(value, bool)
        if kind == "int" and isinstance(value, float) and math.isfinite(value) \
                and value == int(value):
            _fail(path, f"must be an integer, got the float {value!r} (write "
                        f"{int(value)}, not {value!r})")
        if not ok or not math.isfinite(value):
            _fail(path, f"must be a {'whole number' if kind == 'int' else 'number'}, "
                        f"got {value!r}")
        if kind == "positive" and value <= 0:
            _fail(path, f"must be > 0, got {value!r}")
        if kind == "int" and value < 0:
            _fail(path, f"must be >= 0, got {value!r}")
        return value
    if kind == "choice":
        v = str(value) if isinstance(value, int) and not isinstance(value, bool) else value
        if not isinstance(v, str) or v not in spec.choices:
            _fail(path, f"{value!r} is not allowed; allowed: {', '.join(spec.choices)}")
        return v
    if kind == "vector":
        if not isinstance(value, list) or not value or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value):
            _fail(path, f"must be a list of numbers, got {value!r}")
        return [float(v) for v in value]
    if kind == "matrix":
        if not isinstance(value, list) or not value or not all(
                isinstance(row, list) and len(row) == len(value[0]) for row in value):
            _fail(path, f"must be a list of equally long lists of numbers, got {value!r}")
        return [_check_value(f"{path}[{k}]", _Key("vector"), row) for k, row in enumerate(value)]
    if kind == "shapes":
        if not isinstance(value, dict) or not value:
            _fail(path, "must be a table of name = {geometry = ..., ...} shapes")
        keys = {k: _Key("str") if k in ("geometry", "mesh") else
                _Key("positive") if k == "radius" else
                _Key("matrix") if k == "vertices" else _Key("vector") for k in SHAPE_KEYS}
        out = {}
        for k, v in value.items():
            if not k.isidentifier():
                _fail(_join(path, k), "is not a valid shape name")
            out[k] = _check_table(_join(path, k), keys, v)
        return out
    if kind == "h":
        values = value if isinstance(value, list) else [value]
        if not values:
            _fail(path, "must be a positive number or a non-empty list of them")
        for k, v in enumerate(values):
            _check_value(f"{path}[{k}]" if isinstance(value, list) else path,
                         _Key("positive"), v)
        return [float(v) for v in values]
    if kind == "table":
        return _check_table(path, spec.keys, value)
    if kind == "tables":
        if isinstance(value, dict):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            _fail(path, "must be a list of tables ([[outputs]] entries)")
        return [_check_table(f"{path}[{k}]", spec.keys, v) for k, v in enumerate(value)]
    if kind == "exprs":
        if isinstance(value, str) or (isinstance(value, list) and value
                                      and all(isinstance(v, str) for v in value)):
            return value
        _fail(path, f"must be an expression string or a list of them, got {value!r}")
    if kind == "parameters":
        if not isinstance(value, dict):
            _fail(path, "must be a table of name = number")
        for k, v in value.items():
            _check_value(_join(path, k), _Key("number"), v)
            if not k.isidentifier():
                _fail(_join(path, k), "is not a valid name")
        return dict(value)
    if kind == "fields":
        if not isinstance(value, dict):
            _fail(path, "must be a table of name = expression, [expressions] or "
                        "{file = ..., key = ...}")
        for k, v in value.items():
            p = _join(path, k)
            if not k.isidentifier():
                _fail(p, "is not a valid field name")
            if isinstance(v, dict):
                _check_table(p, {"file": _Key("str", required=True),
                                 "key": _Key("str", required=True)}, v)
            else:
                _check_value(p, _Key("exprs"), v)
        return dict(value)
    raise AssertionError(kind)  # pragma: no cover


def _check_table(path, keys, value):
    if not isinstance(value, dict):
        _fail(path, f"must be a table, got {type(value).__name__} {value!r}")
    unknown = sorted(set(value) - set(keys))
    if unknown:
        where = _join(path, unknown[0])
        _fail(where, f"unknown key; allowed keys{' of ' + path if path else ''}: "
                     f"{', '.join(keys)}")
    out = {}
    for k, spec in keys.items():
        p = f"{path}.{k}" if path else k
        if k not in value:
            if spec.required:
                _fail(p, "is missing")
            out[k] = spec.default
            continue
        out[k] = _check_value(p, spec, value[k])
    return out


# -- the validated scene -------------------------------------------------------
@dataclass(frozen=True)
class Output:
    """One requested operator output: ``operator`` applied to ``field``."""

    name: str
    operator: str
    field: str
    lam: str | None = None
    exact: str | list | None = None


@dataclass(frozen=True)
class Scene:
    """A validated scene.

    Attributes
    ----------
    name : str
    coords : str
    lower, upper : list of float
        Domain corners (d entries each).
    h : list of float
        One spacing, or a refinement sequence.
    delta : float
    kernel : str
    correction : int or None
    particles : dict
        ``source`` ("lattice", "npz" or "fill"), ``ghost_layers``, ``file``.
    parameters : dict of str to float
    fields : dict
        Field name to expression, list of expressions, or ``{file, key}``.
    outputs : list of Output
    problem : dict or None
    cache : str or None
        Path of a saved-operator file to reuse.
    output : dict
        ``directory``, ``plots``, ``vtk``.
    base : Path
        Directory that relative paths are resolved against (the scene file's).
    allow_outside : bool
        Whether the scene's paths may lead outside ``base`` (``--allow-outside-paths``).
    domain : Domain or None
        The geometry of ``[domain]`` (:mod:`~sparse_meshfree.scenes.geometry`), filled by
        :func:`~sparse_meshfree.fill`; None for the lattice of the box ``lower``-``upper``.
    spacing : str or None
        ``[domain] spacing``: the fill's spacing, an expression of the coordinates, the
        parameters and ``h`` (the level's); None: ``h``.
    """

    name: str
    description: str
    coords: str
    lower: list
    upper: list
    h: list
    delta: float
    kernel: str
    correction: int | None
    particles: dict
    parameters: dict
    fields: dict
    outputs: list
    problem: dict | None
    cache: str | None
    output: dict
    base: Path = field(default_factory=Path.cwd)
    allow_outside: bool = False
    domain: object = None
    spacing: str | None = None

    @property
    def dim(self) -> int:
        """Number of coordinates d."""
        return len(self.lower)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names usable in expressions for the coordinates (``xi1..`` always allowed too)."""
        cs = get_coordinate_system(self.coords)
        return cs.axes[: self.dim] + tuple(f"xi{a + 1}" for a in range(self.dim))

    @property
    def operators_needed(self) -> tuple[str, ...]:
        """Operator names the outputs and the problem need, in ``Operators`` order."""
        wanted = {o.operator for o in self.outputs}
        if self.problem is not None:
            wanted.add(problem_operator(self))
        return tuple(n for n in OPERATOR_NAMES if n in wanted)

    def resolve(self, path: str) -> Path:
        """A path from the scene, relative to the scene file's directory.

        Every path key was checked by :func:`parse_scene` to stay inside that directory
        (unless ``allow_outside``).
        """
        p = Path(path)
        return p if p.is_absolute() else self.base / p

    @property
    def output_directory(self) -> Path | None:
        """``[output] directory`` resolved against the scene file's directory, or None."""
        d = self.output.get("directory")
        return None if d is None else self.resolve(d)


#: Output names that would collide with the files every scene run writes.
RESERVED_OUTPUT_NAMES = ("results", "summary", "convergence", "solution", "h")


def plain_name(where: str, value: str) -> str:
    """``value`` if it is a plain file name (no directory, not ``.``/``..``), else SceneError.

    Parameters
    ----------
    where : str
        The key path, for the message.
    value : str

    Returns
    -------
    str
    """
    bad = (not value or value in (".", "..") or any(c in value for c in "/\\\0")
           or value != value.strip() or not value.isprintable())
    if bad:
        _fail(where, f"{value!r} must be a plain file name (no '/', '\\\\' or control "
                     f"characters, not '.' or '..', no leading or trailing spaces)")
    return value


def contained_path(base: Path, where: str, value: str, allow_outside: bool) -> str:
    """``value`` if ``base / value`` stays inside ``base`` (symlinks resolved), else SceneError.

    Parameters
    ----------
    base : Path
        The scene file's directory.
    where : str
        The key path, for the message.
    value : str
        A path from the scene.
    allow_outside : bool
        Accept any path (the user said so on the command line).

    Returns
    -------
    str
    """
    if "\0" in value or not value.strip():
        _fail(where, f"{value!r} is not a usable path")
    if allow_outside:
        return value
    p = Path(value)
    hint = ("scene paths are relative to the scene file's directory and stay inside it "
            "(run with --allow-outside-paths to allow this one)")
    if p.is_absolute():
        _fail(where, f"{value!r} is an absolute path; {hint}")
    root = Path(base).resolve()
    target = (root / p).resolve()
    if not target.is_relative_to(root):
        _fail(where, f"{value!r} leads to {target}, outside {root}; {hint}")
    return value


def _field_rank(spec, d):
    if isinstance(spec, list):
        return "vector" if len(spec) == d else None
    return "scalar" if isinstance(spec, str) else "file"


def parse_scene(data: dict, *, base: Path | None = None, source: str = "scene",
                allow_outside: bool = False) -> Scene:
    """Validate a scene given as a dict (the parsed TOML).

    Parameters
    ----------
    data : dict
        The scene's tables.
    base : Path, optional
        Directory for relative paths (default: the working directory).
    source : str, optional
        Name used in error messages.
    allow_outside : bool, optional
        Let the scene's paths (``particles.file``, ``fields.*.file``, ``cache.file``,
        ``output.directory``) lead outside ``base``; by default each must stay inside it.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        Naming the key path and the allowed values.
    """
    t = _check_table("", SCHEMA, data)
    dom, disc = t["domain"], t["discretisation"]
    scene_base = base if base is not None else Path.cwd()
    geometry = None
    if dom["geometry"] is not None or dom["mesh"] is not None:
        if dom["mesh"] is not None:
            contained_path(scene_base, "domain.mesh", dom["mesh"], allow_outside)
        for name, shape in (dom["shapes"] or {}).items():
            if shape.get("mesh") is not None:
                contained_path(scene_base, f"domain.shapes.{name}.mesh", shape["mesh"],
                               allow_outside)
        try:
            geometry = build_domain(dom, lambda p: p if Path(p).is_absolute()
                                    else scene_base / p)
        except GeometryError as exc:
            raise SceneError(str(exc)) from None
        lower, upper = geometry.bounds
        dom["lower"], dom["upper"] = [float(v) for v in lower], [float(v) for v in upper]
    else:
        for key in ("lower", "upper"):
            if dom[key] is None:
                _fail(f"domain.{key}", "is missing (or name a geometry: domain.geometry or "
                                       "domain.mesh)")
        for key in ("spacing", "shapes", "center", "radius", "vertices"):
            if dom[key] is not None:
                _fail(f"domain.{key}", "needs a geometry (domain.geometry or domain.mesh)")
    d = len(dom["lower"])
    if len(dom["upper"]) != d:
        _fail("domain.upper", f"has {len(dom['upper'])} entries but domain.lower has {d}")
    if any(hi <= lo for lo, hi in zip(dom["lower"], dom["upper"], strict=True)):
        _fail("domain", f"needs lower < upper on every axis, got lower={dom['lower']}, "
                        f"upper={dom['upper']}")
    cs = get_coordinate_system(dom["coords"])
    if d not in cs.dims:
        pairs = "; ".join(f"{c.name}: d = {', '.join(map(str, c.dims))}"
                          for c in COORDINATE_SYSTEMS.values())
        _fail("domain.lower", f"{d} coordinates are not supported in {cs.name} coordinates; "
                              f"allowed: {pairs}")
    if cs.is_radial and dom["lower"][0] < 0:
        _fail("domain.lower", f"the radius must start at >= 0 in {cs.name} coordinates, got "
                              f"{dom['lower'][0]}")
    particles = t["particles"] or {"source": None, "ghost_layers": None, "file": None}
    if particles["source"] is None:
        particles["source"] = "fill" if geometry is not None else "lattice"
    if (particles["source"] == "fill") != (geometry is not None):
        _fail("particles.source", f"{particles['source']!r} does not fit the domain: a "
                                  f"geometry is filled (source = 'fill'), a box without one is "
                                  f"a lattice or a file")
    if particles["source"] == "fill" and particles["ghost_layers"]:
        _fail("particles.ghost_layers", "fill places boundary particles, not ghosts; remove it")
    if particles["source"] == "npz" and not particles["file"]:
        _fail("particles.file", "is missing (required when particles.source = 'npz')")
    params = t["parameters"] or {}
    fields = t["fields"] or {}
    names = cs.axes[:d] + tuple(f"xi{a + 1}" for a in range(d)) + tuple(params)
    if dom["spacing"] is not None:
        if "h" in params:
            _fail("parameters.h", "clashes with the level's h in domain.spacing; rename it")
        _expr(dom["spacing"], (*names, "h"), "domain.spacing")
    clash = sorted(set(params) & {*names[:2 * d], "pi", "e"})
    if clash:
        _fail(f"parameters.{clash[0]}", f"clashes with a coordinate or constant name (the "
                                        f"names {', '.join(names[:2 * d])}, pi and e are "
                                        f"taken); rename the parameter")
    for k, spec in fields.items():
        exprs = spec if isinstance(spec, list) else [spec] if isinstance(spec, str) else []
        if isinstance(spec, list) and len(spec) != d:
            _fail(f"fields.{k}", f"a vector field needs {d} components, got {len(spec)}")
        for c, e in enumerate(exprs):
            _expr(e, names, f"fields.{k}" + (f"[{c}]" if isinstance(spec, list) else ""))
    outputs = []
    for k, o in enumerate(t["outputs"] or []):
        p = f"outputs[{k}]"
        if o["field"] not in fields:
            _fail(f"{p}.field", f"{o['field']!r} is not a field; allowed: "
                                f"{', '.join(fields) or '(no [fields] declared)'}")
        want = OUTPUT_RANKS[o["operator"]][0]
        have = _field_rank(fields[o["field"]], d)
        if have != "file" and have != want:
            _fail(f"{p}.field", f"{o['operator']} needs a {want} field, but "
                                f"{o['field']!r} is a {have} field")
        spec = OPERATORS[o["operator"]]
        if d not in spec.dims:
            _fail(f"{p}.operator", f"{o['operator']} needs "
                                   f"{' or '.join(map(str, spec.dims))} coordinates")
        if spec.parameter is not None:
            if o["lam"] is None:
                _fail(f"{p}.lam", "is missing (the dissipation needs a conductivity field)")
            if o["lam"] not in fields:
                _expr(o["lam"], names, f"{p}.lam")
        elif o["lam"] is not None:
            _fail(f"{p}.lam", f"only the dissipation takes lam, not {o['operator']}")
        if o["exact"] is not None:
            n_out = spec.components(d)
            ex = o["exact"] if isinstance(o["exact"], list) else [o["exact"]]
            if len(ex) != n_out:
                _fail(f"{p}.exact", f"{o['operator']} of a {d}D field has {n_out} "
                                    f"component(s), got {len(ex)} expression(s)")
            for c, e in enumerate(ex):
                _expr(e, names, f"{p}.exact" + (f"[{c}]" if n_out > 1 else ""))
        name = plain_name(f"{p}.name", o["name"] or f"{o['operator']}_{o['field']}")
        if name in RESERVED_OUTPUT_NAMES:
            _fail(f"{p}.name", f"{name!r} is taken by the files every run writes; allowed: any "
                               f"other name than {', '.join(RESERVED_OUTPUT_NAMES)}")
        if any(x.name == name for x in outputs):
            _fail(f"{p}.name", f"{name!r} is used twice; give the outputs distinct names")
        outputs.append(Output(name, o["operator"], o["field"], o["lam"], o["exact"]))
    problem = t["problem"]
    if problem is not None:
        _check_problem(problem, fields, names, d, cs, dom["lower"])
        problem["rows"] = _check_rows(t["boundary"] or [], problem, names, d)
    elif t["boundary"]:
        _fail("boundary", "[[boundary]] rules need a [problem] to hold them")
    if not outputs and problem is None:
        _fail("outputs", "the scene asks for nothing: add [[outputs]] entries or a [problem]")
    get_kernel(disc["kernel"])
    output = t["output"] or {"directory": None, "plots": True, "vtk": False}
    name = plain_name("name", t["name"]) if t["name"] is not None else Path(source).stem
    paths = {"particles.file": particles.get("file"),
             "cache.file": (t["cache"] or {}).get("file"), "output.directory": output["directory"]}
    paths.update({f"fields.{k}.file": v["file"] for k, v in fields.items() if isinstance(v, dict)})
    for where, value in paths.items():
        if value is not None:
            contained_path(scene_base, where, value, allow_outside)
    return Scene(
        name=name, description=t["description"] or "", coords=cs.name, lower=dom["lower"],
        upper=dom["upper"], h=disc["h"], delta=float(disc["delta"]), kernel=disc["kernel"],
        correction=_CORRECTION_NAMES[disc["correction"]], particles=particles,
        parameters={k: float(v) for k, v in params.items()}, fields=fields, outputs=outputs,
        problem=t["problem"], cache=(t["cache"] or {}).get("file"), output=output,
        base=scene_base, allow_outside=bool(allow_outside), domain=geometry,
        spacing=dom["spacing"],
    )


def problem_operator(scene) -> str:
    """The operator a scene's problem needs (``"laplacian"`` or ``"dissipation"``).

    A transient problem with a constant conductivity (an expression of numbers and
    parameters only) needs the Laplacian and no dissipation.
    """
    pr = scene.problem
    if pr["type"] == "transient_heat" and pr["conductivity"] not in scene.fields:
        names = (*scene.coordinate_names, *scene.parameters, TIME_NAME, SOLUTION_NAME)
        used = Expression(pr["conductivity"], names).used
        if not used - set(scene.parameters):
            return "laplacian"
    return PROBLEM_TYPES[pr["type"]]


#: keys each problem type needs, and the optional ones it may have besides exact,
#: boundary and solver
_PROBLEM_KEYS = {"poisson": (("source",), ()),
                 "heat": (("conductivity", "heat_source"), ()),
                 "transient_heat": (("conductivity", "time"), ("heat_source", "initial",
                                                              "capacity"))}


def _check_problem(pr, fields, names, d, cs, lower):
    kind = pr["type"]
    need, optional = _PROBLEM_KEYS[kind]
    for key in need:
        if pr[key] is None:
            _fail(f"problem.{key}", f"is missing (required for type = {kind!r})")
    for key in sorted({k for n, o in _PROBLEM_KEYS.values() for k in n + o} - {*need,
                                                                                *optional}):
        if pr[key] is not None:
            _fail(f"problem.{key}", f"is not used by type = {kind!r}; allowed: "
                                    f"{', '.join(need + optional)}, exact, boundary, solver")
    transient = kind == "transient_heat"
    if transient:
        clash = sorted({TIME_NAME, SOLUTION_NAME} & set(names))
        if clash:
            _fail(f"parameters.{clash[0]}", f"clashes with the name of the "
                                            f"{'time' if clash[0] == TIME_NAME else 'solution'}"
                                            f" in a transient problem")
        _check_time(pr)
    timed = (*names, TIME_NAME) if transient else names
    solution = (*timed, SOLUTION_NAME) if transient else names
    for key, allowed in (("source", names), ("heat_source", solution), ("exact", timed),
                         ("initial", names), ("capacity", names)):
        if isinstance(pr[key], list):
            _fail(f"problem.{key}", "must be one expression (the unknown is a scalar)")
        if pr[key] is not None:
            _expr(pr[key], allowed, f"problem.{key}")
    if transient and pr["initial"] is None and pr["exact"] is None:
        _fail("problem.initial", "is missing (the field at time.start; it defaults to "
                                 "problem.exact, which is not given either)")
    if pr["conductivity"] is not None and pr["conductivity"] not in fields:
        _expr(pr["conductivity"], solution, "problem.conductivity")
    names = timed
    bnd = pr["boundary"] or {"dirichlet": None, "axis": None, "neumann": None}
    pr["boundary"] = bnd
    pr["solver"] = pr["solver"] or {"tol": 1e-8, "maxiter": 200, "method": "auto"}
    if pr["solver"]["maxiter"] < 1:
        _fail("problem.solver.maxiter", f"must be >= 1, got {pr['solver']['maxiter']!r}")
    if bnd["dirichlet"] is None and pr["exact"] is None:
        _fail("problem.boundary.dirichlet", "is missing (the ghost values; it defaults to "
                                            "problem.exact, which is not given either)")
    if bnd["dirichlet"] is not None:
        if isinstance(bnd["dirichlet"], list):
            _fail("problem.boundary.dirichlet", "must be one expression")
        _expr(bnd["dirichlet"], names, "problem.boundary.dirichlet")
    for k, wall in enumerate(bnd["neumann"] or []):
        if wall["axis"] >= d:
            _fail(f"problem.boundary.neumann[{k}].axis", f"must be < {d}, got {wall['axis']}")
        if wall["flux"] is not None:
            _expr(wall["flux"], names, f"problem.boundary.neumann[{k}].flux")
    if bnd["axis"] is not None and not cs.is_radial:
        _fail("problem.boundary.axis", f"there is no axis in {cs.name} coordinates (use "
                                       f"problem.boundary.neumann for a symmetry wall)")
    if bnd["axis"] is None and cs.is_radial and lower[0] == 0.0:
        bnd["axis"] = "symmetry"  # zero flux at r = 0 by mirror ghosts


def _check_rows(rows, pr, names, d) -> list:
    """The ``[[boundary]]`` entries: rules of in-domain boundary particles (no ghosts)."""
    timed = (*names, TIME_NAME) if pr["type"] == "transient_heat" else names
    out = []
    for k, row in enumerate(rows):
        p = f"boundary[{k}]"
        kind = row["type"]
        _expr(row["where"], names, f"{p}.where")
        value = row["value"]
        if value is None:
            if kind != "dirichlet" or pr["exact"] is None:
                _fail(f"{p}.value", f"is missing (the {kind} value g"
                                    + ("; it defaults to problem.exact, which is not given)"
                                       if kind == "dirichlet" else ")"))
            value = pr["exact"]
        for key, text, allowed in (("value", value, timed), ("alpha", row["alpha"], names),
                                   ("beta", row["beta"], names)):
            if text is None:
                continue
            if isinstance(text, list):
                _fail(f"{p}.{key}", "must be one expression")
            _expr(text, allowed, f"{p}.{key}")
        if kind == "robin":
            for key in ("alpha", "beta"):
                if row[key] is None:
                    _fail(f"{p}.{key}", "is missing (a robin rule is alpha u + beta du/dn = "
                                        "value)")
        else:
            for key in ("alpha", "beta"):
                if row[key] is not None:
                    _fail(f"{p}.{key}", f"only a robin rule takes {key}, not {kind!r}")
        normal = row["normal"]
        if normal is not None:
            if kind == "dirichlet":
                _fail(f"{p}.normal", "a dirichlet rule has no normal")
            if not isinstance(normal, list) or len(normal) != d:
                _fail(f"{p}.normal", f"must be {d} expressions (one per coordinate), got "
                                     f"{normal!r}")
            for c, text in enumerate(normal):
                _expr(text, names, f"{p}.normal[{c}]")
        out.append({"type": kind, "where": row["where"], "value": value,
                    "alpha": row["alpha"], "beta": row["beta"], "normal": normal})
    return out


def _check_time(pr):
    tm = pr["time"]
    if not tm["end"] > tm["start"]:
        _fail("problem.time.end", f"must be after time.start = {tm['start']!r}, got "
                                  f"{tm['end']!r}")
    if tm["adaptive"]:
        if tm["scheme"] != "bdf2":
            _fail("problem.time.adaptive", f"needs scheme = 'bdf2' (its error estimate), got "
                                           f"{tm['scheme']!r}")
        if not tm["rtol"] >= MIN_RTOL:
            _fail("problem.time.rtol", f"= {tm['rtol']!r} cannot be met in float64 (the error "
                                       f"estimate carries rounding errors of about 1e-16 "
                                       f"relative); use at least {MIN_RTOL:g}")
        if tm["rtol"] < TOLERANCE_MARGIN * tm["tol"]:
            _fail("problem.time.rtol", f"= {tm['rtol']!r} is below {TOLERANCE_MARGIN:g} times "
                                       f"problem.time.tol = {tm['tol']!r} (each step's "
                                       f"nonlinear iterations): the error estimate cannot "
                                       f"resolve it; raise rtol or lower tol")
    elif tm["steps"] is None:
        _fail("problem.time.steps", "is missing (a number >= 1 of fixed steps; or set "
                                    "adaptive = true)")
    for key in ("steps", "output_every", "max_iterations"):
        if tm[key] is not None and tm[key] < 1:
            _fail(f"problem.time.{key}", f"must be >= 1, got {tm[key]!r}")


def _expr(text, names, where):
    try:
        return Expression(text, names, where=where)
    except ExpressionError as exc:
        raise SceneError(str(exc)) from None


def load_scene(path, *, allow_outside: bool = False) -> Scene:
    """Read and validate a scene file.

    Parameters
    ----------
    path : str or Path
        A ``.toml`` scene.
    allow_outside : bool, optional
        As for :func:`parse_scene`.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        For unreadable files, TOML syntax errors and invalid scenes (naming the key path).
    FileNotFoundError
        When the file does not exist.
    """
    path = Path(path)
    try:
        fh = path.open("rb")
    except FileNotFoundError:
        raise
    except OSError as exc:  # a directory, no permission, ...
        raise SceneError(f"{path}: cannot read the scene file ({exc})") from None
    with fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"{path}: not valid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise SceneError(f"{path}: not a UTF-8 text file ({exc.reason} at byte "
                             f"{exc.start})") from None
    return parse_scene(data, base=path.resolve().parent, source=str(path),
                       allow_outside=allow_outside)
