"""C99 from the kernels' formulas: a translator of their restricted scalar Python.

The formulas of :mod:`uhp.model.kernels` are written once, as plain scalar Python that NumPy
broadcasts and Numba compiles.  This module reads the same functions (their :mod:`ast`, through
:func:`inspect.getsource`) and writes them as dependency-free C99 (``<math.h>`` only), so that
the C library and the Python kernels cannot drift: :func:`c_functions` translates some entry
functions and, recursively and once each, every kernel they call, resolving each called name in
the calling function's own globals (a compiled variant of :func:`uhp.model.kernels.compile_variants`
calls the variants its globals are rebound to; ``simd.drive_row`` is followed like ``np.sqrt``).

The subset (the rest raises :class:`CodegenError` naming the function, the line and the
construct) and the type rules are described in ``docs/codegen.md``.  Three scalar kinds are
inferred per expression and per variable: ``double``, an integer (C ``long``) and a boolean
(C ``int``); a variable takes the widest kind of all its assignments; a parameter the widest
kind its call sites pass (an entry's parameters are typed by name through ``param_types``,
``double`` by default).  A function returning a ``k``-tuple writes it through ``k`` output
pointers appended to its parameters.

The translator is three visitors, one per concern: :class:`_Kinds` (the kind of an expression),
:class:`_Inference` (the kinds of variables, parameters and returns, to a fixed point over the
whole call graph) and :class:`_Expressions` / :class:`_Statements` (the C text).
"""

from __future__ import annotations

import ast
import builtins
import inspect
import math
import textwrap
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "CProgram",
    "CodegenError",
    "c_functions",
    "c_initialiser",
    "c_name",
    "c_program",
    "c_struct",
    "default_overrides",
]

# Scalar kinds, in widening order (a variable takes the widest of its assignments).
BOOL, INT, DOUBLE = 0, 1, 2
C_SCALAR = {BOOL: "int", INT: "long", DOUBLE: "double"}
_KIND_NAME = {BOOL: "bool", INT: "int", DOUBLE: "double"}
_C_TYPE_KIND = {"double": DOUBLE, "long": INT, "int": INT}  # (declared types)

C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary NAN INFINITY isfinite isnan "
    "main errno pow y0 y1 yn j0 j1 jn gamma signgam HUGE_VAL isinf signbit fpclassify".split()
)
#: Library functions by qualified name: C name and the number of arguments.
LIBM = {
    **{f"{mod}.{f}": (f, 1) for mod in ("numpy", "math") for f in ("sqrt", "sin", "cos", "tan")},
    **{f"{mod}.{f}": (f, 1) for mod in ("numpy", "math") for f in ("exp", "log")},
    "numpy.floor": ("floor", 1),
    "numpy.ceil": ("ceil", 1),
    "numpy.arctan2": ("atan2", 2),
    "math.atan2": ("atan2", 2),
    "numpy.arctan": ("atan", 1),
    "math.atan": ("atan", 1),
    "numpy.arcsin": ("asin", 1),
    "math.asin": ("asin", 1),
    "numpy.arccos": ("acos", 1),
    "math.acos": ("acos", 1),
    "numpy.hypot": ("hypot", 2),
    "math.hypot": ("hypot", 2),
    "numpy.fabs": ("fabs", 1),
    "math.fabs": ("fabs", 1),
    "numpy.copysign": ("copysign", 2),
    "math.copysign": ("copysign", 2),
}
_LIBM_ARITY = dict(LIBM.values())
#: Calls with their own rule (kind of the result and C text), by qualified name.
SPECIAL = {
    "builtins.abs": "abs",
    "numpy.abs": "abs",
    "numpy.absolute": "abs",
    "builtins.min": "min",
    "builtins.max": "max",
    "builtins.int": "int",
    "builtins.float": "float",
    "builtins.bool": "bool",
    "numpy.isfinite": "isfinite",
    "math.isfinite": "isfinite",
    "numpy.float64": "float",
    "numpy.int64": "int",
    "math.floor": "floor",  # (Python's math.floor and math.ceil return an int)
    "math.ceil": "ceil",
}
# C precedence levels of the emitted operators (higher binds tighter).
_PRIMARY, _UNARY, _MUL, _ADD, _SHIFT, _REL, _EQ, _BAND, _BXOR, _BOR, _AND, _OR, _COND = (
    16, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3
)  # fmt: skip
_BINOPS = {
    ast.Add: ("+", _ADD),
    ast.Sub: ("-", _ADD),
    ast.Mult: ("*", _MUL),
    ast.BitOr: ("|", _BOR),
    ast.BitAnd: ("&", _BAND),
    ast.BitXor: ("^", _BXOR),
    ast.LShift: ("<<", _SHIFT),
    ast.RShift: (">>", _SHIFT),
}
_BITWISE = (ast.BitOr, ast.BitAnd, ast.BitXor, ast.LShift, ast.RShift)
_COMPARE = {
    ast.Lt: ("<", _REL),
    ast.LtE: ("<=", _REL),
    ast.Gt: (">", _REL),
    ast.GtE: (">=", _REL),
    ast.Eq: ("==", _EQ),
    ast.NotEq: ("!=", _EQ),
}
_AUGMENTABLE = (ast.Add, ast.Sub, ast.Mult, ast.Div, *_BITWISE)
_MAX_POWER = 8  # x**k for an integer constant 0 <= k <= 8 is written as k - 1 multiplications
_HELPERS = {
    "floordiv": (
        "static long {p}floordiv(long a, long b)\n{{\n    long q = a / b;\n"
        "    if (a % b != 0 && ((a < 0) != (b < 0))) {{\n        q -= 1;\n    }}\n"
        "    return q;\n}}\n"
    ),
    "mod": (
        "static long {p}mod(long a, long b)\n{{\n    long r = a % b;\n"
        "    if (r != 0 && ((r < 0) != (b < 0))) {{\n        r += b;\n    }}\n"
        "    return r;\n}}\n"
    ),
}


class CodegenError(ValueError):
    """A construct outside the translatable subset (the message names function, line, cause)."""


# ---------------------------------------------------------------------------------------------
# kinds of values beyond the three scalars


@dataclass(frozen=True)
class Struct:
    """A struct parameter: its declared C type and the kinds of its fields (by name)."""

    ctype: str
    fields: tuple[tuple[str, Any], ...] = ()

    @property
    def arrow(self) -> bool:
        return self.ctype.rstrip().endswith("*")

    def field_kind(self, name: str) -> Any:
        return dict(self.fields).get(name, DOUBLE)


@dataclass(frozen=True)
class Array:
    """An array parameter (``ctype``: its pointer type) or a struct's array field (no ctype)."""

    elem: int
    length: int | None = None
    ctype: str | None = None


@dataclass(frozen=True)
class Const:
    """A global tuple of numbers, emitted once as a ``static const`` array."""

    name: str
    values: tuple

    @property
    def elem(self) -> int:
        return INT if all(type(v) in (int, bool) for v in self.values) else DOUBLE

    @property
    def length(self) -> int:
        return len(self.values)


def widest(*kinds: Any) -> Any:
    """The widest scalar kind of ``kinds`` (``None`` entries, not yet known, are ignored)."""
    known = [k for k in kinds if k is not None]
    return max(known) if known else None


def _scalar(k: Any) -> int:
    """A scalar kind for C: an unknown kind (never assigned a known value) is ``double``."""
    return DOUBLE if k is None else k


def _is_scalar(k: Any) -> bool:
    return k is None or isinstance(k, int)


def _value_kind(v: object) -> int | None:
    if type(v) is bool:
        return BOOL
    if type(v) is int:
        return INT
    if type(v) is float:
        return DOUBLE
    return None


def c_double(v: float) -> str:
    """A C literal for the double ``v``, exact (``repr`` round-trips), ``NAN``, ``INFINITY``."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(float(v))
    return f"({text})" if text.startswith("-") else text


def c_number(v: object) -> str:
    """A C literal for a Python number (bool as 0/1, int as a C integer)."""
    if type(v) is bool:
        return "1" if v else "0"
    if type(v) is int:
        text = f"{v}L" if abs(v) > 2**31 - 1 else str(v)
        return f"({text})" if v < 0 else text
    return c_double(v)  # type: ignore[arg-type]


def _library_name(value: object) -> str | None:
    """``"numpy.sin"``, ``"math.sqrt"``, ``"builtins.abs"`` for a library callable, else None."""
    for name in ("abs", "min", "max", "int", "float", "bool", "range"):
        if value is getattr(builtins, name):
            return f"builtins.{name}"
    if type(value).__name__ == "ufunc" and type(value).__module__ == "numpy":
        return f"numpy.{value.__name__}"  # type: ignore[attr-defined]
    module = getattr(value, "__module__", None)
    if module == "math" and callable(value):
        return f"math.{value.__name__}"  # type: ignore[attr-defined]
    if module is not None and module.startswith("numpy") and callable(value):
        return f"numpy.{getattr(value, '__name__', '')}"
    return None


# ---------------------------------------------------------------------------------------------
# struct definitions from NamedTuples


def _field_specs(nt: Any) -> list[tuple[str, int, int | None]]:
    """``(name, element kind, length or None)`` of each field of a NamedTuple (class or value)."""
    cls = nt if isinstance(nt, type) else type(nt)
    hints = typing.get_type_hints(cls)
    specs = []
    for name in cls._fields:
        hint = hints.get(name, float)
        if typing.get_origin(hint) is tuple:
            args = typing.get_args(hint)
            length = None if (len(args) == 2 and args[1] is Ellipsis) else len(args)
            if length is None and not isinstance(nt, type):
                length = len(getattr(nt, name))
            if length is None:
                raise CodegenError(
                    f"{cls.__name__}.{name}: a tuple of unknown length; pass a value, not the type"
                )
            specs.append((name, _hint_kind(args[0], cls, name), length))
        else:
            specs.append((name, _hint_kind(hint, cls, name), None))
    return specs


def _hint_kind(hint: Any, cls: type, name: str) -> int:
    kinds = {float: DOUBLE, int: INT, bool: BOOL}
    if hint not in kinds:
        raise CodegenError(f"{cls.__name__}.{name}: field type {hint!r} has no C translation")
    return kinds[hint]


def c_ident(name: str, taken: frozenset[str] | set[str] = frozenset()) -> str:
    """A C identifier for the Python name ``name``: suffixed with ``_`` while it clashes."""
    reserved = name.startswith("__") or (name[:1] == "_" and name[1:2].isupper())  # (C's own)
    out = "v" + name if reserved else name
    while out in C_KEYWORDS or out in taken:
        out += "_"
    return out


def c_struct(nt: Any, c_name: str) -> str:
    """``typedef struct { ... } c_name;`` for a NamedTuple of floats, ints and tuples of them.

    Parameters
    ----------
    nt : NamedTuple class or value
        A field annotated ``tuple[float, ...]`` needs a value (its length is the value's).
    c_name : str
        The C type name.
    """
    lines = [f"typedef struct {c_name} {{"]
    for name, kind, length in _field_specs(nt):
        dims = "" if length is None else f"[{length}]"
        lines.append(f"    {C_SCALAR[kind]} {c_ident(name)}{dims};")
    lines.append(f"}} {c_name};")
    return "\n".join(lines) + "\n"


def c_initialiser(value: Any) -> str:
    """A C initialiser of a NamedTuple value, ``{ 0.0915, ..., {1.0, -1.0, 1.0, -1.0}, ... }``.

    Numbers are printed exactly (``repr`` of a float round-trips through C's strtod).
    """
    convert = {DOUBLE: float, INT: int, BOOL: bool}
    parts = []
    for (name, kind, length), v in zip(_field_specs(value), value, strict=True):
        if length is None:
            parts.append(c_number(convert[kind](v)))
        else:
            if len(v) != length:
                raise CodegenError(f"{type(value).__name__}.{name}: length {len(v)} != {length}")
            parts.append("{" + ", ".join(c_number(convert[kind](x)) for x in v) + "}")
    return "{ " + ", ".join(parts) + " }"


def _struct_kind(ctype: str, structs: Mapping[str, Any]) -> Struct:
    base = ctype.replace("const", " ").replace("*", " ").split()
    nt = structs.get(base[-1]) if base else None
    if nt is None:
        return Struct(ctype)
    fields = []
    for name, kind, length in _field_specs(nt):
        fields.append((name, kind if length is None else Array(kind, length)))
    return Struct(ctype, tuple(fields))


def _declared_kind(ctype: str, structs: Mapping[str, Any]) -> Any:
    """The kind of a parameter declared with the C type ``ctype``."""
    words = ctype.replace("const", " ").split()
    if ctype.strip().endswith("*"):
        base = ctype.replace("const", " ").replace("*", " ").split()
        if len(base) == 1 and base[0] in _C_TYPE_KIND:
            return Array(_C_TYPE_KIND[base[0]], None, ctype.strip())
        return _struct_kind(ctype.strip(), structs)
    if len(words) == 1 and words[0] in _C_TYPE_KIND:
        return _C_TYPE_KIND[words[0]]
    return _struct_kind(ctype.strip(), structs)


# ---------------------------------------------------------------------------------------------
# the functions: discovery (each once), resolution of the names they use


@dataclass(eq=False)
class _Func:
    """One translated kernel: its AST, where it stands, and the kinds inferred for it."""

    py: types.FunctionType
    node: ast.FunctionDef
    params: list[str]
    local_names: set[str]  # parameters and every name the body stores
    order: list[str]  # locals (not parameters) in the order of their first store
    key: tuple = ()
    name: str = ""
    kinds: dict[str, Any] = field(default_factory=dict)
    ret_mode: str | None = None  # None (not seen), "none", "single" or "tuple"
    ret: list[Any] = field(default_factory=list)

    def where(self, node: ast.AST | None) -> str:
        """``"qualname (file:line)"`` of ``node`` in this function's source file."""
        code = self.py.__code__
        line = code.co_firstlineno + getattr(node, "lineno", 1) - 1
        return f"{self.py.__qualname__} ({code.co_filename}:{line})"


def _what(node: ast.AST) -> str:
    try:
        text = ast.unparse(node)
    except Exception:  # (a synthetic node) pragma: no cover
        text = ""
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{type(node).__name__} `{text}`" if text else type(node).__name__


def _parse(py: types.FunctionType) -> _Func:
    """The AST of ``py`` (its own source, dedented) and the names it binds."""
    try:
        source = textwrap.dedent(inspect.getsource(py))
    except (OSError, TypeError) as exc:
        raise CodegenError(f"{py.__qualname__}: its source cannot be read ({exc})") from exc
    node = ast.parse(source).body[0]
    if not isinstance(node, ast.FunctionDef):
        raise CodegenError(f"{py.__qualname__}: not a plain function definition")
    a = node.args
    if a.vararg or a.kwarg or a.kwonlyargs:
        raise CodegenError(f"{py.__qualname__}: *args, **kwargs and keyword-only parameters")
    params = [p.arg for p in (*a.posonlyargs, *a.args)]
    order: list[str] = []
    for sub in ast.walk(node):
        if isinstance(sub, (ast.Lambda, ast.FunctionDef, ast.ListComp, ast.GeneratorExp)):
            if sub is not node:
                raise CodegenError(f"{_where(py, sub)}: {_what(sub)} is outside the C subset")
    for sub in _in_source_order(node):
        if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Store):
            if sub.id not in params and sub.id not in order and sub.id != "_":
                order.append(sub.id)
    return _Func(py, node, params, {*params, *order, "_"}, order)


def _where(py: types.FunctionType, node: ast.AST) -> str:
    line = py.__code__.co_firstlineno + getattr(node, "lineno", 1) - 1
    return f"{py.__qualname__} ({py.__code__.co_filename}:{line})"


def _in_source_order(node: ast.AST) -> list[ast.AST]:
    nodes = [n for n in ast.walk(node) if hasattr(n, "lineno")]
    return sorted(nodes, key=lambda n: (n.lineno, n.col_offset))


def default_overrides() -> dict[object, str]:
    """Callables translated to a C function rather than from their source.

    The kernels' compiled approximations of ``atan2`` (:func:`uhp.model.kernels.atan2_fast`, exact
    to rounding, and the branch-free series :func:`uhp.model.kernels.atan2_series`) are C's
    ``atan2``, which is exact to rounding everywhere.
    """
    from ..model.kernels import atan2_fast, atan2_series

    return {atan2_fast: "atan2", atan2_series: "atan2"}


class _Program:
    """The call graph of the entries: every kernel once, the names resolved, the C names."""

    def __init__(self, overrides: Mapping[object, str], structs: Mapping[str, Any], prefix: str):
        self.overrides = overrides
        self.structs = structs
        self.prefix = prefix
        self.by_obj: dict[int, _Func] = {}
        self.keep: list[object] = []  # (the objects whose ids key by_obj stay alive)
        self.by_key: dict[tuple, _Func] = {}
        self.funcs: list[_Func] = []  # callees first
        self.active: set[int] = set()
        self.changed = False
        self.consts: dict[tuple, str] = {}  # (name, values) -> C name, in order of first use
        self.helpers: list[str] = []

    def error(self, func: _Func, node: ast.AST | None, what: str) -> CodegenError:
        return CodegenError(f"{func.where(node)}: {what} is outside the C subset")

    def discover(self, py: types.FunctionType) -> _Func:
        """The :class:`_Func` of ``py``; a function with the same code and bindings is one."""
        hit = self.by_obj.get(id(py))
        if hit is not None:
            return hit
        if id(py) in self.active:
            raise CodegenError(f"{py.__qualname__}: recursion is outside the C subset")
        self.active.add(id(py))
        func = _parse(py)
        bindings = {}
        decorators = {id(n) for d in func.node.decorator_list for n in ast.walk(d)}
        for node in _in_source_order(func.node):
            if isinstance(node, ast.Name) and node.id not in func.local_names:
                if node.id not in bindings:
                    bindings[node.id] = self._binding_key(self.resolve(func, node))
            elif isinstance(node, ast.Attribute) and id(node) not in decorators:
                kernel = self._module_kernel(func, node)  # (``simd.drive_row``)
                if kernel is not None:
                    bindings.setdefault(ast.unparse(node), self._binding_key(kernel))
        self.active.discard(id(py))
        key = (py.__code__, tuple(sorted(bindings.items(), key=lambda kv: kv[0])))
        func = self.by_key.setdefault(key, func)
        if not func.key:
            func.key = key
            self.funcs.append(func)
        self.by_obj[id(py)] = func
        self.keep.append(py)
        return func

    def _module_kernel(self, func: _Func, node: ast.Attribute) -> object | None:
        """The kernel a module's attribute ``node`` is (``simd.drive_row``), else None.

        Discovered where it stands, as a kernel called by name is, so that the callees keep
        their order and their C names are assigned with the others'.
        """
        base = node.value
        while isinstance(base, ast.Attribute):
            base = base.value
        if not isinstance(base, ast.Name) or base.id in func.local_names:
            return None
        try:
            value = self.resolve(func, node)
        except CodegenError:
            return None  # (not a module's attribute: the kinds report it where it is used)
        py = getattr(value, "py_func", value)
        if _library_name(value) is None and isinstance(py, types.FunctionType):
            return value
        return None

    def _binding_key(self, value: object) -> tuple:
        override = self.override(value)
        lib = _library_name(value)
        if override is not None or lib in LIBM:
            return ("c", override or LIBM[lib][0])  # (np.arctan2 and atan2_fast: both atan2)
        py = getattr(value, "py_func", value)
        if lib is None and isinstance(py, types.FunctionType):
            return ("kernel", self.discover(py).key)
        if isinstance(value, types.ModuleType):
            return ("module", value.__name__)
        if _value_kind(value) is not None or isinstance(value, tuple):
            return ("value", type(value).__name__, repr(value))
        return ("lib", lib) if lib is not None else ("object", id(value))

    def override(self, value: object) -> str | None:
        for v in (value, getattr(value, "py_func", None)):
            try:
                if v is not None and v in self.overrides:
                    return self.overrides[v]
            except TypeError:  # (an unhashable value is no override)
                pass
        return None

    def resolve(self, func: _Func, node: ast.expr) -> object:
        """The object a global name or a module's attribute (``np.sqrt``) is bound to."""
        if isinstance(node, ast.Name):
            if node.id in func.local_names:
                raise self.error(func, node, f"using the local {node.id} as a global")
            g = func.py.__globals__
            if node.id in g:
                return g[node.id]
            if hasattr(builtins, node.id):
                return getattr(builtins, node.id)
            raise CodegenError(f"{func.where(node)}: the name {node.id} is not defined")
        if isinstance(node, ast.Attribute):
            base = self.resolve(func, node.value)
            if isinstance(base, types.ModuleType) and hasattr(base, node.attr):
                return getattr(base, node.attr)
        raise self.error(func, node, _what(node))

    def callee(self, func: _Func, call: ast.Call) -> tuple[str, Any]:
        """``("kernel", _Func)``, ``("libm", c_name)``, ``("special", rule)`` or ``("range",)``."""
        if call.keywords or any(isinstance(a, ast.Starred) for a in call.args):
            raise self.error(func, call, "a call with keyword or starred arguments")
        if isinstance(call.func, ast.Name) and call.func.id in func.local_names:
            raise self.error(func, call, f"calling the local {call.func.id}")
        value = self.resolve(func, call.func)
        override = self.override(value)
        if override is not None:
            return ("libm", override)
        lib = _library_name(value)
        if lib == "builtins.range":
            return ("range", None)
        if lib in LIBM:
            return ("libm", LIBM[lib][0])
        if lib in SPECIAL:
            return ("special", SPECIAL[lib])
        py = getattr(value, "py_func", value)
        if lib is None and isinstance(py, types.FunctionType):
            return ("kernel", self.discover(py))
        raise self.error(func, call, f"a call to {ast.unparse(call.func)}")

    def kernel(self, func: _Func, call: ast.expr) -> _Func | None:
        """The kernel ``call`` calls, or None if it is not a call of a kernel."""
        if isinstance(call, ast.Call):
            what, target = self.callee(func, call)
            if what == "kernel":
                return target
        return None

    def widen(self, func: _Func, name: str, kind: Any, node: ast.AST) -> None:
        """Widen the kind of variable or parameter ``name`` of ``func`` by ``kind``."""
        if kind is None:
            return
        old = func.kinds.get(name)
        if old is None:
            new = kind
        elif _is_scalar(old) and _is_scalar(kind):
            new = widest(old, kind)
        elif old == kind:
            new = old
        else:
            raise self.error(
                func, node, f"giving {name} both {_describe(old)} and {_describe(kind)}"
            )
        if new != old:
            func.kinds[name] = new
            self.changed = True

    def const_name(self, const: Const) -> str:
        key = (const.name, const.values)
        if key not in self.consts:
            base = self.prefix + (const.name.lstrip("_") or "const")
            name, n = base, 2
            while name in self.consts.values():
                name, n = f"{base}_{n}", n + 1
            self.consts[key] = name
        return self.consts[key]

    def helper(self, name: str) -> str:
        if name not in self.helpers:
            self.helpers.append(name)
        return self.prefix + name


def _describe(kind: Any) -> str:
    if isinstance(kind, int):
        return f"a {_KIND_NAME[kind]}"
    if isinstance(kind, Struct):
        return f"a struct ({kind.ctype})"
    if isinstance(kind, Const):
        return f"the constant array {kind.name}"
    return "an array"


# ---------------------------------------------------------------------------------------------
# kinds: of an expression (_Kinds), of the variables to a fixed point (_Inference)


def _int_constant(prog: _Program, func: _Func, node: ast.expr) -> int | None:
    """The value of an integer constant expression (literal, global int, negated), or None."""
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        inner = _int_constant(prog, func, node.operand)
        return None if inner is None else -inner
    if isinstance(node, ast.Name) and node.id not in func.local_names:
        value = prog.resolve(func, node)
        return value if type(value) is int else None
    return None


class _Kinds(ast.NodeVisitor):
    """The kind of an expression of one function (a scalar kind, :class:`Struct`, arrays)."""

    def __init__(self, prog: _Program, func: _Func):
        self.prog = prog
        self.func = func

    def of(self, node: ast.expr) -> Any:
        return self.visit(node)

    def scalar(self, node: ast.expr) -> Any:
        kind = self.of(node)
        if not _is_scalar(kind):
            raise self.prog.error(self.func, node, f"{_describe(kind)} used as a number")
        return kind

    def generic_visit(self, node: ast.AST) -> Any:
        raise self.prog.error(self.func, node, f"the expression {_what(node)}")

    def visit_Constant(self, node: ast.Constant) -> Any:
        kind = _value_kind(node.value)
        if kind is None:
            raise self.prog.error(self.func, node, f"the constant {node.value!r}")
        return kind

    def visit_Name(self, node: ast.Name) -> Any:
        if node.id == "_":
            raise self.prog.error(self.func, node, "reading `_`")
        if node.id in self.func.local_names:
            return self.func.kinds.get(node.id)
        return self.global_kind(node, node.id)

    def global_kind(self, node: ast.expr, name: str) -> Any:
        value = self.prog.resolve(self.func, node)
        kind = _value_kind(value)
        if kind is not None:
            return kind
        if isinstance(value, tuple) and value and all(_value_kind(v) is not None for v in value):
            return Const(name, value)
        raise self.prog.error(self.func, node, f"the global {name} ({type(value).__name__})")

    def visit_Attribute(self, node: ast.Attribute) -> Any:
        base = node.value
        if isinstance(base, ast.Name) and base.id in self.func.local_names:
            kind = self.func.kinds.get(base.id)
            if isinstance(kind, Struct):
                if kind.fields and node.attr not in dict(kind.fields):
                    raise CodegenError(f"{self.func.where(node)}: {kind.ctype} has no {node.attr}")
                return kind.field_kind(node.attr)
            if kind is None:
                return None
            raise self.prog.error(self.func, node, f"the attribute {node.attr} of {base.id}")
        return self.global_kind(node, node.attr)

    def array_of(self, node: ast.expr) -> Array | None:
        """An array field of a struct whose fields are not given (``structs``): doubles."""
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            kind = self.func.kinds.get(node.value.id)  # (None for a global)
            if isinstance(kind, Struct) and not kind.fields:
                return Array(DOUBLE)
        return None

    def visit_Subscript(self, node: ast.Subscript) -> Any:
        base = self.array_of(node.value) or self.of(node.value)
        if isinstance(base, Struct) or (_is_scalar(base) and base is not None):
            raise self.prog.error(self.func, node, f"subscripting {_describe(base)}")
        if isinstance(node.slice, (ast.Slice, ast.Tuple)):
            raise self.prog.error(self.func, node, f"the slice {_what(node)}")
        index = self.scalar(node.slice)
        if index == DOUBLE:
            hint = ""
            if isinstance(node.slice, ast.Name) and node.slice.id in self.func.params:
                hint = f" (an entry's parameter {node.slice.id}: type it in param_types)"
            raise self.prog.error(self.func, node, "a double used as an index" + hint)
        return None if base is None else base.elem

    def visit_BinOp(self, node: ast.BinOp) -> Any:
        left, right = self.scalar(node.left), self.scalar(node.right)
        op = type(node.op)
        if op is ast.Div:
            return DOUBLE
        if op is ast.Pow:
            k = _int_constant(self.prog, self.func, node.right)
            ints = widest(left, right, INT) == INT
            return INT if ints and k is not None and k >= 0 else DOUBLE
        if DOUBLE in (left, right) and (op in _BITWISE or op in (ast.FloorDiv, ast.Mod)):
            raise self.prog.error(self.func, node, f"{_what(node)} on a double")
        both_bool = left in (BOOL, None) and right in (BOOL, None)
        if op in (ast.BitOr, ast.BitAnd, ast.BitXor) and both_bool:
            return BOOL
        if op not in _BINOPS and op not in (ast.FloorDiv, ast.Mod):
            raise self.prog.error(self.func, node, f"the operator {_what(node)}")
        k = widest(left, right)
        return None if k is None else max(k, INT)

    def visit_UnaryOp(self, node: ast.UnaryOp) -> Any:
        kind = self.scalar(node.operand)
        if isinstance(node.op, ast.Not):
            return BOOL
        if isinstance(node.op, ast.Invert):
            if kind == DOUBLE:
                raise self.prog.error(self.func, node, f"{_what(node)} of a double")
            return kind
        return INT if kind == BOOL else kind

    def visit_BoolOp(self, node: ast.BoolOp) -> Any:
        for value in node.values:
            if self.scalar(value) not in (BOOL, None):
                raise self.prog.error(self.func, node, f"and/or of non-booleans in {_what(node)}")
        return BOOL

    def visit_Compare(self, node: ast.Compare) -> Any:
        for op in node.ops:
            if type(op) not in _COMPARE:
                raise self.prog.error(self.func, node, f"the comparison {_what(node)}")
        for value in (node.left, *node.comparators):
            self.scalar(value)
        return BOOL

    def visit_IfExp(self, node: ast.IfExp) -> Any:
        self.scalar(node.test)
        return widest(self.scalar(node.body), self.scalar(node.orelse))

    def visit_Tuple(self, node: ast.Tuple) -> Any:
        raise self.prog.error(self.func, node, "a tuple outside an unpacking or a return")

    def visit_Call(self, node: ast.Call) -> Any:
        what, target = self.prog.callee(self.func, node)
        if what == "kernel":
            self.call_args(node, target)
            if target.ret_mode in ("tuple", "none"):
                raise self.prog.error(
                    self.func, node, f"using the call {_what(node)} (no single value) as a value"
                )
            return target.ret[0] if target.ret_mode == "single" else None
        kinds = [self.scalar(a) for a in node.args]
        if what == "libm":
            arity = _LIBM_ARITY.get(target, len(kinds))
            if len(kinds) != arity:
                raise self.prog.error(self.func, node, f"{target} with {len(kinds)} arguments")
            return DOUBLE
        if what == "range":
            raise self.prog.error(self.func, node, "range outside a for loop")
        return self.special(node, target, kinds)

    def special(self, node: ast.Call, rule: str, kinds: list[Any]) -> Any:
        if len(kinds) != (2 if rule in ("min", "max") else 1):
            raise self.prog.error(self.func, node, f"{rule} with {len(kinds)} arguments")
        if rule == "abs":
            return None if kinds[0] is None else max(kinds[0], INT)
        if rule in ("min", "max"):
            return widest(*kinds)
        return {"int": INT, "float": DOUBLE, "bool": BOOL, "isfinite": BOOL}.get(rule, INT)

    def call_args(self, node: ast.Call, callee: _Func) -> None:
        """Check the arity of a kernel call and widen the callee's parameters by its arguments."""
        if len(node.args) != len(callee.params):
            raise self.prog.error(
                self.func, node, f"{_what(node)} with {len(node.args)} of {len(callee.params)} args"
            )
        for arg, param in zip(node.args, callee.params, strict=True):
            kind = self.of(arg)
            if isinstance(kind, Const) or (isinstance(kind, Array) and kind.ctype is None):
                raise self.prog.error(self.func, node, f"passing {_describe(kind)} as an argument")
            self.prog.widen(callee, param, kind, node)


class _Inference:
    """One pass over a function: widen its variables, its callees' parameters, its returns."""

    def __init__(self, prog: _Program, func: _Func):
        self.prog = prog
        self.func = func
        self.kinds = _Kinds(prog, func)

    def run(self) -> None:
        self.body(self.func.node.body)

    def body(self, stmts: list[ast.stmt]) -> None:
        for node in stmts:
            method = getattr(self, "do_" + type(node).__name__, None)
            if method is None:
                raise self.prog.error(self.func, node, f"the statement {_what(node)}")
            method(node)

    def widen(self, name: str, kind: Any, node: ast.AST) -> None:
        self.prog.widen(self.func, name, kind, node)

    def do_Assign(self, node: ast.Assign) -> None:
        for target in node.targets:
            self.assign(target, node.value)

    def assign(self, target: ast.expr, value: ast.expr) -> None:
        if isinstance(target, (ast.Tuple, ast.List)):
            self.unpack(target.elts, value)
            return
        callee = self.prog.kernel(self.func, value)
        if callee is not None and callee.ret_mode == "tuple":
            raise self.prog.error(self.func, value, "keeping a returned tuple (unpack it)")
        self.store(target, self.kinds.of(value), value)

    def store(self, target: ast.expr, kind: Any, node: ast.AST) -> None:
        if isinstance(target, ast.Name):
            if target.id != "_":
                if isinstance(kind, (Struct, Array)):
                    raise self.prog.error(self.func, node, f"an alias of {_describe(kind)}")
                self.widen(target.id, kind, node)
            return
        if isinstance(target, ast.Subscript):
            base = self.kinds.of(target.value)
            self.kinds.of(target)
            if not isinstance(base, Array) or base.ctype is None or "const" in base.ctype:
                what = f"storing into {ast.unparse(target.value)} (not a writable array parameter)"
                raise self.prog.error(self.func, target, what)
            if not _is_scalar(kind):
                raise self.prog.error(self.func, node, f"storing {_describe(kind)}")
            return
        raise self.prog.error(self.func, target, f"the assignment target {_what(target)}")

    def unpack(self, targets: list[ast.expr], value: ast.expr) -> None:
        if isinstance(value, ast.IfExp):
            self.kinds.scalar(value.test)
            self.unpack(targets, value.body)
            self.unpack(targets, value.orelse)
            return
        if isinstance(value, (ast.Tuple, ast.List)):
            self.arity(targets, len(value.elts), value)
            for target, part in zip(targets, value.elts, strict=True):
                self.assign(target, part)
            return
        callee = self.prog.kernel(self.func, value)
        if callee is not None:
            self.kinds.call_args(value, callee)  # type: ignore[arg-type]
            if callee.ret_mode not in (None, "tuple"):
                raise self.prog.error(self.func, value, "unpacking a call that returns no tuple")
            if callee.ret_mode == "tuple":
                self.arity(targets, len(callee.ret), value)
                for target, kind in zip(targets, callee.ret, strict=True):
                    self.store(target, kind, value)
            return
        kind = self.kinds.array_of(value) or self.kinds.of(value)
        if not isinstance(kind, (Array, Const)):
            raise self.prog.error(self.func, value, f"unpacking {_describe(kind)}")
        if kind.length is not None:
            self.arity(targets, kind.length, value)
        for target in targets:
            self.store(target, kind.elem, value)

    def arity(self, targets: list[ast.expr], n: int, node: ast.AST) -> None:
        if any(isinstance(t, ast.Starred) for t in targets) or len(targets) != n:
            raise self.prog.error(self.func, node, f"unpacking {n} values into {len(targets)}")

    def do_AugAssign(self, node: ast.AugAssign) -> None:
        if isinstance(node.target, ast.Name):
            load = ast.copy_location(ast.Name(node.target.id, ast.Load()), node.target)
            op = ast.copy_location(ast.BinOp(load, node.op, node.value), node)
            self.widen(node.target.id, self.kinds.scalar(op), node)
        else:
            self.store(node.target, self.kinds.scalar(node.value), node)

    def do_For(self, node: ast.For) -> None:
        if node.orelse or not isinstance(node.target, ast.Name):
            raise self.prog.error(self.func, node, "a for loop with else or a non-name target")
        call = node.iter
        if not isinstance(call, ast.Call) or self.prog.callee(self.func, call)[0] != "range":
            raise self.prog.error(self.func, node, f"the loop over {_what(node.iter)}")
        if not 1 <= len(call.args) <= 3:
            raise self.prog.error(self.func, node, "range with no or more than three arguments")
        for arg in call.args:
            if self.kinds.scalar(arg) == DOUBLE:
                raise self.prog.error(self.func, node, "range of a double")
        self.widen(node.target.id, INT, node)
        self.body(node.body)

    def do_While(self, node: ast.While) -> None:
        if node.orelse:
            raise self.prog.error(self.func, node, "while ... else")
        self.kinds.scalar(node.test)
        self.body(node.body)

    def do_If(self, node: ast.If) -> None:
        self.kinds.scalar(node.test)
        self.body(node.body)
        self.body(node.orelse)

    def do_Return(self, node: ast.Return) -> None:
        if _no_value(node):
            self.returns("none", [], node)
        else:
            parts = self.tuple_kinds(node.value)
            if parts is None:
                self.returns("single", [self.kinds.scalar(node.value)], node)
            elif parts:
                self.returns("tuple", parts, node)

    def tuple_kinds(self, value: ast.expr) -> list[Any] | None:
        """Slot kinds of a tuple-valued expression ([] while a callee's is unknown), or None."""
        if isinstance(value, (ast.Tuple, ast.List)):
            return [self.kinds.scalar(v) for v in value.elts]
        if isinstance(value, ast.IfExp):
            body, orelse = self.tuple_kinds(value.body), self.tuple_kinds(value.orelse)
            if body is None or orelse is None:
                return None if body is None and orelse is None else self._mixed(value)
            self.kinds.scalar(value.test)
            if body and orelse and len(body) != len(orelse):
                raise self.prog.error(self.func, value, "branches with tuples of different sizes")
            return (
                [widest(a, b) for a, b in zip(body, orelse, strict=True)] if body and orelse else []
            )
        callee = self.prog.kernel(self.func, value)
        if callee is not None and callee.ret_mode in (None, "tuple"):
            self.kinds.call_args(value, callee)  # type: ignore[arg-type]
            return list(callee.ret) if callee.ret_mode == "tuple" else []
        return None

    def _mixed(self, value: ast.expr) -> list[Any]:
        raise self.prog.error(self.func, value, "a tuple in one branch and a value in the other")

    def returns(self, mode: str, kinds: list[Any], node: ast.AST) -> None:
        func = self.func
        if func.ret_mode is None:
            func.ret_mode, func.ret = mode, list(kinds)
            self.prog.changed = True
            return
        if func.ret_mode != mode or len(func.ret) != len(kinds):
            raise self.prog.error(func, node, f"returning both a {func.ret_mode} and a {mode}")
        new = [widest(a, b) for a, b in zip(func.ret, kinds, strict=True)]
        if new != func.ret:
            func.ret = new
            self.prog.changed = True

    def do_Expr(self, node: ast.Expr) -> None:
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return  # a docstring
        if not isinstance(node.value, ast.Call):
            raise self.prog.error(self.func, node, f"the statement {_what(node)}")
        callee = self.prog.kernel(self.func, node.value)
        if callee is not None:
            self.kinds.call_args(node.value, callee)
        else:
            self.kinds.of(node.value)

    def do_Pass(self, node: ast.Pass) -> None:
        pass

    def do_Break(self, node: ast.Break) -> None:
        pass

    def do_Continue(self, node: ast.Continue) -> None:
        pass


# ---------------------------------------------------------------------------------------------
# C text: expressions, statements, functions


def _wrap(text_prec: tuple[str, int], min_prec: int) -> str:
    text, prec = text_prec
    return f"({text})" if prec < min_prec else text


class _Expressions(ast.NodeVisitor):
    """C text of an expression, with its C precedence (parentheses follow the AST exactly)."""

    def __init__(self, prog: _Program, func: _Func, names: Mapping[str, str]):
        self.prog = prog
        self.func = func
        self.names = names
        self.kinds = _Kinds(prog, func)

    def text(self, node: ast.expr, min_prec: int = 0) -> str:
        return _wrap(self.visit(node), min_prec)

    def generic_visit(self, node: ast.AST) -> tuple[str, int]:
        raise self.prog.error(self.func, node, f"the expression {_what(node)}")

    def visit_Constant(self, node: ast.Constant) -> tuple[str, int]:
        self.kinds.of(node)
        return c_number(node.value), _PRIMARY

    def visit_Name(self, node: ast.Name) -> tuple[str, int]:
        kind = self.kinds.of(node)
        if isinstance(kind, Const):
            return self.prog.const_name(kind), _PRIMARY
        if node.id in self.func.local_names:
            return self.names[node.id], _PRIMARY
        return self.global_value(node)

    def global_value(self, node: ast.expr) -> tuple[str, int]:
        return c_number(self.prog.resolve(self.func, node)), _PRIMARY

    def visit_Attribute(self, node: ast.Attribute) -> tuple[str, int]:
        kind = self.kinds.of(node)
        base = node.value
        if isinstance(base, ast.Name) and base.id in self.func.local_names:
            struct = self.func.kinds[base.id]
            arrow = "->" if struct.arrow else "."
            return f"{self.names[base.id]}{arrow}{c_ident(node.attr)}", _PRIMARY
        if isinstance(kind, Const):
            return self.prog.const_name(kind), _PRIMARY
        return self.global_value(node)

    def visit_Subscript(self, node: ast.Subscript) -> tuple[str, int]:
        self.kinds.of(node)
        return f"{self.text(node.value, _PRIMARY)}[{self.text(node.slice)}]", _PRIMARY

    def binary(self, op: str, prec: int, left: ast.expr, right: ast.expr) -> tuple[str, int]:
        lt, lp = self.visit(left)
        rt, rp = self.visit(right)
        strict = prec in (_SHIFT, _BAND, _BXOR, _BOR, _AND, _OR)  # (-Wparentheses)
        if (
            lp < prec
            or (strict and lp != prec and lp < _UNARY)
            or (prec in (_REL, _EQ) and lp <= _REL)
        ):
            lt = f"({lt})"
        if rp <= prec or (strict and rp < _UNARY) or (prec in (_REL, _EQ) and rp <= _REL):
            rt = f"({rt})"
        return f"{lt} {op} {rt}", prec

    def visit_BinOp(self, node: ast.BinOp) -> tuple[str, int]:
        kind = self.kinds.of(node)
        left, right = self.kinds.of(node.left), self.kinds.of(node.right)
        op = type(node.op)
        if op is ast.Div:
            if widest(left, right, BOOL) != DOUBLE:
                num = f"(double){self.text(node.left, _UNARY)}"
                return f"{num} / {self.text(node.right, _UNARY)}", _MUL
            return self.binary("/", _MUL, node.left, node.right)
        if op is ast.Pow:
            return self.power(node, kind)
        if op in (ast.FloorDiv, ast.Mod):
            name = self.prog.helper("floordiv" if op is ast.FloorDiv else "mod")
            return f"{name}({self.text(node.left)}, {self.text(node.right)})", _PRIMARY
        symbol, prec = _BINOPS[op]
        if kind == INT and op in (ast.Add, ast.Sub, ast.Mult, ast.LShift) and not self.fits(node):
            if not self.is_long(node.left) and (op is ast.LShift or not self.is_long(node.right)):
                lt, rt = self.long(node.left), self.text(node.right, prec + 1)
                return f"{lt} {symbol} {rt}", prec  # (in long, as Python's ints would not wrap)
        return self.binary(symbol, prec, node.left, node.right)

    def fits(self, node: ast.BinOp) -> bool:
        """Whether an operation of two integer constants stays well inside C's ``int``."""
        a = _int_constant(self.prog, self.func, node.left)
        b = _int_constant(self.prog, self.func, node.right)
        if a is None or b is None or isinstance(node.op, ast.LShift):
            return False
        value = {ast.Add: a + b, ast.Sub: a - b}.get(type(node.op), a * b)
        return abs(value) < 2**31 and max(abs(a), abs(b)) < 2**31

    def is_long(self, node: ast.expr) -> bool:
        """Whether C evaluates an integer expression in ``long`` (not a literal or a boolean)."""
        kind = self.kinds.of(node)
        if kind != INT or _int_constant(self.prog, self.func, node) is not None:
            return False
        if isinstance(node, ast.BinOp):
            if type(node.op) in (ast.Add, ast.Sub, ast.Mult, ast.LShift, ast.FloorDiv, ast.Mod):
                return True
            return self.is_long(node.left) or self.is_long(node.right)
        if isinstance(node, ast.UnaryOp):
            return self.is_long(node.operand)
        if isinstance(node, ast.IfExp):
            return self.is_long(node.body) or self.is_long(node.orelse)
        if isinstance(node, ast.Call) and self.prog.callee(self.func, node)[0] == "special":
            return (
                any(self.is_long(a) for a in node.args)
                or self.prog.callee(self.func, node)[1] == "int"
            )
        return True  # a variable, a field, an element, a kernel's value

    def long(self, node: ast.expr) -> str:
        """``node`` as a C ``long`` operand (``7L``, ``(long)flag``)."""
        value = _int_constant(self.prog, self.func, node)
        if value is not None:
            return f"({value}L)" if value < 0 else f"{value}L"
        return f"(long){self.text(node, _UNARY)}"

    def power(self, node: ast.BinOp, kind: Any) -> tuple[str, int]:
        k = _int_constant(self.prog, self.func, node.right)
        if k is not None and 0 <= k <= _MAX_POWER:
            if k == 0:
                return ("1" if kind == INT else "1.0"), _PRIMARY
            base = self.text(node.left, _UNARY)
            if kind == INT and k > 1 and not self.is_long(node.left):
                base = self.long(node.left)
            return " * ".join([base] * k), (_MUL if k > 1 else _UNARY)
        if kind == INT:
            what = f"an integer power whose exponent is not a constant in 0..{_MAX_POWER}"
            raise self.prog.error(self.func, node, what)
        return f"pow({self.text(node.left)}, {self.text(node.right)})", _PRIMARY

    def visit_UnaryOp(self, node: ast.UnaryOp) -> tuple[str, int]:
        kind = self.kinds.of(node.operand)
        operand = self.text(node.operand, _UNARY)
        if isinstance(node.op, ast.UAdd):
            return self.visit(node.operand)
        if isinstance(node.op, ast.Not) or (isinstance(node.op, ast.Invert) and kind == BOOL):
            return f"!{operand}", _UNARY
        symbol = "~" if isinstance(node.op, ast.Invert) else "-"
        if operand.startswith(("-", "+", "~", "!")):
            operand = f"({operand})"
        return f"{symbol}{operand}", _UNARY

    def visit_BoolOp(self, node: ast.BoolOp) -> tuple[str, int]:
        self.kinds.of(node)
        op, prec = (" && ", _AND) if isinstance(node.op, ast.And) else (" || ", _OR)
        return op.join(self.text(v, _AND + 1) for v in node.values), prec

    def visit_Compare(self, node: ast.Compare) -> tuple[str, int]:
        self.kinds.of(node)
        values = [node.left, *node.comparators]
        parts = []
        for op, a, b in zip(node.ops, values, values[1:], strict=False):
            symbol, prec = _COMPARE[type(op)]
            parts.append(self.binary(symbol, prec, a, b))
        if len(parts) == 1:
            return parts[0]
        return " && ".join(_wrap(p, _AND + 1) for p in parts), _AND

    def visit_IfExp(self, node: ast.IfExp) -> tuple[str, int]:
        self.kinds.of(node)
        test = self.text(node.test, _OR)
        body, orelse = self.text(node.body, _COND + 1), self.text(node.orelse, _COND + 1)
        return f"{test} ? {body} : {orelse}", _COND

    def visit_Call(self, node: ast.Call) -> tuple[str, int]:
        kind = self.kinds.of(node)
        what, target = self.prog.callee(self.func, node)
        if what == "kernel":
            return f"{target.name}({', '.join(self.args(node))})", _PRIMARY
        if what == "libm":
            return f"{target}({', '.join(self.args(node))})", _PRIMARY
        return self.special(node, target, kind)

    def args(self, node: ast.Call) -> list[str]:
        return [self.text(a) for a in node.args]

    def special(self, node: ast.Call, rule: str, kind: Any) -> tuple[str, int]:
        arg_kinds = [self.kinds.of(a) for a in node.args]
        args = [self.text(a, _SHIFT) for a in node.args]
        if rule == "abs" and kind == DOUBLE:
            return f"fabs({self.text(node.args[0])})", _PRIMARY
        if rule == "abs":  # (labs is <stdlib.h>'s)
            return f"{args[0]} < 0 ? -{self.text(node.args[0], _UNARY)} : {args[0]}", _COND
        if rule in ("min", "max"):
            a, b = args
            return f"{b} {'<' if rule == 'min' else '>'} {a} ? {b} : {a}", _COND
        if rule == "int":
            return f"(long){self.text(node.args[0], _UNARY)}", _UNARY
        if rule in ("floor", "ceil"):
            return f"(long){rule}({self.text(node.args[0])})", _UNARY
        if rule == "float":
            return f"(double){self.text(node.args[0], _UNARY)}", _UNARY
        if rule == "bool":
            return f"{self.text(node.args[0], _SHIFT)} != 0", _EQ
        if arg_kinds[0] != DOUBLE:
            return "1", _PRIMARY  # (an integer is finite)
        return f"isfinite({self.text(node.args[0])})", _PRIMARY


def _no_value(node: ast.Return) -> bool:
    """``return`` or ``return None``."""
    value = node.value
    return value is None or (isinstance(value, ast.Constant) and value.value is None)


def _discarded(target: ast.expr) -> bool:
    return isinstance(target, ast.Name) and target.id == "_"


def _loads(node: ast.AST | None) -> set[str]:
    if node is None:
        return set()
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}


def _stores(stmts: list[ast.stmt]) -> set[str]:
    out: set[str] = set()
    for stmt in stmts:
        for n in ast.walk(stmt):
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                out.add(n.id)
    return out


class _ReadsOutside(ast.NodeVisitor):
    """Whether ``name`` is read outside every ``for`` loop that binds it."""

    def __init__(self, name: str):
        self.name = name
        self.found: ast.Name | None = None

    def visit_For(self, node: ast.For) -> None:
        if isinstance(node.target, ast.Name) and node.target.id == self.name:
            self.visit(node.iter)
        else:
            self.generic_visit(node)

    def visit_Name(self, node: ast.Name) -> None:
        if node.id == self.name and isinstance(node.ctx, ast.Load) and self.found is None:
            self.found = node


class _Statements:
    """C statements of one function body (its locals declared by :func:`_function`)."""

    def __init__(self, prog: _Program, func: _Func, names: dict[str, str], rets: list[str]):
        self.prog = prog
        self.func = func
        self.names = names
        self.rets = rets
        self.x = _Expressions(prog, func, names)
        self.lines: list[str] = []
        self.depth = 1
        self.dummies: dict[int, str] = {}
        self.temps = 0

    def line(self, text: str) -> None:
        self.lines.append("    " * self.depth + text)

    def block(self, stmts: list[ast.stmt]) -> None:
        self.depth += 1
        for node in stmts:
            self.stmt(node)
        self.depth -= 1

    def stmt(self, node: ast.stmt) -> None:
        method = getattr(self, "do_" + type(node).__name__, None)
        if method is None:
            raise self.prog.error(self.func, node, f"the statement {_what(node)}")
        method(node)

    def fresh(self, base: str, numbered: bool = True) -> str:
        """A new C name (for a temporary or a dummy) that no Python name of the function uses."""
        taken = set(self.names.values()) | set(self.func.local_names) | set(self.rets)
        taken |= set(self.dummies.values()) | C_KEYWORDS
        if not numbered:
            return c_ident(base, taken)
        n = self.temps
        while f"{base}{n}" in taken:
            n += 1
        self.temps = n + 1
        return f"{base}{n}"

    def dummy(self, kind: Any) -> str:
        kind = _scalar(kind)
        if kind not in self.dummies:
            self.dummies[kind] = self.fresh(f"unused_{_KIND_NAME[kind]}", numbered=False)
        return self.dummies[kind]

    def ctype(self, target: ast.expr) -> str:
        """The C type of an assignment target (a variable or an array element)."""
        if isinstance(target, ast.Name):
            return C_SCALAR[_scalar(self.func.kinds.get(target.id))]
        base = self.x.kinds.of(target.value)  # type: ignore[attr-defined]
        if isinstance(base, Array) and base.ctype is not None:  # (as declared: an int array)
            return base.ctype.replace("const", " ").replace("*", " ").split()[0]
        return C_SCALAR[_scalar(self.x.kinds.of(target))]

    # -- assignments

    def do_Assign(self, node: ast.Assign) -> None:
        for target in node.targets:
            self.assign(target, node.value)

    def assign(self, target: ast.expr, value: ast.expr) -> None:
        if isinstance(target, (ast.Tuple, ast.List)):
            self.unpack(target.elts, value)
        elif _discarded(target) or isinstance(self.x.kinds.of(value), Const):
            return  # (a pure value nobody reads, or an alias of a constant array)
        else:
            self.line(f"{self.x.text(target)} = {self.x.text(value)};")

    def unpack(self, targets: list[ast.expr], value: ast.expr) -> None:
        if isinstance(value, ast.IfExp):
            self.line(f"if ({self.x.text(value.test)}) {{")
            self.depth += 1
            self.unpack(targets, value.body)
            self.depth -= 1
            self.line("} else {")
            self.depth += 1
            self.unpack(targets, value.orelse)
            self.depth -= 1
            self.line("}")
        elif isinstance(value, (ast.Tuple, ast.List)):
            parts = [(self.x.text(v), _loads(v)) for v in value.elts]
            self.parallel(targets, parts)
        elif self.prog.kernel(self.func, value) is not None:
            self.call_into(targets, value)  # type: ignore[arg-type]
        else:
            base = self.x.text(value, _PRIMARY)
            self.parallel(targets, [(f"{base}[{i}]", set()) for i in range(len(targets))])

    def parallel(self, targets: list[ast.expr], parts: list[tuple[str, set[str]]]) -> None:
        """``a, b = x, y``: through temporaries where a target is read after it is stored."""
        live = [(t, p) for t, p in zip(targets, parts, strict=True) if not _discarded(t)]
        stored: set[str] = set()
        clash = False
        for target, (_, reads) in live:
            clash = clash or bool(stored & (reads | _loads(target)))
            if isinstance(target, ast.Name):
                stored.add(target.id)
        if not clash:
            for target, (text, _) in live:
                self.line(f"{self.x.text(target)} = {text};")
            return
        self.line("{")
        temps = [self.fresh("tmp") for _ in live]
        for tmp, (target, (text, _)) in zip(temps, live, strict=True):
            self.line(f"    const {self.ctype(target)} {tmp} = {text};")
        for tmp, (target, _) in zip(temps, live, strict=True):
            self.line(f"    {self.x.text(target)} = {tmp};")
        self.line("}")

    def call_into(self, targets: list[ast.expr], call: ast.Call) -> None:
        """``a, b, _ = f(x)``: ``f(x, &a, &b, &dummy)``, through temporaries of the slot types."""
        callee = self.prog.kernel(self.func, call)
        assert callee is not None
        names = {t.id for t in targets if isinstance(t, ast.Name)}
        pointers, after, decls = [], [], []
        for target, slot in zip(targets, callee.ret, strict=True):
            ctype = C_SCALAR[_scalar(slot)]
            if _discarded(target):
                pointers.append("&" + self.dummy(slot))
            elif self.ctype(target) == ctype and not (_loads(target) & names):
                pointers.append("&" + self.x.text(target, _UNARY))
            else:
                tmp = self.fresh("tmp")
                decls.append(f"{ctype} {tmp};")
                pointers.append("&" + tmp)
                after.append(f"{self.x.text(target)} = {tmp};")
        text = f"{callee.name}({', '.join([*self.x.args(call), *pointers])});"
        if not decls:
            self.line(text)
            return
        self.line("{")
        for line in (*decls, text, *after):
            self.line("    " + line)
        self.line("}")

    def do_AugAssign(self, node: ast.AugAssign) -> None:
        target = self.x.text(node.target)
        op = type(node.op)
        if op in _AUGMENTABLE and not (op is ast.Div and self.ctype(node.target) != "double"):
            symbol = "/" if op is ast.Div else _BINOPS[op][0]
            self.line(f"{target} {symbol}= {self.x.text(node.value)};")
            return
        load = ast.copy_location(
            type(node.target)(**{**vars(node.target), "ctx": ast.Load()}), node.target
        )
        binop = ast.copy_location(ast.BinOp(load, node.op, node.value), node)
        self.line(f"{target} = {self.x.text(binop)};")

    # -- control flow

    def do_If(self, node: ast.If) -> None:
        self.line(f"if ({self.x.text(node.test)}) {{")
        while True:
            self.block(node.body)
            if len(node.orelse) == 1 and isinstance(node.orelse[0], ast.If):
                node = node.orelse[0]
                self.line(f"}} else if ({self.x.text(node.test)}) {{")
                continue
            if node.orelse:
                self.line("} else {")
                self.block(node.orelse)
            break
        self.line("}")

    def do_While(self, node: ast.While) -> None:
        self.line(f"while ({self.x.text(node.test)}) {{")
        self.block(node.body)
        self.line("}")

    def do_For(self, node: ast.For) -> None:
        var = node.target.id  # type: ignore[attr-defined]
        args = node.iter.args  # type: ignore[attr-defined]
        start, stop, step = (
            (ast.Constant(0), args[0], None) if len(args) == 1 else (args[0], args[1], None)
        )
        k = 1
        if len(args) == 3:
            step = args[2]
            k = _int_constant(self.prog, self.func, step)
            if not k:
                raise self.prog.error(self.func, node, "range with a step that is not a constant")
        body = _stores(node.body)
        if var in body or (_loads(stop) | _loads(step)) & body:
            raise self.prog.error(self.func, node, "a loop whose variable or bounds the body sets")
        reads = _ReadsOutside(var)
        for stmt in self.func.node.body:
            reads.visit(stmt)
        if reads.found is not None:
            raise self.prog.error(
                self.func, reads.found, f"reading the loop variable {var} outside it"
            )
        i = self.names[var]
        cond = f"{i} {'<' if k > 0 else '>'} {self.x.text(stop, _SHIFT)}"
        inc = f"{i}++" if k == 1 else f"{i} {'+' if k > 0 else '-'}= {abs(k)}"
        self.line(f"for ({i} = {self.x.text(start)}; {cond}; {inc}) {{")
        self.block(node.body)
        self.line("}")

    def do_Break(self, node: ast.Break) -> None:
        self.line("break;")

    def do_Continue(self, node: ast.Continue) -> None:
        self.line("continue;")

    def do_Pass(self, node: ast.Pass) -> None:
        pass

    def do_Expr(self, node: ast.Expr) -> None:
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return  # a docstring
        callee = self.prog.kernel(self.func, node.value)
        if callee is not None and callee.ret_mode == "tuple":
            pointers = ["&" + self.dummy(k) for k in callee.ret]
            args = [*self.x.args(node.value), *pointers]  # type: ignore[arg-type]
            self.line(f"{callee.name}({', '.join(args)});")
        elif callee is not None and callee.ret_mode == "none":
            self.line(f"{callee.name}({', '.join(self.x.args(node.value))});")  # type: ignore[arg-type]
        else:
            self.line(f"(void){self.x.text(node.value, _UNARY)};")

    # -- returns

    def do_Return(self, node: ast.Return) -> None:
        if not _no_value(node) and self.func.ret_mode == "single":
            self.line(f"return {self.x.text(node.value)};")  # type: ignore[arg-type]
            return
        if not _no_value(node):
            self.return_tuple(node.value)  # type: ignore[arg-type]
        self.line("return;")

    def return_tuple(self, value: ast.expr) -> None:
        if isinstance(value, ast.IfExp):
            self.line(f"if ({self.x.text(value.test)}) {{")
            self.depth += 1
            self.return_tuple(value.body)
            self.depth -= 1
            self.line("} else {")
            self.depth += 1
            self.return_tuple(value.orelse)
            self.depth -= 1
            self.line("}")
        elif isinstance(value, (ast.Tuple, ast.List)):
            for ret, part in zip(self.rets, value.elts, strict=True):
                self.line(f"*{ret} = {self.x.text(part)};")
        else:
            self.forward(value)  # type: ignore[arg-type]

    def forward(self, call: ast.Call) -> None:
        """``return g(x)`` of a tuple: ``g(x, ret0, ...)``, through temporaries of g's slots."""
        callee = self.prog.kernel(self.func, call)
        assert callee is not None
        pointers, after, decls = [], [], []
        for ret, ours, theirs in zip(self.rets, self.func.ret, callee.ret, strict=True):
            if _scalar(ours) == _scalar(theirs):
                pointers.append(ret)
            else:
                tmp = self.fresh("tmp")
                decls.append(f"{C_SCALAR[_scalar(theirs)]} {tmp};")
                pointers.append("&" + tmp)
                after.append(f"*{ret} = {tmp};")
        text = f"{callee.name}({', '.join([*self.x.args(call), *pointers])});"
        for line in (*decls, text, *after):
            self.line(line)


def _function(prog: _Program, func: _Func) -> str:
    """The C definition of one kernel: signature, locals at the top, the body."""
    taken = set(C_KEYWORDS) | {f.name for f in prog.funcs} | set(prog.consts.values())
    taken |= {c for c, _ in LIBM.values()} | set(prog.overrides.values())
    names: dict[str, str] = {}
    for py in (*func.params, *func.order):
        names[py] = c_ident(py, taken | set(names.values()))
    rets = []
    if func.ret_mode == "tuple":
        for i in range(len(func.ret)):
            rets.append(c_ident(f"ret{i}", taken | set(names.values()) | func.local_names))
    body = _Statements(prog, func, names, rets)
    for node in func.node.body:
        body.stmt(node)
    reads = _loads(func.node)
    signature = []
    for p in func.params:
        kind = func.kinds.get(p)
        ctype = kind.ctype if isinstance(kind, (Struct, Array)) else C_SCALAR[_scalar(kind)]
        signature.append(f"{ctype}{'' if ctype.endswith('*') else ' '}{names[p]}")
    for ret, kind in zip(rets, func.ret if rets else [], strict=True):
        signature.append(f"{C_SCALAR[_scalar(kind)]} *{ret}")
    result = C_SCALAR[_scalar(func.ret[0])] if func.ret_mode == "single" else "void"
    code = func.py.__code__
    origin = f"{func.py.__module__}.{code.co_name}, line {code.co_firstlineno}"
    head = [
        f"/* {origin} */",
        f"static {result} {func.name}({', '.join(signature) or 'void'})",
        "{",
    ]
    for p in func.params:
        if p not in reads:
            head.append(f"    (void){names[p]};")
    for py in func.order:
        kind = func.kinds.get(py)
        if isinstance(kind, Const):
            continue
        zero = "0.0" if _scalar(kind) == DOUBLE else "0"
        head.append(f"    {C_SCALAR[_scalar(kind)]} {names[py]} = {zero};")
    for kind, dummy in sorted(body.dummies.items()):
        head.append(f"    {C_SCALAR[kind]} {dummy};")
    unread = [names[py] for py in func.order if py not in reads and _is_scalar(func.kinds.get(py))]
    unread += sorted(body.dummies.values())
    head += [f"    (void){name};" for name in unread]
    return "\n".join([*head, *body.lines, "}"]) + "\n"


def _infer(prog: _Program) -> None:
    """Widen every kind over the whole call graph until nothing changes (kinds only grow)."""
    for _ in range(200):
        prog.changed = False
        for func in reversed(prog.funcs):  # (callers first: their arguments type the callees)
            _Inference(prog, func).run()
        if not prog.changed:
            break
    else:  # pragma: no cover (kinds are a finite lattice: this cannot happen)
        raise CodegenError("the kinds did not settle")
    for func in prog.funcs:
        if func.ret_mode is None:
            func.ret_mode = "none"


def _assign_names(prog: _Program, entries: list[_Func]) -> None:
    used = {prog.prefix + helper for helper in _HELPERS}
    for func in [*entries, *prog.funcs]:
        if func.name:
            continue
        base = c_ident(prog.prefix + (func.py.__name__.lstrip("_") or "kernel"))
        name, n = base, 2
        while name in used:
            name, n = f"{base}_{n}", n + 1
        func.name = name
        used.add(name)


@dataclass(frozen=True)
class CProgram:
    """A translation: its C text and the C name of each translated function."""

    source: str
    names: Mapping[int, str]
    objects: tuple

    def c_name(self, func: Callable) -> str:
        """The C name of ``func`` (a kernel or its Numba Dispatcher) in :attr:`source`."""
        py = getattr(func, "py_func", func)
        try:
            return self.names[id(py)]
        except KeyError:
            raise KeyError(
                f"{getattr(py, '__qualname__', py)} is not in this translation"
            ) from None


def c_program(
    entries: Sequence[Callable],
    *,
    param_types: Mapping[str, str],
    overrides: Mapping[object, str] | None = None,
    structs: Mapping[str, Any] | None = None,
    prefix: str = "uhp_",
) -> CProgram:
    """Translate ``entries`` and every kernel they call to C99 (see :func:`c_functions`)."""
    prog = _Program(default_overrides() if overrides is None else overrides, structs or {}, prefix)
    firsts = []
    for entry in entries:
        func = prog.discover(getattr(entry, "py_func", entry))
        firsts.append(func)
        for p in func.params:
            declared = param_types.get(p)
            kind = DOUBLE if declared is None else _declared_kind(declared, prog.structs)
            func.kinds.setdefault(p, kind)
    _assign_names(prog, firsts)
    _infer(prog)
    functions = [_function(prog, func) for func in prog.funcs]
    consts = []
    for (name, values), cname in prog.consts.items():
        const = Const(name, values)
        items = ", ".join(
            c_number(float(v) if const.elem == DOUBLE else int(v)).strip("()") for v in values
        )
        consts.append(f"static const {C_SCALAR[const.elem]} {cname}[{len(values)}] = {{{items}}};")
    helpers = [_HELPERS[h].format(p=prefix) for h in prog.helpers]
    modules = sorted({f.py.__module__ for f in prog.funcs})
    parts = [f"/* Generated by uhp.export.codegen from {', '.join(modules)}: do not edit. */\n"]
    parts += ["\n".join(consts) + "\n"] if consts else []
    source = "\n".join([*parts, *helpers, *functions])
    names = {i: f.name for i, f in prog.by_obj.items()}
    return CProgram(source, names, tuple(prog.keep))


def c_functions(
    entries: Sequence[Callable],
    *,
    param_types: Mapping[str, str],
    overrides: Mapping[object, str] | None = None,
    structs: Mapping[str, Any] | None = None,
    prefix: str = "uhp_",
) -> str:
    """C99 definitions (all ``static``) of ``entries`` and of every kernel they call.

    Callees come first, each once (two functions with the same code and the same bindings of
    the names they use are one); then the entries.  The global tuples of numbers the functions
    read are ``static const`` arrays before them.  The text needs ``<math.h>`` and the struct
    types of ``param_types`` (:func:`c_struct`) before it.

    Parameters
    ----------
    entries : sequence of callables
        Kernels (plain functions or their Numba Dispatchers, unwrapped through ``py_func``).
    param_types : mapping
        C type of an entry's parameter, by name (``{"m": "const uhp_model *"}``); the others are
        ``double``.  A callee's parameters take the kinds their call sites pass.
    overrides : mapping, optional
        Callables written as a call of a C function, by object (default
        :func:`default_overrides`: the kernels' atan2 approximations are C's ``atan2``).
    structs : mapping, optional
        The NamedTuple (class or value) of each struct type, by C name (``{"uhp_model":
        Model}``), for the kinds of its fields; without it every field is a double.
    prefix : str
        Of every C name (``uhp_cable_at``).

    Returns
    -------
    str
        Deterministic: the same input gives the same text.

    Raises
    ------
    CodegenError
        For a construct outside the subset, naming the function, its file and line, and it.
    """
    program = c_program(
        entries, param_types=param_types, overrides=overrides, structs=structs, prefix=prefix
    )
    return program.source


def c_name(func: Callable, prefix: str = "uhp_") -> str:
    """The C name of an entry of :func:`c_functions` (the first entry of its Python name).

    A later function with the same Python name gets ``_2``, ``_3``, ...; :meth:`CProgram.c_name`
    knows them all.
    """
    py = getattr(func, "py_func", func)
    return c_ident(prefix + (py.__name__.lstrip("_") or "kernel"))
