"""Shape constraints f(p) = 0 (Eq. 3.17) written as expressions in YAML.

The text is parsed with Python's :mod:`ast` into a syntax tree and every node
is checked against a whitelist (numbers, names, + - * / **, unary minus, calls
of a few functions). Nothing is ever passed to ``eval``. The checked tree is
turned into a SymPy expression, which gives exact symbolic derivatives; both
value and gradient are compiled to numpy functions.

Names: ``x3``, ``y3``, ``z3`` are the coordinates of node 3 (1-based) [m];
``k`` is the step index, ``s = k / steps``; ``pi`` is pi. ``lhs = rhs`` means
``lhs - (rhs) = 0``.

An expression must be real and finite: one that is complex for every position (``sqrt(-1)``,
``log(-1 - x3**2)``, ``asin(2)``) is refused when compiled; one that is not a real finite number
at a shape the planner evaluates (``sqrt(x3 - 10)`` left of x = 10, ``exp(1000)``) raises
:class:`ExpressionValueError` (bad input, exit 2) naming the expression, the step and the value.
"""

from __future__ import annotations

import ast
import cmath
import re
from dataclasses import dataclass

import numpy as np

from tenscli.errors import StructureError

FUNCTIONS = ("sin", "cos", "tan", "sqrt", "exp", "log", "tanh", "atan", "asin", "acos")
#: Bounds that keep a hostile expression from hanging the parser or SymPy: its length in characters, the
#: nodes of its syntax tree, and the magnitude of a numeric exponent (9**9**9 would be evaluated exactly).
MAX_LENGTH = 2000
MAX_NODES = 400
MAX_EXPONENT = 100
#: Function calls nested deeper than this are refused: SymPy's derivative of ``asin(asin(...(x3)))`` grows with
#: the square of the depth, and no shape needs more.
MAX_CALL_DEPTH = 16
#: The largest magnitude of a number (or a part without variables) in an expression: the numbers are lengths
#: [m] and factors, and a constraint such as ``x7 = -1e308`` sends the planner's nodes beyond double precision.
MAX_CONSTANT = 1e12
_COORD = re.compile(r"^([xyz])([1-9][0-9]*)$")


class ExpressionError(ValueError):
    """A shape expression that does not parse or names something unknown."""


class ExpressionValueError(StructureError):
    """A shape expression whose value or gradient is not a real finite number at a shape being evaluated."""


@dataclass(frozen=True)
class ShapeExpression:
    """A compiled f(p, k, s) with its gradient w.r.t. the flat coordinates it uses."""

    text: str
    coordinates: tuple[int, ...]  # flat indices (node * dim + direction), 0-based
    depends: tuple[int, ...]  # the coordinates whose symbolic derivative is not identically zero
    _value: object
    _gradient: object
    symbolic: object = None  # the SymPy expression, in ``arguments``
    arguments: tuple = ()  # its symbols: the coordinates (in the order of ``coordinates``), then k and s
    where: str = ""  # its place in the plan, e.g. ``plan.shape_constraints[0]``, for messages

    def evaluate(self, p_flat: np.ndarray, k: int, s: float) -> tuple[float, np.ndarray]:
        """Value and gradient (dense, same length as ``p_flat``) at one step.

        Raises :class:`ExpressionValueError` where either is not a real finite number (k and s are passed as
        floats, so a division by zero is inf rather than an exception).
        """
        args = [p_flat[i] for i in self.coordinates] + [np.float64(k), np.float64(s)]
        try:
            with np.errstate(all="ignore"):
                value = np.asarray(self._value(*args), dtype=complex).reshape(())
                gradient = np.asarray(self._gradient(*args), dtype=complex).reshape(-1)
        except (ArithmeticError, ValueError, TypeError) as exc:
            self._refuse(k, args, f"{type(exc).__name__}: {exc}")
        for what, v in (("value", value.reshape(-1)), ("gradient", gradient)):
            if not (np.all(np.isfinite(v)) and not np.any(v.imag)):
                bad = v[~(np.isfinite(v) & (v.imag == 0))][0]
                self._refuse(k, args, f"its {what} is {bad.real if bad.imag == 0 else bad}")
        grad = np.zeros(p_flat.size)
        grad[list(self.coordinates)] = gradient.real
        return float(value.real), grad

    def _refuse(self, k: int, args: list, why: str):
        names = [str(a) for a in self.arguments[: len(self.coordinates)]]
        at = ", ".join(f"{n} = {float(a):.6g}" for n, a in list(zip(names, args))[:4])
        raise ExpressionValueError(
            f"{self.where + ': ' if self.where else ''}shape constraint '{self.text}' is not a real finite number at "
            f"step {k} ({at}): {why}; a shape expression must be defined wherever the planner looks")


def _call_depth(node: ast.AST) -> int:
    """The deepest nesting of function calls in ``node``."""
    inner = max((_call_depth(child) for child in ast.iter_child_nodes(node)), default=0)
    return inner + isinstance(node, ast.Call)


def _constants(node: ast.AST, text: str) -> complex | None:
    """The value of ``node`` in complex double precision if it names no variable (None otherwise), refusing
    a constant part that is not a real finite double: ``sqrt(-1)``, ``asin(2)``, ``1/0``, ``exp(1000)``.

    SymPy is never asked about such a part: its assumptions on towers like ``exp(exp(exp(1)))`` and
    ``tanh(tanh(...))`` evaluate them to ever higher precision, which can take minutes.
    """
    if isinstance(node, ast.Constant):
        value = node.value
    elif isinstance(node, ast.Name):
        return cmath.pi if node.id == "pi" else None
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _constants(node.operand, text)
        return None if inner is None else (0 - inner if isinstance(node.op, ast.USub) else inner)  # -(1+0j) is -1-0j
    elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)):
        a, b = _constants(node.left, text), _constants(node.right, text)
        if isinstance(node.op, ast.Pow) and b is not None and abs(b) > MAX_EXPONENT:
            shown = f"{int(b.real)}" if b.imag == 0 and b.real == int(b.real) else f"{b.real:g}"
            raise ExpressionError(f"'{text}': exponent {shown} (at most {MAX_EXPONENT} in magnitude)")
        if a is None or b is None:
            return None
        operate = {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b, ast.Div: lambda: a / b,
                   ast.Pow: lambda: a**b}[type(node.op)]
        value = _checked(operate, node, text)
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and len(node.args) == 1 and not node.keywords:
        inner = _constants(node.args[0], text)
        if inner is None or node.func.id not in FUNCTIONS:
            return None
        value = _checked(lambda: getattr(cmath, node.func.id)(inner), node, text)
    else:
        for child in ast.iter_child_nodes(node):
            _constants(child, text)
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, complex)):
        return None  # a string or another literal: build() names it
    try:
        value = complex(value)
    except OverflowError:
        value = complex(float("inf"))
    return _finite_real(value, node, text)


def _checked(operate, node: ast.AST, text: str) -> complex:
    try:
        return operate()
    except (ZeroDivisionError, ValueError, OverflowError):  # 1/0, log(0) (math domain error), exp(1000)
        return complex(float("nan"), 0.0)


def _finite_real(value: complex, node: ast.AST, text: str) -> complex:
    part = ast.unparse(node)
    part = part if len(part) <= 40 else part[:40] + "..."
    if not (cmath.isfinite(value)):
        raise ExpressionError(f"'{text}': infinite or undefined, {part} (a division by zero, log(0), a number beyond "
                              "1.8e308, ...)")
    if value.imag != 0:
        raise ExpressionError(f"'{text}': a complex (non-real) value, {part} = {value:.6g} (sqrt, log, asin, acos and "
                              "fractional powers need arguments in their real domain)")
    if abs(value.real) > MAX_CONSTANT:
        shown = part if isinstance(node, ast.Constant) else f"{part} = {value.real:.6g}"
        raise ExpressionError(f"'{text}': {shown} is beyond {MAX_CONSTANT:g} in magnitude (the numbers "
                              "of a shape expression are lengths in m and factors)")
    return value


def compile_expression(text: str, n_nodes: int, dim: int) -> ShapeExpression:
    """Parse ``text`` safely and compile value and gradient; :class:`ExpressionError` on any problem."""
    import sympy

    text = " ".join(text.split())  # one line in every message (a YAML string may hold line breaks)
    source = text
    if re.search(r"(?<![<>=!])=(?!=)", source):
        parts = re.split(r"(?<![<>=!])=(?!=)", source)
        if len(parts) != 2:
            raise ExpressionError(f"'{text}': more than one '='")
        source = f"({parts[0]}) - ({parts[1]})"
    if len(source) > MAX_LENGTH:
        raise ExpressionError(f"'{text[:40]}...': {len(source)} characters (at most {MAX_LENGTH})")
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"'{text}': syntax error at column {exc.offset}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError(f"'{text[:40]}...': nested too deeply") from None
    size = sum(1 for _ in ast.walk(tree))
    if size > MAX_NODES:
        raise ExpressionError(f"'{text[:40]}...': {size} terms and operators (at most {MAX_NODES})")
    if _call_depth(tree) > MAX_CALL_DEPTH:
        raise ExpressionError(f"'{text[:40]}...': function calls nested {_call_depth(tree)} deep (at most {MAX_CALL_DEPTH})")

    _constants(tree.body, text)
    symbols: dict[str, object] = {}
    k_sym, s_sym = sympy.Symbol("k"), sympy.Symbol("s")

    def name(identifier: str):
        if identifier == "k":
            return k_sym
        if identifier == "s":
            return s_sym
        if identifier == "pi":
            return sympy.pi
        match = _COORD.match(identifier)
        if not match:
            raise ExpressionError(f"'{text}': unknown name '{identifier}' (use x3, y3, z3, k, s, pi)")
        axis, node = "xyz".index(match.group(1)), int(match.group(2))
        if node > n_nodes:
            raise ExpressionError(f"'{text}': unknown node {node}; the structure has {n_nodes} nodes")
        if axis >= dim:
            raise ExpressionError(f"'{text}': '{identifier}' in a {dim}-D structure")
        return symbols.setdefault(identifier, sympy.Symbol(identifier, real=True))

    def power(base, exponent):
        if exponent.is_Number and abs(exponent) > MAX_EXPONENT:
            raise ExpressionError(f"'{text}': exponent {exponent} (at most {MAX_EXPONENT} in magnitude)")
        return base**exponent

    binary = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
              ast.Div: lambda a, b: a / b, ast.Pow: power}

    def build(node: ast.AST):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return sympy.Float(node.value) if isinstance(node.value, float) else sympy.Integer(node.value)
        if isinstance(node, ast.Name):
            return name(node.id)
        if isinstance(node, ast.BinOp) and type(node.op) in binary:
            return binary[type(node.op)](build(node.left), build(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = build(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            if node.func.id not in FUNCTIONS:
                raise ExpressionError(f"'{text}': unknown function '{node.func.id}' (allowed: {', '.join(FUNCTIONS)})")
            if len(node.args) != 1:
                raise ExpressionError(f"'{text}': {node.func.id}() takes one argument")
            return getattr(sympy, node.func.id)(build(node.args[0]))
        raise ExpressionError(f"'{text}': '{ast.unparse(node)}' is not allowed in a shape expression")

    expr = build(tree)
    if expr.has(sympy.zoo, sympy.oo, -sympy.oo, sympy.nan):
        raise ExpressionError(f"'{text}': infinite or undefined (a division by zero, log(0), ...)")
    if not symbols:
        raise ExpressionError(f"'{text}': names no node coordinate")
    names = sorted(symbols, key=lambda n: (int(n[1:]), n[0]))
    coord_syms = [symbols[n] for n in names]
    coordinates = tuple((int(n[1:]) - 1) * dim + "xyz".index(n[0]) for n in names)
    args = coord_syms + [k_sym, s_sym]
    derivatives = [sympy.diff(expr, c) for c in coord_syms]
    depends = tuple(i for i, d in zip(coordinates, derivatives) if d != 0)
    value = sympy.lambdify(args, expr, modules="numpy")
    gradient = sympy.lambdify(args, derivatives, modules="numpy")
    return ShapeExpression(text=text, coordinates=coordinates, depends=depends, _value=value, _gradient=gradient,
                           symbolic=expr, arguments=tuple(args))
