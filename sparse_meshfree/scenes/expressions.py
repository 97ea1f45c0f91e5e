"""A small, safe expression language for fields over the coordinates.

Expressions are parsed with :mod:`ast` into a whitelist of nodes and evaluated
by walking the tree with numpy; nothing is ever passed to ``eval``/``exec``.
Allowed: numbers, the coordinate names of the scene (``x, y, z`` Cartesian,
``r, z`` cylindrical, ``r`` spherical, and ``xi1, xi2, xi3`` in any system),
the constants ``pi`` and ``e``, user parameters, ``+ - * / ** %``, unary
``+ -``, comparisons (giving 0/1) and the functions of :data:`FUNCTIONS`,
e.g. ``where(r < 0.5, 1, 0)``.

Examples
--------
>>> import numpy as np
>>> ex = Expression("sin(2*pi*x) * y**2", names=("x", "y"))
>>> float(ex.evaluate({"x": np.array([0.25]), "y": np.array([3.0])})[0])
9.0
"""

from __future__ import annotations

import ast
import math
import operator

import numpy as np

__all__ = ["FUNCTIONS", "Expression", "ExpressionError"]

MAX_LENGTH = 2000
MAX_DEPTH = 60

FUNCTIONS = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan,
    "arcsin": np.arcsin, "arccos": np.arccos, "arctan": np.arctan, "arctan2": np.arctan2,
    "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh,
    "exp": np.exp, "log": np.log, "log10": np.log10, "sqrt": np.sqrt, "abs": np.abs,
    "sign": np.sign, "floor": np.floor, "ceil": np.ceil,
    "min": np.minimum, "max": np.maximum, "where": np.where,
}
CONSTANTS = {"pi": math.pi, "e": math.e}

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow, ast.Mod: operator.mod}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_COMPARE = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt,
            ast.GtE: operator.ge, ast.Eq: operator.eq, ast.NotEq: operator.ne}


class ExpressionError(ValueError):
    """A malformed or disallowed expression (a ``ValueError``)."""


class Expression:
    """A parsed, validated expression over named arrays.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"cos(2*pi*x) * sin(6*pi*y)"``.
    names : sequence of str
        Variable names it may use (coordinates and parameters).
    where : str, optional
        Where the expression came from (e.g. a scene key path), for error messages.

    Raises
    ------
    ExpressionError
        On syntax errors, unknown names or functions, or disallowed constructs
        (attributes, subscripts, lambdas, strings, keyword arguments, ...).
    """

    def __init__(self, text: str, names=(), *, where: str = "expression"):
        if not isinstance(text, str):
            raise ExpressionError(f"{where} must be a string expression, got "
                                  f"{type(text).__name__}: {text!r}")
        if len(text) > MAX_LENGTH:
            raise ExpressionError(f"{where} is too long ({len(text)} > {MAX_LENGTH} characters)")
        self.text = text
        self.where = where
        self.names = tuple(names)
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ExpressionError(f"{where}: malformed expression {text!r}: {exc.msg}") from None
        self._tree = tree.body
        self.used = set()
        self._check(self._tree, 0)

    def _fail(self, node, why):
        raise ExpressionError(f"{self.where}: {why} in {self.text!r}; allowed: numbers, names "
                              f"{sorted(set(self.names) | set(CONSTANTS))}, + - * / ** %, "
                              f"comparisons, and functions {sorted(FUNCTIONS)}")

    def _check(self, node, depth):
        if depth > MAX_DEPTH:
            self._fail(node, "expression nested too deeply")
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                self._fail(node, f"constant {node.value!r} is not a real number")
        elif isinstance(node, ast.Name):
            if node.id not in self.names and node.id not in CONSTANTS:
                self._fail(node, f"unknown name {node.id!r}")
            self.used.add(node.id)
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                self._fail(node, f"operator {type(node.op).__name__} is not allowed")
            self._check(node.left, depth + 1)
            self._check(node.right, depth + 1)
        elif isinstance(node, ast.UnaryOp):
            if type(node.op) not in _UNARY:
                self._fail(node, f"operator {type(node.op).__name__} is not allowed")
            self._check(node.operand, depth + 1)
        elif isinstance(node, ast.Compare):
            if any(type(op) not in _COMPARE for op in node.ops):
                self._fail(node, "comparison operator is not allowed")
            for child in (node.left, *node.comparators):
                self._check(child, depth + 1)
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                name = getattr(node.func, "id", ast.dump(node.func)[:40])
                self._fail(node, f"unknown function {name!r}")
            if node.keywords:
                self._fail(node, "keyword arguments are not allowed")
            want = 3 if node.func.id == "where" else 2 if node.func.id in (
                "arctan2", "min", "max") else 1
            if len(node.args) != want:
                self._fail(node, f"{node.func.id}() takes {want} argument(s), got "
                                 f"{len(node.args)}")
            for a in node.args:
                self._check(a, depth + 1)
        else:
            self._fail(node, f"{type(node).__name__} is not allowed")

    def evaluate(self, values: dict[str, np.ndarray], shape=None) -> np.ndarray:
        """Evaluate on arrays.

        Parameters
        ----------
        values : dict of str to (N,) float array or float
            Values of the names (coordinates and parameters).
        shape : tuple, optional
            Broadcast the result to this shape (default: the shape of the coordinates).

        Returns
        -------
        (N,) float array

        Raises
        ------
        ExpressionError
            When the result is not finite somewhere (e.g. ``log(0)``, ``1/x`` at ``x = 0``).
        """
        with np.errstate(all="ignore"):
            try:
                out = self._eval(self._tree, values)
            except ExpressionError:
                raise
            except (OverflowError, ZeroDivisionError, ValueError) as exc:
                raise ExpressionError(f"{self.where}: {self.text!r} failed: {exc}") from None
        if shape is None:
            shape = np.broadcast_shapes(*(np.shape(v) for v in values.values())) \
                if values else ()
        out = np.broadcast_to(np.asarray(out, dtype=float), shape).copy()
        if not np.isfinite(out).all():
            k = int(np.flatnonzero(~np.isfinite(out.ravel()))[0])
            at = {n: float(np.ravel(np.broadcast_to(v, shape))[k])
                  for n, v in values.items() if n in self.used}
            raise ExpressionError(f"{self.where}: {self.text!r} is not finite at entry {k} "
                                  f"({at}): {out.ravel()[k]}")
        return out

    def _eval(self, node, values):
        if isinstance(node, ast.Constant):
            return np.float64(node.value)
        if isinstance(node, ast.Name):
            return values[node.id] if node.id in values else CONSTANTS[node.id]
        if isinstance(node, ast.BinOp):
            left, right = self._eval(node.left, values), self._eval(node.right, values)
            return _BINARY[type(node.op)](left, right)
        if isinstance(node, ast.UnaryOp):
            return _UNARY[type(node.op)](self._eval(node.operand, values))
        if isinstance(node, ast.Compare):
            left = self._eval(node.left, values)
            result = True
            for op, comp in zip(node.ops, node.comparators, strict=True):
                right = self._eval(comp, values)
                result = np.logical_and(result, _COMPARE[type(op)](left, right))
                left = right
            return np.asarray(result, dtype=float)
        args = [self._eval(a, values) for a in node.args]  # ast.Call, checked in _check
        return FUNCTIONS[node.func.id](*args)

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"
