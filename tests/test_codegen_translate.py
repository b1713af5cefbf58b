"""The Python -> C translator itself (fxtquad.codegen.translate), against numba as the truth.

Small kernels written here exercise every construct of the subset; each is translated,
compiled with the strict flags and called through ctypes, and its outputs must equal
the same function compiled by numba (the simulator's semantics), bit for bit: both are
IEEE doubles through the same libm, the translator keeps Python's evaluation order and
unrolls ``x ** n`` as numba does (CPython's own ``x ** 4`` calls ``pow`` and can differ
in the last bit, so the interpreter is not the reference for that).
"""

from __future__ import annotations

import math
import os
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

from numba import njit

from fxtquad._jit import jit_helper, sincos
from fxtquad.codegen.emit import generate
from fxtquad.codegen.translate import Translator, UnsupportedError, real_literal
from fxtquad.control.base import KernelController
from fxtquad.plant.vehicle import PAPER

HAVE_CC = any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "gcc", "clang"))
needs_cc = pytest.mark.skipif(not HAVE_CC and not os.environ.get("FXTQUAD_REQUIRE_CC"),
                              reason="no C compiler (CI sets FXTQUAD_REQUIRE_CC and installs gcc)")

OFFSET = 2          # a global int index constant
HALF = 0.5          # a global float constant


@jit_helper
def _pair(a, b):
    """A tuple-returning helper with an early return."""
    if a > b:
        return b, a
    return a, b


@jit_helper
def _nested(a):
    """A helper returning a nested tuple."""
    s, c = sincos(a)
    return (s, c, s * c), (a, -a)


@jit_helper
def _poly(x, k=3.0, flag=True):
    """A scalar helper with defaults and a bool parameter."""
    if flag and not x < 0.0:
        return k * x ** 3
    return x ** 4 - (1.0 + x * x) ** -2


@jit_helper
def _sum3(v):
    """A tuple parameter."""
    return v[0] + v[1] + v[2]


def toy_kernel(t, x, xc, r, g, u, dxc, aux):
    """Every construct of the subset once."""
    a = x[0]
    b = x[1]
    a, b = b, a                        # parallel assignment must swap
    lo, hi = _pair(a, b)
    (s, c, sc), (p, m) = _nested(x[OFFSET])
    e = f = 0.25 * a                   # chained assignment
    e *= 3.0                           # augmented
    f -= b
    q = int(math.floor(x[3] * 2.0)) & 3
    acc = 0.0
    vals = (a, b, s, c, hi)
    for i in range(5):
        if i == q:
            continue
        acc += vals[i] * g[i]
    for j in range(4, 0, -2):
        acc += j * HALF
    n = 0
    while True:
        n = n + 1
        if n >= 3:
            break
    w = 1.0 if (a > 0.0 and not b > 0.0) or 0.0 < c < 0.5 else -1.0
    u[0] = lo + sc + p * m
    u[1] = e + f + acc + n / 2
    u[2] = _poly(a) + _poly(b, flag=False) + _poly(c, 2.0) + abs(x[4]) ** 0.5 + math.atan2(a, b)
    u[3] = w + math.sqrt(abs(t)) + _sum3((a, b, c)) + q + math.pi + g[OFFSET + 3]
    aux[0] = math.tan(x[5]) + math.asin(max_one(x[6]))
    aux[1] = float(q) + math.exp(-a * a) + math.log(1.0 + b * b) + math.hypot(a, b) + math.ceil(a * 0.7)
    dxc[0] = xc[0] * r[0]
    dxc[1] = xc[1] - r[17]


@jit_helper
def max_one(v):
    """Clip to [-1, 1] with a conditional expression."""
    return -1.0 if v < -1.0 else (1.0 if v > 1.0 else v)


def sincos_kernel(t, x, xc, r, g, u, dxc, aux):
    """The fused sine/cosine of the plant and the attitude laws, on one argument."""
    s, c = sincos(x[0])
    u[0] = s
    u[1] = c
    u[2] = x[0]
    u[3] = 0.0
    aux[0] = s * s + c * c
    aux[1] = 0.0


@jit_helper
def _weighted(v, o, g):
    """A read-only array parameter (the kernel's x or xc) with an offset, and g passed on."""
    return v[o] * g[0] + v[o + 1] * g[1]


@jit_helper
def _fill(src, o, out, k, scale):
    """An out-pointer: writes out[k], out[k + 1] from a read-only array."""
    out[k] = src[o] * scale
    out[k + 1] = src[o + 1] - scale
    return


@jit_helper
def _law(x, xc, r, g, bias, u, dxc, aux):
    """A law as a helper: reads x, xc, r and g, writes u, dxc, aux, and passes them on."""
    a = _weighted(x, 0, g) + bias
    u[0] = a
    u[1] = a * a
    _fill(x, 2, u, 2, g[2])
    _fill(xc, 0, dxc, 0, r[0])
    for i in range(2):
        aux[i] = x[i] - bias


def array_kernel(t, x, xc, r, g, u, dxc, aux):
    """A kernel that is its law helper plus a correction: the shape of the ``-do`` kernels."""
    _law(x, xc, r, g, 0.0, u, dxc, aux)
    u[3] = u[3] + _weighted(xc, 0, g)
    if t > 0.0:
        _fill(r, 1, aux, 0, t)


class _Toy(KernelController):
    name = "toy"
    state_names = ("a", "b")

    def __init__(self, fn, nc=2):
        self.kernel = SimpleNamespace(py_func=fn)
        self.state_names = self.state_names[:nc]

    def params(self, vehicle):
        return np.array([1.5, -2.0, 0.25, 3.0, 0.125, 7.0])


def _numba(fn, t, x, xc, r, g):
    u, dxc, aux = np.zeros(4), np.zeros(len(xc)), np.zeros(2)
    fn(t, x, xc, r, g, u, dxc, aux)
    return u, dxc, aux


def _cases(n, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 1, (n, 12)) * rng.choice([1e-300, 1e-6, 1.0, 10.0], size=(n, 1))
    x[:, 6] = rng.uniform(-1.5, 1.5, n)
    x[:, 0] = rng.uniform(-2e5, 2e5, n) * rng.choice([1e-6, 1e-3, 1.0], size=n)  # every sincos branch
    r = rng.normal(0, 1, (n, 18))
    xc = rng.normal(0, 1, (n, 2))
    t = rng.uniform(-5, 5, n)
    return t, x, xc, r


@needs_cc
@pytest.mark.parametrize("fn", [toy_kernel, sincos_kernel, array_kernel], ids=["toy", "sincos", "arrays"])
def test_translated_functions_equal_numba_bit_for_bit(fn):
    from fxtquad.codegen.native import compile_shared

    ctrl = _Toy(fn)
    law = compile_shared(generate(ctrl, PAPER))
    t, x, xc, r = _cases(3000)
    U, DXC, AUX = law.batch(t, x, xc, r)
    g = ctrl.params(PAPER)
    compiled = njit(error_model="numpy")(fn)
    for i in range(len(t)):
        u, dxc, aux = _numba(compiled, t[i], x[i], xc[i], r[i], g)
        np.testing.assert_array_equal(U[i], u, err_msg=f"case {i}: x = {x[i].tolist()}")
        np.testing.assert_array_equal(DXC[i], dxc)
        np.testing.assert_array_equal(AUX[i], aux)


def test_integer_powers_unroll_as_numba_does():
    """x ** n for a literal n is numba's square-and-multiply sequence (so it is bit-identical)."""
    tr = Translator("p", np.zeros(8))
    fn = _Toy(toy_kernel)
    tr.kernel(fn.kernel.py_func, "p_step", 2)
    poly = next(f for f in tr.out.functions if f.name == "p_poly")
    body = "\n".join(poly.body)
    # x**3 = (1*x)*(x*x), x**4 = 1*((x*x)*(x*x)), x**-2 = 1/(1*(x*x))
    assert "((FQ_LIT(1.0) * tmp" in body and "FQ_POW" not in body
    assert "(FQ_LIT(1.0) / (FQ_LIT(1.0) * (tmp" in body


def _load(tmp_path, body, name="bad_kernel"):
    import importlib.util

    path = tmp_path / f"{name}.py"
    path.write_text(f"import math\n\ndef k(t, x, xc, r, g, u, dxc, aux):\n    {body}\n")
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_globals_are_resolved_through___globals___at_translation_time(tmp_path):
    mod = _load(tmp_path, "u[0] = g[IDX] * x[IDX]", "idx_kernel")
    for idx in (3, 5):
        mod.IDX = idx  # the index constants may be redefined: their value at export time counts
        tr = Translator("k", np.arange(8.0))
        step = tr.kernel(mod.k, "k_step", 0)
        assert list(tr.out.constants) == [idx]
        assert tr.out.constants[idx].value == float(idx)
        assert f"x[{idx} /* IDX */]" in step.text() and "K_IDX" in step.text()


@pytest.mark.parametrize("body, words", [
    ("u[0] = x[0] % 2.0", "Mod"),
    ("u[0] = x[0] // 2.0", "FloorDiv"),
    ("u[0] = min(x[0])", "min"),
    ("x[0] = 1.0", "output arrays"),
    ("u[0] = x[0.5]", "expected int"),
    ("u[0] = [1.0, 2.0][0]", "List"),
    ("u[0] = x.sum()", "attribute"),
    ("q = 1\n    q = 2.0\n    u[0] = q", "changes type"),
    ("u[0] = 1.0 if x[0] else 2.0", "bool"),
    ("u[0] = x[0] and x[1]", "bools"),
    ("print(x)", "no effect"),
    ("for i in range(3):\n        i = 2\n    u[0] = 0.0", "loop variable"),
])
def test_outside_the_subset_is_refused_naming_the_line(body, words, tmp_path):
    mod = _load(tmp_path, body)
    with pytest.raises(UnsupportedError) as err:
        Translator("k", [1.0]).kernel(mod.k, "k_step", 1)
    msg = str(err.value)
    assert words in msg and ("bad_kernel.py:4" in msg or "bad_kernel.py:5" in msg), msg


def test_array_arguments_become_const_pointers_or_out_pointers():
    """A helper's array parameter is ``const`` unless it (or a helper it passes it to) writes into it."""
    tr = Translator("a", np.arange(6.0))
    tr.kernel(array_kernel, "a_step", 2)
    protos = {f.name: f.proto for f in tr.out.functions}
    assert "const FQ_REAL *v" in protos["a_weighted"]
    assert "const FQ_REAL *src" in protos["a_fill"] and "FQ_REAL *out" in protos["a_fill"]
    law = protos["a_law"]
    for ro in ("const FQ_REAL *x", "const FQ_REAL *xc", "const FQ_REAL *r"):
        assert ro in law, law
    for rw in ("FQ_REAL *u", "FQ_REAL *dxc", "FQ_REAL *aux"):
        assert rw in law and "const " + rw not in law, law


_WRITES_X = """
from fxtquad._jit import jit_helper

@jit_helper
def poke(v, i):
    v[i] = 1.0

def k(t, x, xc, r, g, u, dxc, aux):
    poke(x, 0)
    u[0] = x[0]
"""

_VOID_VALUE = """
from fxtquad._jit import jit_helper

@jit_helper
def poke(v, i):
    v[i] = 1.0

def k(t, x, xc, r, g, u, dxc, aux):
    u[0] = poke(u, 1)
"""


@pytest.mark.parametrize("src, words", [(_WRITES_X, "read-only"), (_VOID_VALUE, "as a statement")],
                         ids=["writes-read-only", "void-as-value"])
def test_array_arguments_are_refused_where_c_would_differ(src, words, tmp_path):
    import importlib.util

    path = tmp_path / "arr_kernel.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("arr_kernel", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(UnsupportedError) as err:
        Translator("k", [1.0]).kernel(mod.k, "k_step", 1)
    assert words in str(err.value) and "arr_kernel.py:" in str(err.value), str(err.value)


def test_real_literals_round_trip_and_keep_the_sign():
    for v in (0.1, 1e-300, 2.5e17, 1.2217304763960306, 1.0, 0.0):
        lit = real_literal(v)
        assert lit.startswith("FQ_LIT(") and float(lit[7:-1]) == v
    assert real_literal(-0.5) == "(-FQ_LIT(0.5))"
    assert real_literal(-0.0) == "(-FQ_LIT(0.0))"
    assert real_literal(math.inf) == "((FQ_REAL)HUGE_VAL)" and real_literal(-math.inf) == "(-(FQ_REAL)HUGE_VAL)"
    with pytest.raises(UnsupportedError):
        real_literal(math.nan)


def test_locals_never_clash_with_c_names(tmp_path):
    """Locals named like C keywords, math functions, generated temporaries or kernel parameters."""
    body = ("double = x[0]\n    sqrt = x[1]\n    out_ = 2.0\n    tmp1_ = 3.0\n    state = x[2]\n"
            "    u[0] = double + sqrt + out_ + tmp1_ + state")
    mod = _load(tmp_path, body, "clash_kernel")
    src = mod.k.__code__.co_varnames
    assert "double" in src
    step = Translator("k", [1.0]).kernel(mod.k, "k_step", 0).text()
    for c in ("double_ =", "sqrt_ =", "out__ =", "tmp1__ ="):
        assert c in step, step


def test_dotted_layout_constants_resolve_through___globals__(tmp_path):
    """Index layouts as namedtuples (``g[G.k1_xy]``), the form fxtquad.params produces."""
    path = tmp_path / "layout_kernel.py"
    path.write_text("import math\nfrom collections import namedtuple\nL = namedtuple('L', 'a b')(2, 4)\n"
                    "NS = math\n\ndef k(t, x, xc, r, g, u, dxc, aux):\n    u[0] = g[L.b] * x[L.a] + NS.pi\n")
    import importlib.util

    spec = importlib.util.spec_from_file_location("layout_kernel", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    tr = Translator("k", np.arange(6.0))
    text = tr.kernel(mod.k, "k_step", 0).text()
    assert list(tr.out.constants) == [4] and tr.out.constants[4].name == "K_L_B"
    assert "x[2 /* L.a */]" in text and real_literal(math.pi) in text
