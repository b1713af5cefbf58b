"""Translate a controller kernel's Python source into C99.

The built-in kernels are written in a small, numba-compatible subset of Python; this
module turns one kernel and every helper it calls into C functions, so the exported C
is generated from the same source the simulator compiles and cannot drift from it.

The subset (anything else raises :class:`UnsupportedError`, naming the line):

* values: floats (C ``FQ_REAL``: ``double``, or ``float`` in the single-precision
  build), ints (C ``int``), bools (C ``int``) and tuples of floats (C arrays);
* arrays: the kernel's arrays (``x``, ``xc``, ``r`` read-only, ``u``, ``dxc``, ``aux``
  written) may be passed on to helpers by name; a helper's array parameter becomes a
  C pointer, ``const FQ_REAL *`` when the helper only reads it, ``FQ_REAL *`` (an
  out-pointer) when it (or a helper it passes the array to) assigns into it; passing
  a read-only array where a helper writes is refused;
* expressions: ``+ - * / **``, ``&`` on ints, comparisons (chained too), ``and``,
  ``or``, ``not``, ``a if c else b``, ``math.*`` functions and constants, ``abs``,
  ``int``, ``float``, array and tuple indexing, calls of helper functions (numba
  dispatchers or plain functions) that return a float or a (nested) tuple of floats;
* statements: a call of a helper that returns nothing (it writes through its
  out-pointers), assignment (also tuple unpacking, chained and augmented), ``if``/
  ``elif``/``else``, ``for i in range(...)``, ``while``, ``break``, ``continue``,
  ``return``, docstrings and ``pass``.

Global names (index constants such as ``G_K1XY`` or ``PHI``, dotted ones such as
``G.k1_xy`` from a namedtuple layout, float constants, helpers, modules, ``math`` under
any alias) are resolved through each function's ``__globals__`` when the translation
runs, exactly as numba freezes them at compile time; the module text is never parsed
for them.

Numerical semantics follow numba's (``error_model="numpy"``, no fastmath): IEEE
division, ``x ** n`` for an integer literal ``n`` unrolled into the same sequence of
multiplications numba emits (so it is bit-identical), ``x ** y`` otherwise as ``pow``,
``math.floor`` as C ``floor`` (numba returns an int64; identical whenever the value
fits one). Every binary operation is fully parenthesised, so C evaluates in Python's
order; C compilers must not contract ``a * b + c`` into a fused multiply-add for the
double build to be bit-identical (``-ffp-contract=off``; x86-64 without ``-march``
never contracts).

The kernel contract (:mod:`fxtquad.control.base`): ``kernel(t, x, xc, r, g, u, dxc,
aux)``. ``g`` (the packed parameters) is baked in: a read at a constant index becomes a
named ``static const``, a read at a run-time index one ``static const`` array.
"""

from __future__ import annotations

import ast
import builtins
import re
import inspect
import math
import textwrap
from dataclasses import dataclass, field

REAL, INT, BOOL = "real", "int", "bool"
#: The type of a helper argument that is the kernel's packed parameter vector itself: the
#: helper reads the baked-in vector (its run-time reads become the static PARAMS array).
PARAMS = "params"
#: The type of a helper argument that is an array of the caller (passed by pointer).
ARRAY = "array"

#: C99 keywords and names from <math.h> a Python local must not take (renamed ``name_``).
_RESERVED = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline int long
register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
_Bool _Complex _Imaginary sqrt sin cos tan asin acos atan atan2 exp log log10 floor ceil fabs pow hypot
fmod copysign sinh cosh tanh isnan isfinite isinf abs main NAN INFINITY
""".split())

#: math.<name> -> (C macro of the private prelude, arity, result type)
MATH_FUNCS = {
    "sqrt": ("FQ_SQRT", 1), "sin": ("FQ_SIN", 1), "cos": ("FQ_COS", 1), "tan": ("FQ_TAN", 1),
    "asin": ("FQ_ASIN", 1), "acos": ("FQ_ACOS", 1), "atan": ("FQ_ATAN", 1), "atan2": ("FQ_ATAN2", 2),
    "exp": ("FQ_EXP", 1), "log": ("FQ_LOG", 1), "log10": ("FQ_LOG10", 1), "floor": ("FQ_FLOOR", 1),
    "ceil": ("FQ_CEIL", 1), "fabs": ("FQ_FABS", 1), "hypot": ("FQ_HYPOT", 2),
    "copysign": ("FQ_COPYSIGN", 2), "sinh": ("FQ_SINH", 1), "cosh": ("FQ_COSH", 1), "tanh": ("FQ_TANH", 1),
}
#: the macros above as (name, double function, float function), for the C prelude
MATH_MACROS = [(macro, name, name + "f") for name, (macro, _) in MATH_FUNCS.items()] + [("FQ_POW", "pow", "powf")]
_MATH_PREDICATES = {"isnan": "isnan", "isfinite": "isfinite", "isinf": "isinf"}


class UnsupportedError(ValueError):
    """The Python source uses something outside the translatable subset (message names the line)."""


def real_literal(v: float) -> str:
    """A C literal for a float, round-tripping exactly in the double build (``FQ_LIT(...)``).

    Infinities (an unlimited motor's force bound) become ``HUGE_VAL`` of ``<math.h>``
    (C99: +inf where IEEE 754 holds, in both builds); NaN is refused.
    """
    v = float(v)
    if math.isinf(v):
        return "((FQ_REAL)HUGE_VAL)" if v > 0 else "(-(FQ_REAL)HUGE_VAL)"
    if not math.isfinite(v):
        raise UnsupportedError(f"non-finite constant {v!r} cannot be baked into C")
    s = repr(abs(v))
    if "e" not in s and "." not in s:
        s += ".0"
    if s.startswith("."):
        s = "0" + s
    lit = f"FQ_LIT({s})"
    return f"(-{lit})" if math.copysign(1.0, v) < 0 else lit


#: ``writable`` of a helper's array parameter: written or not, as its body decides.
_PARAM_ARRAY = "param"


def _cdecl_type(ty: str) -> str:
    return "FQ_REAL" if ty == REAL else "int"


# --- values ------------------------------------------------------------------------------
@dataclass
class Value:
    """A translated expression: a scalar (``c`` is C text) or a tuple of Values.

    ``base`` = (array name, offset) when the tuple's leaves are contiguous in a C array.
    """

    ty: object  # REAL / INT / BOOL or a tuple of types
    c: str | None = None
    items: list | None = None
    base: tuple | None = None

    @property
    def is_tuple(self) -> bool:
        """Whether this is a tuple value."""
        return isinstance(self.ty, tuple)


def _size(ty) -> int:
    return sum(_size(t) for t in ty) if isinstance(ty, tuple) else 1


def _leaves(v: Value) -> list[Value]:
    if not v.is_tuple:
        return [v]
    return [leaf for item in v.items for leaf in _leaves(item)]


def _all_real(ty) -> bool:
    return all(_all_real(t) for t in ty) if isinstance(ty, tuple) else ty == REAL


def _from_array(name: str, ty, offset: int = 0) -> Value:
    """The Value of a tuple type stored flat in C array ``name`` from ``offset``."""
    if not isinstance(ty, tuple):
        return Value(ty, c=f"{name}[{offset}]")
    items = []
    o = offset
    for t in ty:
        items.append(_from_array(name, t, o))
        o += _size(t)
    return Value(ty, items=items, base=(name, offset))


def _arith(a: str, b: str) -> str:
    if BOOL in (a, b):
        raise UnsupportedError("arithmetic on a bool")
    return INT if a == b == INT else REAL


@dataclass
class CFunction:
    """One generated C function: its prototype and body lines."""

    name: str
    proto: str
    body: list[str]
    doc: str = ""

    def text(self) -> str:
        """The C definition."""
        head = f"/* {self.doc} */\n" if self.doc else ""
        return head + self.proto + "\n{\n" + "\n".join(self.body) + "\n}\n"


@dataclass
class Constant:
    """A baked-in parameter: C name, value and a description for the comment."""

    name: str
    value: float
    index: int
    what: str = ""


@dataclass
class Translation:
    """The C translation of one kernel: helper functions (callees first) and constants used."""

    functions: list[CFunction] = field(default_factory=list)
    constants: dict = field(default_factory=dict)  # index -> Constant
    param_array: str | None = None  # name of the whole parameter vector, if read at run-time indices


class _Module:
    def __init__(self, mod):
        self.mod = mod


class _Func:
    def __init__(self, py):
        self.py = py


class _Builtin:
    def __init__(self, name):
        self.name = name


# --- the translator ----------------------------------------------------------------------
class Translator:
    """Translate one kernel and its helpers (see module docstring).

    Parameters
    ----------
    prefix : str
        C identifier prefix of the generated static functions and constants, e.g. ``fxt_ibs``.
    params : (n,) array_like
        The packed parameter vector ``g`` to bake in.
    param_names : callable, optional
        ``param_names(index, identifier) -> (c_name_suffix, description)`` naming the
        constant for ``g[index]`` (``identifier`` is the global name used in the source,
        or None); default: the identifier, or ``P<index>``.
    """

    def __init__(self, prefix: str, params, param_names=None):
        self.prefix = prefix
        self.params = [float(v) for v in params]
        self.param_names = param_names or (lambda i, ident: (ident or f"P{i}", ""))
        self.out = Translation()
        self._done: dict = {}  # (py function, arg types) -> (C name, return type)
        self._names: set = set()

    # public ----------------------------------------------------------------------------
    def kernel(self, py_func, c_name: str, nc: int) -> CFunction:
        """Translate the kernel ``py_func`` into ``void c_name(t, x, xc, r, u, dxc, aux)``."""
        sig = inspect.signature(py_func)
        names = list(sig.parameters)
        if len(names) != 8:
            raise UnsupportedError(f"{py_func.__name__}: a kernel takes (t, x, xc, r, g, u, dxc, aux)")
        t, x, xc, r, g, u, dxc, aux = names
        xc_decl = f"const FQ_REAL xc[{nc}]" if nc > 0 else "const FQ_REAL *xc"
        dxc_decl = f"FQ_REAL dxc[{nc}]" if nc > 0 else "FQ_REAL *dxc"
        arrays = {x: ("x", 12, False), xc: ("xc", nc, False), r: ("r", 18, False),
                  u: ("u", 4, True), dxc: ("dxc", nc, True), aux: ("aux", 2, True)}
        fn = _FunctionTranslator(self, py_func, scalars={t: (REAL, "t")}, arrays=arrays, params_name=g)
        fn.run()
        if fn.ret_ty is not None:
            raise UnsupportedError(f"{py_func.__name__}: a kernel returns nothing")
        proto = (f"void {c_name}(FQ_REAL t, const FQ_REAL x[12], {xc_decl}, const FQ_REAL r[18], "
                 f"FQ_REAL u[4], {dxc_decl}, FQ_REAL aux[2])")
        cnames = {t: "t", x: "x", xc: "xc", r: "r", u: "u", dxc: "dxc", aux: "aux"}
        return CFunction(c_name, proto, fn.body_lines(unused=[c for p, c in cnames.items() if p not in fn.loaded]))

    # helpers -----------------------------------------------------------------------------
    def constant(self, index: int, ident: str | None) -> str:
        if not 0 <= index < len(self.params):
            raise UnsupportedError(f"parameter index {index} outside the {len(self.params)} packed parameters")
        if index not in self.out.constants:
            suffix, what = self.param_names(index, ident)
            name = f"{self.prefix.upper()}_{suffix}"
            while name in {c.name for c in self.out.constants.values()}:
                name += "_"
            self.out.constants[index] = Constant(name, self.params[index], index, what)
        return self.out.constants[index].name

    def helper(self, py, arg_types: tuple, line: str):
        """C name, return type and written array arguments of helper ``py`` for ``arg_types``.

        Translated once per ``arg_types``; the third item is the set of the positions of
        the :data:`ARRAY` arguments the helper assigns into (its out-pointers).
        """
        key = (py, arg_types)
        if key in self._done:
            if self._done[key] is None:
                raise UnsupportedError(f"{line}: {py.__name__} calls itself (recursion is not translatable)")
            return self._done[key]
        base = f"{self.prefix}_{py.__name__.lstrip('_')}"
        name = base
        k = 2
        while name in self._names:
            name = f"{base}_{k}"
            k += 1
        self._names.add(name)
        self._done[key] = None  # recursion guard (a recursive helper fails: no entry to read)
        params = list(inspect.signature(py).parameters)
        scalars, arrays, decls = {}, {}, []
        params_name = None
        for p, ty in zip(params, arg_types):
            cp = _cname(p)
            if ty == PARAMS:
                params_name = p
                decls.append(None)
                continue
            if ty == ARRAY:  # a caller's array: const unless the body writes into it (decided below)
                arrays[p] = (cp, None, _PARAM_ARRAY, None)
                decls.append(None)
            elif isinstance(ty, tuple):
                if not _all_real(ty):
                    raise UnsupportedError(f"{line}: tuple argument {p!r} of {py.__name__} is not all floats")
                arrays[p] = (cp, _size(ty), False, ty)
                decls.append(f"const FQ_REAL {cp}[{_size(ty)}]")
            else:
                scalars[p] = (ty, cp)
                decls.append(f"{_cdecl_type(ty)} {cp}")
        fn = _FunctionTranslator(self, py, scalars=scalars, arrays=arrays, params_name=params_name)
        fn.run()
        written = frozenset(k for k, (p, ty) in enumerate(zip(params, arg_types))
                            if ty == ARRAY and p in fn.written)
        for k, (p, ty) in enumerate(zip(params, arg_types)):
            if ty == ARRAY:
                decls[k] = f"FQ_REAL *{_cname(p)}" if k in written else f"const FQ_REAL *{_cname(p)}"
        decls = [d for d in decls if d is not None]
        ret = fn.ret_ty
        if ret is None:
            cret = "void"
        elif isinstance(ret, tuple):
            cret = "void"
            decls.append(f"FQ_REAL out_[{_size(ret)}]")
        else:
            cret = _cdecl_type(ret)
        proto = f"static inline {cret} {name}({', '.join(decls) or 'void'})"
        doc = (inspect.getdoc(py) or "").splitlines()
        body = fn.body_lines(unused=[_cname(p) for p in params if p not in fn.loaded and p != params_name])
        self.out.functions.append(CFunction(name, proto, body, doc=f"{py.__module__}.{py.__name__}"
                                            + (f": {doc[0]}" if doc else "")))
        self._done[key] = (name, ret, written)
        return name, ret, written


def _cname(name: str, taken=()) -> str:
    """A Python local's C name: renamed (``name_``) if it is a C keyword or <math.h> name,
    or could clash with a generated name (``out_``, ``tmpN_``, ``FQ_*``) or a kernel parameter."""
    clash = (name in _RESERVED or name in taken or name.startswith("FQ_") or name == "out_"
             or re.fullmatch(r"tmp\d+_", name) is not None)
    return _cname(name + "_", taken) if clash else name


class _FunctionTranslator:
    def __init__(self, tr: Translator, py, scalars: dict, arrays: dict, params_name):
        self.tr = tr
        self.py = py
        self.glob = py.__globals__
        src = textwrap.dedent(inspect.getsource(py))
        self.first_line = py.__code__.co_firstlineno
        tree = ast.parse(src)
        self.fdef = tree.body[0]
        if not isinstance(self.fdef, ast.FunctionDef):
            raise UnsupportedError(f"{py.__name__}: not a plain function")
        self.file = inspect.getsourcefile(py)
        self.loaded = {n.id for n in ast.walk(self.fdef) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
        self.scalars = dict(scalars)  # python name -> (type, C name)
        self.arrays = {}  # python name -> (C name, size, writable, tuple type or None)
        for k, v in arrays.items():
            self.arrays[k] = v if len(v) == 4 else (*v, None)
        self.params_name = params_name
        #: C names of the parameters, which a local must not take
        self.taken = {c for _, c in self.scalars.values()} | {v[0] for v in self.arrays.values()}
        self.locals: dict = {}  # C name -> type (declared at the top)
        self.lines: list[str] = []
        self.ret_ty = None
        #: names of the array parameters assigned into, here or by a helper they are passed to
        self.written: set = set()
        self._returns = False
        self._tmp = 0
        self._indent = 1
        self.loop_vars: list[str] = []

    # infrastructure ------------------------------------------------------------------------
    def where(self, node) -> str:
        return f"{self.file}:{self.first_line + getattr(node, 'lineno', 1) - 1} ({self.py.__name__})"

    def fail(self, node, msg):
        raise UnsupportedError(f"{self.where(node)}: {msg}")

    def emit(self, line: str):
        self.lines.append("    " * self._indent + line)

    def tmp(self, ty) -> str:
        self._tmp += 1
        name = f"tmp{self._tmp}_"
        self.locals[name] = ty
        return name

    def body_lines(self, unused) -> list[str]:
        decls = []
        for name, ty in self.locals.items():
            if isinstance(ty, tuple):
                decls.append(f"    FQ_REAL {name}[{_size(ty)}] = {{0}};")
            elif ty == REAL:
                decls.append(f"    FQ_REAL {name} = FQ_LIT(0.0);")
            else:
                decls.append(f"    int {name} = 0;")
        voids = [f"    (void){c};" for c in unused]
        return decls + voids + self.lines

    def run(self):
        body = self.fdef.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]  # docstring
        for st in body:
            self.stmt(st)

    # names ---------------------------------------------------------------------------------
    def lookup(self, node: ast.Name):
        n = node.id
        if n in self.scalars:
            ty, c = self.scalars[n]
            return Value(ty, c=c)
        if n in self.arrays:
            c, size, _, tty = self.arrays[n]
            if tty is not None:
                return _from_array(c, tty)
            return ("array", n)
        if n == self.params_name:
            return ("params", n)
        if n in self.glob:
            obj = self.glob[n]
        elif hasattr(builtins, n):
            return _Builtin(n)
        else:
            self.fail(node, f"name {n!r} is neither local nor global")
        return self.global_value(node, obj)

    def global_value(self, node, obj):
        if obj is math:
            return _Module(math)
        if isinstance(obj, bool):
            return Value(BOOL, c="1" if obj else "0")
        if isinstance(obj, int):
            return Value(INT, c=str(obj))
        if isinstance(obj, float):
            return Value(REAL, c=real_literal(obj))
        py = getattr(obj, "py_func", None)
        if py is not None:
            return _Func(py)
        if inspect.isfunction(obj):
            return _Func(obj)
        self.fail(node, f"global {getattr(node, 'id', '?')!r} of type {type(obj).__name__} is not translatable")

    # expressions ---------------------------------------------------------------------------
    def expr(self, node) -> Value:
        v = self.expr_any(node)
        if not isinstance(v, Value):
            self.fail(node, "expected a value")
        return v

    def scalar(self, node, *types) -> Value:
        v = self.expr(node)
        if v.is_tuple or (types and v.ty not in types):
            self.fail(node, f"expected {' or '.join(types) or 'a scalar'}, got {v.ty}")
        return v

    def expr_any(self, node):
        m = getattr(self, "e_" + type(node).__name__, None)
        if m is None:
            self.fail(node, f"unsupported expression {type(node).__name__}")
        return m(node)

    def e_Constant(self, node):
        v = node.value
        if isinstance(v, bool):
            return Value(BOOL, c="1" if v else "0")
        if isinstance(v, int):
            return Value(INT, c=str(v))
        if isinstance(v, float):
            return Value(REAL, c=real_literal(v))
        self.fail(node, f"unsupported constant {v!r}")

    def e_Name(self, node):
        return self.lookup(node)

    def global_object(self, node):
        """The Python object a global name or dotted global name (``G.k1_xy``) denotes, else None."""
        if isinstance(node, ast.Name):
            n = node.id
            if n in self.scalars or n in self.arrays or n == self.params_name or n not in self.glob:
                return None
            return self.glob[n]
        if isinstance(node, ast.Attribute):
            base = self.global_object(node.value)
            if base is None or base is math:
                return None
            if not hasattr(base, node.attr):
                self.fail(node, f"{_dotted(node.value)} has no attribute {node.attr!r}")
            return getattr(base, node.attr)
        return None

    def e_Attribute(self, node):
        obj = self.global_object(node)
        if obj is not None:  # a constant or helper reached through a global (a layout, a module)
            return self.global_value(node, obj)
        base = self.expr_any(node.value)
        if isinstance(base, _Module):
            attr = node.attr
            if attr in MATH_FUNCS or attr in _MATH_PREDICATES:
                return ("math", attr)
            val = getattr(math, attr, None)
            if isinstance(val, float):
                return Value(REAL, c=real_literal(val))
            self.fail(node, f"math.{attr} is not translatable")
        self.fail(node, "attribute access is only supported on globals (constants, layouts, modules)")

    def e_Tuple(self, node):
        items = [self.expr(e) for e in node.elts]
        return Value(tuple(i.ty for i in items), items=items)

    def e_BinOp(self, node):
        a = self.scalar(node.left)
        op = type(node.op)
        if op is ast.Pow:
            return self.power(node, a)
        b = self.scalar(node.right)
        if op in (ast.Add, ast.Sub, ast.Mult):
            sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*"}[op]
            return Value(_arith(a.ty, b.ty), c=f"({a.c} {sym} {b.c})")
        if op is ast.Div:
            _arith(a.ty, b.ty)
            left = f"(FQ_REAL){a.c}" if a.ty == INT and b.ty == INT else a.c
            return Value(REAL, c=f"({left} / {b.c})")
        if op in (ast.BitAnd, ast.BitOr, ast.BitXor):
            if a.ty != INT or b.ty != INT:
                self.fail(node, "bitwise operators need ints")
            sym = {ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^"}[op]
            return Value(INT, c=f"({a.c} {sym} {b.c})")
        self.fail(node, f"unsupported operator {op.__name__} (Python's // and % differ from C's)")

    def power(self, node, a: Value):
        e = node.right
        neg = False
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub):
            neg, e = True, e.operand
        if isinstance(e, ast.Constant) and isinstance(e.value, int) and not isinstance(e.value, bool):
            n = e.value
            if a.ty == BOOL or n > 64:
                self.fail(node, "integer power of a bool or above 64")
            # numba's static_power_impl: res = 1; while n: if n & 1: res *= val; n >>= 1; val *= val
            base = self.tmp(a.ty)
            self.emit(f"{base} = {a.c};")
            res, val = ("FQ_LIT(1.0)" if a.ty == REAL else "1"), base
            while n:
                if n & 1:
                    res = f"({res} * {val})"
                n >>= 1
                if n:
                    val = f"({val} * {val})"
            if neg:
                if a.ty != REAL:
                    self.fail(node, "negative integer power of an int")
                res = f"(FQ_LIT(1.0) / {res})"
            return Value(a.ty, c=res)
        if neg:
            e = node.right
        b = self.scalar(e, REAL, INT)
        if a.ty == INT and b.ty == INT:
            self.fail(node, "int ** non-literal int is not translatable")
        return Value(REAL, c=f"FQ_POW({a.c}, {b.c})")

    def e_UnaryOp(self, node):
        a = self.scalar(node.operand)
        if isinstance(node.op, ast.USub):
            if a.ty == BOOL:
                self.fail(node, "negating a bool")
            return Value(a.ty, c=f"(-{a.c})")
        if isinstance(node.op, ast.UAdd):
            return a
        if isinstance(node.op, ast.Not):
            if a.ty != BOOL:
                self.fail(node, "'not' needs a bool")
            return Value(BOOL, c=f"(!{a.c})")
        self.fail(node, "unsupported unary operator")

    def e_BoolOp(self, node):
        vals = [self.scalar(v) for v in node.values]
        if any(v.ty != BOOL for v in vals):
            self.fail(node, "'and'/'or' are only translatable on bools (Python returns an operand)")
        sym = " && " if isinstance(node.op, ast.And) else " || "
        return Value(BOOL, c="(" + sym.join(v.c for v in vals) + ")")

    def e_Compare(self, node):
        ops = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
        left = self.scalar(node.left)
        parts = []
        for op, comp in zip(node.ops, node.comparators):
            if type(op) not in ops:
                self.fail(node, f"unsupported comparison {type(op).__name__}")
            right = self.scalar(comp)
            if BOOL in (left.ty, right.ty) and left.ty != right.ty:
                self.fail(node, "comparing a bool with a number")
            parts.append(f"({left.c} {ops[type(op)]} {right.c})")
            left = right
        return Value(BOOL, c=parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")")

    def e_IfExp(self, node):
        c = self.scalar(node.test, BOOL)
        a = self.expr(node.body)
        b = self.expr(node.orelse)
        if a.is_tuple or b.is_tuple:
            self.fail(node, "conditional expressions of tuples are not translatable")
        if a.ty != b.ty:
            if BOOL in (a.ty, b.ty):
                self.fail(node, "conditional expression mixes a bool and a number")
            return Value(REAL, c=f"({c.c} ? (FQ_REAL){a.c} : (FQ_REAL){b.c})")
        return Value(a.ty, c=f"({c.c} ? {a.c} : {b.c})")

    def e_Subscript(self, node):
        base = self.expr_any(node.value)
        idx_node = node.slice
        if isinstance(base, tuple) and base[0] == "params":
            try:
                idx = self.const_int(idx_node)
            except UnsupportedError:  # a run-time index: read the whole baked-in vector
                i = self.scalar(idx_node, INT)
                self.tr.out.param_array = f"{self.tr.prefix.upper()}_PARAMS"
                return Value(REAL, c=f"{self.tr.out.param_array}[{i.c}]")
            ident = _dotted(idx_node)
            return Value(REAL, c=self.tr.constant(idx, ident and ident.replace(".", "_").upper()))
        if isinstance(base, tuple) and base[0] == "array":
            c, size, _, _ = self.arrays[base[1]]
            i = self.scalar(idx_node, INT)
            # no bounds check: a constant index beyond xc may sit in a branch that the
            # baked-in parameters make dead (fxt-bs reads xc[5] only if integral)
            name = _dotted(idx_node)
            if name and isinstance(self.global_object(idx_node), int):
                return Value(REAL, c=f"{c}[{i.c} /* {name} */]")  # keep the source's name
            return Value(REAL, c=f"{c}[{i.c}]")
        if isinstance(base, Value) and base.is_tuple:
            try:
                k = self.const_int(idx_node)
            except UnsupportedError:
                k = None
            if k is not None:
                if not -len(base.items) <= k < len(base.items):
                    self.fail(node, "tuple index out of range")
                return base.items[k]
            # dynamic index: the tuple must be a flat float array
            if not all(t == REAL for t in base.ty):
                self.fail(node, "dynamic index into a tuple that is not flat floats")
            arr, off = self.materialise(base)
            i = self.scalar(idx_node, INT)
            return Value(REAL, c=f"{arr}[{off} + {i.c}]" if off else f"{arr}[{i.c}]")
        self.fail(node, "unsupported subscript")

    def const_int(self, node) -> int:
        """Evaluate a compile-time integer expression (literals, global ints, + - *)."""
        if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
            return node.value
        if isinstance(node, (ast.Name, ast.Attribute)):
            v = self.global_object(node)
            if isinstance(v, int) and not isinstance(v, bool):
                return v
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -self.const_int(node.operand)
        if isinstance(node, ast.BinOp) and type(node.op) in (ast.Add, ast.Sub, ast.Mult):
            a, b = self.const_int(node.left), self.const_int(node.right)
            return {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b}[type(node.op)]
        raise UnsupportedError(f"{self.where(node)}: not a compile-time integer")

    def materialise(self, v: Value):
        """(array, offset) holding the leaves of tuple ``v`` (copies into a temporary if needed)."""
        if v.base is not None:
            return v.base
        name = self.tmp(v.ty)
        for k, leaf in enumerate(_leaves(v)):
            self.emit(f"{name}[{k}] = {leaf.c};")
        return name, 0

    def e_Call(self, node):
        f = self.expr_any(node.func)
        if isinstance(f, tuple) and f[0] == "math":
            return self.math_call(node, f[1])
        if isinstance(f, _Builtin):
            return self.builtin_call(node, f.name)
        if isinstance(f, _Func):
            return self.helper_call(node, f.py)
        self.fail(node, "unsupported call")

    def math_call(self, node, name):
        if node.keywords:
            self.fail(node, "keyword arguments to math functions")
        args = [self.scalar(a, REAL, INT) for a in node.args]
        if name in _MATH_PREDICATES:
            return Value(BOOL, c=f"({_MATH_PREDICATES[name]}({args[0].c}) != 0)")
        macro, arity = MATH_FUNCS[name]
        if len(args) != arity:
            self.fail(node, f"math.{name} takes {arity} argument(s)")
        return Value(REAL, c=f"{macro}({', '.join(a.c for a in args)})")

    def builtin_call(self, node, name):
        if name in ("min", "max") and not node.keywords and len(node.args) >= 2:
            # numba's order: acc = first; acc = v if v > acc (max) / v < acc (min), so NaN and
            # signed zeros come out as numba gives them (max(nan, 1) = nan, max(1, nan) = 1)
            vals = [self.scalar(a) for a in node.args]
            ty = REAL if any(v.ty == REAL for v in vals) else vals[0].ty
            acc = self.tmp(ty)
            self.emit(f"{acc} = {vals[0].c};")
            op = ">" if name == "max" else "<"
            for v in vals[1:]:
                t = self.tmp(ty)
                self.emit(f"{t} = {v.c};")
                self.emit(f"if ({t} {op} {acc}) {acc} = {t};")
            return Value(ty, c=acc)
        if node.keywords or len(node.args) != 1:
            self.fail(node, f"{name}() with other than one positional argument")
        a = self.scalar(node.args[0])
        if name == "abs":
            if a.ty == REAL:
                return Value(REAL, c=f"FQ_FABS({a.c})")
            if a.ty == INT:
                t = self.tmp(INT)
                self.emit(f"{t} = {a.c};")
                return Value(INT, c=f"({t} < 0 ? -{t} : {t})")
        if name == "int" and a.ty in (REAL, INT):
            return Value(INT, c=f"((int){a.c})")
        if name == "float" and a.ty in (REAL, INT):
            return Value(REAL, c=f"((FQ_REAL){a.c})")
        self.fail(node, f"builtin {name}() is not translatable here")

    def argument(self, node):
        """A helper argument: the kernel's ``g`` (:data:`PARAMS`), an array name (``(ARRAY, name)``) or a Value."""
        if isinstance(node, ast.Name) and self.params_name is not None and node.id == self.params_name:
            return PARAMS  # the kernel's g, passed on: the helper reads the baked-in vector
        if isinstance(node, ast.Name) and node.id in self.arrays and self.arrays[node.id][3] is None:
            return (ARRAY, node.id)  # an array of this function, passed by pointer
        return self.expr(node)

    def helper_call(self, node, py, statement: bool = False):
        params = list(inspect.signature(py).parameters.values())
        args: list = [None] * len(params)
        if len(node.args) > len(params):
            self.fail(node, f"too many arguments to {py.__name__}")
        for k, a in enumerate(node.args):
            args[k] = self.argument(a)
        names = [p.name for p in params]
        for kw in node.keywords:
            if kw.arg not in names:
                self.fail(node, f"{py.__name__} has no parameter {kw.arg!r}")
            args[names.index(kw.arg)] = self.argument(kw.value)
        for k, p in enumerate(params):
            if args[k] is None:
                if p.default is inspect.Parameter.empty:
                    self.fail(node, f"missing argument {p.name!r} to {py.__name__}")
                args[k] = self.e_Constant(ast.Constant(p.default))
        types = tuple(a if a is PARAMS else ARRAY if isinstance(a, tuple) else a.ty for a in args)
        cname, ret, written = self.tr.helper(py, types, self.where(node))
        cargs = []
        for k, a in enumerate(args):
            if a is PARAMS:
                continue
            if isinstance(a, tuple):  # (ARRAY, name)
                c, _, writable, _ = self.arrays[a[1]]
                if k in written:
                    if not writable:
                        self.fail(node, f"{py.__name__} assigns into its argument {names[k]!r}, "
                                        f"but {a[1]!r} is read-only here")
                    self.mark_written(a[1])
                cargs.append(c)
            elif a.is_tuple:
                arr, off = self.materialise(a)
                cargs.append(f"{arr} + {off}" if off else arr)
            else:
                cargs.append(a.c)
        if statement:
            if ret is not None:
                self.fail(node, f"{py.__name__} returns a value: a call as a statement would discard it")
            if not written:
                self.fail(node, f"{py.__name__} returns nothing and writes no array: the call has no effect")
            self.emit(f"{cname}({', '.join(cargs)});")
            return None
        if isinstance(ret, tuple):
            out = self.tmp(ret)
            self.emit(f"{cname}({', '.join(cargs + [out])});")
            return _from_array(out, ret)
        if ret is None:
            self.fail(node, f"{py.__name__} returns nothing: call it as a statement (it writes its out-pointers)")
        # scalar helpers are called in place; keep the call out of repeated expansion
        t = self.tmp(ret)
        self.emit(f"{t} = {cname}({', '.join(cargs)});")
        return Value(ret, c=t)

    # statements ----------------------------------------------------------------------------
    def stmt(self, node):
        m = getattr(self, "s_" + type(node).__name__, None)
        if m is None:
            self.fail(node, f"unsupported statement {type(node).__name__}")
        m(node)

    def block(self, stmts):
        self._indent += 1
        for st in stmts:
            self.stmt(st)
        self._indent -= 1

    def s_Expr(self, node):
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return  # a string statement (comment)
        if isinstance(node.value, ast.Call):
            f = self.expr_any(node.value.func)
            if isinstance(f, _Func):  # a helper that writes through its out-pointers
                self.helper_call(node.value, f.py, statement=True)
                return
        self.fail(node, "expression statements have no effect in a pure kernel")

    def s_Pass(self, node):
        pass

    def s_Break(self, node):
        self.emit("break;")

    def s_Continue(self, node):
        self.emit("continue;")

    def s_Return(self, node):
        if node.value is None:
            if self.ret_ty is not None and self._returns:
                self.fail(node, "mixes 'return' and 'return value'")
            self.emit("return;")
            return
        v = self.expr(node.value)
        if self.ret_ty is None and not self._returns:
            self.ret_ty = v.ty
        elif self.ret_ty != v.ty:
            if {self.ret_ty, v.ty} == {REAL, INT}:
                self.fail(node, "returns both an int and a float (write 0.0, not 0)")
            self.fail(node, f"returns different types ({self.ret_ty} and {v.ty})")
        self._returns = True
        if v.is_tuple:
            if not _all_real(v.ty):
                self.fail(node, "returned tuples must hold floats only")
            for k, leaf in enumerate(_leaves(v)):
                self.emit(f"out_[{k}] = {leaf.c};")
            self.emit("return;")
        else:
            self.emit(f"return {v.c};")

    def s_If(self, node):
        c = self.scalar(node.test, BOOL)
        self.emit(f"if ({c.c}) {{")
        self.block(node.body)
        if node.orelse:
            self.emit("} else {")
            self.block(node.orelse)
        self.emit("}")

    def s_While(self, node):
        if node.orelse:
            self.fail(node, "while/else")
        mark = len(self.lines)
        c = self.scalar(node.test, BOOL)
        if len(self.lines) != mark:
            self.fail(node, "a while condition must not call tuple helpers")
        self.emit(f"while ({c.c}) {{")
        self.block(node.body)
        self.emit("}")

    def s_For(self, node):
        if node.orelse:
            self.fail(node, "for/else")
        it = node.iter
        if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name) and it.func.id == "range"
                and not it.keywords and 1 <= len(it.args) <= 3):
            self.fail(node, "only 'for i in range(...)' loops are translatable")
        if not isinstance(node.target, ast.Name):
            self.fail(node, "loop target must be a name")
        var = node.target.id
        for sub in ast.walk(ast.Module(body=node.body, type_ignores=[])):
            if isinstance(sub, ast.Name) and sub.id == var and isinstance(sub.ctx, ast.Store):
                self.fail(node, f"loop variable {var!r} is assigned inside the loop")
        bounds = [self.scalar(a, INT) for a in it.args]
        start, stop, step = ("0", bounds[0].c, 1) if len(bounds) == 1 else (bounds[0].c, bounds[1].c, 1)
        if len(bounds) == 3:
            step = self.const_int(it.args[2])
            if step == 0:
                self.fail(node, "range step 0")
        cv = self.assign_target_name(node.target, INT)
        stop_t = self.tmp(INT)
        self.emit(f"{stop_t} = {stop};")
        cmp = "<" if step > 0 else ">"
        self.emit(f"for ({cv} = {start}; {cv} {cmp} {stop_t}; {cv} += {step}) {{")
        self.block(node.body)
        self.emit("}")

    def assign_target_name(self, target: ast.Name, ty) -> str:
        n = target.id
        if n in self.arrays or n == self.params_name:
            self.fail(target, f"cannot rebind the array {n!r}")
        if n in self.scalars:
            old, c = self.scalars[n]
            if old != ty:
                self.fail(target, f"{n!r} changes type ({old} -> {ty})")
            return c
        c = _cname(n, self.taken)
        if c in self.locals and self.locals[c] != ty:
            self.fail(target, f"{n!r} changes type")
        self.locals[c] = ty
        self.scalars[n] = (ty, c)
        return c

    def assign(self, target, v: Value):
        if isinstance(target, ast.Name):
            if target.id == "_" or target.id not in self.loaded:
                return  # discarded, or never read: the kernel is pure, so nothing to compute
            if v.is_tuple:
                if not _all_real(v.ty):
                    self.fail(target, "tuple variables must hold floats only")
                n = target.id
                if n in self.scalars or n in self.arrays and self.arrays[n][3] != v.ty:
                    self.fail(target, f"{n!r} changes type")
                c = _cname(n, self.taken)
                self.locals[c] = v.ty
                self.arrays[n] = (c, _size(v.ty), True, v.ty)
                for k, leaf in enumerate(_leaves(v)):
                    if leaf.c != f"{c}[{k}]":
                        self.emit(f"{c}[{k}] = {leaf.c};")
                return
            ty = v.ty
            if target.id in self.scalars and self.scalars[target.id][0] == REAL and ty == INT:
                ty, v = REAL, Value(REAL, c=f"(FQ_REAL){v.c}")
            c = self.assign_target_name(target, ty)
            self.emit(f"{c} = {v.c};")
        elif isinstance(target, (ast.Tuple, ast.List)):
            if not v.is_tuple or len(v.items) != len(target.elts):
                self.fail(target, "unpacking needs a tuple of the same length")
            for t, item in zip(target.elts, v.items):
                self.assign(t, item)
        elif isinstance(target, ast.Subscript):
            base = self.expr_any(target.value)
            if not (isinstance(base, tuple) and base[0] == "array" and self.arrays[base[1]][2]
                    and self.arrays[base[1]][3] is None):
                self.fail(target, "only the output arrays (u, dxc, aux, or a helper's array "
                                  "parameter) can be assigned into")
            self.mark_written(base[1])
            c, size, _, _ = self.arrays[base[1]]
            i = self.scalar(target.slice, INT)
            val = self.scalar_of(target, v)
            self.emit(f"{c}[{i.c}] = {val};")
        else:
            self.fail(target, "unsupported assignment target")

    def mark_written(self, name: str):
        """Record that the array ``name`` is assigned into (an out-pointer if it is a parameter)."""
        if self.arrays[name][2] == _PARAM_ARRAY:
            self.written.add(name)

    def scalar_of(self, node, v: Value) -> str:
        if v.is_tuple or v.ty == BOOL:
            self.fail(node, "array elements are floats")
        return v.c

    def snapshot(self, v: Value) -> Value:
        """Copy the scalar leaves of ``v`` into temporaries (for parallel assignment)."""
        if not v.is_tuple:
            t = self.tmp(v.ty)
            self.emit(f"{t} = {v.c};")
            return Value(v.ty, c=t)
        return Value(v.ty, items=[self.snapshot(i) for i in v.items])

    def s_Assign(self, node):
        v = self.expr(node.value)
        stored = {n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        read = {n.id for n in ast.walk(node.value) if isinstance(n, ast.Name)}
        parallel = any(isinstance(t, (ast.Tuple, ast.List)) for t in node.targets) and stored & read
        if parallel or len(node.targets) > 1 and not isinstance(node.value, ast.Constant):
            v = self.snapshot(v)
        for t in node.targets:
            self.assign(t, v)

    def s_AnnAssign(self, node):
        if node.value is None:
            self.fail(node, "annotation without a value")
        self.assign(node.target, self.expr(node.value))

    def s_AugAssign(self, node):
        load = ast.copy_location(_as_load(node.target), node.target)
        value = ast.copy_location(ast.BinOp(left=load, op=node.op, right=node.value), node)
        self.assign(node.target, self.expr(value))


def _dotted(node) -> str | None:
    """``a.b.c`` for a Name/Attribute chain, else None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return base and f"{base}.{node.attr}"
    return None


def _as_load(target):
    if isinstance(target, ast.Name):
        return ast.Name(id=target.id, ctx=ast.Load())
    if isinstance(target, ast.Subscript):
        return ast.Subscript(value=target.value, slice=target.slice, ctx=ast.Load())
    raise UnsupportedError("unsupported augmented assignment target")
